#!/usr/bin/env bash
# Boots a VM built by build-vm.sh under qemu (TCG, no KVM needed), captures its
# console, and unpacks the files the payload sent back between HIL markers.
#
#   tests/hil/run-vm.sh ARCH VM_DIR RESULT_DIR [TIMEOUT_S]
# Exit status: 0 if the payload's run.sh exited 0, else 1.
set -euo pipefail
arch=$1 vm=$(realpath "$2") result=$(realpath -m "$3") timeout_s=${4:-240}
mkdir -p "$result"
case "$arch" in
  x86_64) qemu=(qemu-system-x86_64 -cpu max -m 512 -append "console=ttyS0 panic=-1 quiet") ;;
  aarch64) qemu=(qemu-system-aarch64 -M virt -cpu cortex-a72 -m 512 -append "console=ttyAMA0 panic=-1 quiet") ;;
  *) echo "run-vm: unknown arch $arch" >&2; exit 2 ;;
esac
console="$result/console.log"
timeout "$timeout_s" "${qemu[@]}" -nographic -no-reboot -smp 1 \
  -kernel "$vm/vmlinuz" -initrd "$vm/initrd.cpio.gz" </dev/null >"$console" 2>&1 || true
tr -d '\r' < "$console" | awk -v dir="$result" '
  /=== HIL-BEGIN / { sub(/.*=== HIL-BEGIN /, ""); name = $1; file = dir "/" name ".b64"; printf "" > file; next }
  /=== HIL-END/ { close(file); file = ""; next }
  file != "" { print >> file }'
for b in "$result"/*.b64; do
  [ -f "$b" ] || continue
  base64 -d "$b" | gunzip > "${b%.b64}" && rm "$b"
done
status=$(tr -d '\r' < "$console" | sed -n 's/.*HIL: run.sh exit \([0-9]*\)$/\1/p' | tail -1)
grep -aq "HIL: vcan0 up" "$console" || { echo "run-vm: vcan0 did not come up (see $console)" >&2; exit 1; }
[ "$status" = 0 ] || { echo "run-vm: payload exit '${status:-none}' (see $console)" >&2; exit 1; }
