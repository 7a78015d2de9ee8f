#!/usr/bin/env bash
# Installs every Debian bookworm package that dtfcn needs to build, test and run.
# Idempotent and non-interactive; run as root (the README, .ci/run and the
# Dockerfile all call it). Fails loudly on the first error.
#
#   deploy/install-deps.sh            build + test + run dependencies
#   deploy/install-deps.sh --build    what a build without tests needs (the image's build stage)
#   deploy/install-deps.sh --runtime  only the shared libraries the binaries need
#   deploy/install-deps.sh --image    the tools that build and run the image (podman, debootstrap)
set -euo pipefail

if [[ $(id -u) -ne 0 ]]; then
  echo "install-deps.sh: must run as root (it calls apt-get)" >&2
  exit 1
fi

export DEBIAN_FRONTEND=noninteractive

runtime_packages=(
  libtorch1.13 libgrpc++1.51 libprotobuf32 libabsl20220623
  libprometheus-cpp-core1.0 libprometheus-cpp-pull1.0 libsqlite3-0 libpng16-16 libcairo2 fonts-dejavu-core
  # LibTorch sends matrix products to libblas.so.3; the reference BLAS is ~20x slower.
  libopenblas0-pthread
  ca-certificates
)

build_packages=(
  build-essential cmake ninja-build ccache pkg-config git
  libtorch-dev
  libgrpc++-dev libgrpc-dev protobuf-compiler-grpc libprotobuf-dev protobuf-compiler
  prometheus-cpp-dev libabsl-dev
  libsqlite3-dev libpng-dev zlib1g-dev libcairo2-dev
  # The image's runtime stage: deploy/runtime-libs.py picks and trims the libraries it copies.
  python3 patchelf
)

test_packages=(
  # The sanitizer and fuzzer builds.
  clang lld libclang-rt-14-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  # Real CMU recordings used by the tests and the quickstart.
  assimp-testmodels
  # Tools used by tests: HTTP scrapes, certificates, the Python ecosystem check, promtool.
  curl openssl python3 python3-grpcio python3-protobuf python3-yaml prometheus
  # The JSON output schema check, the SQLite ingest check and the guide's jq line (tests/integration).
  python3-jsonschema sqlite3 jq
  # dtfcn view's pages in a real browser (tests/integration/view_test.sh).
  chromium chromium-driver python3-selenium
  # The Python client package: installed with pip into a venv, tested with pytest.
  python3-numpy python3-pip python3-venv python3-setuptools python3-wheel python3-pytest
  # The study plots (docs/results) and the PyTorch-from-Python comparison benchmark.
  gnuplot-nox python3-torch
)

# deploy/image.sh and tests/deploy/image_test.sh; runc where crun cannot set
# rlimits (deploy/README.md); catatonit is the pause process `podman kube play`
# starts first in every pod (without it: "finding pause binary").
image_packages=(podman runc catatonit debootstrap uidmap curl python3-yaml python3-grpcio)

packages=("${runtime_packages[@]}")
case "${1:-}" in
  --runtime) ;;
  --image) packages=("${image_packages[@]}") ;;
  --build) packages+=("${build_packages[@]}") ;;
  "") packages+=("${build_packages[@]}" "${test_packages[@]}") ;;
  *) echo "install-deps.sh: unknown option $1 (--build, --runtime, --image or none)" >&2; exit 2 ;;
esac

# Skip the slow apt-get update when everything is already installed.
missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if ((${#missing[@]})); then
  echo "install-deps.sh: installing ${#missing[@]} package(s): ${missing[*]}"
  apt-get update -q
  apt-get install -y -q --no-install-recommends "${missing[@]}"
else
  echo "install-deps.sh: all ${#packages[@]} packages already installed"
fi

# Make sure libblas.so.3 resolves to OpenBLAS, not the reference implementation.
blas_alt=$(update-alternatives --list libblas.so.3-x86_64-linux-gnu 2>/dev/null | grep openblas-pthread | head -n1 || true)
if [[ -n "$blas_alt" ]]; then
  update-alternatives --set libblas.so.3-x86_64-linux-gnu "$blas_alt" >/dev/null
fi
lapack_alt=$(update-alternatives --list liblapack.so.3-x86_64-linux-gnu 2>/dev/null | grep openblas-pthread | head -n1 || true)
if [[ -n "$lapack_alt" ]]; then
  update-alternatives --set liblapack.so.3-x86_64-linux-gnu "$lapack_alt" >/dev/null
fi
echo "install-deps.sh: libblas.so.3 -> $(readlink -f /etc/alternatives/libblas.so.3-x86_64-linux-gnu 2>/dev/null || echo unknown)"
