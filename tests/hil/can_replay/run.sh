#!/bin/sh
# Replays the controller log onto vcan0 with canplayer while candump records
# it: proves the VM's CAN stack end to end before the runtime reads it.
mkdir -p /tmp/out
candump -L vcan0 > /tmp/out/captured.log &
dump=$!
sleep 0.3
canplayer vcan0=can0 -I controller.log
sleep 0.3
kill $dump
wait $dump 2>/dev/null
test -s /tmp/out/captured.log
