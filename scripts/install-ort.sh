#!/usr/bin/env bash
# Installs ONNX Runtime from the npm package onnxruntime-node (no install
# scripts run, so nothing is downloaded besides the package itself) into the
# gitignored folder .deps/ort/. Idempotent: does nothing when the pinned version
# is already there. Prints where libonnxruntime.so.1 lives for this machine, for
# the model's parity test and the benchmarks.
#
#   scripts/install-ort.sh            install if missing, print the library path
#   scripts/install-ort.sh --libdir   print only the folder holding libonnxruntime.so.1
set -euo pipefail
cd "$(dirname "$0")/.."

ORT_VERSION=1.30.0
prefix="$PWD/.deps/ort"
pkg="$prefix/node_modules/onnxruntime-node"

case "$(uname -m)" in
  x86_64) arch=x64 ;;
  aarch64) arch=arm64 ;;
  *) echo "install-ort: no onnxruntime-node binaries for $(uname -m)" >&2; exit 1 ;;
esac

installed_version() {
  [ -f "$pkg/package.json" ] && node -p "require('$pkg/package.json').version" 2>/dev/null || true
}

# Tests may call this in parallel (ctest -j): one installer at a time.
mkdir -p "$prefix"
exec 9>"$prefix/.install.lock"
flock 9

if [ "$(installed_version)" != "$ORT_VERSION" ]; then
  [ -f "$prefix/package.json" ] || echo '{"name":"i2x-ort","private":true}' >"$prefix/package.json"
  echo "install-ort: installing onnxruntime-node@$ORT_VERSION into $prefix" >&2
  npm install --prefix "$prefix" --ignore-scripts --no-audit --no-fund --silent \
    "onnxruntime-node@$ORT_VERSION" </dev/null >&2
fi

libdir="$pkg/bin/napi-v6/linux/$arch"
if [ ! -f "$libdir/libonnxruntime.so.1" ]; then
  libdir="$(dirname "$(find "$pkg/bin" -path "*linux/$arch/libonnxruntime.so.1" | head -n1)")"
fi
[ -f "$libdir/libonnxruntime.so.1" ] || { echo "install-ort: libonnxruntime.so.1 not found under $pkg" >&2; exit 1; }

if [ "${1:-}" = "--libdir" ]; then
  echo "$libdir"
else
  echo "install-ort: onnxruntime-node $ORT_VERSION ready; libonnxruntime.so.1 in $libdir"
fi
