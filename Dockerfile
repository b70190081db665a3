# One image for the API, the Ray head and the Ray workers.
# torch==2.13.0 is pinned in pyproject.toml; for a CPU-only image pass your CPU wheel index:
#   docker build --build-arg PIP_EXTRA_INDEX_URL=<cpu wheel index> .
# The index is a build argument used by the one pip command below, never part of the image's environment.
FROM python:3.11-slim
ARG PIP_EXTRA_INDEX_URL=""
ENV PYTHONUNBUFFERED=1 HOPPER_CHECKPOINT_DIR=/data/checkpoints
WORKDIR /app
COPY pyproject.toml README.md ./
COPY workers ./workers
COPY db ./db
COPY service ./service
RUN PIP_EXTRA_INDEX_URL="${PIP_EXTRA_INDEX_URL}" pip install --no-cache-dir . && mkdir -p /data/checkpoints
EXPOSE 8000
CMD ["hopper", "serve", "--host", "0.0.0.0", "--port", "8000"]
