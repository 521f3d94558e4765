"""Observation building (SPEC §4): per-robot history buffers, FOV masks and the critic's joint state.

Layout per robot (L = history, M = humans, K = max(N−1, 1) other-robot slots):
``self`` [L, 9] = px, py, vx, vy, ρ, gx, gy, v_pref, θ; ``self_mask`` [L];
``humans`` [L, M, D] = (px, py) relative to the robot, (vx, vy) world frame, ρ;
``humans_mask`` [L, M]; ``robots`` [L, K, D]; ``robots_mask`` [L, K]; frame L−1 is the
current one, invisible slots are zero and masked. D = ``entity_dim(perception)``: 5 under
``fov`` and ``full``; 7 under ``belief``, whose rows add ``age`` (s since the entity was last
seen) and ``visible`` (1 if seen in this frame). These six keys are the env's per-agent
observation. The joint state (PettingZoo's ``env.state()``) [N·10 + M·5] is every robot's
9-vector plus its at-goal flag, then every human's 5-vector; the centralized critic reads
``global`` = joint state + this robot's one-hot id [N], which only the training adapter adds
to an agent's observation. The buffers (``global`` included, per robot) are updated in
place by ``write_frame`` (one env, one decision); under ``belief``, ``write_belief`` then
completes the current frame from the robots' belief state (see its docstring).

``belief`` (SPEC §4, NaviSTAR's model): per human and per other robot each robot keeps the
last public state it saw (absolute position, velocity, radius, the local step it was seen
at). A visible entity's row is its true state, age 0, visible 1. An entity seen before but
not now is believed to have moved at its last seen velocity: its row holds
``last_pos + v_last · age`` (relative to the robot now), ``v_last``, its radius, ``age`` =
(local steps since it was seen)·Δt and visible 0; its mask is 1. A belief is dropped (row
zero, mask 0, as for one never seen) once its age exceeds ``belief_forget_s``, when its
predicted position lies inside the robot's wedge and range but the entity is not seen
there, or when the predicted position leaves the sensor range. A human's predicted position
is clamped radially to ``circle_radius + spawn_noise + 0.25`` m of the circle's centre
(humans walk between points of the spawn circle, so a straight-line extrapolation never
leaves it); other robots' predictions are not clamped.

This module owns the layout: key names, row widths, column indices and the spaces. Every
other module (the extractors, the critic, the training adapter) imports them from here.
"""

from __future__ import annotations

import math

import numpy as np
from gymnasium import spaces
from numba import njit

from mrsan.sim.dynamics import wrap_angle

#: Observation keys.
SELF_KEY = "self"
SELF_MASK_KEY = "self_mask"
HUMANS_KEY = "humans"
HUMANS_MASK_KEY = "humans_mask"
ROBOTS_KEY = "robots"
ROBOTS_MASK_KEY = "robots_mask"
GLOBAL_KEY = "global"
#: The env's per-agent observation (what an actor reads); ``global`` is the critic's.
LOCAL_KEYS = (SELF_KEY, SELF_MASK_KEY, HUMANS_KEY, HUMANS_MASK_KEY, ROBOTS_KEY, ROBOTS_MASK_KEY)

#: Column indices inside a ``self`` row (world frame, absolute); also the first columns of
#: a robot's row in the joint state, which adds its at-goal flag.
S_PX, S_PY, S_VX, S_VY, S_RADIUS, S_GX, S_GY, S_VPREF, S_THETA = range(9)
SELF_DIM = 9
S_AT_GOAL = SELF_DIM
ROBOT_GLOBAL_DIM = SELF_DIM + 1
#: Column indices inside an entity row: a ``humans`` / ``robots`` slot (position relative
#: to the observing robot) or a human's row in the joint state (absolute position).
E_PX, E_PY, E_VX, E_VY, E_RADIUS = range(5)
ENTITY_DIM = 5
#: The two columns a ``humans`` / ``robots`` row adds under ``perception: belief`` (never in
#: the joint state): age (s since last seen; 0 when visible) and visible-now flag (1 / 0).
E_AGE, E_VISIBLE = 5, 6
BELIEF_ENTITY_DIM = 7
PERCEPTIONS = ("fov", "full", "belief")
#: Columns of a robot's belief about one entity (``BatchedWorld.belief``, float64): last
#: seen absolute position, velocity, radius; the local step it was seen at; 1 while believed.
B_PX, B_PY, B_VX, B_VY, B_RADIUS, B_SEEN, B_VALID = range(7)
BELIEF_STATE_DIM = 7


