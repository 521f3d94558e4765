"""The SAMARL hybrid spatial-temporal transformer (paper §IV-A, after NaviSTAR).

Pipeline for one robot's local observation (``global`` is never read)::

    ego features (obs_layout.ego_features)  ->  per-frame embeddings
    self token  e  = temporal block over the robot's own history
    humans: spatial block on the current frame over [e, h_1..h_M]  -> Y_HS (+ self token)
            temporal block per human over the L frames              -> Y_HT
    robots: the same with separate weights                          -> Y_RS, Y_RT
    multi-modal cross-attention: every modality (self, HS, HT, RS, RT) queries with its
            own projection; keys/values = all fused tokens
    final transformer layer over all tokens, pooled with the self tokens -> features

Spatial block = entity-type embedding, masked multi-head attention, a GCN over the
distance graph (adjacency exp(-d/sigma), masked, symmetric-normalised), a fusion gate
mixing the two, residual + LayerNorm and a feed-forward sublayer. Temporal block =
learned frame-position embedding and masked attention along the history axis, batched
as ``[B*M, L, d]`` with the current frame as query.

Speed (SPEC training budget): spatial attention runs on the current frame only (the
history reaches the features through the temporal blocks), d_model is small, there is
no Python loop over agents or entities.

Masks: inputs are zeroed where masked before anything else (ego_features), every
attention masks its keys (``-inf`` before the softmax) and always has one valid key
(the self token, or a learned null key in the temporal blocks), so all-masked rows
give finite outputs; masked tokens are zeroed after each block and excluded from the
pooling. A masked slot's content therefore never changes the output.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from gymnasium import spaces
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

from mrsan.models.obs_layout import ENTITY_FEAT_DIM, SELF_FEAT_DIM, ego_features, obs_dims


class MaskedMultiheadAttention(nn.Module):
    """Multi-head attention with a key mask (True = valid) and an optional learned null key.

    ``query [B, Nq, d]``, ``context [B, Nk, d]``, ``key_mask [B, Nk]`` bool. With
    ``null_key=True`` a learned key with a zero value is always attendable, so a row
    whose keys are all masked still has a finite softmax (its output is the null value).
    Without it the caller must guarantee one valid key per row.
    """

    def __init__(self, d_model: int, n_heads: int, null_key: bool = False):
        super().__init__()
        if d_model % n_heads:
            raise ValueError(f"d_model={d_model} must be divisible by n_heads={n_heads}")
        self.d_model, self.n_heads, self.d_head = d_model, n_heads, d_model // n_heads
        self.q_proj = nn.Linear(d_model, d_model)
        self.kv_proj = nn.Linear(d_model, 2 * d_model)
        self.out_proj = nn.Linear(d_model, d_model)
        self.null_k = nn.Parameter(torch.zeros(1, n_heads, 1, self.d_head)) if null_key else None

    def forward(self, query: torch.Tensor, context: torch.Tensor, key_mask: torch.Tensor, q: torch.Tensor | None = None) -> torch.Tensor:
        b, nq, _ = query.shape
        nk = context.shape[1]
        h, dh = self.n_heads, self.d_head
        if q is None:
            q = self.q_proj(query)
        q = q.view(b, nq, h, dh).transpose(1, 2)  # [B, h, Nq, dh]
        k, v = self.kv_proj(context).view(b, nk, 2, h, dh).permute(2, 0, 3, 1, 4)  # 2 x [B, h, Nk, dh]
        scores = torch.matmul(q, k.transpose(-1, -2)) * (1.0 / math.sqrt(dh))  # [B, h, Nq, Nk]
        scores = scores.masked_fill(~key_mask[:, None, None, :], float("-inf"))
        if self.null_k is not None:
            null = torch.matmul(q, self.null_k.transpose(-1, -2)) * (1.0 / math.sqrt(dh))  # [B, h, Nq, 1]
            w = torch.softmax(torch.cat([null, scores], dim=-1), dim=-1)[..., 1:]  # null value is 0
        else:
            w = torch.softmax(scores, dim=-1)
        out = torch.matmul(w, v).transpose(1, 2).reshape(b, nq, self.d_model)
        return self.out_proj(out)


class FeedForward(nn.Module):
    def __init__(self, d_model: int, mult: int = 2):
        super().__init__()
        self.net = nn.Sequential(nn.Linear(d_model, mult * d_model), nn.ReLU(), nn.Linear(mult * d_model, d_model))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x)


class SpatialBlock(nn.Module):
    """Attention + distance-graph GCN + fusion gate over [self token, entities] of one frame.

    ``x [B, 1+E, d]`` (token 0 = self), ``pos [B, 1+E, 2]`` (self at the origin),
    ``mask [B, 1+E]`` bool (token 0 always True).
    """

    def __init__(self, d_model: int, n_heads: int, ffn_mult: int = 2, gcn_sigma: float = 2.0):
        super().__init__()
        self.type_emb = nn.Parameter(torch.randn(2, d_model) * 0.02)  # 0: self, 1: entity
        self.attn = MaskedMultiheadAttention(d_model, n_heads)
        self.gcn = nn.Linear(d_model, d_model)
        self.gate = nn.Linear(2 * d_model, d_model)
        self.norm1 = nn.LayerNorm(d_model)
        self.ffn = FeedForward(d_model, ffn_mult)
        self.norm2 = nn.LayerNorm(d_model)
        self.gcn_sigma = float(gcn_sigma)

    def forward(self, x: torch.Tensor, pos: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        n = x.shape[1]
        x = torch.cat([x[:, :1] + self.type_emb[0], x[:, 1:] + self.type_emb[1]], dim=1)
        att = self.attn(x, x, mask)
        # distance graph, masked, with self-loops, D^-1/2 A D^-1/2
        mf = mask.to(x.dtype)
        diff = pos.unsqueeze(2) - pos.unsqueeze(1)
        dist = torch.sqrt((diff * diff).sum(-1) + 1e-8)
        eye = torch.eye(n, dtype=x.dtype, device=x.device)
        adj = torch.exp(-dist / self.gcn_sigma) * (mf.unsqueeze(2) * mf.unsqueeze(1)) * (1 - eye) + eye
        dinv = adj.sum(-1).rsqrt()
        adj = dinv.unsqueeze(2) * adj * dinv.unsqueeze(1)
        gcn = F.relu(torch.matmul(adj, self.gcn(x)))
        g = torch.sigmoid(self.gate(torch.cat([att, gcn], dim=-1)))
        y = self.norm1(x + g * att + (1 - g) * gcn)
        y = self.norm2(y + self.ffn(y))
        return y * mf.unsqueeze(-1)


class TemporalBlock(nn.Module):
    """Attention along the history: an entity's current-frame token queries all its valid frames.

    The frame tokens are linear embeddings of ``[features_t, one-hot(t)]`` (the one-hot
    is a learned positional embedding), and keys/values are linear in the tokens, so
    attention is computed in input space without materialising ``[B', L, d]`` keys and
    values: ``score_t = (A_k^T q) . [x_t; e_t] + q . c_k`` and
    ``out = A_v (sum_t w_t [x_t; e_t]) + c_v sum_t w_t``. This is exactly multi-head
    attention over those tokens, at a fraction of the memory traffic (what bounds a
    CPU here). A learned null key (zero value) keeps all-masked rows finite.

    ``x [B', L, F]`` (zero where masked), ``query [B', d]``, ``mask [B', L]`` bool -> ``[B', d]``.
    """

    def __init__(self, in_dim: int, d_model: int, n_heads: int, history: int, ffn_mult: int = 2):
        super().__init__()
        if d_model % n_heads:
            raise ValueError(f"d_model={d_model} must be divisible by n_heads={n_heads}")
        self.in_dim, self.history, self.n_heads, self.d_head = in_dim, history, n_heads, d_model // n_heads
        tok = in_dim + history
        self.q_proj = nn.Linear(d_model, d_model)
        self.k_in = nn.Linear(tok, d_model)  # key = A_k [x; e] + c_k
        self.v_in = nn.Linear(tok, d_model)  # value = A_v [x; e] + c_v
        self.null_k = nn.Parameter(torch.zeros(n_heads, self.d_head))
        self.out_proj = nn.Linear(d_model, d_model)
        self.norm1 = nn.LayerNorm(d_model)
        self.ffn = FeedForward(d_model, ffn_mult)
        self.norm2 = nn.LayerNorm(d_model)

    def attend(self, x: torch.Tensor, query: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        """The attention sublayer alone (before out_proj): ``[B', d]``."""
        bp = x.shape[0]
        h, dh, f = self.n_heads, self.d_head, self.in_dim
        scale = 1.0 / math.sqrt(dh)
        q = self.q_proj(query).view(bp, h, dh) * scale
        a_k = self.k_in.weight.view(h, dh, -1)  # [h, dh, F+L]
        qk = torch.einsum("bhd,hdf->bhf", q, a_k)  # [B', h, F+L]
        scores = torch.matmul(qk[..., :f], x.transpose(1, 2)) + qk[..., f:]  # [B', h, L]
        scores = scores + (q * self.k_in.bias.view(h, dh)).sum(-1, keepdim=True)
        scores = scores.masked_fill(~mask.unsqueeze(1), float("-inf"))
        null = (q * self.null_k).sum(-1, keepdim=True)  # [B', h, 1]
        w = torch.softmax(torch.cat([null, scores], dim=-1), dim=-1)[..., 1:]  # [B', h, L]; null value = 0
        agg = torch.cat([torch.matmul(w, x), w], dim=-1)  # [B', h, F+L]
        out = torch.einsum("bhf,hdf->bhd", agg, self.v_in.weight.view(h, dh, -1))
        out = out + self.v_in.bias.view(h, dh) * w.sum(-1, keepdim=True)
        return out.reshape(bp, h * dh)

    def forward(self, x: torch.Tensor, query: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        y = self.norm1(query + self.out_proj(self.attend(x, query, mask)))
        return self.norm2(y + self.ffn(y))


class CrossModalLayer(nn.Module):
    """Multi-modal cross-attention: each modality queries the fused token set.

    ``queries [B, n_mod, d]`` (one summary token per modality, each with its own query
    projection), ``fused [B, T, d]`` with ``mod_ids [T]`` and ``mask [B, T]`` bool.
    """

    def __init__(self, d_model: int, n_heads: int, n_modalities: int, ffn_mult: int = 2):
        super().__init__()
        self.mod_emb = nn.Parameter(torch.randn(n_modalities, d_model) * 0.02)
        self.q_weight = nn.Parameter(torch.empty(n_modalities, d_model, d_model))
        self.q_bias = nn.Parameter(torch.zeros(n_modalities, d_model))
        for i in range(n_modalities):
            nn.init.xavier_uniform_(self.q_weight.data[i])
        self.attn = MaskedMultiheadAttention(d_model, n_heads)
        self.norm1 = nn.LayerNorm(d_model)
        self.ffn = FeedForward(d_model, ffn_mult)
        self.norm2 = nn.LayerNorm(d_model)

    def forward(self, queries: torch.Tensor, fused: torch.Tensor, mod_ids: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        queries = queries + self.mod_emb
        fused = fused + self.mod_emb[mod_ids]
        q = torch.einsum("bmd,mde->bme", queries, self.q_weight) + self.q_bias
        y = self.norm1(queries + self.attn(queries, fused, mask, q=q))
        return self.norm2(y + self.ffn(y))


class TransformerLayer(nn.Module):
    """A vanilla post-norm transformer encoder layer with a key mask."""

    def __init__(self, d_model: int, n_heads: int, ffn_mult: int = 2):
        super().__init__()
        self.attn = MaskedMultiheadAttention(d_model, n_heads)
        self.norm1 = nn.LayerNorm(d_model)
        self.ffn = FeedForward(d_model, ffn_mult)
        self.norm2 = nn.LayerNorm(d_model)

    def forward(self, x: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        y = self.norm1(x + self.attn(x, x, mask))
        y = self.norm2(y + self.ffn(y))
        return y * mask.unsqueeze(-1).to(y.dtype)


def _masked_mean(x: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """``x [B, T, d]``, ``mask [B, T]`` float -> ``[B, d]`` (zeros where nothing is valid)."""
    return (x * mask.unsqueeze(-1)).sum(1) / mask.sum(1, keepdim=True).clamp(min=1.0)


class _EntityBranch(nn.Module):
    """Spatial + temporal blocks for one entity kind (humans or other robots)."""

    def __init__(self, d_model: int, n_heads: int, history: int, ffn_mult: int, gcn_sigma: float):
        super().__init__()
        self.embed = nn.Sequential(nn.Linear(ENTITY_FEAT_DIM, d_model), nn.ReLU(), nn.Linear(d_model, d_model))
        self.spatial = SpatialBlock(d_model, n_heads, ffn_mult, gcn_sigma)
        self.temporal = TemporalBlock(ENTITY_FEAT_DIM, d_model, n_heads, history, ffn_mult)

    def forward(self, self_tok: torch.Tensor, feat: torch.Tensor, mask: torch.Tensor):
        """``self_tok [B, d]``, ``feat [B, L, E, F]`` (zero where masked), ``mask [B, L, E]`` float.

        Returns (self token after the spatial block [B, d], Y_S [B, E, d], Y_T [B, E, d],
        mask_S [B, E] (visible now), mask_T [B, E] (visible in some frame)), masked tokens zero.
        """
        b, hist, e, f = feat.shape
        now = feat[:, -1]  # [B, E, F]
        m_now = mask[:, -1]
        emb = self.embed(now) * m_now.unsqueeze(-1)  # current-frame tokens [B, E, d]
        d = emb.shape[-1]
        ones = torch.ones(b, 1, dtype=torch.bool, device=feat.device)
        tokens = torch.cat([self_tok.unsqueeze(1), emb], dim=1)
        pos = torch.cat([feat.new_zeros(b, 1, 2), torch.stack([now[..., 0], now[..., 4]], dim=-1)], dim=1)
        sp = self.spatial(tokens, pos, torch.cat([ones, m_now > 0], dim=1))
        m_ever = mask.amax(dim=1)  # [B, E]
        seq = feat.permute(0, 2, 1, 3).reshape(b * e, hist, f)
        tm = self.temporal(seq, emb.reshape(b * e, d), mask.permute(0, 2, 1).reshape(b * e, hist) > 0)
        tm = tm.reshape(b, e, d) * m_ever.unsqueeze(-1)
        return sp[:, 0], sp[:, 1:], tm, m_now, m_ever


class STTransformer(BaseFeaturesExtractor):
    """SAMARL's hybrid spatial-temporal transformer as an SB3 features extractor.

    Reads only the local keys (see :mod:`mrsan.models.obs_layout`); ignores ``global``.

    :param observation_space: the per-robot Dict space (with or without ``global``)
    :param d_model: token width
    :param n_heads: attention heads (must divide ``d_model``)
    :param features_dim: output width
    :param ffn_mult: feed-forward hidden width = ``ffn_mult * d_model``
    :param gcn_sigma: length scale (m) of the GCN's distance graph, adjacency exp(-d/sigma)
    """

    N_MODALITIES = 5  # self, HS, HT, RS, RT

    def __init__(
        self,
        observation_space: spaces.Dict,
        d_model: int = 32,
        n_heads: int = 2,
        features_dim: int = 128,
        ffn_mult: int = 2,
        gcn_sigma: float = 2.0,
    ):
        super().__init__(observation_space, features_dim)
        dims = obs_dims(observation_space)
        self.history, self.num_humans, self.num_other = dims.history, dims.num_humans, dims.num_other
        self.d_model = d_model
        self.self_embed = nn.Sequential(nn.Linear(SELF_FEAT_DIM, d_model), nn.ReLU(), nn.Linear(d_model, d_model))
        self.self_temporal = TemporalBlock(SELF_FEAT_DIM, d_model, n_heads, dims.history, ffn_mult)
        self.humans = _EntityBranch(d_model, n_heads, dims.history, ffn_mult, gcn_sigma)
        self.robots = _EntityBranch(d_model, n_heads, dims.history, ffn_mult, gcn_sigma)
        self.cross = CrossModalLayer(d_model, n_heads, self.N_MODALITIES, ffn_mult)
        self.final = TransformerLayer(d_model, n_heads, ffn_mult)
        m, k = dims.num_humans, dims.num_other
        # fused token order: [self_T, self_HS, self_RS] + HS(M) + HT(M) + RS(K) + RT(K)
        mod_ids = [0, 0, 0] + [1] * m + [2] * m + [3] * k + [4] * k
        self.register_buffer("mod_ids", torch.tensor(mod_ids, dtype=torch.long), persistent=False)
        self.head = nn.Sequential(nn.Linear(self.N_MODALITIES * d_model + SELF_FEAT_DIM, features_dim), nn.ReLU())

    def forward(self, observations: dict[str, torch.Tensor]) -> torch.Tensor:
        sf, sm, hf, hm, rf, rm = ego_features(observations)
        b = sf.shape[0]
        now = sf[:, -1]
        # robot self-state token: its current state queries its own history
        e = self.self_temporal(sf, self.self_embed(now), sm > 0)  # [B, d]
        e_h, hs, ht, hm_now, hm_ever = self.humans(e, hf, hm)  # Y_HS, Y_HT
        e_r, rs, rt, rm_now, rm_ever = self.robots(e, rf, rm)  # Y_RS, Y_RT
        fused = torch.cat([e.unsqueeze(1), e_h.unsqueeze(1), e_r.unsqueeze(1), hs, ht, rs, rt], dim=1)
        maskf = torch.cat([sf.new_ones(b, 3), hm_now, hm_ever, rm_now, rm_ever], dim=1)
        # one query per modality: self; HS/RS -> the self token after the spatial block
        # (attention-pooled over that modality); HT/RT -> masked mean of the temporal tokens
        queries = torch.stack([e, e_h, _masked_mean(ht, hm_ever), e_r, _masked_mean(rt, rm_ever)], dim=1)
        y = self.cross(queries, fused, self.mod_ids, maskf > 0)  # [B, 5, d]
        y = self.final(y, torch.ones(b, self.N_MODALITIES, dtype=torch.bool, device=y.device))
        return self.head(torch.cat([y.reshape(b, self.N_MODALITIES * self.d_model), now], dim=-1))
