#!/usr/bin/python3
"""The foreign-export test family: graphs written the way other people write
them, exported from PyTorch (torch.onnx, opset 17), for i2x-codegen to
recognise. Writes into OUT_DIR, per member NAME:

  NAME.onnx, NAME.json        the graph and its model card
  NAME/inputs.json + *.bin    the inputs (model/i2xtraj/ort.py's raw form)
  members.txt                 one member name per line

Members (N = 64 nodes, F = 16 features, D = 64, H = 4 heads; every GATv2 form
takes x [N, F] and an adjacency mask [N, N] of 0/1 with self loops):

  gat_exporter      the committed model's own form: two projections, queries
                    major, score MatMul(z, W[D, H]), mask added as a bias
  gat_heads_keys    heads split before the score, ReduceSum(Mul(LeakyRelu(
                    z[.., H, D/H]), a[H, D/H]), -1); keys-major [E, Q, ..]
                    (softmax and value sum over axis 0); the mask added after
                    the head reduction; queries and keys from one projection
  gat_heads_where   heads split, queries-major, the mask applied by Where
                    (masked_fill with -inf), two projections
  gat_keepdim       heads split with keepdim=True: the mask added to the
                    scores before the head reduction's kept axis is dropped,
                    softmax over axis 1 of [Q, E, H, 1], no Unsqueeze
  transformer       torch.nn.TransformerEncoderLayer (batch_first, d_model 64,
                    4 heads, feed-forward 128) with a key padding mask
  mlp_layernorm     Linear, LayerNorm, ReLU, Linear, LayerNorm, Linear

    /usr/bin/python3 export_family.py OUT_DIR
"""
import json
import sys
from pathlib import Path

import numpy as np

np.float = float  # Debian's onnx still names these aliases
np.int = int
np.bool = bool
np.object = object

import torch  # noqa: E402
from torch import nn  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[3] / "model"))
from i2xtraj import ort  # noqa: E402

N, F, D, H = 64, 16, 64, 4
HD = D // H
ALPHA = 0.2


class Gat(nn.Module):
    """One GATv2 block (scores, masked softmax over the keys, weighted values,
    output projection) in one of the family's forms."""

    def __init__(self, form):
        super().__init__()
        self.form = form
        self.q = nn.Linear(F, D)
        self.k = nn.Linear(F, D)
        self.v = nn.Linear(F, D)
        self.out = nn.Linear(D, D)
        self.w = nn.Parameter(torch.randn(D, H) * 0.3)  # the exporter's [D, H] score weight
        self.a = nn.Parameter(torch.randn(H, HD) * 0.3)  # per head, for the split forms

    def forward(self, x, adj):
        f = self.form
        q = self.q(x)
        k = q if f == "gat_heads_keys" else self.k(x)
        v = self.v(x)
        if f == "gat_exporter":
            z = nn.functional.leaky_relu(q[:, None, :] + k[None, :, :], ALPHA)  # [Q, E, D]
            s = z @ self.w + ((1.0 - adj) * -1e9)[:, :, None]  # [Q, E, H]
            att = torch.softmax(s, dim=-2)
            o = (att[..., None] * v.reshape(N, H, HD)).sum(-3)  # [Q, H, HD]
        elif f == "gat_heads_keys":
            z = nn.functional.leaky_relu(k[:, None, :] + q[None, :, :], ALPHA)  # [E, Q, D]
            s = (z.reshape(N, N, H, HD) * self.a).sum(-1)  # [E, Q, H]
            s = s + ((1.0 - adj.t()) * -1e9)[:, :, None]  # after the head reduction
            att = torch.softmax(s, dim=0)
            o = (att[..., None] * v.reshape(N, 1, H, HD)).sum(0)  # [Q, H, HD]
        elif f == "gat_heads_where":
            z = nn.functional.leaky_relu(q[:, None, :] + k[None, :, :], ALPHA)
            s = (z.reshape(N, N, H, HD) * self.a).sum(-1)  # [Q, E, H]
            s = s.masked_fill(adj[:, :, None] < 0.5, float("-inf"))
            att = torch.softmax(s, dim=-2)
            o = (att[..., None] * v.reshape(N, H, HD)).sum(-3)
        elif f == "gat_keepdim":
            z = nn.functional.leaky_relu(q[:, None, :] + k[None, :, :], ALPHA)
            s = (z.reshape(N, N, H, HD) * self.a).sum(-1, keepdim=True)  # [Q, E, H, 1]
            s = s + ((1.0 - adj) * -1e9)[:, :, None, None]
            att = torch.softmax(s, dim=1)
            o = (att * v.reshape(N, H, HD)).sum(1)
        else:
            raise ValueError(f)
        return self.out(o.reshape(N, D))


