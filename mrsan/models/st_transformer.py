"""The SAMARL hybrid spatial-temporal transformer (paper §IV-A, after NaviSTAR).

Pipeline for one robot's local observation (``global`` is never read)::

    ego features (ego_features.ego_features), masked content zeroed
    self token  e    = temporal block: the robot's current state queries its own history
    humans  Y_HS     = spatial block on the current frame over [e, h_1..h_M]
                       (entity-type embedding, masked multi-head attention, GCN over the
                       distance graph, fusion gate, residual + LayerNorm)
            Y_HT     = temporal block per human: its current token queries its L frames
    robots  Y_RS, Y_RT: the same, separate weights
    multi-modal cross-attention: one query per modality (self, HS, HT, RS, RT), each with
            its own projection; keys/values = all fused tokens [e, e_H, e_R, Y_HS, Y_HT,
            Y_RS, Y_RT]
    a final transformer layer over the modality tokens -> flatten (+ current self
            features) -> Linear -> ReLU = the features

Speed (SPEC training budget, a 2-core CPU, where memory traffic of small ops is what
costs): spatial attention runs on the current frame only (the history reaches the
features through the temporal blocks); temporal attention uses a single query (the
current frame) and is computed in input space (see :class:`TemporalAttention`); the
cross-attention queries are the 5 modality tokens, not all fused tokens; softmax is
written out (PyTorch's CPU softmax is slow over short rows); no Python loop over
agents or entities.

Masks: inputs are zeroed where masked before anything else (ego_features), every
attention masks its keys (``-inf`` before the softmax) and always has one valid key
(the self token, or a learned null key in the temporal blocks), so all-masked rows give
finite outputs; the GCN adjacency keeps only edges between valid nodes; masked tokens
are masked out as keys downstream and left out of every pooling. A masked slot's
content therefore never changes the output (tests randomise it and compare).
"""

from __future__ import annotations

import math

import torch
from gymnasium import spaces
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

from mrsan.models.ego_features import F_REL_X, F_REL_Y, ego_features, entity_feat_dim, self_feat_dim
from mrsan.models.obs_layout import obs_dims


def softmax_lastdim(x: torch.Tensor) -> torch.Tensor:
    """Softmax over the last axis, written out (faster than ``torch.softmax`` on short rows on CPU).

    ``-inf`` entries get weight 0; every row needs one finite entry.
    """
    e = torch.exp(x - x.detach().amax(dim=-1, keepdim=True))
    return e / e.sum(dim=-1, keepdim=True)


def mask_bias(mask: torch.Tensor, dtype: torch.dtype = torch.float32) -> torch.Tensor:
    """0 where ``mask`` (bool) is True, ``-inf`` where False: added to attention scores
    (an add is cheaper than ``masked_fill`` forward and backward on CPU)."""
    return torch.zeros(mask.shape, dtype=dtype, device=mask.device).masked_fill(~mask, float("-inf"))


