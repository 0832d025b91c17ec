#!/usr/bin/env bash
# HIL: boots the VM of ARCH with PROBE (built for ARCH) inside, replays the
# controller log onto vcan0 with canplayer while the probe reads it through
# the project's SocketCanSource and DBC codec. Passes when the probe received
# exactly the log's frames, in order, and its codec accepted and rejected
# exactly what the host's i2x-inspect decodes from the log itself.
#   tests/hil/hil_socketcan.sh ARCH WORK_DIR PROBE DBC INSPECT_COMMAND...
# (INSPECT_COMMAND may carry an emulator prefix, e.g. qemu-aarch64 -L ... i2x-inspect)
set -euo pipefail
arch=$1 root=$(realpath -m "$2") probe=$3 dbc=$4
shift 4
inspect=("$@")
here=$(cd "$(dirname "$0")" && pwd)
work="$root/socketcan-$arch"
export I2X_HIL_CACHE="$root/debs-$arch"

payload="$work/payload"
rm -rf "$payload" && mkdir -p "$payload"
cp "$here/socketcan/run.sh" "$here/socketcan/controller.log" "$dbc" "$payload/"
cp "$probe" "$payload/socketcan_probe"
bash "$here/build-vm.sh" "$arch" "$work/vm" "$payload"
bash "$here/run-vm.sh" "$arch" "$work/vm" "$work/result"

frames() { sed -E 's/^\([0-9.]+\) [a-z0-9]+ //' "$1"; }
if ! diff <(frames "$payload/controller.log") <(frames "$work/result/frames.log") >"$work/diff.txt"; then
  echo "hil_socketcan $arch: received frames differ from the log ($work/diff.txt):"
  head -20 "$work/diff.txt"; exit 1
fi
expected=$("${inspect[@]}" can --dbc "$dbc" "$payload/controller.log" | tail -1)
/usr/bin/python3 - "$expected" "$work/result/summary.json" <<'PY'
import json, sys
host = json.loads(sys.argv[1])["summary"]
vm = json.load(open(sys.argv[2]))
vm_errors = {k: v for k, v in vm["rejected"].items() if v}
problems = []
if vm["received"] != host["frames"]:
    problems.append(f"received {vm['received']} frames, log has {host['frames']}")
if vm["accepted"] != host["accepted"]:
    problems.append(f"accepted {vm['accepted']}, host decoder accepted {host['accepted']}")
if vm_errors != host["errors"]:
    problems.append(f"rejections {vm_errors} != host {host['errors']}")
if problems:
    sys.exit("hil_socketcan: " + "; ".join(problems))
print(f"hil_socketcan: {vm['received']} frames over vcan0, {vm['accepted']} accepted, "
      f"{vm['groups']} group states, {vm['heartbeats']} heartbeats, rejected {vm_errors}")
PY
