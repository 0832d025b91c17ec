// Runs an ONNX file with ONNX Runtime (npm onnxruntime-node, 1 thread) on raw
// tensors and writes the outputs as raw tensors, so Python can compare them to
// torch without a Python binding of ONNX Runtime.
//
//   node ort_run.js MODEL.onnx DIR
// DIR/inputs.json: [{name, dtype: "float32"|"int64", shape: [...], file}], files
// little-endian raw, relative to DIR. Writes DIR/outputs.json of the same form
// and one DIR/out_<name>.bin per output.
'use strict';
const fs = require('fs');
const path = require('path');
const {loadOrt, readFeeds, createSession} = require('./ort_tensors.js');

async function main() {
  const [modelPath, dir] = process.argv.slice(2);
  if (!modelPath || !dir) {
    console.error('usage: node ort_run.js MODEL.onnx DIR');
    process.exit(2);
  }
  const ort = loadOrt();
  const feeds = readFeeds(ort, dir);
  const session = await createSession(ort, modelPath);
  const results = await session.run(feeds);
  const written = [];
  for (const name of session.outputNames) {
    const tensor = results[name];
    const file = `out_${name}.bin`;
    const data = tensor.data;
    fs.writeFileSync(path.join(dir, file), Buffer.from(data.buffer, data.byteOffset, data.byteLength));
    written.push({name, dtype: tensor.type, shape: tensor.dims, file});
  }
  fs.writeFileSync(path.join(dir, 'outputs.json'), JSON.stringify(written));
}

main().catch((err) => {
  console.error(`ort_run: ${err.message}`);
  process.exit(1);
});