def entity_dim(perception: str = "fov") -> int:
    """Width of a ``humans`` / ``robots`` row: 5 under ``fov`` / ``full``, 7 under ``belief``."""
    if perception == "belief":
        return BELIEF_ENTITY_DIM
    if perception in PERCEPTIONS:
        return ENTITY_DIM
    raise ValueError(f"perception={perception!r} is not allowed; choose one of {list(PERCEPTIONS)}")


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


def observation_shapes(num_robots: int, num_humans: int, history: int,
                       perception: str = "fov") -> dict[str, tuple[int, ...]]:
    k = robot_slots(num_robots)
    d = entity_dim(perception)
    return {
        SELF_KEY: (history, SELF_DIM),
        SELF_MASK_KEY: (history,),
        HUMANS_KEY: (history, num_humans, d),
        HUMANS_MASK_KEY: (history, num_humans),
        ROBOTS_KEY: (history, k, d),
        ROBOTS_MASK_KEY: (history, k),
        GLOBAL_KEY: (global_dim(num_robots, num_humans),),
    }


def observation_space(num_robots: int, num_humans: int, history: int, *, with_global: bool = False,
                      perception: str = "fov") -> spaces.Dict:
    """One robot's observation space: unbounded float32 Boxes, masks in [0, 1].

    The env's own space has the six local keys; ``with_global=True`` adds the critic's
    ``global`` (what the training adapter gives each agent). ``perception`` sets the entity
    rows' width (``entity_dim``).
    """
    if num_robots < 1 or num_humans < 0 or history < 1:
        raise ValueError(f"need num_robots >= 1, num_humans >= 0, history >= 1; got {num_robots}, {num_humans}, {history}")

    def box(key: str, shape: tuple[int, ...]) -> spaces.Box:
        lo, hi = (0.0, 1.0) if key.endswith("_mask") else (-np.inf, np.inf)
        return spaces.Box(lo, hi, shape, dtype=np.float32)

    shapes = observation_shapes(num_robots, num_humans, history, perception)
    return spaces.Dict({k: box(k, s) for k, s in shapes.items() if with_global or k != GLOBAL_KEY})


def allocate_buffers(num_envs: int, num_robots: int, num_humans: int, history: int,
                     perception: str = "fov") -> dict[str, np.ndarray]:
    """Zeroed float32 buffers [E, N, ...] per key, with the one-hot ids already in ``global``."""
    bufs = {key: np.zeros((num_envs, num_robots) + shape, dtype=np.float32)
            for key, shape in observation_shapes(num_robots, num_humans, history, perception).items()}
    g = bufs[GLOBAL_KEY]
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
    """One entity row: position, world-frame velocity, radius."""
    row[E_PX] = dx
    row[E_PY] = dy
    row[E_VX] = vx
    row[E_VY] = vy
    row[E_RADIUS] = radius


@njit(cache=True)
def _put_self(row, rpos, rvel, rtheta, rgoal, rrad, rvpref, e, i):
    """Robot i's own row: position, velocity, radius, goal, v_pref, heading (world frame)."""
    row[S_PX] = rpos[e, i, 0]
    row[S_PY] = rpos[e, i, 1]
    row[S_VX] = rvel[e, i, 0]
    row[S_VY] = rvel[e, i, 1]
    row[S_RADIUS] = rrad[e, i]
    row[S_GX] = rgoal[e, i, 0]
    row[S_GY] = rgoal[e, i, 1]
    row[S_VPREF] = rvpref[e, i]
    row[S_THETA] = rtheta[e, i]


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
        _put_self(self_h[e, i, cur], rpos, rvel, rtheta, rgoal, rrad, rvpref, e, i)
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
            row = g[j * ROBOT_GLOBAL_DIM:(j + 1) * ROBOT_GLOBAL_DIM]
            _put_self(row, rpos, rvel, rtheta, rgoal, rrad, rvpref, e, j)
            row[S_AT_GOAL] = 1.0 if reached[e, j] else 0.0
        base = N * ROBOT_GLOBAL_DIM
        for j in range(M):
            o = base + j * ENTITY_DIM
            _put(g[o:o + ENTITY_DIM], hpos[e, j, 0], hpos[e, j, 1], hvel[e, j, 0], hvel[e, j, 1], hrad[e, j])


