# hopper-rrt as a service: Postgres for the result store, a Ray cluster (head + workers) for the
# jobs, and the REST API. The API waits for a healthy database and a finished migration.
# Secrets come from .env beside this file (see .env.example): the database's password and the one
# Ray token every node and client of the cluster shares (Ray's token authentication, RAY_AUTH_MODE=token).
# Nothing is published beyond this host: the API and the Ray dashboard on 127.0.0.1 only.

x-hopper-env: &hopper-env
  HOPPER_DATABASE_URL: postgresql+psycopg://hopper:${POSTGRES_PASSWORD:?set POSTGRES_PASSWORD in .env}@postgres:5432/hopper
  HOPPER_CHECKPOINT_DIR: /data/checkpoints
  HOPPER_ALLOWED_HOSTS: localhost,127.0.0.1,api
  RAY_ADDRESS: ray-head:6379
  RAY_AUTH_MODE: token
  RAY_AUTH_TOKEN: ${RAY_AUTH_TOKEN:?set RAY_AUTH_TOKEN in .env (ray get-auth-token --generate prints one)}

services:
  postgres:
    image: postgres:15
    environment:
      POSTGRES_USER: hopper
      POSTGRES_PASSWORD: ${POSTGRES_PASSWORD:?set POSTGRES_PASSWORD in .env}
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
    ports:
      - "127.0.0.1:8265:8265"  # the dashboard, on this host only (it asks for the token)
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
      - "127.0.0.1:8000:8000"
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