def small_bmm(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """``a [B, N, K] @ b [B, K, d]``; for K <= 4 as a broadcast sum (MKL's batched GEMM is
    slow for a tiny inner dimension on CPU)."""
    if a.shape[-1] <= 4:
        return (a.unsqueeze(-1) * b.unsqueeze(1)).sum(2)
    return torch.matmul(a, b)


def _masked_mean(x: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """``x [B, T, d]`` (zero where masked), ``mask [B, T]`` float -> ``[B, d]`` (zeros if none valid)."""
    return x.sum(1) / mask.sum(1, keepdim=True).clamp(min=1.0)


class MaskedMultiheadAttention(nn.Module):
    """Multi-head attention with a key mask (True = valid); the caller keeps one valid key per row.

    ``q [B, Nq, d]`` (already projected), ``k``/``v [B, Nk, d]`` (projected),
    ``key_mask [B, Nk]`` bool -> ``[B, Nq, d]`` (before the output projection).
    """

    def __init__(self, d_model: int, n_heads: int):
        super().__init__()
        if d_model % n_heads:
            raise ValueError(f"d_model={d_model} must be divisible by n_heads={n_heads}")
        self.d_model, self.n_heads, self.d_head = d_model, n_heads, d_model // n_heads
        self.scale = 1.0 / math.sqrt(self.d_head)

    def forward(self, q: torch.Tensor, k: torch.Tensor, v: torch.Tensor, key_mask: torch.Tensor) -> torch.Tensor:
        dh = self.d_head
        bias = mask_bias(key_mask.unsqueeze(1), q.dtype)  # [B, 1, Nk]
        outs = []
        for i in range(self.n_heads):  # heads as column slices: cheaper than view/transpose copies at tiny d
            sl = slice(i * dh, (i + 1) * dh)
            scores = torch.matmul(q[..., sl], k[..., sl].transpose(1, 2)).mul(self.scale) + bias
            outs.append(small_bmm(softmax_lastdim(scores), v[..., sl]))
        return outs[0] if len(outs) == 1 else torch.cat(outs, dim=-1)


def distance_graph(pos: torch.Tensor, mask: torch.Tensor, sigma: float) -> torch.Tensor:
    """GCN adjacency of one frame: ``exp(-d_ij / sigma)`` between valid nodes, self-loops,
    symmetric normalisation ``D^-1/2 A D^-1/2``. ``pos [B, N, 2]``, ``mask [B, N]`` bool
    -> ``[B, N, N]``. An invalid node only keeps its self-loop (no edge to or from it)."""
    n = pos.shape[1]
    px, py = pos[..., 0], pos[..., 1]
    dist = torch.hypot(px.unsqueeze(2) - px.unsqueeze(1), py.unsqueeze(2) - py.unsqueeze(1))
    eye = torch.eye(n, dtype=torch.bool, device=pos.device)
    keep = (mask.unsqueeze(2) & mask.unsqueeze(1)) | eye
    adj = torch.where(keep, torch.exp(dist * (-1.0 / sigma)), torch.zeros((), dtype=pos.dtype, device=pos.device))
    dinv = adj.sum(-1).rsqrt()  # >= 1 on the diagonal, so finite
    return adj * dinv.unsqueeze(2) * dinv.unsqueeze(1)


class SpatialBlock(nn.Module):
    """One frame's [self token, entities]: attention + distance-graph GCN + fusion gate, residual.

    ``self_tok [B, d]``, ``ents [B, E, d]``, ``pos [B, 1+E, 2]`` (self at the origin),
    ``mask [B, 1+E]`` bool (token 0 always True) -> ``[B, 1+E, d]``. The entity-type
    embedding is a learned vector on the self token (the entities' one is the bias of
    their embedding layer). Masked tokens are masked out as keys and GCN neighbours;
    their own outputs are never used downstream (masked there too).
    """

    def __init__(self, d_model: int, n_heads: int, gcn_sigma: float = 2.0):
        super().__init__()
        self.self_type = nn.Parameter(torch.randn(d_model) * 0.02)  # entity-type embedding of the self token
        self.qkv = nn.Linear(d_model, 3 * d_model)
        self.attn = MaskedMultiheadAttention(d_model, n_heads)
        self.attn_out = nn.Linear(d_model, 2 * d_model)  # attention output and its fusion-gate logits
        self.gcn = nn.Linear(d_model, d_model)
        self.gate_g = nn.Linear(d_model, d_model, bias=False)
        self.norm = nn.LayerNorm(d_model)
        self.gcn_sigma = float(gcn_sigma)

    def forward(self, self_tok: torch.Tensor, ents: torch.Tensor, pos: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        x = torch.cat([(self_tok + self.self_type).unsqueeze(1), ents], dim=1)
        d = x.shape[2]
        q, k, v = self.qkv(x).split(d, dim=-1)
        att, gate_a = self.attn_out(self.attn(q, k, v, mask)).split(d, dim=-1)
        adj = distance_graph(pos, mask, self.gcn_sigma)
        gcn = torch.relu(small_bmm(adj, self.gcn(x)))
        gate = torch.sigmoid(gate_a + self.gate_g(gcn))  # fusion gate
        return self.norm(x + gcn + gate * (att - gcn))


class TemporalAttention(nn.Module):
    """Attention along the history: one query token attends over an entity's L frames.

    Frame tokens are ``[x_t; onehot(t)]`` (the one-hot is a learned positional
    embedding once projected). Because keys and values are linear in the tokens, the
    attention is computed in input space, never materialising ``[B', L, d]`` keys or
    values (memory traffic is what bounds a CPU here):

    * ``Linear(query) -> [h, F+L+1]`` gives per head the key-side vector ``W_k^T W_q q``
      (its query-key bilinear form; standard attention is the low-rank special case)
      and the score of a learned null key;
    * ``score_t = <u_h, [x_t; e_t]> / sqrt(dh)``, masked, softmax over the null key and
      the valid frames (so an all-masked row is finite and yields the null value 0);
    * the weighted token sum ``sum_t w_t [x_t; e_t]`` and ``sum_t w_t`` per head go
      through one ``Linear -> d`` (value and output projections folded).

    ``x [B', L, F]`` (zero where masked), ``query [B', d]``, ``mask [B', L]`` bool ->
    ``[B', d]``, followed by residual + LayerNorm with the query token.
    """

    def __init__(self, in_dim: int, d_model: int, n_heads: int, history: int):
        super().__init__()
        self.in_dim, self.history, self.n_heads = in_dim, history, n_heads
        self.d_head = max(d_model // n_heads, 1)
        tok = in_dim + history
        self.to_key_space = nn.Linear(d_model, n_heads * (tok + 1))
        self.from_token_space = nn.Linear(n_heads * (tok + 1), d_model)
        self.norm = nn.LayerNorm(d_model)

    def forward(self, x: torch.Tensor, query: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        bp = x.shape[0]
        h, f, hist = self.n_heads, self.in_dim, self.history
        u = self.to_key_space(query).view(bp, h, f + hist + 1) * (1.0 / math.sqrt(self.d_head))
        scores = torch.matmul(u[..., :f], x.transpose(1, 2)) + u[..., f : f + hist]  # [B', h, L]
        scores = scores + mask_bias(mask.unsqueeze(1), scores.dtype)
        w = softmax_lastdim(torch.cat([scores, u[..., f + hist :]], dim=-1))  # last = null key
        wf = w[..., :hist]
        agg = torch.cat([torch.matmul(wf, x), wf, 1.0 - w[..., hist:]], dim=-1)  # [B', h, F+L+1]
        return self.norm(query + self.from_token_space(agg.reshape(bp, h * (f + hist + 1))))


class FeedForward(nn.Module):
    def __init__(self, d_model: int, mult: int = 2):
        super().__init__()
        self.net = nn.Sequential(nn.Linear(d_model, mult * d_model), nn.ReLU(), nn.Linear(mult * d_model, d_model))
        self.norm = nn.LayerNorm(d_model)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.norm(x + self.net(x))


class CrossModalLayer(nn.Module):
    """Multi-modal cross-attention: each modality's query token attends over the fused tokens.

    ``queries [B, n_mod, d]`` (one per modality, each with its own query projection),
    ``fused [B, T, d]`` with ``mod_ids [T]`` (a learned modality embedding is added to the keys)
    and ``mask [B, T]`` bool -> ``[B, n_mod, d]``; residual, LayerNorm, feed-forward.
    """

    def __init__(self, d_model: int, n_heads: int, n_modalities: int, ffn_mult: int = 2):
        super().__init__()
        self.q_weight = nn.Parameter(torch.empty(n_modalities, d_model, d_model))
        self.q_bias = nn.Parameter(torch.zeros(n_modalities, d_model))
        for i in range(n_modalities):
            nn.init.xavier_uniform_(self.q_weight.data[i])
        self.kv = nn.Linear(d_model, 2 * d_model)
        self.key_mod = nn.Parameter(torch.randn(n_modalities, d_model) * 0.02)  # modality embedding of the keys
        self.attn = MaskedMultiheadAttention(d_model, n_heads)
        self.out = nn.Linear(d_model, d_model)
        self.norm = nn.LayerNorm(d_model)
        self.ffn = FeedForward(d_model, ffn_mult)

    def forward(self, queries: torch.Tensor, fused: torch.Tensor, mod_ids: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        d = queries.shape[-1]
        q = torch.einsum("bmd,mde->bme", queries, self.q_weight) + self.q_bias
        k, v = self.kv(fused).split(d, dim=-1)
        k = k + self.key_mod[mod_ids]
        y = self.norm(queries + self.out(self.attn(q, k, v, mask)))
        return self.ffn(y)


class TransformerLayer(nn.Module):
    """A vanilla post-norm transformer encoder layer (all tokens valid)."""

    def __init__(self, d_model: int, n_heads: int, ffn_mult: int = 2):
        super().__init__()
        self.qkv = nn.Linear(d_model, 3 * d_model)
        self.attn = MaskedMultiheadAttention(d_model, n_heads)
        self.out = nn.Linear(d_model, d_model)
        self.norm = nn.LayerNorm(d_model)
        self.ffn = FeedForward(d_model, ffn_mult)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        q, k, v = self.qkv(x).split(x.shape[-1], dim=-1)
        ones = torch.ones(x.shape[0], x.shape[1], dtype=torch.bool, device=x.device)
        return self.ffn(self.norm(x + self.out(self.attn(q, k, v, ones))))


class _EntityBranch(nn.Module):
    """Spatial + temporal blocks for one entity kind (humans or other robots)."""

    def __init__(self, d_model: int, n_heads: int, history: int, gcn_sigma: float, feat_dim: int):
        super().__init__()
        self.embed = nn.Sequential(nn.Linear(feat_dim, d_model), nn.ReLU())
        self.spatial = SpatialBlock(d_model, n_heads, gcn_sigma)
        self.temporal = TemporalAttention(feat_dim, d_model, n_heads, history)

    def forward(self, self_tok: torch.Tensor, feat: torch.Tensor, mask: torch.Tensor):
        """``self_tok [B, d]``, ``feat [B, L, E, F]`` (zero where masked), ``mask [B, L, E]`` float.

        Returns (self token after the spatial block [B, d], Y_S [B, E, d], Y_T [B, E, d]
        (zero where never visible), mask_S [B, E] (visible now), mask_T [B, E] (visible in
        some frame)).
        """
        b, hist, e, f = feat.shape
        now = feat[:, -1]  # [B, E, F]
        m_now = mask[:, -1]
        emb = self.embed(now)  # current-frame tokens [B, E, d] (masked ones are a constant)
        d = emb.shape[-1]
        pos = torch.cat([feat.new_zeros(b, 1, 2), torch.stack([now[..., F_REL_X], now[..., F_REL_Y]], dim=-1)], dim=1)
        smask = torch.cat([torch.ones(b, 1, dtype=torch.bool, device=feat.device), m_now > 0], dim=1)
        sp = self.spatial(self_tok, emb, pos, smask)
        m_ever = mask.amax(dim=1)  # [B, E]
        seq = feat.transpose(1, 2).reshape(b * e, hist, f)
        tmask = mask.transpose(1, 2).reshape(b * e, hist) > 0
        tm = self.temporal(seq, emb.reshape(b * e, d), tmask).view(b, e, d) * m_ever.unsqueeze(-1)
        return sp[:, 0], sp[:, 1:], tm, m_now, m_ever


class STTransformer(BaseFeaturesExtractor):
    """SAMARL's hybrid spatial-temporal transformer as an SB3 features extractor.

    Reads only the local keys (see :mod:`mrsan.env.observations`); ignores ``global``.

    :param observation_space: the per-robot Dict space (with or without ``global``)
    :param d_model: token width
    :param n_heads: attention heads (must divide ``d_model``)
    :param features_dim: output width
    :param ffn_mult: feed-forward hidden width = ``ffn_mult * d_model``
    :param gcn_sigma: length scale (m) of the GCN's distance graph, adjacency exp(-d/sigma)
    :param arena_features: add the arena centre (heading frame) and the distance from it to
        the self features (``ego_features(arena=True)``; off: the layout older checkpoints have)
    """

    N_MODALITIES = 5  # self, HS, HT, RS, RT
    compile_pays = True  # train.compile: Inductor fuses its ~1,700 small ops (mrsan/marl/compiled.py)

    def __init__(
        self,
        observation_space: spaces.Dict,
        d_model: int = 32,
        n_heads: int = 1,
        features_dim: int = 128,
        ffn_mult: int = 2,
        gcn_sigma: float = 2.0,
        arena_features: bool = False,
    ):
        super().__init__(observation_space, features_dim)
        dims = obs_dims(observation_space)
        self.history, self.num_humans, self.num_other = dims.history, dims.num_humans, dims.num_other
        self.d_model = d_model
        self.arena_features = bool(arena_features)
        sdim = self_feat_dim(self.arena_features)
        self.self_embed = nn.Sequential(nn.Linear(sdim, d_model), nn.ReLU(), nn.Linear(d_model, d_model))
        self.self_temporal = TemporalAttention(sdim, d_model, n_heads, dims.history)
        feat = entity_feat_dim(dims.entity_dim)  # 11, or 13 with belief rows' age / visible
        self.humans = _EntityBranch(d_model, n_heads, dims.history, gcn_sigma, feat)
        self.robots = _EntityBranch(d_model, n_heads, dims.history, gcn_sigma, feat)
        self.cross = CrossModalLayer(d_model, n_heads, self.N_MODALITIES, ffn_mult)
        self.final = TransformerLayer(d_model, n_heads, ffn_mult)
        m, k = dims.num_humans, dims.num_other
        # fused token order: [self, self_HS, self_RS] + HS(M) + HT(M) + RS(K) + RT(K)
        mod_ids = [0, 1, 3] + [1] * m + [2] * m + [3] * k + [4] * k
        self.register_buffer("mod_ids", torch.tensor(mod_ids, dtype=torch.long), persistent=False)
        self.head = nn.Sequential(nn.Linear(self.N_MODALITIES * d_model + sdim, features_dim), nn.ReLU())

    def forward(self, observations: dict[str, torch.Tensor]) -> torch.Tensor:
        sf, sm, hf, hm, rf, rm = ego_features(observations, arena=self.arena_features)
        b = sf.shape[0]
        now = sf[:, -1]
        e = self.self_temporal(sf, self.self_embed(now), sm > 0)  # robot self-state token [B, d]
        e_h, hs, ht, hm_now, hm_ever = self.humans(e, hf, hm)  # Y_HS, Y_HT
        e_r, rs, rt, rm_now, rm_ever = self.robots(e, rf, rm)  # Y_RS, Y_RT
        fused = torch.cat([e.unsqueeze(1), e_h.unsqueeze(1), e_r.unsqueeze(1), hs, ht, rs, rt], dim=1)
        maskf = torch.cat([sf.new_ones(b, 3), hm_now, hm_ever, rm_now, rm_ever], dim=1)
        # one query per modality: self; HS / RS: the self token after that spatial block
        # (attention-pooled over the modality); HT / RT: masked mean of the temporal tokens
        queries = torch.stack([e, e_h, _masked_mean(ht, hm_ever), e_r, _masked_mean(rt, rm_ever)], dim=1)
        y = self.final(self.cross(queries, fused, self.mod_ids, maskf > 0))  # [B, 5, d]
        return self.head(torch.cat([y.reshape(b, self.N_MODALITIES * self.d_model), now], dim=-1))
