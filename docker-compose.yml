# hopper-rrt as a service: Postgres for the result store, a Ray cluster (head + workers) for the
# jobs, and the REST API. The API waits for a healthy database and a finished migration.
name: hopper-rrt

x-hopper-env: &hopper-env
  HOPPER_DATABASE_URL: postgresql+psycopg://hopper:hopper@postgres:5432/hopper
  HOPPER_CHECKPOINT_DIR: /data/checkpoints
  RAY_ADDRESS: ray-head:6379

services:
  postgres:
    image: postgres:15
    environment:
      POSTGRES_USER: hopper
      POSTGRES_PASSWORD: hopper
      POSTGRES_DB: hopper
    volumes:
      - pgdata:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U hopper -d hopper"]
      interval: 5s
      timeout: 3s
      retries: 20

  migrate:
    build: .
    image: hopper-rrt:latest
    command: ["hopper", "db", "upgrade"]
    environment: *hopper-env
    depends_on:
      postgres:
        condition: service_healthy
    restart: "no"

  ray-head:
    image: hopper-rrt:latest
    command: ["ray", "start", "--head", "--port=6379", "--dashboard-host=0.0.0.0", "--num-cpus=2", "--block"]
    environment: *hopper-env
    shm_size: 2gb
    volumes:
      - checkpoints:/data/checkpoints
    depends_on:
      migrate:
        condition: service_completed_successfully

  ray-worker:
    image: hopper-rrt:latest
    command: ["ray", "start", "--address=ray-head:6379", "--num-cpus=2", "--block"]
    environment: *hopper-env
    shm_size: 2gb
    volumes:
      - checkpoints:/data/checkpoints
    depends_on:
      - ray-head
    deploy:
      replicas: 2

  api:
    image: hopper-rrt:latest
    command: ["hopper", "serve", "--host", "0.0.0.0", "--port", "8000"]
    environment: *hopper-env
    ports:
      - "8000:8000"
    volumes:
      - checkpoints:/data/checkpoints
    depends_on:
      postgres:
        condition: service_healthy
      migrate:
        condition: service_completed_successfully
      ray-head:
        condition: service_started
    healthcheck:
      test: ["CMD", "python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/health')"]
      interval: 10s
      timeout: 5s
      retries: 6

volumes:
  pgdata:
  checkpoints:
