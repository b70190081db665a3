# One image for the API, the job runner, the Ray head and the Ray workers; it runs as the user hopper.
#
# Built on a Debian base with Python 3.11 (BASE): python:3.11-slim where a registry is reachable, or
# the one `make deploy-test` makes from Debian's packages where none is (deploy/base-images.sh:
# debootstrap, then docker import). The build context's deploy/context/ may hold what the build
# stage alone uses and the image never keeps: a CA bundle for the package index (ca.crt) and local
# wheels (wheels/, e.g. torch 2.13.0's CPU wheel).
ARG BASE=python:3.11-slim

FROM ${BASE} AS build
COPY deploy/context/ /tmp/context/
COPY pyproject.toml README.md /src/
COPY workers /src/workers
COPY db /src/db
COPY service /src/service
# (PIP_CERT only when a bundle was given; the index's own settings stay the image's defaults)
RUN python3 -m venv /opt/hopper \
 && if [ -f /tmp/context/ca.crt ]; then export PIP_CERT=/tmp/context/ca.crt; fi \
 && /opt/hopper/bin/pip install --no-cache-dir --disable-pip-version-check --find-links /tmp/context/wheels "/src[cluster]"

FROM ${BASE}
RUN useradd --create-home --uid 1000 --shell /usr/sbin/nologin hopper \
 && mkdir -p /data/checkpoints && chown hopper:hopper /data/checkpoints
COPY --from=build /opt/hopper /opt/hopper
ENV PATH=/opt/hopper/bin:$PATH PYTHONUNBUFFERED=1 HOPPER_CHECKPOINT_DIR=/data/checkpoints
USER hopper
WORKDIR /home/hopper
EXPOSE 8000
CMD ["hopper", "serve", "--host", "0.0.0.0", "--port", "8000"]