@njit(cache=True)
def _believe(bel, row, seen, x, y, vx, vy, radius, px, py, th, t_now, dt, forget_s, clamp_r,
             fov_half, sensor_range):
    """One entity of one robot's current frame under ``belief``; returns its mask (1.0 / 0.0).

    ``bel`` is the robot's belief state about it [BELIEF_STATE_DIM], ``row`` its entity row
    as ``write_frame`` left it (true state if ``seen``, else zeros). Seen: remember (x, y,
    vx, vy, radius, t_now), age 0, visible 1. Not seen but believed: extrapolate at the last
    velocity by its age (clamped within ``clamp_r`` of the origin when ``clamp_r`` > 0) and
    drop it if too old, out of range, or predicted where the robot looks and sees nothing.
    """
    if seen:
        bel[B_PX] = x
        bel[B_PY] = y
        bel[B_VX] = vx
        bel[B_VY] = vy
        bel[B_RADIUS] = radius
        bel[B_SEEN] = t_now
        bel[B_VALID] = 1.0
        row[E_AGE] = 0.0
        row[E_VISIBLE] = 1.0
        return 1.0
    if bel[B_VALID] == 0.0:
        return 0.0
    age = (t_now - bel[B_SEEN]) * dt
    if age > forget_s:
        bel[B_VALID] = 0.0
        return 0.0
    qx = bel[B_PX] + bel[B_VX] * age
    qy = bel[B_PY] + bel[B_VY] * age
    if clamp_r > 0.0:
        r = math.hypot(qx, qy)
        if r > clamp_r:
            qx *= clamp_r / r
            qy *= clamp_r / r
    dx = qx - px
    dy = qy - py
    # out of range, or inside the view (wedge and range) where nothing is seen: forget
    if math.hypot(dx, dy) > sensor_range or in_view(dx, dy, th, fov_half, sensor_range, False):
        bel[B_VALID] = 0.0
        return 0.0
    _put(row, dx, dy, bel[B_VX], bel[B_VY], bel[B_RADIUS])
    row[E_AGE] = age
    row[E_VISIBLE] = 0.0
    return 1.0


@njit(cache=True)
def write_belief(e, t_now, dt, forget_s, clamp_r, fov_half, sensor_range, rpos, rvel, rtheta, rrad,
                 hpos, hvel, hrad, hum_h, hum_m, rob_h, rob_m, bel_h, bel_r):
    """Complete env ``e``'s current frame under ``perception: belief`` (after ``write_frame``).

    ``write_frame`` (wedge and range, 7-wide rows) has written what each robot sees now;
    this adds age / visible to those rows, updates the belief state ``bel_h`` [E, N, M, 7]
    and ``bel_r`` [E, N, K, 7] (``B_*`` columns) and fills the rows of believed, unseen
    entities. ``t_now`` is the env's local step count, ``clamp_r`` the humans' clamp radius.
    """
    N = rpos.shape[1]
    M = hpos.shape[1]
    cur = hum_h.shape[2] - 1
    t = float(t_now)
    for i in range(N):
        px = rpos[e, i, 0]
        py = rpos[e, i, 1]
        th = rtheta[e, i]
        for j in range(M):
            hum_m[e, i, cur, j] = _believe(
                bel_h[e, i, j], hum_h[e, i, cur, j], hum_m[e, i, cur, j] > 0.0, hpos[e, j, 0],
                hpos[e, j, 1], hvel[e, j, 0], hvel[e, j, 1], hrad[e, j], px, py, th, t, dt,
                forget_s, clamp_r, fov_half, sensor_range)
        k = 0
        for j in range(N):
            if j == i:
                continue
            rob_m[e, i, cur, k] = _believe(
                bel_r[e, i, k], rob_h[e, i, cur, k], rob_m[e, i, cur, k] > 0.0, rpos[e, j, 0],
                rpos[e, j, 1], rvel[e, j, 0], rvel[e, j, 1], rrad[e, j], px, py, th, t, dt,
                forget_s, 0.0, fov_half, sensor_range)
            k += 1
