#!/bin/sh
# Inside the VM: the probe reads vcan0 through SocketCanSource while canplayer
# replays the controller log onto it.
mkdir -p /tmp/out
./socketcan_probe vcan0 signal_controller.dbc 8 /tmp/out/frames.log /tmp/out/summary.json > /tmp/out/probe.log 2>&1 &
probe=$!
i=0
until grep -q listening /tmp/out/probe.log 2>/dev/null || [ $i -ge 50 ]; do sleep 0.1; i=$((i+1)); done
canplayer vcan0=can0 -I controller.log
wait $probe
