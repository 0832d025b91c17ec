#!/usr/bin/python3
"""Writes the generator's own test graphs with their model cards, inputs and
numpy reference outputs into OUT_DIR:

  attention.onnx/.json   a map-attention block shaped like I2XTraj's: a static
                         lane encoder (hoisted into init()), an agent MLP
                         (MatMul + bias + ReLU, fused), scaled dot-product
                         attention of agents to lanes, LayerNorm, a Gather of
                         neighbour rows by index, a shape chain that must fold
                         (Shape -> Gather -> Concat -> Reshape) and a dead branch.
  unsupported.onnx       uses an operator the generator does not know (Erf).
  unknown_attribute.onnx a Softmax with an attribute ONNX does not define.
  dynamic.onnx           a symbolic batch dimension and no card.

    make_test_models.py OUT_DIR
"""
import json
import os
import sys

import numpy as np

np.float = float
np.int = int
np.bool = bool
np.object = object

import onnx  # noqa: E402
from onnx import TensorProto, helper, numpy_helper  # noqa: E402

LANES, AGENTS, FEATURES, HIDDEN, OUT, NEIGHBOURS = 16, 32, 8, 16, 4, 4


def const(name, array):
    return numpy_helper.from_array(np.asarray(array), name)


def attention(out_dir, rng):
    w_lane = rng.normal(0, 0.4, (FEATURES, HIDDEN)).astype(np.float32)
    b_lane = rng.normal(0, 0.1, (HIDDEN,)).astype(np.float32)
    w_agent = rng.normal(0, 0.4, (FEATURES, HIDDEN)).astype(np.float32)
    b_agent = rng.normal(0, 0.1, (HIDDEN,)).astype(np.float32)
    gamma = rng.normal(1, 0.1, (HIDDEN,)).astype(np.float32)
    beta = rng.normal(0, 0.1, (HIDDEN,)).astype(np.float32)
    w_out = rng.normal(0, 0.4, (HIDDEN, OUT)).astype(np.float32)
    b_out = rng.normal(0, 0.1, (OUT,)).astype(np.float32)
    scale = np.array(1.0 / np.sqrt(HIDDEN), np.float32)
    nodes = [
        helper.make_node("MatMul", ["lanes", "w_lane"], ["lane_mm"], name="lane_mm"),
        helper.make_node("Add", ["lane_mm", "b_lane"], ["lane_pre"], name="lane_bias"),
        helper.make_node("Relu", ["lane_pre"], ["lane_emb"], name="lane_relu"),
        helper.make_node("Transpose", ["lane_emb"], ["lane_t"], perm=[1, 0], name="lane_t"),
        helper.make_node("MatMul", ["agents", "w_agent"], ["agent_mm"], name="agent_mm"),
        helper.make_node("Add", ["agent_mm", "b_agent"], ["agent_pre"], name="agent_bias"),
        helper.make_node("Relu", ["agent_pre"], ["agent_emb"], name="agent_relu"),
        helper.make_node("MatMul", ["agent_emb", "lane_t"], ["scores_raw"], name="scores"),
        helper.make_node("Mul", ["scores_raw", "scale"], ["scores"], name="scale"),
        helper.make_node("Softmax", ["scores"], ["attn"], axis=-1, name="softmax"),
        helper.make_node("MatMul", ["attn", "lane_emb"], ["context"], name="context"),
        helper.make_node("Add", ["agent_emb", "context"], ["residual"], name="residual"),
        helper.make_node("LayerNormalization", ["residual", "gamma", "beta"], ["normed"],
                         axis=-1, epsilon=1e-5, name="norm"),
        helper.make_node("MatMul", ["normed", "w_out"], ["head_mm"], name="head_mm"),
        helper.make_node("Add", ["head_mm", "b_out"], ["head"], name="head_bias"),
        # neighbour rows: [AGENTS * NEIGHBOURS, OUT] -> reshaped by a folded shape chain
        helper.make_node("Reshape", ["neighbours", "flat_shape"], ["flat_idx"], name="flatten_idx"),
        helper.make_node("Gather", ["head", "flat_idx"], ["picked"], axis=0, name="pick"),
        helper.make_node("Shape", ["neighbours"], ["idx_shape"], name="idx_shape"),
        helper.make_node("Concat", ["idx_shape", "out_dim"], ["picked_shape"], axis=0, name="cat_shape"),
        helper.make_node("Reshape", ["picked", "picked_shape"], ["neighbour_out"], name="shape_out"),
        helper.make_node("ReduceMax", ["neighbour_out"], ["pooled"], axes=[1], keepdims=0, name="pool"),
        # dead: never reaches an output
        helper.make_node("Exp", ["head"], ["unused"], name="dead_exp"),
    ]
    graph = helper.make_graph(
        nodes, "attention",
        [helper.make_tensor_value_info("lanes", TensorProto.FLOAT, [LANES, FEATURES]),
         helper.make_tensor_value_info("agents", TensorProto.FLOAT, ["N", FEATURES]),
         helper.make_tensor_value_info("neighbours", TensorProto.INT64, ["N", NEIGHBOURS])],
        [helper.make_tensor_value_info("head", TensorProto.FLOAT, ["N", OUT]),
         helper.make_tensor_value_info("pooled", TensorProto.FLOAT, ["N", OUT])],
        [const("w_lane", w_lane), const("b_lane", b_lane), const("w_agent", w_agent),
         const("b_agent", b_agent), const("gamma", gamma), const("beta", beta),
         const("w_out", w_out), const("b_out", b_out), const("scale", scale),
         const("flat_shape", np.array([-1], np.int64)), const("out_dim", np.array([OUT], np.int64))])
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    onnx.checker.check_model(model)
    onnx.save(model, os.path.join(out_dir, "attention.onnx"))
    card = {
        "sizes": {"N_max": AGENTS, "L": LANES, "H": HIDDEN},
        "inputs": [
            {"name": "lanes", "shape": [LANES, FEATURES], "dtype": "float32", "static": True,
             "meaning": "lane features (the map)"},
            {"name": "agents", "shape": [AGENTS, FEATURES], "dtype": "float32", "static": False,
             "meaning": "agent features"},
            {"name": "neighbours", "shape": [AGENTS, NEIGHBOURS], "dtype": "int64", "static": False,
             "meaning": "neighbour row of each agent"},
        ],
        "outputs": [
            {"name": "head", "shape": [AGENTS, OUT], "dtype": "float32", "meaning": "per agent"},
            {"name": "pooled", "shape": [AGENTS, OUT], "dtype": "float32", "meaning": "max over neighbours"},
        ],
    }
    with open(os.path.join(out_dir, "attention.json"), "w") as f:
        json.dump(card, f, indent=1)

    lanes = rng.normal(0, 1, (LANES, FEATURES)).astype(np.float32)
    agents = rng.normal(0, 1, (AGENTS, FEATURES)).astype(np.float32)
    neighbours = rng.integers(-AGENTS, AGENTS, (AGENTS, NEIGHBOURS)).astype(np.int64)
    d = np.float64
    lane_emb = np.maximum(lanes.astype(d) @ w_lane + b_lane, 0)
    agent_emb = np.maximum(agents.astype(d) @ w_agent + b_agent, 0)
    scores = agent_emb @ lane_emb.T * d(scale)
    attn = np.exp(scores - scores.max(-1, keepdims=True))
    attn /= attn.sum(-1, keepdims=True)
    residual = agent_emb + attn @ lane_emb
    mu = residual.mean(-1, keepdims=True)
    var = ((residual - mu) ** 2).mean(-1, keepdims=True)
    normed = (residual - mu) / np.sqrt(var + 1e-5) * gamma + beta
    head = normed @ w_out + b_out
    pooled = head[neighbours.reshape(-1)].reshape(AGENTS, NEIGHBOURS, OUT).max(1)
    for name, array in [("lanes", lanes), ("agents", agents), ("neighbours", neighbours),
                        ("head", head.astype(np.float32)), ("pooled", pooled.astype(np.float32))]:
        array.tofile(os.path.join(out_dir, f"attention_{name}.bin"))


