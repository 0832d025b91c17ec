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
ip link add dev vcan0 type vcan && ip link set vcan0 up && echo "HIL: vcan0 up"
cd /payload
sh ./run.sh > /tmp/run.log 2>&1
echo "HIL: run.sh exit $?"
# Everything the payload left in /tmp/out goes to the host through the console.
for f in /tmp/run.log /tmp/out/*; do
  [ -f "$f" ] || continue
  echo "=== HIL-BEGIN $(basename "$f")"
  base64 "$f"
  echo "=== HIL-END"
done
echo "HIL: done"
poweroff -f
