// Times ONNX Runtime (npm onnxruntime-node) on one ONNX file: 1 intra-op and
// 1 inter-op thread, every graph optimisation, inputs from raw tensors.
//
//   node bench/ort_time.js MODEL.onnx DIR RUNS
// DIR/inputs.json: [{name, dtype, shape, file}] (model/i2xtraj/ort.py's form).
// Prints {"median_ms", "median_cpu_ms", "runs_ms"} after 3 warm-up runs; the
// CPU time is the whole process's (user + system), which other processes on a
// shared machine inflate less than the wall time.
'use strict';
const path = require('path');
const {loadOrt, readFeeds, createSession} = require(path.join(__dirname, '../model/i2xtraj/ort_tensors.js'));

async function main() {
  const [modelPath, dir, runsText] = process.argv.slice(2);
  const runs = Number(runsText || 20);
  const ort = loadOrt();
  const feeds = readFeeds(ort, dir);
  const session = await createSession(ort, modelPath);
  for (let i = 0; i < 3; ++i) await session.run(feeds);
  const times = [];
  const cpu = [];
  for (let i = 0; i < runs; ++i) {
    const c0 = process.cpuUsage();
    const t0 = process.hrtime.bigint();
    await session.run(feeds);
    times.push(Number(process.hrtime.bigint() - t0) / 1e6);
    const c = process.cpuUsage(c0);
    cpu.push((c.user + c.system) / 1e3);
  }
  const median = (v) => [...v].sort((a, b) => a - b)[Math.floor(v.length / 2)];
  console.log(JSON.stringify({median_ms: median(times), median_cpu_ms: median(cpu), runs_ms: times}));
}

main().catch((err) => {
  console.error(`ort_time: ${err.message}`);
  process.exit(1);
});
