"""I2XTraj-RT: the I2XTraj model of DESIGN.md, sized for an RSU.

Every position and heading reaches the network only through the polar edge
features of preprocess.py (QCNet's encoding); node attributes are frame-free.
The graph has no data-dependent control flow and no op outside EXPORT_OPS: all
neighbour choices arrive as index tensors with masks.

Tensors carry no batch axis: a training batch is the disjoint union of its
scenes (indices offset), the exported graph is one scene at N_max.
"""
from __future__ import annotations

import math
from typing import Dict

import torch
from torch import nn

from .config import EDGE_FEATURES, LANE_FEATURES, AGENT_FEATURES, NUM_MOVES, Geometry, Sizes, Switches

MASKED_SCORE = 1e9


def bernstein_basis(degree: int, steps: int) -> torch.Tensor:
    """[steps, degree + 1]: the Bernstein polynomials b_i(t) at t = (j + 1) / steps,
    the future steps 1..T_f of a curve that starts (t = 0) at the present state."""
    t = torch.arange(1, steps + 1, dtype=torch.float64) / steps
    cols = [math.comb(degree, i) * t**i * (1 - t) ** (degree - i) for i in range(degree + 1)]
    return torch.stack(cols, dim=1).to(torch.float32)


def mlp(d_in: int, d: int) -> nn.Sequential:
    """The paper's 2-layer MLP."""
    return nn.Sequential(nn.Linear(d_in, d), nn.LayerNorm(d), nn.ReLU(), nn.Linear(d, d))


