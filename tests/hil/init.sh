#!/bin/busybox sh
# PID 1 of the HIL VM: mount, load the CAN stack, bring up vcan0, run the
# payload, print its results between markers on the console, power off.
/bin/busybox --install -s /bin
export PATH=/bin:/sbin:/usr/bin
mount -t proc proc /proc
mount -t sysfs sys /sys
mount -t devtmpfs dev /dev
mount -t tmpfs tmp /tmp
for m in can can-raw can-dev vcan; do insmod /lib/modules/$m.ko || echo "HIL: insmod $m failed"; done
# MTU 72: vcan0 carries CAN FD frames too.
ip link add dev vcan0 type vcan && ip link set vcan0 mtu 72 && ip link set vcan0 up && echo "HIL: vcan0 up"
cd /payload
sh ./run.sh > /tmp/run.log 2>&1
echo "HIL: run.sh exit $?"
# Everything the payload left in /tmp/out goes to the host through the console,
# gzipped (the emulated console is slow under TCG).
for f in /tmp/run.log /tmp/out/*; do
  [ -f "$f" ] || continue
  echo "=== HIL-BEGIN $(basename "$f")"
  gzip -c "$f" | base64
  echo "=== HIL-END"
done
echo "HIL: done"
poweroff -f
