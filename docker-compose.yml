# hopper-rrt as a service: Postgres for the result store, a Ray cluster (head + workers) for the
# jobs, one or more job runners, and the REST API (2 worker processes). The runner and the API wait
# for a healthy database and a finished migration.
#
#   cp .env.example .env   # then fill in the three secrets (the commands are in it)
#   docker-compose up -d --scale ray-worker=2        (or: docker compose up -d --scale ray-worker=2)
#
# Secrets come from .env beside this file: the database's password, the API's token and the one Ray
# token every node and client of the cluster shares (Ray's token authentication, RAY_AUTH_MODE=token).
# Published on this host's loopback only: the API (API_PORT, 8000) and the Ray dashboard
# (RAY_DASHBOARD_PORT, 8265; it asks for the token). Ray's GCS port stays inside the compose network.
# No top-level `name:` (Debian's docker-compose 1.29 refuses it): set COMPOSE_PROJECT_NAME instead.

# Each service gets only the secrets it uses: the database's password (in its URL) where the store is
# opened, the API's token in the API, Ray's token on the cluster's nodes and its driver (the runner).
x-hopper-env: &hopper-env
  HOPPER_CHECKPOINT_DIR: /data/checkpoints
  HOPPER_ALLOWED_HOSTS: localhost,127.0.0.1,api
  HOPPER_RUN_JOBS: "false"  # the runner service runs the jobs
  RAY_ADDRESS: ray-head:6379
  RAY_AUTH_MODE: token
x-database-url: &database-url postgresql+psycopg://hopper:${POSTGRES_PASSWORD:?set POSTGRES_PASSWORD in .env}@postgres:5432/hopper
x-ray-token: &ray-token ${RAY_AUTH_TOKEN:?set RAY_AUTH_TOKEN in .env}

services:
  postgres:
    image: ${POSTGRES_IMAGE:-postgres:15}
    environment:
      POSTGRES_USER: hopper
      POSTGRES_PASSWORD: ${POSTGRES_PASSWORD:?set POSTGRES_PASSWORD in .env}
      POSTGRES_DB: hopper
    volumes:
      - pgdata:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -h 127.0.0.1 -U hopper -d hopper"]
      interval: 2s
      timeout: 3s
      retries: 30

  migrate:
    build: .
    image: ${HOPPER_IMAGE:-hopper-rrt:latest}
    command: ["hopper", "db", "upgrade"]
    environment:
      <<: *hopper-env
      HOPPER_DATABASE_URL: *database-url
    depends_on:
      postgres:
        condition: service_healthy
    restart: "no"

  ray-head:
    image: ${HOPPER_IMAGE:-hopper-rrt:latest}
    # --num-cpus=0: the head schedules and keeps the cluster's state; the workers solve
    command: ["ray", "start", "--head", "--port=6379", "--dashboard-host=0.0.0.0", "--num-cpus=0", "--block"]
    environment:
      <<: *hopper-env
      RAY_AUTH_TOKEN: *ray-token
    ports:
      - "127.0.0.1:${RAY_DASHBOARD_PORT:-8265}:8265"
    shm_size: 1gb
    depends_on:
      migrate:
        condition: service_completed_successfully

  ray-worker:
    image: ${HOPPER_IMAGE:-hopper-rrt:latest}
    command: ["ray", "start", "--address=ray-head:6379", "--num-cpus=2", "--block"]
    environment:
      <<: *hopper-env
      RAY_AUTH_TOKEN: *ray-token
    shm_size: 1gb
    depends_on:
      - ray-head

  runner:
    image: ${HOPPER_IMAGE:-hopper-rrt:latest}
    shm_size: 1gb
    # a node of the cluster without CPUs: Ray connects a driver only from one of its nodes
    command: ["hopper", "runner", "--join-cluster"]
    environment:
      <<: *hopper-env
      HOPPER_DATABASE_URL: *database-url
      RAY_AUTH_TOKEN: *ray-token
    volumes:
      - checkpoints:/data/checkpoints
    depends_on:
      migrate:
        condition: service_completed_successfully
      ray-head:
        condition: service_started
    restart: unless-stopped

  api:
    image: ${HOPPER_IMAGE:-hopper-rrt:latest}
    command: ["hopper", "serve", "--host", "0.0.0.0", "--port", "8000", "--workers", "2"]
    environment:
      <<: *hopper-env
      HOPPER_DATABASE_URL: *database-url
      HOPPER_API_TOKEN: ${HOPPER_API_TOKEN:?set HOPPER_API_TOKEN in .env}
    ports:
      - "127.0.0.1:${API_PORT:-8000}:8000"
    volumes:
      - checkpoints:/data/checkpoints
    depends_on:
      postgres:
        condition: service_healthy
      migrate:
        condition: service_completed_successfully
    healthcheck:
      test: ["CMD", "python3", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/health')"]
      interval: 5s
      timeout: 5s
      retries: 12
    restart: unless-stopped

volumes:
  pgdata:
  checkpoints:
