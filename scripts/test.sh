#!/usr/bin/env bash
# The whole test suite, as CI runs it: installs what is missing, then builds and
# tests the host release build (every label but `slow`, the x86_64 HIL VM runs
# among them), the sanitizer build's unit tests, the aarch64 cross build's unit,
# golden and HIL tests (qemu-aarch64, qemu-system-aarch64), the armv7 cross
# build's unit and golden tests (qemu-arm), and a bounded libFuzzer run of every
# decoder (clang); after the aarch64 preset, the board bundle's smoke under
# qemu-aarch64 (scripts/board-bench.sh aarch64 --qemu: the bundle a board
# runs, from the same build, so it cannot rot).
#
#   scripts/test.sh                 everything above
#   scripts/test.sh host-release    one preset only (host-release, host-debug-asan, aarch64, armv7, host-fuzz)
set -euo pipefail
cd "$(dirname "$0")/.."

jobs=$(nproc)
bash scripts/install-deps.sh

presets=("$@")
[ ${#presets[@]} -gt 0 ] || presets=(host-release host-debug-asan aarch64 armv7 host-fuzz)

failed=()
for preset in "${presets[@]}"; do
  echo "=== ${preset}: configure and build"
  # Build only what the preset's tests need: armv7 runs no benchmark (the
  # board bundle's smoke is the aarch64 one), so its bench targets are off.
  extra=()
  [ "$preset" = armv7 ] && extra=(-DI2X_BUILD_BENCH=OFF)
  cmake --preset "$preset" "${extra[@]}" >/dev/null
  cmake --build --preset "$preset" -j "$jobs"
  echo "=== ${preset}: test"
  if ! ctest --preset "$preset" -j "$jobs"; then failed+=("$preset"); fi
  if [ "$preset" = aarch64 ]; then
    echo "=== aarch64: the board bundle's smoke under qemu"
    if ! bash scripts/board-bench.sh aarch64 --qemu; then failed+=("board-bench-aarch64"); fi
  fi
done

if [ ${#failed[@]} -gt 0 ]; then
  echo "FAILED presets: ${failed[*]}"
  exit 1
fi
echo "all presets passed: ${presets[*]}"