def unsupported(out_dir):
    graph = helper.make_graph(
        [helper.make_node("Erf", ["x"], ["y"], name="the_erf")], "unsupported",
        [helper.make_tensor_value_info("x", TensorProto.FLOAT, [4])],
        [helper.make_tensor_value_info("y", TensorProto.FLOAT, [4])])
    onnx.save(helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)]),
              os.path.join(out_dir, "unsupported.onnx"))


def unknown_attribute(out_dir):
    graph = helper.make_graph(
        [helper.make_node("Softmax", ["x"], ["y"], name="odd_softmax", axis=-1, temperature=2.0)],
        "unknown_attribute",
        [helper.make_tensor_value_info("x", TensorProto.FLOAT, [4])],
        [helper.make_tensor_value_info("y", TensorProto.FLOAT, [4])])
    onnx.save(helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)]),
              os.path.join(out_dir, "unknown_attribute.onnx"))


def dynamic(out_dir):
    graph = helper.make_graph(
        [helper.make_node("Relu", ["x"], ["y"], name="relu")], "dynamic",
        [helper.make_tensor_value_info("x", TensorProto.FLOAT, ["batch", 4])],
        [helper.make_tensor_value_info("y", TensorProto.FLOAT, ["batch", 4])])
    onnx.save(helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)]),
              os.path.join(out_dir, "dynamic.onnx"))


def sized_constant(out_dir, rng):
    """A per-agent constant that is not one value repeated: --dim N_max cannot re-size it."""
    agents = 8  # the card's N_max, unlike the float element size (4) an old message named
    graph = helper.make_graph(
        [helper.make_node("Add", ["x", "offsets"], ["y"], name="add_offsets")], "sized_constant",
        [helper.make_tensor_value_info("x", TensorProto.FLOAT, [agents, 4])],
        [helper.make_tensor_value_info("y", TensorProto.FLOAT, [agents, 4])],
        [const("offsets", rng.normal(0, 1, (agents, 4)).astype(np.float32))])
    onnx.save(helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)]),
              os.path.join(out_dir, "sized_constant.onnx"))
    card = {
        "sizes": {"N_max": agents},
        "inputs": [{"name": "x", "shape": [agents, 4], "dtype": "float32", "static": False}],
        "outputs": [{"name": "y", "shape": [agents, 4], "dtype": "float32"}],
    }
    with open(os.path.join(out_dir, "sized_constant.json"), "w") as f:
        json.dump(card, f, indent=1)


def main():
    out_dir = sys.argv[1]
    os.makedirs(out_dir, exist_ok=True)
    rng = np.random.default_rng(7)
    attention(out_dir, rng)
    unsupported(out_dir)
    unknown_attribute(out_dir)
    dynamic(out_dir)
    sized_constant(out_dir, rng)


if __name__ == "__main__":
    main()
