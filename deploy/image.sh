#!/usr/bin/env bash
# Builds the dtfcn image from the Dockerfile with podman (docker where there
# is no podman). With no debian:bookworm-slim image on the machine (no
# registry reachable, say), it first makes one with debootstrap: Debian's
# minimal base, without docs, man pages, translations or apt lists.
#   deploy/image.sh [TAG]          default dtfcn:latest
# Environment: DTFCN_ENGINE (podman or docker), DTFCN_MIRROR (Debian mirror
# for debootstrap, default http://deb.debian.org/debian).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
tag=${1:-dtfcn:latest}
engine=${DTFCN_ENGINE:-$(command -v podman >/dev/null && echo podman || echo docker)}
command -v "$engine" >/dev/null || {
  echo "image.sh: neither podman nor docker found (Debian: apt-get install podman runc; see deploy/README.md)" >&2
  exit 1
}

make_base() {
  command -v debootstrap >/dev/null || { echo "image.sh: no base image, and debootstrap is not installed" >&2; exit 1; }
  [[ $(id -u) -eq 0 ]] || { echo "image.sh: making the base image with debootstrap needs root" >&2; exit 1; }
  local dir
  dir=$(mktemp -d)
  trap 'rm -rf "$dir"' RETURN
  echo "image.sh: making debian:bookworm-slim with debootstrap"
  debootstrap --variant=minbase bookworm "$dir" "${DTFCN_MIRROR:-http://deb.debian.org/debian}" >"$dir.log" 2>&1 ||
    { tail -n 20 "$dir.log" >&2; exit 1; }
  rm -f "$dir.log"
  # As Debian's slim images: later package installs leave these out too.
  cat >"$dir/etc/dpkg/dpkg.cfg.d/docker-slim" <<'CFG'
path-exclude /usr/share/doc/*
path-include /usr/share/doc/*/copyright
path-exclude /usr/share/man/*
path-exclude /usr/share/info/*
path-exclude /usr/share/locale/*
CFG
  find "$dir/usr/share/doc" -mindepth 2 ! -name copyright -delete 2>/dev/null || true
  rm -rf "$dir"/usr/share/{man,info,locale}/* "$dir"/var/lib/apt/lists/* "$dir"/var/cache/apt/archives/*.deb
  tar -C "$dir" -c . | "$engine" import - debian:bookworm-slim >/dev/null
}

if ! "$engine" image inspect debian:bookworm-slim >/dev/null 2>&1; then
  make_base
fi
start=$(date +%s)
"$engine" build -t "$tag" -f "$root/Dockerfile" "$root"
echo "image.sh: built $tag in $(($(date +%s) - start)) s, $("$engine" image inspect "$tag" --format '{{.Size}}' | awk '{printf "%.0f MB", $1 / 1e6}')"
