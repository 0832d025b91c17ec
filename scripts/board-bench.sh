#!/usr/bin/env bash
# The cycle-time benchmark for a board: cross-builds it with the board's preset
# and packs what the board needs into one tarball (binaries, the libraries they
# need beyond glibc/libstdc++, the board profile, a golden scene, a recording,
# and run.sh), then prints how to run it there. With --qemu it also runs a
# short smoke of the bundle here under qemu-user.
#
#   scripts/board-bench.sh PRESET [--qemu]
#   PRESET: aarch64-cortex-a53 | aarch64-cortex-a72 | aarch64-cortex-a76 | armv7-cortex-a7
#           (or aarch64 / armv7: generic tuning)
#
# On the board (any Linux with glibc >= the build's, e.g. Debian 12 / Ubuntu 22.04+):
#   tar xzf board-bench-PRESET.tar.gz && board-bench-PRESET/run.sh
# run.sh prints the generated model's cycle (Google Benchmark, median of 5) and
# the whole RSU cycle (i2x-rsu replay of the recording at the board's profile:
# p50/p99/max per stage), and writes them to results/.
set -euo pipefail
cd "$(dirname "$0")/.."

preset=${1:-}
qemu=0
[ "${2:-}" = --qemu ] && qemu=1
case "$preset" in
  aarch64*) triplet=aarch64-linux-gnu emulator=qemu-aarch64 ;;
  armv7*) triplet=arm-linux-gnueabihf emulator=qemu-arm ;;
  *) sed -n '2,16p' "$0" | sed 's/^# \{0,1\}//'; exit 2 ;;
esac
board=$(cmake --preset "$preset" -N 2>/dev/null | sed -n 's/^ *I2X_BOARD="\(.*\)"$/\1/p')
profile=boards/profiles/${board:-}.toml
[ -n "$board" ] && [ -f "$profile" ] || profile=boards/profiles/cortex-a72.toml
[ "$preset" != armv7 ] || profile=boards/profiles/cortex-a7.toml

# The generator runs on the build host: cross builds take it from host-release.
if [ ! -x build/host-release/codegen/i2x-codegen ]; then
  cmake --preset host-release >/dev/null
  cmake --build --preset host-release --target i2x-codegen -j "$(nproc)"
fi
cmake --preset "$preset" >/dev/null
cmake --build --preset "$preset" --target i2xtraj_rt_bench i2x-rsu -j "$(nproc)"

