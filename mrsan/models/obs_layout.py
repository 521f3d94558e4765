"""Helpers that read the observation layout on the model side (numpy/gymnasium only).

The layout itself (key names, row widths, column indices, the spaces) is owned by
:mod:`mrsan.env.observations` and imported from there; the torch features the extractors
share are in :mod:`mrsan.models.ego_features`. This module reads a layout space's sizes
(:func:`obs_dims`), splits the critic's ``global`` vector (:func:`split_global`), keeps
only the local keys (:func:`local_space`, :func:`local_obs`) and samples valid random
observations for tests and benchmarks (:func:`sample_observation`). It does not import
torch.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping, NamedTuple

import numpy as np
from gymnasium import spaces

from mrsan.env.observations import (BELIEF_ENTITY_DIM, E_AGE, E_PX, E_PY, E_RADIUS, E_VISIBLE, E_VX, E_VY,
                                    ENTITY_DIM, GLOBAL_KEY, HUMANS_KEY, LOCAL_KEYS, ROBOT_GLOBAL_DIM, ROBOTS_KEY, S_GX, S_GY, S_PX, S_PY, S_RADIUS,
                                    S_THETA, S_VPREF, S_VX, S_VY, SELF_DIM, SELF_KEY, SELF_MASK_KEY, HUMANS_MASK_KEY,
                                    ROBOTS_MASK_KEY, global_dim)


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
    entity_dim: int = ENTITY_DIM  # D, width of a humans / robots row (7 under perception: belief)


def obs_dims(space: spaces.Dict) -> ObsDims:
    """Read L, M, K, D (and N, from ``global`` when present) off a layout space."""
    missing = [k for k in LOCAL_KEYS if k not in space.spaces]
    if missing:
        raise ValueError(f"observation space lacks keys {missing}; has {list(space.spaces)}")
    hist, m, e = space[HUMANS_KEY].shape
    if e not in (ENTITY_DIM, BELIEF_ENTITY_DIM) or space[SELF_KEY].shape != (hist, SELF_DIM):
        raise ValueError(f"unexpected shapes: self {space[SELF_KEY].shape}, humans {space[HUMANS_KEY].shape}")
    k = space[ROBOTS_KEY].shape[1]
    if space[ROBOTS_KEY].shape != (hist, k, e):
        raise ValueError(f"unexpected shapes: humans {space[HUMANS_KEY].shape}, robots {space[ROBOTS_KEY].shape}")
    n = None
    if GLOBAL_KEY in space.spaces:
        g = space[GLOBAL_KEY].shape[0]
        rest = g - m * ENTITY_DIM
        if rest <= 0 or rest % (ROBOT_GLOBAL_DIM + 1):
            raise ValueError(f"global width {g} does not fit N*10 + {m}*5 + N")
        n = rest // (ROBOT_GLOBAL_DIM + 1)
    return ObsDims(history=int(hist), num_humans=int(m), num_other=int(k), num_robots=None if n is None else int(n),
                   entity_dim=int(e))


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
    a, b = n * ROBOT_GLOBAL_DIM, n * ROBOT_GLOBAL_DIM + m * ENTITY_DIM
    robots = global_vec[..., :a].reshape(*lead, n, ROBOT_GLOBAL_DIM)
    humans = global_vec[..., a:b].reshape(*lead, m, ENTITY_DIM)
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
    always exists); entity slots are valid with probability ``p_visible`` on existing
    frames and zero where masked; with 7-wide (belief) rows a valid slot is visible now or
    believed (age in (0, 3] s) by a coin flip. ``global`` (if in the space) is random with a
    valid one-hot id.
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
        e = np.empty(bs + (hist, count, dims.entity_dim), f32)
        e[..., [E_PX, E_PY]] = rng.uniform(-arena, arena, bs + (hist, count, 2))
        e[..., [E_VX, E_VY]] = rng.uniform(-1, 1, bs + (hist, count, 2))
        e[..., E_RADIUS] = 0.3
        if dims.entity_dim == BELIEF_ENTITY_DIM:
            e[..., E_VISIBLE] = rng.random(bs + (hist, count)) < 0.5
            e[..., E_AGE] = (1.0 - e[..., E_VISIBLE]) * rng.uniform(0.25, 3.0, bs + (hist, count))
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
