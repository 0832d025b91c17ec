"""The operator set the code generator supports, and the check the exporter runs."""
from __future__ import annotations

from collections import Counter
from typing import Dict

import onnx

# The same list as `i2x-codegen --list-ops` (codegen/src/ops/*.cc, one record
# per op); codegen_op_list_matches_exporter fails when they differ. Shape,
# ConstantOfShape and Range are evaluated at generation time only (their
# inputs must be known then).
SUPPORTED_OPS = frozenset(
    """MatMul Gemm Add Sub Mul Div Neg Abs Sqrt Exp Log Sin Cos Tanh Sigmoid Relu LeakyRelu Softmax
    LayerNormalization ReduceSum ReduceMean ReduceMax Gather GatherElements Concat Reshape Transpose
    Unsqueeze Squeeze Slice Expand Where Cast Equal Greater Less Not And Min Max Clip Pow TopK ArgMax
    Constant Identity Flatten Tile Atan Shape ConstantOfShape Range""".split()
)


class UnsupportedOpError(ValueError):
    pass


def op_histogram(model: onnx.ModelProto) -> Dict[str, int]:
    return dict(sorted(Counter(n.op_type for n in model.graph.node).items()))


def check_ops(model: onnx.ModelProto) -> Dict[str, int]:
    """Raises UnsupportedOpError naming every node whose op the generator lacks."""
    bad = [f"{n.name or '?'} ({n.op_type})" for n in model.graph.node if n.op_type not in SUPPORTED_OPS]
    if bad:
        raise UnsupportedOpError(f"{len(bad)} node(s) outside the supported op set: " + ", ".join(bad[:20]))
    for value in list(model.graph.input) + list(model.graph.output):
        dims = value.type.tensor_type.shape.dim
        if any(not d.HasField("dim_value") for d in dims):
            raise UnsupportedOpError(f"tensor {value.name} has a dynamic shape")
    return op_histogram(model)
