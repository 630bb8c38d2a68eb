#!/usr/bin/env bash
# Make `docker build` of the project's Dockerfile possible on a machine that
# reaches Debian's and PyPI's package servers but no container registry.
#
#   .ci/container-base.sh        # then: docker build --network host -t planner .
#
# 1. installs docker.io and debootstrap from Debian's packages if missing, and
#    starts dockerd if no daemon answers: with the overlay2 storage driver where
#    this kernel mounts overlayfs (a build and each container start then take a
#    fraction of vfs's time, which copies every layer), else with vfs, which
#    needs no kernel support;
# 2. builds a minimal Debian bookworm root with python3, venv and pip, trusting
#    the same CA bundle as this machine (so pip inside a build reaches PyPI as
#    it does here), with `python` and `pip` on PATH and no PEP 668 marker, and
#    imports it as the local image python:3.11-slim, unless that tag exists.
# The stand-in is close to, not the same as, the official image (Debian's
# CPython 3.11.2 under /usr/bin, not /usr/local). Build with --network host.
# Takes about a minute the first time; idempotent afterwards.
set -euo pipefail
TAG=${BASE_TAG:-python:3.11-slim}
need() { command -v "$1" >/dev/null 2>&1; }
if ! need dockerd || ! need debootstrap; then
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq docker.io debootstrap >/dev/null
fi
# Probed where dockerd keeps its layers, whose file system is the one that must take it.
overlay_mounts() {
  local probe ok=1
  mkdir -p /var/lib/docker
  probe=$(mktemp -d -p /var/lib/docker overlay-probe.XXXXXX)
  mkdir -p "$probe"/lower "$probe"/upper "$probe"/work "$probe"/merged
  if mount -t overlay overlay \
      -o "lowerdir=$probe/lower,upperdir=$probe/upper,workdir=$probe/work" \
      "$probe/merged" 2>/dev/null; then
    umount "$probe/merged" || return 1  # never remove the layers of a live mount
    ok=0
  fi
  rm -rf "$probe"
  return $ok
}
start_dockerd() {
  dlog=$(mktemp -t dockerd.XXXXXX.log)
  nohup dockerd --storage-driver="$1" >"$dlog" 2>&1 &
  local pid=$!
  for _ in $(seq 60); do
    docker info >/dev/null 2>&1 && return 0
    kill -0 "$pid" 2>/dev/null || break
    sleep 1
  done
  kill "$pid" 2>/dev/null || true
  wait "$pid" 2>/dev/null || true
  echo "dockerd --storage-driver=$1 did not start; see $dlog" >&2
  return 1
}
if ! docker info >/dev/null 2>&1; then
  { overlay_mounts && start_dockerd overlay2; } || start_dockerd vfs || exit 1
fi
if docker image inspect "$TAG" >/dev/null 2>&1; then
  echo "$TAG already present"; exit 0
fi
root=$(mktemp -d)
chmod 755 "$root"  # the image root: mktemp makes it 0700, which locks out non-root users
trap 'rm -rf "$root"' EXIT
debootstrap --variant=minbase --include=python3,python3-venv,python3-pip,ca-certificates \
  bookworm "$root" >"$root.log" 2>&1 \
  || { echo "debootstrap failed; see $root.log" >&2; exit 1; }
cp /etc/ssl/certs/ca-certificates.crt "$root/etc/ssl/certs/ca-certificates.crt"
rm -f "$root"/usr/lib/python3*/EXTERNALLY-MANAGED
ln -sf /usr/bin/python3 "$root/usr/local/bin/python"
ln -sf /usr/bin/pip3 "$root/usr/local/bin/pip"
tar -C "$root" -c . | docker import -c 'ENV PATH=/usr/local/bin:/usr/bin:/bin:/usr/sbin:/sbin' - "$TAG" >/dev/null
echo "$TAG built locally"
