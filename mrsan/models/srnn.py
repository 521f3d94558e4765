"""DS-RNN's structural RNN (Liu et al., ICRA 2021) as an SB3 features extractor.

The ST-graph of one robot, unrolled over the L frames of its observation (the history
lives in the observation, so no recurrent state crosses env steps):

* temporal edge RNN: a GRU over the robot's own motion (egocentric self features);
* spatial edge RNNs: a GRU per robot-human edge (weights shared by all humans), and a
  second edge set, with its own weights, for the other robots;
* edge attention: at every frame the temporal-edge state queries the spatial-edge
  states of the entities visible in that frame (masked softmax; zero when none);
* node RNN: a GRU over [robot node embedding, temporal edge, attended human edges,
  attended robot edges]; its last state (with the current self features) is the output.

A GRU state is only updated on frames where its slot is valid (robot: ``self_mask``;
edge: visible), and held otherwise. Inputs are zeroed where masked first, so masked
content never reaches the output. All edges go through one batched GRUCell per frame
(``[B*M, .]``); the only Python loop is over the L frames.
"""

from __future__ import annotations

import math

import torch
from gymnasium import spaces
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

from mrsan.models.obs_layout import ENTITY_FEAT_DIM, SELF_FEAT_DIM, ego_features, obs_dims


def _masked_gru(cell: nn.GRUCell, x: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Run ``cell`` over ``x [B', L, F]``; hold the state where ``mask [B', L]`` is False.

    Returns the states after every frame, ``[B', L, H]``.
    """
    h = x.new_zeros(x.shape[0], cell.hidden_size)
    out = []
    for t in range(x.shape[1]):
        h = torch.where(mask[:, t : t + 1], cell(x[:, t], h), h)
        out.append(h)
    return torch.stack(out, dim=1)


class _EdgeAttention(nn.Module):
    """Temporal-edge state queries the spatial-edge states of one frame (masked)."""

    def __init__(self, edge_size: int, attn_dim: int):
        super().__init__()
        self.q = nn.Linear(edge_size, attn_dim)
        self.k = nn.Linear(edge_size, attn_dim)
        self.scale = 1.0 / math.sqrt(attn_dim)

    def forward(self, query: torch.Tensor, edges: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        """``query [B, L, H]``, ``edges [B, L, E, H]``, ``mask [B, L, E]`` bool -> ``[B, L, H]``."""
        scores = (self.k(edges) * self.q(query).unsqueeze(2)).sum(-1) * self.scale  # [B, L, E]
        scores = scores.masked_fill(~mask, float("-inf"))
        anyv = mask.any(dim=-1, keepdim=True)  # rows with no visible entity -> zero output
        w = torch.softmax(torch.where(anyv, scores, torch.zeros_like(scores)), dim=-1) * anyv.to(edges.dtype)
        return (w.unsqueeze(-1) * edges).sum(2)


class _EdgeSet(nn.Module):
    def __init__(self, embed_dim: int, edge_size: int, attn_dim: int):
        super().__init__()
        self.embed = nn.Sequential(nn.Linear(ENTITY_FEAT_DIM, embed_dim), nn.ReLU())
        self.rnn = nn.GRUCell(embed_dim, edge_size)
        self.attn = _EdgeAttention(edge_size, attn_dim)

    def forward(self, temporal: torch.Tensor, feat: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        b, hist, e, _ = feat.shape
        x = self.embed(feat)  # [B, L, E, D]
        d = x.shape[-1]
        seq = x.permute(0, 2, 1, 3).reshape(b * e, hist, d)
        mb = mask > 0
        hs = _masked_gru(self.rnn, seq, mb.permute(0, 2, 1).reshape(b * e, hist))
        hs = hs.reshape(b, e, hist, self.rnn.hidden_size).permute(0, 2, 1, 3)  # [B, L, E, H]
        return self.attn(temporal, hs, mb)


class SRNN(BaseFeaturesExtractor):
    """DS-RNN structural RNN over the local observation (ignores ``global``).

    :param observation_space: per-robot Dict space (with or without ``global``)
    :param embed_dim: width of the input embeddings
    :param edge_rnn_size: hidden size of the temporal and spatial edge GRUs
    :param node_rnn_size: hidden size of the node GRU
    :param attn_dim: width of the edge attention's query/key
    :param features_dim: output width
    """

    def __init__(
        self,
        observation_space: spaces.Dict,
        embed_dim: int = 32,
        edge_rnn_size: int = 32,
        node_rnn_size: int = 64,
        attn_dim: int = 32,
        features_dim: int = 128,
    ):
        super().__init__(observation_space, features_dim)
        obs_dims(observation_space)  # validates the layout
        self.temporal_embed = nn.Sequential(nn.Linear(SELF_FEAT_DIM, embed_dim), nn.ReLU())
        self.temporal_rnn = nn.GRUCell(embed_dim, edge_rnn_size)
        self.humans = _EdgeSet(embed_dim, edge_rnn_size, attn_dim)
        self.robots = _EdgeSet(embed_dim, edge_rnn_size, attn_dim)
        self.node_embed = nn.Sequential(nn.Linear(SELF_FEAT_DIM, embed_dim), nn.ReLU())
        self.edge_to_node = nn.Sequential(nn.Linear(3 * edge_rnn_size, embed_dim), nn.ReLU())
        self.node_rnn = nn.GRUCell(2 * embed_dim, node_rnn_size)
        self.head = nn.Sequential(nn.Linear(node_rnn_size + SELF_FEAT_DIM, features_dim), nn.ReLU())

    def forward(self, observations: dict[str, torch.Tensor]) -> torch.Tensor:
        sf, sm, hf, hm, rf, rm = ego_features(observations)
        smb = sm > 0
        temporal = _masked_gru(self.temporal_rnn, self.temporal_embed(sf), smb)  # [B, L, H]
        att_h = self.humans(temporal, hf, hm)
        att_r = self.robots(temporal, rf, rm)
        edges = self.edge_to_node(torch.cat([temporal, att_h, att_r], dim=-1))
        node_in = torch.cat([self.node_embed(sf), edges], dim=-1)
        node = _masked_gru(self.node_rnn, node_in, smb)[:, -1]
        return self.head(torch.cat([node, sf[:, -1]], dim=-1))
