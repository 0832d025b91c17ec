#!/usr/bin/env bash
# Installs every Debian package i2x-rt needs, and nothing from anywhere else.
# Idempotent: only missing packages are installed; `apt-get update` runs once,
# and only when something is missing. Works as root with no stdin.
#
#   scripts/install-deps.sh            everything (build, tests, model, sim, cross, HIL)
#   scripts/install-deps.sh --check    exit 1 if anything is missing, install nothing
set -euo pipefail

export DEBIAN_FRONTEND=noninteractive
SUDO=""
[ "$(id -u)" -eq 0 ] || SUDO="sudo"

host_packages=(
  # build
  build-essential cmake ninja-build pkg-config git ccache
  clang libclang-rt-14-dev clang-format lld
  # C++ libraries
  libeigen3-dev libflatbuffers-dev flatbuffers-compiler
  libgtest-dev libgmock-dev libbenchmark-dev
  libonnx-dev libprotobuf-dev protobuf-compiler libssl-dev
  libcli11-dev nlohmann-json3-dev libtomlplusplus-dev libfmt-dev libboost-dev
  libcpp-httplib-dev
  # oneDNN's int8 matmul: the peer in bench/qgemm_ceiling_bench's int GEMM ceiling (optional there)
  libdnnl-dev
  # Python: model, data, plots (always run as /usr/bin/python3)
  python3 python3-numpy python3-torch python3-onnx python3-matplotlib
  python3-tqdm python3-can python3-scipy python3-pytest libopenblas0-pthread
  # the live view's browser test (headless, driven over DevTools)
  chromium python3-websocket
  # scene generation
  sumo sumo-tools
  # signal controller tooling
  can-utils
  # cross builds and emulation
  g++-aarch64-linux-gnu g++-arm-linux-gnueabihf qemu-user
  # hardware-in-the-loop VM
  qemu-system-x86 qemu-system-arm busybox-static cpio xz-utils
)

cross_arches=(arm64 armhf)
cross_packages=(libgtest-dev libgmock-dev libbenchmark-dev libflatbuffers-dev)

missing=()
is_installed() { dpkg-query -W -f='${Status}' "$1" 2>/dev/null | grep -q "install ok installed"; }

need_arch=0
for arch in "${cross_arches[@]}"; do
  if ! dpkg --print-foreign-architectures | grep -qx "$arch"; then need_arch=1; fi
done

for p in "${host_packages[@]}"; do is_installed "$p" || missing+=("$p"); done
# The ONNX Runtime peer comes from the npm package onnxruntime-node; the machine
# image ships Node.js and npm outside dpkg, and Debian's npm conflicts with it.
command -v npm >/dev/null || missing+=(nodejs npm)
for arch in "${cross_arches[@]}"; do
  for p in "${cross_packages[@]}"; do is_installed "$p:$arch" || missing+=("$p:$arch"); done
done

if [ "${1:-}" = "--check" ]; then
  if [ ${#missing[@]} -eq 0 ] && [ $need_arch -eq 0 ]; then echo "all packages present"; exit 0; fi
  echo "missing: ${missing[*]}"; exit 1
fi

if [ ${#missing[@]} -eq 0 ] && [ $need_arch -eq 0 ]; then
  echo "install-deps: all ${#host_packages[@]} host and $(( ${#cross_arches[@]} * ${#cross_packages[@]} )) cross packages present"
  exit 0
fi

for arch in "${cross_arches[@]}"; do
  dpkg --print-foreign-architectures | grep -qx "$arch" || $SUDO dpkg --add-architecture "$arch"
done
echo "install-deps: installing ${#missing[@]} packages: ${missing[*]}"
$SUDO apt-get update -q </dev/null
$SUDO apt-get install -y -q --no-install-recommends "${missing[@]}" </dev/null
echo "install-deps: done"
