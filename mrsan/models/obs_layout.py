"""The per-robot observation layout shared by the env and every learned extractor (SPEC §4).

One robot's observation is a ``gymnasium.spaces.Dict`` of float32 Boxes, with
``L`` = history frames (oldest first, frame ``L-1`` is the current one),
``M`` = humans, ``N`` = robots and ``K = max(N-1, 1)`` other-robot slots:

========================  ==================  ==============================================
key                       shape               content
========================  ==================  ==============================================
``self``                  ``[L, 9]``          px, py, vx, vy, radius, gx, gy, v_pref, theta
                                              (world frame, absolute)
``self_mask``             ``[L]``             1 where the frame exists (0 = zero-padded frame
                                              from before the episode began)
``humans``                ``[L, M, 5]``       px-px_self, py-py_self (world axes), vx, vy
                                              (world), radius; zero where invisible
``humans_mask``           ``[L, M]``          1 visible (FOV and range), else 0; slot j is
                                              always human j
``robots``                ``[L, K, 5]``       other robots, same layout
``robots_mask``           ``[L, K]``          same meaning
``global``                ``[N*10+M*5+N]``    critic only: per robot px,py,vx,vy,radius,gx,gy,
                                              v_pref,theta,at_goal; per human px,py,vx,vy,
                                              radius; one-hot id of this robot
========================  ==================  ==============================================

The actor-side extractors read only :data:`LOCAL_KEYS`; ``global`` is for the
centralized critic (CTDE). The layout itself (key names, widths, the space) is defined
once, in ``mrsan.env.observations``, and imported here; this module adds the extractor-side
helpers and does not import torch at import time (:func:`ego_features` imports it lazily).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping, NamedTuple

import numpy as np
from gymnasium import spaces

from mrsan.env.observations import (ENTITY_DIM, LOCAL_KEYS, ROBOT_GLOBAL_DIM, SELF_DIM,  # noqa: F401
                                    global_dim, observation_space, robot_slots)

SELF_KEY = "self"
SELF_MASK_KEY = "self_mask"
HUMANS_KEY = "humans"
HUMANS_MASK_KEY = "humans_mask"
ROBOTS_KEY = "robots"
ROBOTS_MASK_KEY = "robots_mask"
GLOBAL_KEY = "global"

local_keys = LOCAL_KEYS  # the name used in the brief

#: Widths of the raw rows.
GLOBAL_ROBOT_DIM = ROBOT_GLOBAL_DIM  # px, py, vx, vy, radius, gx, gy, v_pref, theta, at_goal
GLOBAL_HUMAN_DIM = ENTITY_DIM  # px, py, vx, vy, radius

#: Column indices inside a ``self`` row.
S_PX, S_PY, S_VX, S_VY, S_RADIUS, S_GX, S_GY, S_VPREF, S_THETA = range(SELF_DIM)
#: Column indices inside a ``humans`` / ``robots`` row.
E_RX, E_RY, E_VX, E_VY, E_RADIUS = range(ENTITY_DIM)

#: Widths of the derived (egocentric) features made by :func:`ego_features`.
SELF_FEAT_DIM = 14
ENTITY_FEAT_DIM = 11


def num_other_slots(num_robots: int) -> int:
    """K: the number of other-robot slots (at least one, masked when N == 1)."""
    return robot_slots(int(num_robots))


def make_observation_space(num_robots: int, num_humans: int, history: int = 5, *, include_global: bool = True) -> spaces.Dict:
    """The per-robot observation space (one robot's view), exactly as the env builds it.

    Masks are Boxes in [0, 1]; states are unbounded float32 Boxes.
    ``include_global=False`` gives the actor-only (local) space.
    """
    n, m, hist = int(num_robots), int(num_humans), int(history)
    if n < 1 or m < 0 or hist < 1:
        raise ValueError(f"need num_robots >= 1, num_humans >= 0, history >= 1; got {n}, {m}, {hist}")
    return observation_space(n, m, hist, with_global=include_global)


def local_space(space: spaces.Dict) -> spaces.Dict:
    """The same space without ``global`` (what an actor sees)."""
    return spaces.Dict({k: space[k] for k in LOCAL_KEYS})


def local_obs(obs: Mapping[str, Any]) -> dict[str, Any]:
    """Only the local keys of an observation (numpy or torch, batched or not)."""
    return {k: obs[k] for k in LOCAL_KEYS}


@dataclass(frozen=True)
class ObsDims:
    """Sizes read off an observation space."""

    history: int  # L
    num_humans: int  # M
    num_other: int  # K
    num_robots: int | None  # N (None when the space has no ``global`` to read it from)


def obs_dims(space: spaces.Dict) -> ObsDims:
    """Read L, M, K (and N, from ``global`` when present) off a layout space."""
    missing = [k for k in LOCAL_KEYS if k not in space.spaces]
    if missing:
        raise ValueError(f"observation space lacks keys {missing}; has {list(space.spaces)}")
    hist, m, e = space[HUMANS_KEY].shape
    if e != ENTITY_DIM or space[SELF_KEY].shape != (hist, SELF_DIM):
        raise ValueError(f"unexpected shapes: self {space[SELF_KEY].shape}, humans {space[HUMANS_KEY].shape}")
    k = space[ROBOTS_KEY].shape[1]
    n = None
    if GLOBAL_KEY in space.spaces:
        g = space[GLOBAL_KEY].shape[0]
        rest = g - m * GLOBAL_HUMAN_DIM
        if rest <= 0 or rest % (GLOBAL_ROBOT_DIM + 1):
            raise ValueError(f"global width {g} does not fit N*10 + {m}*5 + N")
        n = rest // (GLOBAL_ROBOT_DIM + 1)
    return ObsDims(history=int(hist), num_humans=int(m), num_other=int(k), num_robots=None if n is None else int(n))


class GlobalParts(NamedTuple):
    robots: Any  # [..., N, 10]
    humans: Any  # [..., M, 5]
    robot_id: Any  # [..., N] one-hot


def split_global(global_vec: Any, num_robots: int, num_humans: int) -> GlobalParts:
    """Split a ``global`` vector (numpy array or torch tensor, any leading batch shape).

    Returns ``GlobalParts(robots [..., N, 10], humans [..., M, 5], robot_id [..., N])``.
    """
    n, m = int(num_robots), int(num_humans)
    g = global_vec.shape[-1]
    if g != global_dim(n, m):
        raise ValueError(f"global width {g} != N*10 + M*5 + N = {global_dim(n, m)} for N={n}, M={m}")
    lead = tuple(global_vec.shape[:-1])
    a, b = n * GLOBAL_ROBOT_DIM, n * GLOBAL_ROBOT_DIM + m * GLOBAL_HUMAN_DIM
    robots = global_vec[..., :a].reshape(*lead, n, GLOBAL_ROBOT_DIM)
    humans = global_vec[..., a:b].reshape(*lead, m, GLOBAL_HUMAN_DIM)
    return GlobalParts(robots, humans, global_vec[..., b:])


def sample_observation(
    space: spaces.Dict,
    rng: np.random.Generator,
    batch_shape: tuple[int, ...] = (),
    *,
    p_visible: float = 0.6,
    arena: float = 6.0,
) -> dict[str, np.ndarray]:
    """A random observation that obeys the layout's invariants (for tests and benchmarks).

    Frames before a random start are padded (zeros, ``self_mask`` 0; the current frame
    always exists); entity slots are visible with probability ``p_visible`` on existing
    frames and zero where masked. ``global`` (if in the space) is random with a valid
    one-hot id.
    """
    dims = obs_dims(space)
    hist, m, k = dims.history, dims.num_humans, dims.num_other
    bs = tuple(batch_shape)
    f32 = np.float32

    start = rng.integers(0, hist, size=bs)  # first existing frame
    self_mask = (np.arange(hist) >= start[..., None]).astype(f32)
    st = np.empty(bs + (hist, SELF_DIM), f32)
    st[..., [S_PX, S_PY, S_GX, S_GY]] = rng.uniform(-arena, arena, bs + (hist, 4))
    st[..., [S_VX, S_VY]] = rng.uniform(-1, 1, bs + (hist, 2))
    st[..., S_RADIUS] = 0.3
    st[..., S_VPREF] = 1.0
    st[..., S_THETA] = rng.uniform(-np.pi, np.pi, bs + (hist,))
    st *= self_mask[..., None]

    def entities(count: int) -> tuple[np.ndarray, np.ndarray]:
        mask = (rng.random(bs + (hist, count)) < p_visible).astype(f32) * self_mask[..., None]
        e = np.empty(bs + (hist, count, ENTITY_DIM), f32)
        e[..., [E_RX, E_RY]] = rng.uniform(-arena, arena, bs + (hist, count, 2))
        e[..., [E_VX, E_VY]] = rng.uniform(-1, 1, bs + (hist, count, 2))
        e[..., E_RADIUS] = 0.3
        return e * mask[..., None], mask

    humans, humans_mask = entities(m)
    robots, robots_mask = entities(k)
    if dims.num_robots == 1:  # the one robot slot is a placeholder
        robots[...] = 0.0
        robots_mask[...] = 0.0
    out = {
        SELF_KEY: st,
        SELF_MASK_KEY: self_mask,
        HUMANS_KEY: humans,
        HUMANS_MASK_KEY: humans_mask,
        ROBOTS_KEY: robots,
        ROBOTS_MASK_KEY: robots_mask,
    }
    if GLOBAL_KEY in space.spaces:
        n = dims.num_robots
        g = rng.uniform(-arena, arena, bs + (space[GLOBAL_KEY].shape[0],)).astype(f32)
        ids = rng.integers(0, n, size=bs)
        g[..., -n:] = np.eye(n, dtype=f32)[ids]
        out[GLOBAL_KEY] = g
    return out


def ego_features(obs: Mapping[str, Any], eps: float = 1e-8):
    """Derived, egocentric features for the extractors (torch tensors, batch first).

    Masked content is zeroed first, so whatever a masked slot holds never reaches a
    network. Every vector is rotated into the robot's *current* heading frame
    (theta at frame L-1), the frame its macro-action waypoints live in.

    Returns ``(self_feat [B, L, 14], self_mask [B, L], human_feat [B, L, M, 11],
    human_mask [B, L, M], robot_feat [B, L, K, 11], robot_mask [B, L, K])``, masks as
    float {0, 1}; entity masks are ANDed with ``self_mask``.

    Self features per frame (columns): x then y components of (goal g-p_t, velocity,
    displacement p_t-p_now) (6), |g-p_t|, speed (2), unit goal direction (2),
    cos/sin(theta_t - theta_now) (2), radius, v_pref (2).
    Entity features per frame: x then y components of (relative position, velocity,
    position relative to the robot's *current* position, velocity relative to the
    robot) (8), centre distance, surface distance, radius (3).
    """
    import torch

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
    self_feat = torch.cat(
        [rx, ry, norms, rx[..., :1] / norms[..., :1], ry[..., :1] / norms[..., :1], torch.cos(dth), torch.sin(dth),
         s[..., S_RADIUS : S_RADIUS + 1], s[..., S_VPREF : S_VPREF + 1]],
        dim=-1,
    ) * smu

    c4, s4 = c.unsqueeze(-1), sn.unsqueeze(-1)  # [B, 1, 1, 1]
    # rotated offsets taking (rel, v) to (rel + p_t - p_now, v - v_self): [B, L, 1, 2]
    off_x = torch.stack([rx[..., 2], -rx[..., 1]], dim=-1).unsqueeze(-2)
    off_y = torch.stack([ry[..., 2], -ry[..., 1]], dim=-1).unsqueeze(-2)
    self_r = s[..., S_RADIUS : S_RADIUS + 1].unsqueeze(-1)  # [B, L, 1, 1]

    def entity(key: str, mkey: str):
        m = obs[mkey].float() * smu  # [B, L, E]
        mu = m.unsqueeze(-1)
        e = obs[key].float() * mu
        ex, ey = e[..., E_RX : E_VX + 1 : 2], e[..., E_RY : E_VY + 1 : 2]  # (rel, v) x and y components
        qx, qy = c4 * ex + s4 * ey, c4 * ey - s4 * ex  # rotated rel, v
        d = torch.sqrt((e[..., E_RX : E_RY + 1] ** 2).sum(-1, keepdim=True) + eps)
        rad = e[..., E_RADIUS : E_RADIUS + 1]
        f = torch.cat([qx, qx + off_x, qy, qy + off_y, d, d - rad - self_r, rad], dim=-1) * mu
        return f, m

    hf, hm = entity(HUMANS_KEY, HUMANS_MASK_KEY)
    rf, rm = entity(ROBOTS_KEY, ROBOTS_MASK_KEY)
    return self_feat, sm, hf, hm, rf, rm
