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

As in DS-RNN, every edge RNN runs over every frame; an unseen agent's frame enters as
zeros plus a 0 "visible" bit (DS-RNN feeds placeholders) and is masked out of the
attention. Inputs are zeroed where masked first, so masked content never reaches the
output. All edges of a kind go through one fused ``nn.GRU`` call on ``[B*M, L, .]``;
there is no Python loop at all.
"""

from __future__ import annotations

import math

import torch
from gymnasium import spaces
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

from mrsan.models.ego_features import ego_features, entity_feat_dim, self_feat_dim
from mrsan.models.obs_layout import obs_dims
from mrsan.models.st_transformer import mask_bias


def _run_gru(gru: nn.GRU, x: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """``x [B', L, F]`` (zero where masked), ``mask [B', L]`` float -> states after each frame ``[B', L, H]``.

    The mask bit is an input too (DS-RNN feeds placeholders for unseen agents and masks
    them in the attention); the GRU runs over every frame in one fused call.
    """
    return gru(torch.cat([x, mask.unsqueeze(-1)], dim=-1))[0]


class _EdgeAttention(nn.Module):
    """Temporal-edge state queries the spatial-edge states of one frame (masked softmax).

    Score ``<W q_t, h_{j,t}> / sqrt(H)`` (query and key projections folded into one
    bilinear form); rows with no visible entity give a zero vector.
    """

    def __init__(self, edge_size: int, query_size: int):
        super().__init__()
        self.q = nn.Linear(query_size, edge_size)
        self.scale = 1.0 / math.sqrt(edge_size)

    def forward(self, query: torch.Tensor, edges: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        """``query [B, L, Hq]``, ``edges [B, L, E, H]``, ``mask [B, L, E]`` bool -> ``[B, L, H]``."""
        q = self.q(query).unsqueeze(-2) * self.scale  # [B, L, 1, H]
        scores = (edges * q).sum(-1)  # [B, L, E] (broadcast, not a bmm: inner dim 1 is slow on CPU)
        anyv = mask.any(dim=-1, keepdim=True)  # rows with no visible entity -> zero output
        scores = scores + mask_bias(mask | ~anyv, scores.dtype)
        w = torch.exp(scores - scores.detach().amax(dim=-1, keepdim=True))
        w = w * (anyv.to(w.dtype) / w.sum(dim=-1, keepdim=True))
        return (w.unsqueeze(-1) * edges).sum(-2)


class _EdgeSet(nn.Module):
    """Spatial edges of one kind: a GRU per edge over the frames, then edge attention.

    The edge GRU reads the egocentric edge features and the visible bit directly (its
    input projection is the edge embedding), which saves a full ``[B*M*L, .]`` layer.
    """

    def __init__(self, edge_size: int, query_size: int, feat_dim: int):
        super().__init__()
        self.rnn = nn.GRU(feat_dim + 1, edge_size, batch_first=True)
        self.attn = _EdgeAttention(edge_size, query_size)

    def forward(self, temporal: torch.Tensor, feat: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        b, hist, e, f = feat.shape
        if e == 0:  # no slots of this kind (static shape)
            return temporal.new_zeros(b, hist, self.rnn.hidden_size)
        seq = feat.transpose(1, 2).reshape(b * e, hist, f)  # zero where masked (ego_features)
        hs = _run_gru(self.rnn, seq, mask.transpose(1, 2).reshape(b * e, hist))
        hs = hs.reshape(b, e, hist, -1).transpose(1, 2)  # [B, L, E, H]
        return self.attn(temporal, hs, mask > 0)


class SRNN(BaseFeaturesExtractor):
    """DS-RNN structural RNN over the local observation (ignores ``global``).

    :param observation_space: per-robot Dict space (with or without ``global``)
    :param embed_dim: width of the robot's temporal-edge and node input embeddings
    :param edge_rnn_size: hidden size of the temporal and spatial edge GRUs
    :param node_rnn_size: hidden size of the node GRU
    :param features_dim: output width
    :param arena_features: add the arena centre (heading frame) and the distance from it to
        the self features (``ego_features(arena=True)``; off: the layout older checkpoints have)
    """

    def __init__(
        self,
        observation_space: spaces.Dict,
        embed_dim: int = 32,
        edge_rnn_size: int = 32,
        node_rnn_size: int = 64,
        features_dim: int = 128,
        arena_features: bool = False,
    ):
        super().__init__(observation_space, features_dim)
        feat = entity_feat_dim(obs_dims(observation_space).entity_dim)  # validates the layout
        self.arena_features = bool(arena_features)
        sdim = self_feat_dim(self.arena_features)
        self.temporal_embed = nn.Sequential(nn.Linear(sdim, embed_dim), nn.ReLU())
        self.temporal_rnn = nn.GRU(embed_dim + 1, edge_rnn_size, batch_first=True)
        self.humans = _EdgeSet(edge_rnn_size, edge_rnn_size, feat)
        self.robots = _EdgeSet(edge_rnn_size, edge_rnn_size, feat)
        self.node_embed = nn.Sequential(nn.Linear(sdim, embed_dim), nn.ReLU())
        self.edge_to_node = nn.Sequential(nn.Linear(3 * edge_rnn_size, embed_dim), nn.ReLU())
        self.node_rnn = nn.GRU(2 * embed_dim + 1, node_rnn_size, batch_first=True)
        self.head = nn.Sequential(nn.Linear(node_rnn_size + sdim, features_dim), nn.ReLU())

    def forward(self, observations: dict[str, torch.Tensor]) -> torch.Tensor:
        sf, sm, hf, hm, rf, rm = ego_features(observations, arena=self.arena_features)
        smu = sm.unsqueeze(-1)
        temporal = _run_gru(self.temporal_rnn, self.temporal_embed(sf) * smu, sm)  # [B, L, H]
        att_h = self.humans(temporal, hf, hm)
        att_r = self.robots(temporal, rf, rm)
        edges = self.edge_to_node(torch.cat([temporal, att_h, att_r], dim=-1))
        node_in = torch.cat([self.node_embed(sf), edges], dim=-1) * smu
        node = _run_gru(self.node_rnn, node_in, sm)[:, -1]
        return self.head(torch.cat([node, sf[:, -1]], dim=-1))