build=build/$preset
name=board-bench-$preset
bundle=$build/$name
rm -rf "$bundle" && mkdir -p "$bundle/lib" "$bundle/scene" "$bundle/recording"
cp "$build/bench/i2xtraj_rt_bench" "$build/runtime/i2x-rsu" "$bundle/"
cp models/i2xtraj-rt/golden/scene_01/* "$bundle/scene/"  # bench/i2xtraj_scene.h: default_scene()
# The dense scenes (bench/dense_scene.py, made on this host), the benchmark's RunDense case.
if cmake --build --preset "$preset" --target bench_dense_scenes >/dev/null; then
  mkdir -p "$bundle/dense_scenes"
  for d in "$build"/bench/dense_scenes/dense_*; do cp -r "$d" "$bundle/dense_scenes/"; done
else
  echo "board-bench: no dense scenes (bench_dense_scenes failed): the bundle runs the sparse one" >&2
fi
cp "$profile" "$bundle/board.toml"
cp io/signal_controller.dbc models/i2xtraj-rt/model_card.json "$bundle/"
# Running it as a service (boards/README.md): the unit and the sample /etc config.
mkdir -p "$bundle/systemd" && cp boards/systemd/i2x-rsu.service boards/systemd/i2x-rsu.toml "$bundle/systemd/"
rec=sim/sample/recordings/demo_medium_0_sparse_r0
# The whole recording the model needs: tracks, controller log, the map (lanes and
# each head's signal group) and the stop lines (traffic_lights.csv).
cp "$rec/tracks_observed.csv" "$rec/can.log" "$rec/map.json" "$rec/traffic_lights.csv" "$bundle/recording/"
# Shared libraries a board may lack (Google Benchmark, ...); glibc, libstdc++
# and libgcc come from the board's own system.
for bin in "$bundle/i2xtraj_rt_bench" "$bundle/i2x-rsu"; do
  for lib in $("$triplet-readelf" -d "$bin" | sed -n 's/.*(NEEDED).*\[\(.*\)\]/\1/p'); do
    case "$lib" in libc.so*|libm.so*|libstdc++.so*|libgcc_s.so*|ld-linux*|libpthread.so*|libdl.so*) continue ;; esac
    cp -L "/usr/lib/$triplet/$lib" "$bundle/lib/" 2>/dev/null || cp -L "/usr/$triplet/lib/$lib" "$bundle/lib/"
  done
done
cat > "$bundle/run.sh" <<'EOF'
#!/bin/sh
# On the board: the generated model's cycle, then the whole RSU cycle on a
# recording. I2X_EMULATOR runs it under qemu-user instead (scripts/board-bench.sh --qemu).
# I2X_BENCH_QUICK=1: a short smoke (fewer repetitions, 20 cycles).
set -e
cd "$(dirname "$0")"
export LD_LIBRARY_PATH="$PWD/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
export I2X_GOLDEN_SCENE="$PWD/scene"
[ -d dense_scenes ] && export I2X_DENSE_SCENES="$PWD/dense_scenes"
run=${I2X_EMULATOR:-}
mkdir -p results
reps=5 min_time=1 cycles=0
if [ -n "${I2X_BENCH_QUICK:-}" ]; then reps=1 min_time=0.01 cycles=20; fi
uname -m > results/machine.txt
cat /proc/cpuinfo 2>/dev/null | grep -m1 -iE "model name|CPU part" >> results/machine.txt || true
echo "== generated model, one cycle (board $(sed -n 's/^name = "\(.*\)"/\1/p' board.toml))"
$run ./i2xtraj_rt_bench --benchmark_repetitions=$reps --benchmark_report_aggregates_only=true \
  --benchmark_min_time=$min_time --benchmark_out=results/model_cycle.json \
  --benchmark_out_format=json
# The whole cycle on both numeric paths: the profile's (numeric = ...) is what
# the board runs in service; the other is there to compare.
for numeric in float fixed; do
  echo "== RSU cycle: i2x-rsu replay of the recording, $numeric model"
  $run ./i2x-rsu replay --recording recording --numeric $numeric \
    --profile board.toml --dbc signal_controller.dbc --model-card model_card.json \
    --max-cycles $cycles --predictor model --stats-json results/rsu_cycle_$numeric.json --quiet
done
echo "results in $PWD/results. Float against fixed point on this board:"
echo "  the model alone: BM_I2xTrajRtFloat_Run<I2xTrajRtN{N}> vs BM_I2xTrajRtFixed_Run<I2xTrajRtFixedN{N}>"
echo "    (cpu_time medians) in results/model_cycle.json, at each generated N;"
echo "  the whole cycle: results/rsu_cycle_float.json vs rsu_cycle_fixed.json (stage latencies,"
echo "    model vs fallback cycles); the board profile's numeric = \"$(sed -n 's/^numeric = "\([a-z]*\)".*/\1/p' board.toml)\" is what it runs in service."
EOF
chmod +x "$bundle/run.sh"
tar -C "$build" -czf "$build/$name.tar.gz" "$name"
echo
echo "bundle: $build/$name.tar.gz ($(du -h "$build/$name.tar.gz" | cut -f1)), board profile $(basename "$profile")"
echo "on the board:"
echo "  scp $build/$name.tar.gz BOARD:"
echo "  ssh BOARD 'tar xzf $name.tar.gz && $name/run.sh'"
echo "  scp -r BOARD:$name/results ."

if [ "$qemu" = 1 ]; then
  echo
  echo "== smoke under $emulator (emulated: the times say nothing about the board)"
  I2X_EMULATOR="$emulator -L /usr/$triplet" I2X_BENCH_QUICK=1 "$bundle/run.sh"
fi
