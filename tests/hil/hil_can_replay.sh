#!/usr/bin/env bash
# HIL: boots the VM of ARCH, replays a controller candump log onto vcan0 with
# canplayer and records the bus with candump inside the VM; passes when the
# recorded frames are exactly the log's frames, in order.
#   tests/hil/hil_can_replay.sh ARCH WORK_DIR
set -euo pipefail
arch=$1 work=$(realpath -m "$2")/can_replay-$arch
export I2X_HIL_CACHE=$(realpath -m "$2")/debs-$arch
here=$(cd "$(dirname "$0")" && pwd)
bash "$here/build-vm.sh" "$arch" "$work/vm" "$here/can_replay"
bash "$here/run-vm.sh" "$arch" "$work/vm" "$work/result"
frames() { sed -E 's/^\([0-9.]+\) [a-z0-9]+ //' "$1"; }
if ! diff <(frames "$here/can_replay/controller.log") <(frames "$work/result/captured.log") >"$work/diff.txt"; then
  echo "hil_can_replay: frames differ ($work/diff.txt):"; head -20 "$work/diff.txt"; exit 1
fi
echo "hil_can_replay $arch: $(wc -l < "$work/result/captured.log") frames replayed and recorded identically"
