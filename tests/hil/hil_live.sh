#!/usr/bin/env bash
# HIL live run: boots the VM of ARCH with RSU (i2x-rsu built for ARCH) inside;
# `i2x-rsu live --recording-clock --can vcan0 --tracks` runs while canplayer
# replays the controller log of a slice of RECORDING (3 s; MODE faults: 4.5 s with
# the controller silent for 2 s, corrupt frames and error frames). The host
# then checks (live_check.py compare) that vcan0 carried the log frame for
# frame, that live equals `i2x-rsu replay` of the same tracks with the frames
# as they arrived (same cycles, predictions to 1e-4 m, same signal state and
# counters), reports how far it is from replay of the log's own times, and in
# faults mode that the silence was flagged stale, every corrupt frame counted
# and the controller recovered.
#   tests/hil/hil_live.sh ARCH WORK_DIR MODE RSU DBC RECORDING START_S HOST_RSU_CMD HOST_INSPECT_CMD [NUMERIC]
# (the host commands may carry an emulator prefix, e.g. "qemu-aarch64 -L ... i2x-rsu")
# NUMERIC (float, the default, or fixed): the model's numeric path in the clean
# run, `--numeric NUMERIC` on the VM's live run and the host's replays alike.
set -euo pipefail
arch=$1 root=$(realpath -m "$2") mode=$3 rsu=$4 dbc=$5 recording=$6 start=$7 host_rsu=$8 host_inspect=$9
numeric=${10:-float}
here=$(cd "$(dirname "$0")" && pwd)
work="$root/live-$mode-$arch"
export I2X_HIL_CACHE="$root/debs-$arch"
check=(/usr/bin/python3 "$here/live_check.py")

payload="$work/payload"
rm -rf "$work" && mkdir -p "$payload"
# Whichever predictor the build has. Without a choice (constant velocity):
# 3 s (30 cycles) clean, 4.5 s with faults. Once i2x-rsu offers --predictor,
# the clean run predicts with the model on a 1.5 s slice and the VM profile
# whose deadline it meets under TCG (seconds a cycle: boards/profiles/
# hil-vm-model.toml); the fault run, which is about the signal path, keeps
# constant velocity and the 10 Hz pace.
# (The help text is read whole first: `grep -q` in a pipe would end it early,
# and under pipefail the SIGPIPE would read as "no --predictor".)
profile=hil-vm seconds=3 args=""
help=$($host_rsu replay --help 2>/dev/null || true)
if grep -q -- '--predictor' <<<"$help"; then
  # The card (history length, horizon, dt) and the model's start-up inputs
  # travel with the payload; both sides read them relative to its folder.
  if [ "$mode" = faults ]; then args="--predictor cv --model-card model_card.json"; else
    args="--predictor model --model-card model_card.json --map map.json"
    args+=" --signal-heads traffic_lights.csv"
    # An i2x-rsu without --numeric has the float model only.
    if grep -q -- '--numeric' <<<"$help"; then args+=" --numeric $numeric"; fi
    profile=hil-vm-model seconds=1.5
  fi
fi
[ "$mode" = faults ] && seconds=4.5
"${check[@]}" slice "$recording" "$start" "$seconds" "$payload"
echo "$args" > "$payload/rsu_args"
faults=()
if [ "$mode" = faults ]; then
  mv "$payload/can.log" "$work/recording_can.log"
  "${check[@]}" faults "$work/recording_can.log" "$payload/can.log" "$work/faults.json"
  faults=(--faults "$work/faults.json")
fi
cp "$here/live/run.sh" "$dbc" "$payload/"
if [[ "$args" == *model-card* ]]; then
  cp "$here/../../models/i2xtraj-rt/model_card.json" "$recording/map.json" \
    "$recording/traffic_lights.csv" "$payload/"
fi
cp "$rsu" "$payload/i2x-rsu"
# The VM holds glibc, libstdc++ and libgcc only: any other shared library the
# binary links (a native build's --http links cpp-httplib and, through it,
# OpenSSL and zlib) travels in the payload's lib/. A cross binary has none
# (ldd cannot read it: nothing to copy).
mkdir -p "$payload/lib"
{ ldd "$rsu" 2>/dev/null || true; } | awk '$2 == "=>" && $3 ~ /^\// {print $3}' | while read -r lib; do
  case "$(basename "$lib")" in
    libc.so*|libm.so*|libpthread.so*|libdl.so*|librt.so*|ld-linux*|libstdc++.so*|libgcc_s.so*) ;;
    *) cp -L "$lib" "$payload/lib/" ;;
  esac
done
cp "$here/../../boards/profiles/$profile.toml" "$payload/board.toml"
bash "$here/build-vm.sh" "$arch" "$work/vm" "$payload"
bash "$here/run-vm.sh" "$arch" "$work/vm" "$work/result" 600
"${check[@]}" compare "$work" --rsu "$host_rsu" --inspect "$host_inspect" "${faults[@]}"
