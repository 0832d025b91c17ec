#!/usr/bin/python3
"""Selects ONNX's backend node tests for the operators i2x-codegen supports and
writes them as the generator and the conformance test read them.

For each case: DIR/cases/<name>/model.onnx, input_<i>.bin and output_<i>.bin
(raw little-endian values in graph order), plus DIR/list.txt (the generator's
batch list) and DIR/manifest.json (ops, dtypes, skip reasons, for the table).

Shapes are static in every model i2x-rt deploys, so inputs that only say a
shape (Reshape's shape, Slice's starts, TopK's K, ...) become initializers with
the test's own values; everything else stays a run() input.

    prepare.py --data DIR_OF_GENERATED_NODE_TESTS --ops OPS_FILE --out DIR
"""
import argparse
import json
import os
import sys

import numpy as np

# numpy 1.24 removed these aliases; Debian's onnx 1.12 still uses them.
np.float = float
np.int = int
np.bool = bool
np.object = object

import onnx  # noqa: E402
from onnx import numpy_helper  # noqa: E402

# Operand positions that carry shapes, axes or bounds the generator needs as
# constants.
SHAPE_OPERANDS = {
    "Reshape": [1], "Expand": [1], "Tile": [1], "Slice": [1, 2, 3, 4], "TopK": [1],
    "Squeeze": [1], "Unsqueeze": [1], "ReduceSum": [1], "Clip": [1, 2],
    "ConstantOfShape": [0], "Range": [0, 1, 2],
}
# Cases whose output shape depends on an input's value: a deployed model has
# static shapes, so the generator rejects these by design.
DYNAMIC_SHAPE = {
    "test_blackmanwindow_expanded", "test_blackmanwindow_symmetric_expanded",
    "test_hammingwindow_expanded", "test_hammingwindow_symmetric_expanded",
    "test_hannwindow_expanded", "test_hannwindow_symmetric_expanded",
}
SUPPORTED_DTYPES = {1, 2, 3, 4, 5, 6, 7, 9, 11, 12, 13}


def read_tensor(path):
    t = onnx.TensorProto()
    with open(path, "rb") as f:
        t.ParseFromString(f.read())
    return t


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", required=True, help="the node/ folder of generate-data")
    ap.add_argument("--ops", required=True, help="file with one supported op per line")
    ap.add_argument("--out", required=True)
    args = ap.parse_args()
    supported = set(open(args.ops).read().split())
    cases_dir = os.path.join(args.out, "cases")
    os.makedirs(cases_dir, exist_ok=True)
    manifest = []
    lines = []
    for name in sorted(os.listdir(args.data)):
        case_dir = os.path.join(args.data, name)
        model_path = os.path.join(case_dir, "model.onnx")
        if not os.path.exists(model_path):
            continue
        model = onnx.load(model_path)
        ops = sorted({n.op_type for n in model.graph.node})
        entry = {"name": name, "ops": ops, "skip": None}
        if not ops or not set(ops) <= supported:
            continue  # not an operator of ours: not part of the table
        manifest.append(entry)
        if name in DYNAMIC_SHAPE:
            entry["skip"] = "output shape depends on an input value"
            continue
        values = model.graph.input[:] + model.graph.output[:]
        dtypes = {v.type.tensor_type.elem_type for v in values if v.type.HasField("tensor_type")}
        if any(not v.type.HasField("tensor_type") for v in values):
            entry["skip"] = "sequence or optional values"
            continue
        if not dtypes <= SUPPORTED_DTYPES:
            names = sorted(onnx.TensorProto.DataType.Name(d) for d in dtypes - SUPPORTED_DTYPES)
            entry["skip"] = "dtype " + ", ".join(names)
            continue
        data_set = os.path.join(case_dir, "test_data_set_0")
        inputs = [read_tensor(os.path.join(data_set, f"input_{i}.pb"))
                  for i in range(len(model.graph.input))]
        outputs = [read_tensor(os.path.join(data_set, f"output_{i}.pb"))
                   for i in range(len(model.graph.output))]
        baked = set()
        for node in model.graph.node:
            for pos in SHAPE_OPERANDS.get(node.op_type, []):
                if pos < len(node.input) and node.input[pos]:
                    baked.add(node.input[pos])
        kept_inputs = []
        kept_values = []
        for value, tensor in zip(model.graph.input, inputs):
            if value.name in baked:
                tensor.name = value.name
                model.graph.initializer.append(tensor)
            else:
                kept_inputs.append(value)
                kept_values.append(tensor)
        del model.graph.input[:]
        model.graph.input.extend(kept_inputs)
        out_dir = os.path.join(cases_dir, name)
        os.makedirs(out_dir, exist_ok=True)
        onnx.save(model, os.path.join(out_dir, "model.onnx"))
        for i, t in enumerate(kept_values):
            numpy_helper.to_array(t).tofile(os.path.join(out_dir, f"input_{i}.bin"))
        for i, t in enumerate(outputs):
            numpy_helper.to_array(t).tofile(os.path.join(out_dir, f"output_{i}.bin"))
        entry["baked"] = sorted(baked & {v.name for v in values})
        lines.append(f"{name} {os.path.join(out_dir, 'model.onnx')}\n")
    with open(os.path.join(args.out, "list.txt"), "w") as f:
        f.writelines(lines)
    with open(os.path.join(args.out, "manifest.json"), "w") as f:
        json.dump(manifest, f, indent=1)
    print(f"prepare.py: {len(lines)} cases selected, "
          f"{sum(1 for e in manifest if e['skip'])} skipped (see manifest.json)")


if __name__ == "__main__":
    sys.exit(main())
