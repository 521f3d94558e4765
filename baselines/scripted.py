"""A hand-written FOV-limited policy (registry name ``scripted``): the reference that tells what
a robot that sees only its own wedge can reach on circle crossing.

Every robot decides from its *own* observation (the current frame of ``self``, ``humans``,
``robots`` with their masks) plus a memory it keeps itself; nothing privileged. It acts in
``direct`` mode, so its heading (where it looks) and its velocity (where it goes) are chosen
separately and both pass through the SPEC §2 dynamics like every other method.

The design (issue 27, facts measured on this project):

* **Go round, outside the humans' band.** Humans start on the circle (radius R, ±noise per
  axis) and walk chords between points of it, so they stay within ``R + noise + 0.25`` m of
  the centre (5.75 m by default). Every robot leaves its start outward to a lane at
  ``lane_radius`` (7.5 m) and travels round it counter-clockwise (all robots the same way,
  so robots on the lane never meet head-on) until it is on its goal's bearing.
* **Look where you move.** Only velocities within ``±view_cone_deg`` (45°) of the current
  heading are allowed; a wanted direction outside that cone means stop (brake) and turn in
  place. So the start is a rotation in place, not a blind reverse, and a robot never
  drives into the part of the world it cannot see.
* **Memory with forgetting.** Each seen human (and robot) is remembered for
  ``memory_s`` (3 s) and moved at its last seen velocity, never beyond the humans' band
  (humans never leave the circle); its safety margin grows by ``margin_rate`` (0.3 m/s) of
  age. A memory whose predicted position lies inside the current wedge and range while
  nothing is seen there is dropped (otherwise the robot freezes on phantoms).
* **Wait and dash.** At the staging point on the lane on the goal's bearing the robot
  turns to face the goal and goes in only when the straight run keeps ``dash_clearance``
  (1 m) from every known human over its predicted course; if the run stops being clear it
  backs out to the lane.
* **Local avoidance.** Each step the robot samples velocities in its cone (speeds × angles)
  and takes the one closest to its preferred velocity whose straight course keeps clear of
  every known human and robot over ``horizon_s`` (2 s); stopping is always a candidate.

Numbers here are the policy's own parameters (``ScriptedParams``), tuned on validation
suites only (``mrsan eval --suite validation``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping

import numpy as np
from numba import njit

from mrsan.env.config import EnvConfig
from mrsan.eval.behaviour import band_radius
from mrsan.eval.policy import LocalObs, Policy
from mrsan.sim.dynamics import heading_limit

# columns of a self row / an entity row (mrsan.env.observations owns the layout)
from mrsan.env.observations import (E_PX, E_PY, E_RADIUS, E_VISIBLE, E_VX, E_VY, S_GX, S_GY, S_PX, S_PY, S_RADIUS,
                                    S_THETA, S_VPREF, S_VX, S_VY)


@dataclass(frozen=True)
class ScriptedParams:
    lane_radius: float = 7.5        # m from the centre: the lane the robots travel round
    view_cone_deg: float = 45.0     # velocities allowed within ± this of the heading
    memory_s: float = 3.0           # how long an unseen entity is remembered
    margin_rate: float = 0.3        # m of extra margin per s of a memory's age
    safety: float = 0.15            # m of surface clearance the local planner keeps
    horizon_s: float = 2.0          # s over which candidate velocities are checked
    dash_clearance: float = 1.0     # m of surface clearance a dash to the goal needs
    stage_tolerance: float = 0.35   # m: close enough to the staging point to start waiting
    speeds: tuple[float, ...] = (1.0, 0.7, 0.4)
    angles_deg: tuple[float, ...] = (0.0, -15.0, 15.0, -30.0, 30.0, -45.0, 45.0)
    direction: int = 1              # +1: counter-clockwise round the lane, -1: clockwise


@dataclass
class _Memory:
    """What one robot remembers: per entity slot the last seen absolute position, velocity,
    radius and the time it was seen (NaN: nothing remembered)."""
    pos: np.ndarray
    vel: np.ndarray
    radius: np.ndarray
    seen_t: np.ndarray

    @classmethod
    def empty(cls, n: int) -> "_Memory":
        return cls(np.zeros((n, 2)), np.zeros((n, 2)), np.zeros(n), np.full(n, np.nan))


@dataclass
class _RobotState:
    humans: _Memory
    robots: _Memory
    phase: str = "lane"   # lane -> stage -> dash (-> back to stage when a dash is unsafe)
    t: float = 0.0


def _wrap(a):
    return (a + math.pi) % (2 * math.pi) - math.pi


@njit(cache=True)
def _remember_kernel(pos, vel, radius, seen_t, rows, mask, has_visible, px, py, th, t, memory_s, clamp, band,
                     sensor_range, half_fov, full_view, margin_rate):
    """One frame into one memory (``pos``, ``vel``, ``radius``, ``seen_t`` updated in place).

    An entity seen now is stored at its absolute position. A remembered one is moved at its
    last velocity for its age, and humans (``clamp``) are kept within ``band`` of the centre.
    A memory is forgotten when its predicted position lies in the wedge (or beyond the range)
    while nothing is seen there, or when it is older than ``memory_s``. Returns the known
    entities (mask), every slot's predicted position and its extra margin (``margin_rate``
    per second of age; 0 when seen now)."""
    n = rows.shape[0]
    known = np.zeros(n, np.bool_)
    pred = np.empty((n, 2))
    margin = np.empty(n)
    for i in range(n):
        vis = mask[i] > 0.5
        if has_visible:  # perception: belief rows say whether they are seen now
            vis = vis and rows[i, E_VISIBLE] > 0.5
        if vis:
            pos[i, 0] = rows[i, E_PX] + px
            pos[i, 1] = rows[i, E_PY] + py
            vel[i, 0] = rows[i, E_VX]
            vel[i, 1] = rows[i, E_VY]
            radius[i] = rows[i, E_RADIUS]
            seen_t[i] = t
        age = t - seen_t[i]
        remembered = not np.isnan(seen_t[i])
        k = remembered and age <= memory_s
        a = 0.0 if np.isnan(age) else age
        x = pos[i, 0] + vel[i, 0] * a
        y = pos[i, 1] + vel[i, 1] * a
        if clamp:  # humans never leave the circle
            r = np.hypot(x, y)
            if r > band:
                f = band / r
                x *= f
                y *= f
        pred[i, 0] = x
        pred[i, 1] = y
        dx = x - px
        dy = y - py
        dist = np.hypot(dx, dy)
        bearing = abs((np.arctan2(dy, dx) - th + math.pi) % (2 * math.pi) - math.pi)
        in_wedge = dist <= sensor_range and (bearing <= half_fov or full_view)
        stale = k and not vis and (in_wedge or dist > sensor_range)
        if stale or (remembered and age > memory_s):
            seen_t[i] = np.nan
        known[i] = k and not stale
        margin[i] = 0.0 if vis else margin_rate * a
    return known, pred, margin


class ScriptedPolicy(Policy):
    """Hand-written FOV-limited lane policy (see the module docstring)."""

    name = "scripted"
    action_mode = "direct"

    def __init__(self, env_cfg: EnvConfig | None = None, params: ScriptedParams | None = None,
                 action_mode: str = "direct"):
        if action_mode not in ("direct", "macro"):
            raise ValueError(f"action_mode={action_mode!r} is not allowed; choose 'direct' or 'macro'")
        self.action_mode = action_mode
        self.params = params or ScriptedParams()
        self.env_cfg = None
        self._state: dict[str, _RobotState] = {}
        p = self.params
        ang = np.radians(np.asarray(p.angles_deg, float))
        sp = np.asarray(p.speeds, float)
        self._cand_rel = np.array([(s, a) for s in sp for a in ang])  # (speed, angle from heading)
        self._times = np.arange(1, int(round(p.horizon_s / 0.25)) + 1) * 0.25
        if env_cfg is not None:
            self.reset(env_cfg)

    # ----------------------------------------------------------------- episode
    def reset(self, env_cfg: EnvConfig) -> None:
        cfg = env_cfg.replace(action_mode=self.action_mode) if env_cfg.action_mode != self.action_mode else env_cfg
        self.env_cfg = cfg
        self._band = band_radius(cfg)  # humans stay within it
        self._state = {}

    def _robot(self, agent: str, obs: LocalObs) -> _RobotState:
        st = self._state.get(agent)
        if st is None:
            st = _RobotState(_Memory.empty(obs["humans"].shape[-2]), _Memory.empty(obs["robots"].shape[-2]))
            self._state[agent] = st
        return st

    # ----------------------------------------------------------------- memory
    def _remember(self, mem: _Memory, rows: np.ndarray, mask: np.ndarray, me: np.ndarray, t: float,
                  clamp: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Update ``mem`` from one frame; return the known entities now: absolute positions,
        velocities, radii and extra margins (visible: 0; remembered: growing with age)."""
        cfg, p = self.env_cfg, self.params
        known, pred, margin = _remember_kernel(
            mem.pos, mem.vel, mem.radius, mem.seen_t, rows, mask, rows.shape[1] > E_VISIBLE,
            me[S_PX], me[S_PY], me[S_THETA], t, p.memory_s, clamp, self._band, cfg.sensor_range,
            math.radians(cfg.fov_deg) / 2, cfg.fov_deg >= 360, p.margin_rate)
        return pred[known], mem.vel[known], mem.radius[known], margin[known]

    # ---------------------------------------------------------------- planning
    def _clearances(self, me_pos, me_r, vels, others) -> np.ndarray:
        """Smallest predicted surface clearance (minus margins) of each candidate velocity
        [C, 2] against the known entities over the horizon."""
        pos, vel, rad, margin = others
        if len(pos) == 0:
            return np.full(len(vels), np.inf)
        t = self._times[None, :, None, None]
        mine = me_pos[None, None, None, :] + vels[:, None, None, :] * t          # [C, T, 1, 2]
        theirs = pos[None, None, :, :] + vel[None, None, :, :] * t                # [1, T, K, 2]
        gap = np.linalg.norm(mine - theirs, axis=-1) - me_r - rad[None, None, :] - margin[None, None, :]
        return gap.min(axis=(1, 2))

    def _preferred(self, st: _RobotState, me: np.ndarray, humans, robots) -> tuple[np.ndarray, float | None]:
        """The velocity the robot would like now and, when waiting, the heading to hold."""
        p = self.params
        px, py = me[S_PX], me[S_PY]
        gx, gy = me[S_GX], me[S_GY]
        v_pref = me[S_VPREF]
        r = math.hypot(px, py)
        phi = math.atan2(py, px)
        phi_g = math.atan2(gy, gx)
        r_goal = math.hypot(gx, gy)
        stage = np.array([math.cos(phi_g), math.sin(phi_g)]) * max(p.lane_radius, r_goal)
        arc = _wrap(phi_g - phi) * p.direction  # angle still to travel round (in our direction)
        if arc < 0:
            arc += 2 * math.pi
        to_goal = np.array([gx - px, gy - py])
        d_goal = float(np.hypot(*to_goal))
        if st.phase == "lane" and (arc * max(r, 1.0) < 1.0 or d_goal < 1.0):
            st.phase = "stage"
        if st.phase == "lane":
            tangent = np.array([-math.sin(phi), math.cos(phi)]) * p.direction
            radial = np.array([math.cos(phi), math.sin(phi)])
            w = np.clip((p.lane_radius - r) / 1.0, -1.5, 2.5)
            d = tangent + w * radial
            return d / np.linalg.norm(d) * v_pref, None
        if st.phase == "stage":
            off = stage - np.array([px, py])
            dist = float(np.hypot(*off))
            if dist > p.stage_tolerance and d_goal > 1.0:
                speed = min(v_pref, dist / 0.5)
                return off / dist * speed, None
            # at the staging point: face the goal, go once the run is clear
            face = math.atan2(to_goal[1], to_goal[0])
            if abs(_wrap(face - me[S_THETA])) < math.radians(20) and self._dash_clear(me, to_goal, humans, robots):
                st.phase = "dash"
            else:
                return np.zeros(2), face
        # dash: straight at the goal (slowing over the last 0.5 m), unless it stops being clear
        if not self._dash_clear(me, to_goal, humans, robots, clearance=0.3):
            st.phase = "stage"
            off = stage - np.array([px, py])
            dist = float(np.hypot(*off))
            return (off / dist * v_pref if dist > 1e-6 else np.zeros(2)), None
        speed = v_pref if d_goal > 0.5 else max(0.3, d_goal / 0.5 * v_pref)
        return to_goal / max(d_goal, 1e-9) * speed, None

    def _dash_clear(self, me, to_goal, humans, robots, clearance: float | None = None) -> bool:
        """Does a straight run to the goal at full speed keep ``clearance`` from every known
        human (and the planner's ``safety`` from every known robot: they are seen, slow or
        parked), over the run's duration plus 0.5 s?"""
        c = self.params.dash_clearance if clearance is None else clearance
        return (self._run_gap(me, to_goal, humans) >= c
                and self._run_gap(me, to_goal, robots) >= self.params.safety)

    def _run_gap(self, me, to_goal, others) -> float:
        """Smallest surface gap (minus margins) to ``others`` along a straight run to the goal."""
        pos, vel, rad, margin = others
        if len(pos) == 0:
            return math.inf
        d = float(np.hypot(*to_goal))
        v = me[S_VPREF]
        t = np.arange(0.0, d / v + 0.5 + 1e-9, 0.25)
        frac = np.minimum(t * v / max(d, 1e-9), 1.0)
        mine = np.array([me[S_PX], me[S_PY]])[None, :] + frac[:, None] * to_goal[None, :]
        theirs = pos[None, :, :] + vel[None, :, :] * t[:, None, None]
        gap = np.linalg.norm(mine[:, None, :] - theirs, axis=-1) - me[S_RADIUS] - rad[None, :] - margin[None, :]
        return float(gap.min())

    def _act_one(self, agent: str, obs: LocalObs) -> np.ndarray:
        cfg, p = self.env_cfg, self.params
        st = self._robot(agent, obs)
        me = np.asarray(obs["self"][-1], float)
        humans = self._remember(st.humans, np.asarray(obs["humans"][-1], float),
                                np.asarray(obs["humans_mask"][-1]), me, st.t, clamp=True)
        robots = self._remember(st.robots, np.asarray(obs["robots"][-1], float),
                                np.asarray(obs["robots_mask"][-1]), me, st.t, clamp=False)
        others = tuple(np.concatenate([h, r_]) for h, r_ in zip(humans, robots))
        st.t += cfg.time_step * cfg.steps_per_decision
        v_want, hold = self._preferred(st, me, humans, robots)
        theta = me[S_THETA]
        cone = math.radians(p.view_cone_deg)
        speed_want = float(np.hypot(*v_want))
        if hold is not None or speed_want < 1e-6:
            return self._action(me, np.zeros(2), hold if hold is not None else theta)
        want_dir = math.atan2(v_want[1], v_want[0])
        if abs(_wrap(want_dir - theta)) > cone:
            return self._action(me, np.zeros(2), want_dir)  # stop and turn
        # candidate velocities inside the cone (and stopping), closest to the wish among the safe
        rel = self._cand_rel
        ang = theta + rel[:, 1]
        vels = np.stack([np.cos(ang), np.sin(ang)], axis=1) * (rel[:, 0] * me[S_VPREF])[:, None]
        vels = np.concatenate([vels, np.zeros((1, 2))])
        gap = self._clearances(np.array([me[S_PX], me[S_PY]]), me[S_RADIUS], vels, others)
        cost = np.linalg.norm(vels - v_want[None, :], axis=1)
        safe = gap >= p.safety
        if safe.any():
            k = int(np.argmin(np.where(safe, cost, np.inf)))
        else:  # nothing is clear: the candidate that keeps the most room
            k = int(np.argmax(gap))
        v = vels[k]
        look = math.atan2(v[1], v[0]) if np.hypot(*v) > 1e-6 else want_dir
        return self._action(me, v, look)

    def _action(self, me: np.ndarray, v: np.ndarray, heading: float) -> np.ndarray:
        """The action for velocity ``v`` and heading ``heading`` in this policy's action mode."""
        if self.action_mode == "macro":
            return self._macro_action(me, v, heading)
        return self._direct_action(me, v, heading)

    def _macro_action(self, me: np.ndarray, v: np.ndarray, heading: float) -> np.ndarray:
        """Macro waypoint (robot frame, unit disc = v_pref·T·Δt) that drives at ``v`` for the
        decision; standing still and turning is a short waypoint toward ``heading``: inside
        ``macro_turn_zone`` when the env has one, else so short that it is tracked slower than
        ``rotate_in_place_speed``, so the base turns in place (SPEC §2)."""
        cfg = self.env_cfg
        theta = me[S_THETA]
        c, s = math.cos(theta), math.sin(theta)
        if math.hypot(v[0], v[1]) > 1e-6:
            u = np.array([c * v[0] + s * v[1], -s * v[0] + c * v[1]]) / me[S_VPREF]
            zone = cfg.macro_turn_zone
            if zone > 0.0:  # the env maps [zone, 1] onto the whole disc: invert that map
                n = min(math.hypot(u[0], u[1]), 1.0)
                u = u / max(math.hypot(u[0], u[1]), 1e-9) * (zone + (1.0 - zone) * n)
        else:
            turn = _wrap(heading - theta)
            if abs(turn) < 1e-3:
                return np.zeros(2, dtype=np.float32)
            if cfg.macro_turn_zone > 0.0:  # the env turns the robot in place for waypoints in the zone
                tiny = 0.5 * cfg.macro_turn_zone
            else:  # a waypoint so close that tracking it (dist / Δt) stays below the rotate-in-place speed
                tiny = 0.4 * cfg.rotate_in_place_speed * cfg.time_step / cfg.waypoint_radius
            u = tiny * np.array([math.cos(turn), math.sin(turn)])
        n = math.hypot(u[0], u[1])
        return (u / n if n > 1.0 else u).astype(np.float32)

    def _direct_action(self, me: np.ndarray, v: np.ndarray, heading: float) -> np.ndarray:
        """Direct-mode action reaching velocity ``v`` as closely as the limits allow while
        turning toward ``heading``."""
        cfg = self.env_cfg
        vx, vy, theta = me[S_VX], me[S_VY], me[S_THETA]
        speed = math.hypot(vx, vy)
        lim = heading_limit(speed, cfg.max_turn, cfg.min_turn_radius, cfg.time_step, cfg.rotate_in_place_speed)
        turn = max(-lim, min(lim, _wrap(heading - theta)))
        th = theta + turn
        ax = (v[0] - speed * math.cos(th)) / cfg.time_step
        ay = (v[1] - speed * math.sin(th)) / cfg.time_step
        n = math.hypot(ax, ay)
        if n > cfg.max_accel:
            ax, ay = ax * cfg.max_accel / n, ay * cfg.max_accel / n
        return np.array([ax / cfg.max_accel, ay / cfg.max_accel, turn / cfg.max_turn], dtype=np.float32)

    def act(self, observations: Mapping[str, LocalObs]) -> dict[str, np.ndarray]:
        if self.env_cfg is None:
            raise RuntimeError("ScriptedPolicy.act() before reset(env_cfg)")
        return {agent: self._act_one(agent, obs) for agent, obs in observations.items()}


def load_policy(checkpoint: str | None, env_cfg: EnvConfig) -> ScriptedPolicy:
    """Registry loader (``scripted``): direct actions; no trained parameters, so no checkpoint."""
    if checkpoint:
        raise ValueError(f"method 'scripted' takes no checkpoint (got {checkpoint!r}); it is hand-written")
    return ScriptedPolicy(env_cfg)


def load_macro_policy(checkpoint: str | None, env_cfg: EnvConfig) -> ScriptedPolicy:
    """Registry loader (``scripted-macro``): the same logic deciding a macro waypoint every
    decision, in the learned methods' action space (the demonstrator for behaviour cloning)."""
    if checkpoint:
        raise ValueError(f"method 'scripted-macro' takes no checkpoint (got {checkpoint!r}); it is hand-written")
    return ScriptedPolicy(env_cfg, action_mode="macro")