class GATv2(nn.Module):
    """Multi-head GATv2 attention of queries to masked keys with edge embeddings.

    q: [..., Q, D]; keys: broadcastable to [..., Q, E, D]; edges: same or None;
    mask: broadcastable to [..., Q, E] (1 = key present). Returns the residual
    update of q, normalised (or, with residual=False, the message alone). A query
    with no key present gets no message.
    """

    def __init__(self, d: int, heads: int, residual: bool = True):
        super().__init__()
        self.heads, self.d, self.residual = heads, d, residual
        self.w_q = nn.Linear(d, d)
        self.w_k = nn.Linear(d, d, bias=False)
        self.w_v = nn.Linear(d, d)
        self.score = nn.Linear(d, heads, bias=False)
        self.out = nn.Linear(d, d)
        self.norm = nn.LayerNorm(d) if residual else nn.Identity()

    def forward(self, q, keys, edges, mask, select=None):
        """select, if given, picks each query's keys from the projected key rows
        (a gather): projecting the source rows once before gathering does the
        same arithmetic as projecting every gathered copy, for a fraction of it."""
        k = self.w_k(keys)
        v = self.w_v(keys)
        if select is not None:
            k, v = select(k), select(v)
        if edges is not None:  # W (key + edge) with the bias counted once
            k = k + self.w_k(edges)
            v = v + nn.functional.linear(edges, self.w_v.weight)
        z = nn.functional.leaky_relu(self.w_q(q).unsqueeze(-2) + k, 0.2)
        s = self.score(z)  # [..., Q, E, H]
        m = mask.unsqueeze(-1)
        s = s + (m - 1.0) * MASKED_SCORE
        a = torch.softmax(s, dim=-2)
        shape = v.shape[:-1] + (self.heads, self.d // self.heads)
        v = v.reshape(shape)
        o = (a.unsqueeze(-1) * v).sum(dim=-3)  # [..., Q, H, D/H]
        o = o.reshape(o.shape[:-2] + (self.d,))
        any_key = torch.amax(mask, dim=-1, keepdim=True)
        message = self.out(o) * any_key
        return self.norm(q + message) if self.residual else message


class I2XTrajRT(nn.Module):
    def __init__(self, sizes: Sizes, geo: Geometry, switches: Switches = Switches()):
        super().__init__()
        self.sizes, self.geo, self.switches = sizes, geo, switches
        d, h = sizes.hidden, sizes.heads
        e = len(EDGE_FEATURES)
        self.agent_enc = mlp(len(AGENT_FEATURES), d)
        self.hist_edge_enc = mlp(e, d)
        self.history_attn = GATv2(d, h)
        # Modules of a switched-off part are not built, so data-parallel training
        # sees no unused parameters and the exported graph carries no dead weight.
        if switches.csi:  # continuous traffic-light encoder
            self.light_pe_enc = mlp(3, d)
            self.light_dir_enc = mlp(NUM_MOVES, d)
            self.light_edge_enc = mlp(e, d)
            self.prop_light = GATv2(d, h, residual=False)
        if switches.map:  # map encoder with lane-graph attention (static: init() in C++)
            self.lane_enc = mlp(len(LANE_FEATURES), d)
            self.lane_lane_edge_enc = mlp(e, d)
            self.lane_graph_attn = GATv2(d, h)
            self.lane_edge_enc = mlp(e, d)
            self.prop_lane = GATv2(d, h, residual=False)
        # Driving-strategy awareness: one query per maneuver interval.
        if switches.dsa:
            self.mode_query = mlp(2, d)
        else:
            self.mode_embedding = nn.Parameter(torch.randn(sizes.k, d) * 0.1)
        self.prop_history = GATv2(d, h, residual=False)
        self.prop_norm = nn.LayerNorm(d)
        self.classifier = nn.Sequential(nn.Linear(d, d), nn.ReLU(), nn.Linear(d, 1))
        self.nbr_edge_enc = mlp(e, d)
        self.spatial = nn.ModuleList(GATv2(d, h) for _ in range(sizes.iterations))
        self.temporal = nn.ModuleList(GATv2(d, h) for _ in range(sizes.iterations))
        self.modal = nn.ModuleList(GATv2(d, h) for _ in range(sizes.iterations))
        if sizes.basis_degree > 0:
            # Control points c_0 = 0 (the present position) and c_1 = c_0 + v0 H / n (the present
            # velocity, H the horizon) are fixed; c_i = i c_1 + delta_i for i >= 2, so delta = 0 is
            # constant velocity (Bernstein curves reproduce lines) and the decoder predicts delta.
            # Position and velocity are continuous from now, the curve is smooth after it.
            n = sizes.basis_degree
            if n < 2:
                raise ValueError("basis_degree must be 0 (points) or at least 2")
            out = (n - 1) * 2
            self.register_buffer("basis_free", bernstein_basis(n, sizes.t_f)[:, 2:].contiguous())  # [T_f, n-1]
            self.register_buffer("step_time", (torch.arange(1, sizes.t_f + 1, dtype=torch.float32) * geo.dt_s)[:, None])
        else:
            out = sizes.t_f * 2
        self.decoder = nn.Sequential(nn.Linear(d, 2 * d), nn.ReLU(), nn.Linear(2 * d, out))
        self.register_buffer("mode_slots", torch.arange(sizes.k), persistent=False)
        if switches.map and sizes.topology_slots > 0:  # which relation each lane-graph slot is
            self.lane_slot_embedding = nn.Parameter(torch.zeros(sizes.k_lane_lane, d))
        # PE divisors T_Omega * (1/3)^d for d = red, green, yellow.
        self.register_buffer(
            "pe_divisor", torch.tensor([geo.t_omega_s * (1.0 / 3.0) ** i for i in range(3)], dtype=torch.float32)
        )

    def encode_map(self, x: Dict[str, torch.Tensor]) -> torch.Tensor:
        lanes = self.lane_enc(x["lane_attr"])  # [M, D]
        index = x["lane_nbr_index"]  # [M, k]
        edges = self.lane_lane_edge_enc(x["lane_nbr_edge"])
        if self.sizes.topology_slots > 0:
            edges = edges + self.lane_slot_embedding
        return self.lane_graph_attn(lanes.unsqueeze(-2), lanes, edges.unsqueeze(-3), x["lane_nbr_mask"].unsqueeze(-2),
                                    select=lambda t: t[index].unsqueeze(-3)).squeeze(-2)

    def decode(self, modes: torch.Tensor, agent_feat: torch.Tensor) -> torch.Tensor:
        """[N, K, D] -> traj_local [N, K, T_f, 2]."""
        sz = self.sizes
        n_agents = modes.shape[0]
        if sz.basis_degree == 0:
            return self.decoder(modes).reshape(n_agents, sz.k, sz.t_f, 2) * self.geo.output_scale_m
        delta = self.decoder(modes).reshape(n_agents, sz.k, sz.basis_degree - 1, 2) * self.geo.output_scale_m
        now = agent_feat[:, -1, :]  # speed / scale, velocity direction in the agent's frame
        v0 = now[:, 0:1] * self.geo.speed_scale_mps * now[:, 1:3]  # [N, 2] local velocity
        line = self.step_time * v0.unsqueeze(1)  # [N, T_f, 2]: constant velocity from now
        return torch.matmul(self.basis_free, delta) + line.unsqueeze(1)

    def forward(self, x: Dict[str, torch.Tensor], with_order: bool = False):
        """Returns (traj_local [N, K, T_f, 2] in each agent's frame, logits [N, K]); with_order also
        the maneuver interval of each mode slot [N, K] (slot k is interval k unless sort_modes)."""
        sz, sw = self.sizes, self.switches
        n_agents = x["agent_feat"].shape[0]
        steps = self.agent_enc(x["agent_feat"])  # [N, T, D]
        hist_edges = self.hist_edge_enc(x["hist_edge"])  # [N, T, D]
        hist_mask = x["agent_mask"]  # [N, T]
        agent = self.history_attn(
            steps[:, -1:, :], steps.unsqueeze(-3), hist_edges.unsqueeze(-3), hist_mask.unsqueeze(-2)
        ).squeeze(-2)  # [N, D]

        if sw.dsa:
            queries = self.mode_query(x["mode_bounds"])  # [K, D]
        else:
            queries = self.mode_embedding
        if "batch_scene" in x and queries.dim() == 3:  # [S, K, D] per scene of a batch
            queries = queries[x["batch_scene"]]
        modes = agent.unsqueeze(-2) + queries  # [N, K, D]

        # Proposals: cross-attention to history, lights and lanes, summed.
        update = self.prop_history(modes, steps.unsqueeze(-3), hist_edges.unsqueeze(-3), hist_mask.unsqueeze(-2))
        if sw.csi:
            pe = torch.sin(x["light_time"] / self.pe_divisor)  # [L, 3]
            lights = self.light_pe_enc(pe) + self.light_dir_enc(x["light_dir"])  # [L, D]
            light_edges = self.light_edge_enc(x["light_edge"])  # [N, L, D]
            if "batch_light_index" in x:  # each agent sees its own scene's heads
                light_keys = lights[x["batch_light_index"]].unsqueeze(-3)  # [N, 1, L, D]
                light_mask = x["light_mask"][x["batch_light_index"]]  # [N, L]
            else:
                light_keys = lights.unsqueeze(0).unsqueeze(0)  # [1, 1, L, D]
                light_mask = x["light_mask"].unsqueeze(0) * torch.ones_like(x["light_edge"][..., 0])
            update = update + self.prop_light(modes, light_keys, light_edges.unsqueeze(-3), light_mask.unsqueeze(-2))
        if sw.map:
            lanes = self.encode_map(x)
            index = x["lane_index"]  # [N, k_l]
            lane_edges = self.lane_edge_enc(x["lane_edge"])
            update = update + self.prop_lane(modes, lanes, lane_edges.unsqueeze(-3), x["lane_edge_mask"].unsqueeze(-2),
                                             select=lambda t: t[index].unsqueeze(-3))
        modes = self.prop_norm(modes + update)
        logits = self.classifier(modes).squeeze(-1)  # [N, K]
        if sw.sort_modes:  # Eq. 8-10: each agent's strategies by its own score, most likely first
            logits, order = torch.topk(logits, sz.k, dim=-1)
            # The permutation as a 0/1 matrix (Equal, Cast, MatMul): a gather along the mode axis
            # would export an Expand over a computed shape, outside the generator's ops.
            perm = (order.unsqueeze(-1) == self.mode_slots).to(modes.dtype)  # [N, K, K]
            modes = torch.matmul(perm, modes)
        else:
            order = torch.arange(sz.k).unsqueeze(0).expand(n_agents, -1)

        # Spatial-temporal-mode attention.
        nbr_edges = self.nbr_edge_enc(x["agent_nbr_edge"]).unsqueeze(-3)  # [N, 1, k_a, D]
        nbr_mask = x["agent_nbr_mask"].unsqueeze(-2)  # [N, 1, k_a]
        mode_mask = torch.ones_like(logits).unsqueeze(-2)  # [N, 1, K]
        nbr_index = x["agent_nbr_index"]  # [N, k_a]
        for i in range(sz.iterations):
            modes = self.spatial[i](modes, modes, nbr_edges, nbr_mask,
                                    select=lambda t: t[nbr_index].transpose(1, 2))  # keys [N, K, k_a, D]
            modes = self.temporal[i](modes, steps.unsqueeze(-3), hist_edges.unsqueeze(-3), hist_mask.unsqueeze(-2))
            modes = self.modal[i](modes, modes.unsqueeze(-3), None, mode_mask)
        traj = self.decode(modes, x["agent_feat"])
        return (traj, logits, order) if with_order else (traj, logits)


class ExportWrapper(nn.Module):
    """One scene at N_max: sorts scene modes by probability, adds map-frame outputs.

    Scene probability of mode k: mean over present agents of P_k; every agent's
    modes follow the same order, so mode k stays one joint scene.
    """

    def __init__(self, net: I2XTrajRT, input_names):
        super().__init__()
        self.net, self.input_names = net, list(input_names)

    def forward(self, *tensors):
        x = dict(zip(self.input_names, tensors))
        traj, logits = self.net(x)
        probs = torch.softmax(logits, dim=-1)  # [N, K]
        present = x["agent_mask"][:, -1:]  # [N, 1]
        count = torch.clamp(present.sum(), min=1.0)
        scene = (probs * present).sum(dim=0) / count  # [K]
        scene_probs, order = torch.topk(scene, self.net.sizes.k)
        traj = torch.index_select(traj, 1, order)
        probs = torch.index_select(probs, 1, order)
        pose = x["agent_pose"]
        px, py = pose[:, 0:1].unsqueeze(-1), pose[:, 1:2].unsqueeze(-1)
        c, s = pose[:, 2:3].unsqueeze(-1), pose[:, 3:4].unsqueeze(-1)
        lx, ly = traj[..., 0], traj[..., 1]
        world = torch.stack([px + c * lx - s * ly, py + s * lx + c * ly], dim=-1)
        return world, traj, probs, scene_probs, order


OUTPUT_NAMES = ["traj_map", "traj_local", "agent_probs", "scene_probs", "mode_order"]


def parameter_count(net: nn.Module) -> int:
    return int(sum(p.numel() for p in net.parameters()))

