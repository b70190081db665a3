#!/usr/bin/env bash
# The base images an air-gapped site builds from Debian's packages when no image registry answers:
#   hopper-base:bookworm           python3, python3-venv, ca-certificates (the app's BASE)
#   hopper-postgres-base:bookworm  postgresql (15) (deploy/postgres/Dockerfile's BASE)
# Each is a debootstrap --variant=minbase root file system, `docker import`ed. An image already
# present is kept. MIRROR: the Debian mirror (default: the one apt uses here, else deb.debian.org).
set -euo pipefail
MIRROR="${MIRROR:-$(awk '/^URIs:/ {print $2; exit}' /etc/apt/sources.list.d/debian.sources 2>/dev/null || true)}"
MIRROR="${MIRROR:-http://deb.debian.org/debian}"
WORK="${WORK:-$(mktemp -d /tmp/hopper-rootfs.XXXXXX)}"
trap 'rm -rf "$WORK"' EXIT

image() {  # image TAG PACKAGES
  local tag="$1" packages="$2" root="$WORK/${1%%:*}"
  if docker image inspect "$tag" >/dev/null 2>&1; then
    echo "base image $tag: present"
    return
  fi
  echo "base image $tag: debootstrap bookworm ($packages) from $MIRROR"
  local t0=$SECONDS
  debootstrap --variant=minbase --include="$packages" bookworm "$root" "$MIRROR" >"$WORK/${1%%:*}.log" 2>&1 \
    || { tail -n 20 "$WORK/${1%%:*}.log"; exit 1; }
  rm -rf "$root"/var/cache/apt/archives/*.deb "$root"/var/lib/apt/lists/*
  tar -C "$root" -c . | docker import --change 'ENV LANG=C.UTF-8' - "$tag" >/dev/null
  echo "base image $tag: $(du -sh "$root" | cut -f1) root file system, built in $((SECONDS - t0)) s"
  rm -rf "$root"
}

image hopper-base:bookworm python3,python3-venv,ca-certificates
image hopper-postgres-base:bookworm postgresql,ca-certificates
