"""Observation building (SPEC §4): per-robot history buffers, FOV masks and the critic's joint state.

Layout per robot (L = history, M = humans, K = max(N−1, 1) other-robot slots):
``self`` [L, 9] = px, py, vx, vy, ρ, gx, gy, v_pref, θ; ``self_mask`` [L];
``humans`` [L, M, 5] = (px, py) relative to the robot, (vx, vy) world frame, ρ;
``humans_mask`` [L, M]; ``robots`` [L, K, 5]; ``robots_mask`` [L, K]; frame L−1 is the
current one, invisible slots are zero and masked. These six keys are the env's per-agent
observation. The joint state (PettingZoo's ``env.state()``) [N·10 + M·5] is every robot's
9-vector plus its at-goal flag, then every human's 5-vector; the centralized critic reads
``global`` = joint state + this robot's one-hot id [N], which only the training adapter adds
to an agent's observation. The buffers (``global`` included, per robot) are updated in
place by ``write_frame`` (one env, one decision).
"""

from __future__ import annotations

import math

import numpy as np
from gymnasium import spaces
from numba import njit

from mrsan.sim.dynamics import wrap_angle

SELF_DIM = 9
ENTITY_DIM = 5
ROBOT_GLOBAL_DIM = SELF_DIM + 1
LOCAL_KEYS = ("self", "self_mask", "humans", "humans_mask", "robots", "robots_mask")


def robot_slots(num_robots: int) -> int:
    """Other-robot slots K; a single robot keeps one always-masked slot."""
    return max(num_robots - 1, 1)


def state_dim(num_robots: int, num_humans: int) -> int:
    """Width of the joint state (``env.state()``)."""
    return num_robots * ROBOT_GLOBAL_DIM + num_humans * ENTITY_DIM


def global_dim(num_robots: int, num_humans: int) -> int:
    """Width of ``global``: the joint state plus the robot's one-hot id."""
    return state_dim(num_robots, num_humans) + num_robots


def state_space(num_robots: int, num_humans: int) -> spaces.Box:
    return spaces.Box(-np.inf, np.inf, (state_dim(num_robots, num_humans),), dtype=np.float32)


def observation_shapes(num_robots: int, num_humans: int, history: int) -> dict[str, tuple[int, ...]]:
    k = robot_slots(num_robots)
    return {
        "self": (history, SELF_DIM),
        "self_mask": (history,),
        "humans": (history, num_humans, ENTITY_DIM),
        "humans_mask": (history, num_humans),
        "robots": (history, k, ENTITY_DIM),
        "robots_mask": (history, k),
        "global": (global_dim(num_robots, num_humans),),
    }


def observation_space(num_robots: int, num_humans: int, history: int, *, with_global: bool = False) -> spaces.Dict:
    """One robot's observation space: unbounded float32 Boxes, masks in [0, 1].

    The env's own space has the six local keys; ``with_global=True`` adds the critic's
    ``global`` (what the training adapter gives each agent).
    """
    def box(key: str, shape: tuple[int, ...]) -> spaces.Box:
        lo, hi = (0.0, 1.0) if key.endswith("_mask") else (-np.inf, np.inf)
        return spaces.Box(lo, hi, shape, dtype=np.float32)

    shapes = observation_shapes(num_robots, num_humans, history)
    return spaces.Dict({k: box(k, s) for k, s in shapes.items() if with_global or k != "global"})


def allocate_buffers(num_envs: int, num_robots: int, num_humans: int, history: int) -> dict[str, np.ndarray]:
    """Zeroed float32 buffers [E, N, ...] per key, with the one-hot ids already in ``global``."""
    bufs = {key: np.zeros((num_envs, num_robots) + shape, dtype=np.float32)
            for key, shape in observation_shapes(num_robots, num_humans, history).items()}
    g = bufs["global"]
    base = global_dim(num_robots, num_humans) - num_robots
    for i in range(num_robots):
        g[:, i, base + i] = 1.0
    return bufs


