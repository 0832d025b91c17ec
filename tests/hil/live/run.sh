#!/bin/sh
# Inside the VM: i2x-rsu live reads vcan0 on the recording's clock while
# canplayer replays the controller log (can.log) onto it; candump records what
# arrived, with the kernel receive times both readers see, for the host's
# replay. Everything the host checks goes to /tmp/out.
mkdir -p /tmp/out
# A cycle slower than the log under TCG (a model) leaves frames queued on the
# socket until the next poll: room for the whole log, so none is dropped.
echo 16777216 > /proc/sys/net/core/rmem_default
args=$(cat rsu_args 2>/dev/null || true)
candump -L vcan0,0:0,#FFFFFFFF > /tmp/out/received.log 2>/tmp/out/candump.err &
dump=$!
LD_LIBRARY_PATH=$PWD/lib ./i2x-rsu live --recording-clock --can vcan0 --tracks tracks.csv --profile board.toml \
  --dbc signal_controller.dbc --capture /tmp/out/live.cap --stats-json /tmp/out/live_stats.json \
  --duration 600 --quiet $args > /tmp/out/live.log 2>&1 &
rsu=$!
i=0
until grep -q "waiting for the first frame" /tmp/out/live.log 2>/dev/null || [ $i -ge 300 ]; do
  sleep 0.1; i=$((i+1))
done
# candump binds right after it opens its socket.
i=0
until ls -l /proc/$dump/fd 2>/dev/null | grep -q socket || [ $i -ge 100 ]; do
  sleep 0.1; i=$((i+1))
done
sleep 0.3
start=$(date +%s)
canplayer vcan0=can0 -I can.log
wait $rsu
status=$?
end=$(date +%s)
sleep 0.2
kill $dump
echo "{\"live_exit\": $status, \"wall_s\": $((end - start))}" > /tmp/out/timing.json
exit $status
