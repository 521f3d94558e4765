"""Egocentric torch features of a robot's observation, shared by every actor-side extractor.

:func:`ego_features` zeroes masked content and rotates every vector into the robot's
current heading frame; the column constants name where the extractors find things in its
output rows.
"""

from __future__ import annotations

from typing import Any, Mapping

import torch

from mrsan.env.observations import (E_PX, E_PY, E_RADIUS, E_VX, E_VY, ENTITY_DIM, HUMANS_KEY, HUMANS_MASK_KEY, ROBOTS_KEY,
                                    ROBOTS_MASK_KEY, S_GX, S_GY, S_PX, S_PY, S_RADIUS, S_THETA, S_VPREF, S_VX,
                                    S_VY, SELF_KEY, SELF_MASK_KEY)

#: Widths of the derived feature rows.
SELF_FEAT_DIM = 14
ENTITY_FEAT_DIM = 11
#: Extra self columns with ``arena=True``: the arena centre in the robot's heading frame
#: (x, y) and the robot's distance from it.
ARENA_FEAT_DIM = 3


def self_feat_dim(arena: bool = False) -> int:
    """Width of a self feature row: 14, or 17 with the arena-centre columns."""
    return SELF_FEAT_DIM + (ARENA_FEAT_DIM if arena else 0)
#: Columns of the rotated relative position inside an entity feature row.
F_REL_X, F_REL_Y = 0, 4


def entity_feat_dim(entity_dim: int = ENTITY_DIM) -> int:
    """Width of an entity feature row for observation rows ``entity_dim`` wide: the 11
    derived columns, plus the rows' columns past the first 5 (under ``perception: belief``
    age and visible), passed through (``ObsDims.entity_dim`` gives ``entity_dim``)."""
    return ENTITY_FEAT_DIM + int(entity_dim) - ENTITY_DIM


def ego_features(obs: Mapping[str, Any], eps: float = 1e-8, arena: bool = False):
    """Derived, egocentric features for the extractors (torch tensors, batch first).

    Masked content is zeroed first, so whatever a masked slot holds never reaches a
    network. Every vector is rotated into the robot's *current* heading frame
    (theta at frame L-1), the frame its macro-action waypoints live in.

    Returns ``(self_feat [B, L, 14 (17 with arena)], self_mask [B, L], human_feat [B, L, M, F],
    human_mask [B, L, M], robot_feat [B, L, K, F], robot_mask [B, L, K])``, F = 11 (13 with
    belief rows), masks as
    float {0, 1}; entity masks are ANDed with ``self_mask``.

    Self features per frame (columns): x then y components of (goal g-p_t, velocity,
    displacement p_t-p_now) (6), |g-p_t|, speed (2), unit goal direction (2),
    cos/sin(theta_t - theta_now) (2), radius, v_pref (2); with ``arena`` three more: the
    arena's centre (the origin of the world frame, which the observation's absolute positions
    already give) relative to p_t in the current heading frame (2) and |p_t| (1), so that
    where the robot is in the arena (inside or outside the humans' circle) is an input.
    Entity features per frame: x then y components of (relative position, velocity,
    position relative to the robot's *current* position, velocity relative to the
    robot) (8), centre distance, surface distance, radius (3); then, for entity rows wider
    than 5 (``perception: belief``), their extra columns as they are (age, visible), so an
    entity feature row is ``entity_feat_dim(D)`` wide.
    """
    sm = obs[SELF_MASK_KEY].float()
    smu = sm.unsqueeze(-1)
    s = obs[SELF_KEY].float() * smu  # [B, L, 9]
    cur = s[:, -1:]  # [B, 1, 9] current frame (zeros if it is masked)
    th = cur[..., S_THETA : S_THETA + 1]  # [B, 1, 1]
    c, sn = torch.cos(th), torch.sin(th)
    # x and y components of (goal - p, v, p - p_now), then one rotation for all three
    sx = s[..., [S_GX, S_VX, S_PX]] - torch.cat([s[..., S_PX : S_PX + 1], torch.zeros_like(smu), cur[..., S_PX : S_PX + 1].expand_as(smu)], -1)
    sy = s[..., [S_GY, S_VY, S_PY]] - torch.cat([s[..., S_PY : S_PY + 1], torch.zeros_like(smu), cur[..., S_PY : S_PY + 1].expand_as(smu)], -1)
    rx, ry = c * sx + sn * sy, c * sy - sn * sx  # [B, L, 3]
    norms = torch.sqrt(sx[..., :2] * sx[..., :2] + sy[..., :2] * sy[..., :2] + eps)  # |g - p|, speed
    dth = s[..., S_THETA : S_THETA + 1] - th
    parts = [rx, ry, norms, rx[..., :1] / norms[..., :1], ry[..., :1] / norms[..., :1], torch.cos(dth), torch.sin(dth),
             s[..., S_RADIUS : S_RADIUS + 1], s[..., S_VPREF : S_VPREF + 1]]
    if arena:  # the centre relative to p_t, rotated like every other vector, and |p_t|
        px, py = s[..., S_PX : S_PX + 1], s[..., S_PY : S_PY + 1]
        parts += [-(c * px + sn * py), -(c * py - sn * px), torch.sqrt(px * px + py * py + eps)]
    self_feat = torch.cat(parts, dim=-1) * smu

    c4, s4 = c.unsqueeze(-1), sn.unsqueeze(-1)  # [B, 1, 1, 1]
    # rotated offsets taking (rel, v) to (rel + p_t - p_now, v - v_self): [B, L, 1, 2]
    off_x = torch.stack([rx[..., 2], -rx[..., 1]], dim=-1).unsqueeze(-2)
    off_y = torch.stack([ry[..., 2], -ry[..., 1]], dim=-1).unsqueeze(-2)
    self_r = s[..., S_RADIUS : S_RADIUS + 1].unsqueeze(-1)  # [B, L, 1, 1]

    def entity(key: str, mkey: str):
        m = obs[mkey].float() * smu  # [B, L, E]
        mu = m.unsqueeze(-1)
        e = obs[key].float() * mu
        ex, ey = e[..., E_PX : E_VX + 1 : 2], e[..., E_PY : E_VY + 1 : 2]  # (rel, v) x and y components
        qx, qy = c4 * ex + s4 * ey, c4 * ey - s4 * ex  # rotated rel, v
        d = torch.sqrt((e[..., E_PX : E_PY + 1] ** 2).sum(-1, keepdim=True) + eps)
        rad = e[..., E_RADIUS : E_RADIUS + 1]
        parts = [qx, qx + off_x, qy, qy + off_y, d, d - rad - self_r, rad]
        if e.shape[-1] > ENTITY_DIM:  # static: belief rows' age and visible columns (already masked)
            parts.append(e[..., ENTITY_DIM:])
        f = torch.cat(parts, dim=-1) * mu
        return f, m

    hf, hm = entity(HUMANS_KEY, HUMANS_MASK_KEY)
    rf, rm = entity(ROBOTS_KEY, ROBOTS_MASK_KEY)
    return self_feat, sm, hf, hm, rf, rm
