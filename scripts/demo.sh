#!/usr/bin/env bash
# The main job: the bundled 60 s SUMO recording (tracks as roadside perception
# sees them + the signal controller's CAN log) through the RSU runtime on the
# default board profile, as fast as possible; prints the run's summary.
# Extra arguments go to `i2x-rsu replay` (e.g. --realtime, --udp 127.0.0.1:47100).
# The model's numeric path is the board profile's (float on host-x86_64):
# I2X_NUMERIC=fixed scripts/demo.sh (or scripts/demo.sh --numeric fixed) runs the
# fixed-point model instead.
set -euo pipefail
numeric=()
if [ -n "${I2X_NUMERIC:-}" ]; then numeric=(--numeric "$I2X_NUMERIC"); fi
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
cmake --preset host-release >/dev/null
cmake --build --preset host-release -j "$(nproc)" --target i2x-rsu i2x-inspect
out=build/demo
rm -f "$out/payloads.cap"
build/host-release/runtime/i2x-rsu replay \
  --recording sim/sample/recordings/demo_medium_0_sparse_r0 --board host-x86_64 \
  --capture "$out/payloads.cap" --stats-json "$out/stats.json" "${numeric[@]}" "$@"
echo "payload fragments: $out/payloads.cap  statistics: $out/stats.json"
echo "decode them: build/host-release/io/inspect/i2x-inspect payload $out/payloads.cap"
/usr/bin/python3 scripts/plot_cycle.py --capture "$out/payloads.cap" --cycle 300 \
  --map sim/sample/recordings/demo_medium_0_sparse_r0/map.json --out "$out/cycle_300.png"
