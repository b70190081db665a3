#!/usr/bin/env bash
# `make deploy-test`: the compose stack built and brought up here as an air-gapped site would, used
# through its API with the token, checked, and taken down (no container, volume or network left).
#
#  1. Debian's docker.io, docker-compose (1.29) and debootstrap, installed when missing; dockerd
#     started when no daemon answers (and stopped at the end if this script started it).
#  2. Base images from Debian's packages when none can be pulled (deploy/base-images.sh), the
#     Postgres image from Debian's postgresql (deploy/postgres/), the app image (Dockerfile) with the
#     host's CA bundle and local wheels in its build stage only.
#  3. COMPOSE_PROJECT_NAME=hopper-deploy-test, fresh secrets in an env file of its own:
#     up --scale ray-worker=2; an optimisation job, a training job and a plan through the API;
#     `hopper db check` inside the stack; down -v.
set -euo pipefail
cd "$(dirname "$0")/.."
export COMPOSE_PROJECT_NAME=hopper-deploy-test
T0=$SECONDS
say() { printf '[deploy-test %4ds] %s\n' "$((SECONDS - T0))" "$*"; }

# --- 1. the tools ------------------------------------------------------------------------------
need=()
command -v dockerd >/dev/null || need+=(docker.io)
command -v docker-compose >/dev/null || need+=(docker-compose)
command -v debootstrap >/dev/null || need+=(debootstrap)
if ((${#need[@]})); then
  say "installing ${need[*]} (Debian's packages)"
  DEBIAN_FRONTEND=noninteractive apt-get install -y -q "${need[@]}" >/tmp/hopper-deploy-apt.log 2>&1 \
    || { apt-get update -q >/dev/null 2>&1 && DEBIAN_FRONTEND=noninteractive apt-get install -y -q "${need[@]}"; }
fi
DOCKER=/usr/bin/docker; [ -x "$DOCKER" ] || DOCKER="$(command -v docker)"
STARTED_DOCKERD=""
if ! "$DOCKER" info >/dev/null 2>&1; then
  say "starting dockerd"
  nohup dockerd >/tmp/hopper-dockerd.log 2>&1 &
  STARTED_DOCKERD=$!
  for _ in $(seq 1 60); do "$DOCKER" info >/dev/null 2>&1 && break; sleep 1; done
  "$DOCKER" info >/dev/null 2>&1 || { tail -n 30 /tmp/hopper-dockerd.log; exit 1; }
fi

ENV_FILE="$(mktemp /tmp/hopper-deploy-env.XXXXXX)"
COMPOSE=(docker-compose --env-file "$ENV_FILE" -f docker-compose.yml)
cleanup() {
  say "taking the stack down"
  "${COMPOSE[@]}" down -v --remove-orphans >/dev/null 2>&1 || true
  left="$("$DOCKER" ps -a --filter "label=com.docker.compose.project=$COMPOSE_PROJECT_NAME" -q | wc -l)"
  say "containers left: $left"
  rm -f "$ENV_FILE" deploy/context/ca.crt deploy/context/wheels/*.whl
  if [ -n "$STARTED_DOCKERD" ]; then kill "$STARTED_DOCKERD" 2>/dev/null || true; wait "$STARTED_DOCKERD" 2>/dev/null || true; fi
}
trap cleanup EXIT

# --- 2. the images -----------------------------------------------------------------------------
if "$DOCKER" pull -q python:3.11-slim >/dev/null 2>&1; then
  BASE=python:3.11-slim
else
  say "no registry answers (pulling python:3.11-slim failed): base images from Debian's packages"
  PATH="$(dirname "$DOCKER"):/usr/sbin:$PATH" bash deploy/base-images.sh
  BASE=hopper-base:bookworm
fi
if "$DOCKER" pull -q postgres:15 >/dev/null 2>&1; then
  POSTGRES_IMAGE=postgres:15
else
  t=$SECONDS
  "$DOCKER" build -q -t hopper-postgres:15 deploy/postgres >/dev/null
  POSTGRES_IMAGE=hopper-postgres:15
  say "image $POSTGRES_IMAGE built in $((SECONDS - t)) s"
fi
# the build stage's own inputs, never part of the image: the CA bundle the package index is signed
# with here, and the local wheels pip finds (torch 2.13.0's CPU wheel)
[ -f /etc/ssl/certs/ca-certificates.crt ] && cp /etc/ssl/certs/ca-certificates.crt deploy/context/ca.crt
for dir in $(pip config list 2>/dev/null | sed -n "s/.*find-links='\(.*\)'/\1/p" | sort -u); do
  [ -d "$dir" ] && cp "$dir"/*.whl deploy/context/wheels/ 2>/dev/null || true
done
t=$SECONDS
"$DOCKER" build -q --build-arg BASE="$BASE" -t hopper-rrt:latest . >/dev/null
say "image hopper-rrt:latest built in $((SECONDS - t)) s ($("$DOCKER" image inspect -f '{{.Size}}' hopper-rrt:latest | awk '{printf "%.0f MB", $1/1e6}'))"
user="$("$DOCKER" run --rm hopper-rrt:latest id -un)"
[ "$user" = hopper ] || { say "the image runs as $user, not hopper"; exit 1; }
if "$DOCKER" run --rm hopper-rrt:latest sh -c 'test -e /tmp/context || env | grep -qi PIP_CERT'; then
  say "the build stage's CA bundle reached the image"; exit 1
fi

# --- 3. the stack ------------------------------------------------------------------------------
API_PORT="$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')"
TOKEN="$(python3 -c 'import secrets; print(secrets.token_urlsafe(32))')"
cat >"$ENV_FILE" <<EOF
POSTGRES_PASSWORD=$(python3 -c 'import secrets; print(secrets.token_urlsafe(24))')
HOPPER_API_TOKEN=$TOKEN
RAY_AUTH_TOKEN=$(python3 -c 'import secrets; print(secrets.token_hex(32))')
API_PORT=$API_PORT
RAY_DASHBOARD_PORT=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
POSTGRES_IMAGE=$POSTGRES_IMAGE
EOF
t=$SECONDS
"${COMPOSE[@]}" up -d --no-build --scale ray-worker=2 >/tmp/hopper-deploy-up.log 2>&1 \
  || { cat /tmp/hopper-deploy-up.log; "${COMPOSE[@]}" logs --tail 40; exit 1; }
BASE_URL="http://127.0.0.1:$API_PORT"
for _ in $(seq 1 120); do curl -fs "$BASE_URL/health" >/dev/null 2>&1 && break; sleep 1; done
curl -fs "$BASE_URL/health" >/dev/null || { "${COMPOSE[@]}" logs --tail 40; exit 1; }
say "stack up in $((SECONDS - t)) s: $("${COMPOSE[@]}" ps --services | tr '\n' ' ')"

DASH_PORT="$(sed -n 's/^RAY_DASHBOARD_PORT=//p' "$ENV_FILE")"
code="$(curl -s -o /dev/null -w '%{http_code}' "http://127.0.0.1:$DASH_PORT/" || true)"
say "the Ray dashboard on 127.0.0.1:$DASH_PORT answers HTTP $code"
STACK_URL="$BASE_URL" STACK_TOKEN="$TOKEN" python3 deploy/exercise.py \
  || { "${COMPOSE[@]}" logs --tail 60; exit 1; }
"${COMPOSE[@]}" exec -T api hopper db check || { say "hopper db check failed inside the stack"; exit 1; }
say "passed"