def relu(t):
    return torch.relu(t)


class Transformer(nn.Module):
    def __init__(self):
        super().__init__()
        # torch's fused fast paths (aten::_transformer_encoder_layer_fwd,
        # _native_multi_head_attention) have no ONNX export: a plain function as
        # the activation and the attention in training mode (dropout 0, so the
        # same arithmetic; see export()) keep the layer's ops as users see them.
        self.layer = nn.TransformerEncoderLayer(D, H, dim_feedforward=2 * D, dropout=0.0, batch_first=True,
                                                activation=relu)

    def forward(self, x, pad):
        return self.layer(x, src_key_padding_mask=pad > 0.5)


class Mlp(nn.Module):
    def __init__(self):
        super().__init__()
        self.net = nn.Sequential(nn.Linear(F, D), nn.LayerNorm(D), nn.ReLU(), nn.Linear(D, D), nn.LayerNorm(D),
                                 nn.Linear(D, 8))

    def forward(self, x):
        return self.net(x)


def adjacency(rng):
    adj = (rng.random((N, N)) < 0.3).astype(np.float32)
    np.fill_diagonal(adj, 1.0)  # every query keeps at least itself
    return adj


def members(rng):
    """(name, module, {input name: array}, meaning per input)."""
    x = rng.normal(0, 1, (N, F)).astype(np.float32)
    adj = adjacency(rng)
    out = []
    for form in ("gat_exporter", "gat_heads_keys", "gat_heads_where", "gat_keepdim"):
        out.append((form, Gat(form), {"x": x, "mask": adj}))
    pad = np.zeros((1, N), np.float32)
    pad[0, N - 9:] = 1.0  # the last 9 tokens are padding
    out.append(("transformer", Transformer(), {"x": rng.normal(0, 1, (1, N, D)).astype(np.float32), "mask": pad}))
    out.append(("mlp_layernorm", Mlp(), {"x": x}))
    return out


def export(out_dir, name, module, inputs):
    module.eval()
    for m in module.modules():
        if isinstance(m, nn.MultiheadAttention):
            m.train()
    args = tuple(torch.from_numpy(v) for v in inputs.values())
    path = out_dir / f"{name}.onnx"
    with torch.no_grad():
        torch.onnx.export(module, args, str(path), input_names=list(inputs), output_names=["y"], opset_version=17,
                          training=torch.onnx.TrainingMode.PRESERVE)
        y = module(*args)
    card = {
        "sizes": {"N_max": N},
        "inputs": [{"name": k, "shape": list(v.shape), "dtype": "float32", "static": False}
                   for k, v in inputs.items()],
        "outputs": [{"name": "y", "shape": list(y.shape), "dtype": "float32"}],
    }
    (out_dir / f"{name}.json").write_text(json.dumps(card, indent=1) + "\n")
    ort.write_tensors(out_dir / name, inputs, "inputs.json")


def main():
    out_dir = Path(sys.argv[1])
    out_dir.mkdir(parents=True, exist_ok=True)
    torch.manual_seed(14)
    rng = np.random.default_rng(14)
    names = []
    for name, module, inputs in members(rng):
        export(out_dir, name, module, inputs)
        names.append(name)
    (out_dir / "members.txt").write_text("\n".join(names) + "\n")


if __name__ == "__main__":
    main()