@njit(cache=True)
def in_view(dx, dy, theta, fov_half, sensor_range, full_view):
    """Is the point at offset (dx, dy) from a robot with heading θ visible to it?

    Visible if its centre is within ``sensor_range`` and, unless ``full_view``, the bearing
    from the heading is at most ``fov_half`` in magnitude (FOV ≥ 360° sees all around).
    """
    dist = math.hypot(dx, dy)
    if dist > sensor_range:
        return False
    if full_view or fov_half >= math.pi or dist == 0.0:
        return True
    return abs(wrap_angle(math.atan2(dy, dx) - theta)) <= fov_half


@njit(cache=True)
def _put(row, dx, dy, vx, vy, radius):
    """One entity slot: relative position, world-frame velocity, radius."""
    row[0] = dx
    row[1] = dy
    row[2] = vx
    row[3] = vy
    row[4] = radius


@njit(cache=True)
def _shift(buf, e, i):
    L = buf.shape[2]
    for t in range(L - 1):
        buf[e, i, t] = buf[e, i, t + 1]


@njit(cache=True)
def write_frame(e, rpos, rvel, rtheta, rgoal, rrad, rvpref, reached, hpos, hvel, hrad,
                fov_half, sensor_range, full_view,
                self_h, self_m, hum_h, hum_m, rob_h, rob_m, glob):
    """Append the current frame of env ``e`` to every robot's history and refresh ``global``."""
    N = rpos.shape[1]
    M = hpos.shape[1]
    L = self_h.shape[2]
    cur = L - 1
    for i in range(N):
        _shift(self_h, e, i)
        _shift(self_m, e, i)
        _shift(hum_h, e, i)
        _shift(hum_m, e, i)
        _shift(rob_h, e, i)
        _shift(rob_m, e, i)
        px = rpos[e, i, 0]
        py = rpos[e, i, 1]
        th = rtheta[e, i]
        s = self_h[e, i, cur]
        s[0] = px
        s[1] = py
        s[2] = rvel[e, i, 0]
        s[3] = rvel[e, i, 1]
        s[4] = rrad[e, i]
        s[5] = rgoal[e, i, 0]
        s[6] = rgoal[e, i, 1]
        s[7] = rvpref[e, i]
        s[8] = th
        self_m[e, i, cur] = 1.0
        for j in range(M):
            dx = hpos[e, j, 0] - px
            dy = hpos[e, j, 1] - py
            if in_view(dx, dy, th, fov_half, sensor_range, full_view):
                _put(hum_h[e, i, cur, j], dx, dy, hvel[e, j, 0], hvel[e, j, 1], hrad[e, j])
                hum_m[e, i, cur, j] = 1.0
            else:
                hum_h[e, i, cur, j, :] = 0.0
                hum_m[e, i, cur, j] = 0.0
        rob_h[e, i, cur, :, :] = 0.0
        rob_m[e, i, cur, :] = 0.0
        k = 0
        for j in range(N):
            if j == i:
                continue
            dx = rpos[e, j, 0] - px
            dy = rpos[e, j, 1] - py
            if in_view(dx, dy, th, fov_half, sensor_range, full_view):
                _put(rob_h[e, i, cur, k], dx, dy, rvel[e, j, 0], rvel[e, j, 1], rrad[e, j])
                rob_m[e, i, cur, k] = 1.0
            k += 1
    # joint state for the critic (identical for all robots but the one-hot id tail)
    for i in range(N):
        g = glob[e, i]
        for j in range(N):
            o = j * 10
            g[o + 0] = rpos[e, j, 0]
            g[o + 1] = rpos[e, j, 1]
            g[o + 2] = rvel[e, j, 0]
            g[o + 3] = rvel[e, j, 1]
            g[o + 4] = rrad[e, j]
            g[o + 5] = rgoal[e, j, 0]
            g[o + 6] = rgoal[e, j, 1]
            g[o + 7] = rvpref[e, j]
            g[o + 8] = rtheta[e, j]
            g[o + 9] = 1.0 if reached[e, j] else 0.0
        base = N * 10
        for j in range(M):
            o = base + j * 5
            g[o + 0] = hpos[e, j, 0]
            g[o + 1] = hpos[e, j, 1]
            g[o + 2] = hvel[e, j, 0]
            g[o + 3] = hvel[e, j, 1]
            g[o + 4] = hrad[e, j]
