"""The batched world: E independent circle-crossing episodes stepped by one numba call.

``BatchedWorld`` owns every state array ([E, N, ·] robots, [E, M, ·] humans), the
observation buffers and the per-decision event arrays. ``step(actions)`` advances every
live env by one decision (T local steps in macro mode, one in direct mode): humans move
by ORCA (robots are invisible to them), robots by SPEC §2 dynamics, then collisions,
goals, rewards and the next observation frame are computed — all inside ``_step_kernel``.
The PettingZoo env wraps one of these with E = 1; benchmarks and batched adapters use E > 1.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from mrsan.env.actions import check_finite_actions
from mrsan.env.config import EnvConfig
from mrsan.env.observations import allocate_buffers, write_frame
from mrsan.env.reward import robot_reward
from mrsan.sim.dynamics import robot_step, track_velocity, waypoint_velocity
from mrsan.sim.orca import make_orca_scratch, orca_crowd_step
from mrsan.sim.scenarios import new_human_goal, sample_circle_crossing

# Indices into the float64 parameter vector handed to the kernels.
(P_DT, P_AMAX, P_MAXTURN, P_RMIN, P_ROTSPEED, P_HUM_VPREF, P_HUM_ORCA_R, P_NDIST, P_MAXN,
 P_THORIZON, P_CIRCLE, P_NOISE, P_GOALCHG, P_FOV_HALF, P_RANGE, P_FULL, P_GAMMA, P_R_ALL,
 P_R_GOAL, P_R_COLL, P_DISC, P_DISC_MIN, P_PROG, P_WP_R, P_MAX_STEPS, P_T, P_MACRO,
 N_PARAMS) = range(28)

# collision flags per robot
COLL_HUMAN = 1
COLL_ROBOT = 2


def kernel_params(cfg: EnvConfig) -> np.ndarray:
    p = np.zeros(N_PARAMS, dtype=np.float64)
    p[P_DT] = cfg.time_step
    p[P_AMAX] = cfg.max_accel
    p[P_MAXTURN] = cfg.max_turn
    p[P_RMIN] = cfg.min_turn_radius
    p[P_ROTSPEED] = cfg.rotate_in_place_speed
    p[P_HUM_VPREF] = cfg.human_v_pref
    p[P_HUM_ORCA_R] = cfg.human_orca_radius
    p[P_NDIST] = cfg.orca_neighbor_dist
    p[P_MAXN] = cfg.orca_max_neighbors
    p[P_THORIZON] = cfg.orca_time_horizon
    p[P_CIRCLE] = cfg.circle_radius
    p[P_NOISE] = cfg.spawn_noise
    p[P_GOALCHG] = 1.0 if cfg.human_goal_changing else 0.0
    p[P_FOV_HALF] = math.radians(cfg.fov_deg) / 2.0
    p[P_RANGE] = cfg.sensor_range
    p[P_FULL] = 1.0 if cfg.perception == "full" else 0.0
    p[P_GAMMA] = cfg.gamma
    p[P_R_ALL] = cfg.reward_all_reached
    p[P_R_GOAL] = cfg.reward_goal
    p[P_R_COLL] = cfg.reward_collision
    p[P_DISC] = cfg.discomfort_dist
    p[P_DISC_MIN] = cfg.discomfort_min_penalty
    p[P_PROG] = cfg.progress_weight
    p[P_WP_R] = cfg.waypoint_radius
    p[P_MAX_STEPS] = cfg.max_steps
    p[P_T] = cfg.steps_per_decision
    p[P_MACRO] = 1.0 if cfg.action_mode == "macro" else 0.0
    return p


@njit(cache=True)
def _human_pref_velocity(hpos, hgoal, e, j, v_pref, radius, out):
    dx = hgoal[e, j, 0] - hpos[e, j, 0]
    dy = hgoal[e, j, 1] - hpos[e, j, 1]
    d = math.hypot(dx, dy)
    if d < radius:
        out[j, 0] = 0.0
        out[j, 1] = 0.0
    elif d > 1.0:
        out[j, 0] = dx / d * v_pref
        out[j, 1] = dy / d * v_pref
    else:  # CrowdNav: slow down over the last metre
        out[j, 0] = dx * v_pref
        out[j, 1] = dy * v_pref


@njit(cache=True)
def _local_step(e, P, actions, waypoints,
                rpos, rvel, rtheta, rgoal, rrad, rvpref, reached, racc,
                hpos, hvel, hgoal, hrad, h_orca_r, h_vmax, rng_state,
                pref, tmp_pos, tmp_vel, s_idx, s_dist, s_lines,
                r_local, parked, goal_prev, reached_now, hd,
                coll, min_hd, disc_steps, disc_sum, path_len, jerk_sum, reach_step, t):
    """One Δt for env e. Writes r_local[N], reached_now[N], coll[e, :]; returns
    (any_collision, all_reached). ``parked``, ``goal_prev`` and ``hd`` are [N] scratch."""
    N = rpos.shape[1]
    M = hpos.shape[1]
    dt = P[P_DT]
    # --- humans: one central ORCA step over humans only (robots are invisible to them)
    if M > 0:
        for j in range(M):
            _human_pref_velocity(hpos, hgoal, e, j, P[P_HUM_VPREF], hrad[e, j], pref)
        orca_crowd_step(hpos[e], hvel[e], pref, h_orca_r, h_vmax, dt, P[P_NDIST],
                        int(P[P_MAXN]), P[P_THORIZON], tmp_pos, tmp_vel, s_idx, s_dist, s_lines)
        for j in range(M):
            hpos[e, j, 0] = tmp_pos[j, 0]
            hpos[e, j, 1] = tmp_pos[j, 1]
            hvel[e, j, 0] = tmp_vel[j, 0]
            hvel[e, j, 1] = tmp_vel[j, 1]
            if P[P_GOALCHG] > 0.0:
                if math.hypot(hgoal[e, j, 0] - hpos[e, j, 0], hgoal[e, j, 1] - hpos[e, j, 1]) < hrad[e, j]:
                    gx, gy = new_human_goal(rng_state, e, P[P_CIRCLE], P[P_NOISE])
                    hgoal[e, j, 0] = gx
                    hgoal[e, j, 1] = gy
    # --- robots
    for i in range(N):
        parked[i] = reached[e, i]
        px = rpos[e, i, 0]
        py = rpos[e, i, 1]
        vx = rvel[e, i, 0]
        vy = rvel[e, i, 1]
        th = rtheta[e, i]
        goal_prev[i] = math.hypot(rgoal[e, i, 0] - px, rgoal[e, i, 1] - py)
        if parked[i]:
            ax, ay, thc = track_velocity(vx, vy, th, 0.0, 0.0, P[P_AMAX], P[P_MAXTURN],
                                         P[P_RMIN], dt, P[P_ROTSPEED])
        elif P[P_MACRO] > 0.0:
            dvx, dvy = waypoint_velocity(px, py, waypoints[i, 0], waypoints[i, 1], rvpref[e, i], dt)
            ax, ay, thc = track_velocity(vx, vy, th, dvx, dvy, P[P_AMAX], P[P_MAXTURN],
                                         P[P_RMIN], dt, P[P_ROTSPEED])
        else:
            ax = actions[e, i, 0] * P[P_AMAX]
            ay = actions[e, i, 1] * P[P_AMAX]
            turn = min(max(actions[e, i, 2], -1.0), 1.0)
            thc = th + turn * P[P_MAXTURN]
        npx, npy, nvx, nvy, nth = robot_step(px, py, vx, vy, th, ax, ay, thc, rvpref[e, i],
                                             P[P_AMAX], P[P_MAXTURN], P[P_RMIN], dt, P[P_ROTSPEED])
        # realised acceleration, its change (jerk) and path length, for the metrics
        aax = (nvx - vx) / dt
        aay = (nvy - vy) / dt
        if t[e] > 0:
            jerk_sum[e, i] += math.hypot(aax - racc[e, i, 0], aay - racc[e, i, 1]) / dt
        racc[e, i, 0] = aax
        racc[e, i, 1] = aay
        path_len[e, i] += math.hypot(npx - px, npy - py)
        rpos[e, i, 0] = npx
        rpos[e, i, 1] = npy
        rvel[e, i, 0] = nvx
        rvel[e, i, 1] = nvy
        rtheta[e, i] = nth
    t[e] += 1
    # --- events on the post-step positions
    all_reached = True
    for i in range(N):
        reached_now[i] = False
        if not parked[i]:
            d = math.hypot(rgoal[e, i, 0] - rpos[e, i, 0], rgoal[e, i, 1] - rpos[e, i, 1])
            if d < rrad[e, i]:
                reached[e, i] = True
                reached_now[i] = True
                reach_step[e, i] = t[e]
        if not reached[e, i]:
            all_reached = False
    any_coll = False
    for i in range(N):
        best = np.inf
        for j in range(M):
            cd = math.hypot(hpos[e, j, 0] - rpos[e, i, 0], hpos[e, j, 1] - rpos[e, i, 1])
            sd = cd - rrad[e, i] - hrad[e, j]
            if sd < best:
                best = sd
            if not parked[i] and sd < 0.0:
                coll[e, i] |= COLL_HUMAN
                any_coll = True
        hd[i] = best
        if not parked[i] and best < min_hd[e, i]:  # distances count while navigating only
            min_hd[e, i] = best
        if not parked[i] and best < P[P_DISC]:
            disc_steps[e, i] += 1
            disc_sum[e, i] += best
        for j in range(i + 1, N):
            if parked[i] and parked[j]:
                continue
            cd = math.hypot(rpos[e, j, 0] - rpos[e, i, 0], rpos[e, j, 1] - rpos[e, i, 1])
            if cd < rrad[e, i] + rrad[e, j]:
                coll[e, i] |= COLL_ROBOT
                coll[e, j] |= COLL_ROBOT
                any_coll = True
    for i in range(N):
        goal_now = math.hypot(rgoal[e, i, 0] - rpos[e, i, 0], rgoal[e, i, 1] - rpos[e, i, 1])
        r_local[i] = robot_reward(all_reached, reached_now[i], coll[e, i] != 0, parked[i], hd[i],
                                  goal_prev[i], goal_now, P[P_R_ALL], P[P_R_GOAL], P[P_R_COLL],
                                  P[P_DISC], P[P_DISC_MIN], P[P_PROG])
    return any_coll, all_reached


@njit(cache=True)
def _step_kernel(P, actions, live,
                 rpos, rvel, rtheta, rgoal, rrad, rvpref, reached, racc,
                 hpos, hvel, hgoal, hrad, h_orca_r, h_vmax, rng_state,
                 pref, tmp_pos, tmp_vel, s_idx, s_dist, s_lines,
                 rewards, reached_dec, coll, min_hd_dec, disc_steps, disc_sum, path_len, jerk_sum,
                 reach_step, t, terminated, truncated, steps_done,
                 self_h, self_m, hum_h, hum_m, rob_h, rob_m, glob,
                 trace_r, trace_h, record):
    E = rpos.shape[0]
    N = rpos.shape[1]
    T = int(P[P_T])
    gamma = P[P_GAMMA]
    max_steps = int(P[P_MAX_STEPS])
    waypoints = np.zeros((N, 2))
    r_local = np.zeros(N)
    parked = np.zeros(N, dtype=np.bool_)
    goal_prev = np.zeros(N)
    reached_now = np.zeros(N, dtype=np.bool_)
    hd = np.zeros(N)
    for e in range(E):
        if not live[e]:
            continue
        for i in range(N):
            rewards[e, i] = 0.0
            reached_dec[e, i] = False
            min_hd_dec[e, i] = np.inf
        if P[P_MACRO] > 0.0:
            for i in range(N):
                # SPEC §3: scale the raw 2-vector onto the unit disc by its norm, never per
                # component (a per-axis clip bends the waypoint's direction)
                ux = actions[e, i, 0]
                uy = actions[e, i, 1]
                n = math.hypot(ux, uy)
                if n > 1.0:
                    ux /= n
                    uy /= n
                ux *= P[P_WP_R]
                uy *= P[P_WP_R]
                c = math.cos(rtheta[e, i])
                s = math.sin(rtheta[e, i])
                waypoints[i, 0] = rpos[e, i, 0] + c * ux - s * uy
                waypoints[i, 1] = rpos[e, i, 1] + s * ux + c * uy
        disc = 1.0
        steps_done[e] = 0
        for k in range(T):
            any_coll, all_reached = _local_step(
                e, P, actions, waypoints, rpos, rvel, rtheta, rgoal, rrad, rvpref, reached, racc,
                hpos, hvel, hgoal, hrad, h_orca_r, h_vmax, rng_state, pref, tmp_pos, tmp_vel,
                s_idx, s_dist, s_lines, r_local, parked, goal_prev, reached_now, hd, coll,
                min_hd_dec, disc_steps, disc_sum, path_len, jerk_sum, reach_step, t)
            steps_done[e] += 1
            for i in range(N):
                rewards[e, i] += disc * r_local[i]
                if reached_now[i]:
                    reached_dec[e, i] = True
            disc *= gamma
            if record:
                tt = t[e]
                for i in range(N):
                    trace_r[e, tt, i, 0] = rpos[e, i, 0]
                    trace_r[e, tt, i, 1] = rpos[e, i, 1]
                    trace_r[e, tt, i, 2] = rvel[e, i, 0]
                    trace_r[e, tt, i, 3] = rvel[e, i, 1]
                    trace_r[e, tt, i, 4] = rtheta[e, i]
                for j in range(hpos.shape[1]):
                    trace_h[e, tt, j, 0] = hpos[e, j, 0]
                    trace_h[e, tt, j, 1] = hpos[e, j, 1]
                    trace_h[e, tt, j, 2] = hvel[e, j, 0]
                    trace_h[e, tt, j, 3] = hvel[e, j, 1]
            if any_coll or all_reached:
                terminated[e] = True
                break
            if t[e] >= max_steps:
                truncated[e] = True
                break
        write_frame(e, rpos, rvel, rtheta, rgoal, rrad, rvpref, reached, hpos, hvel, hrad,
                    P[P_FOV_HALF], P[P_RANGE], P[P_FULL] > 0.0,
                    self_h, self_m, hum_h, hum_m, rob_h, rob_m, glob)


@njit(cache=True)
def _reset_state(e, robot_pos, robot_goal, human_pos, human_goal, rpos, rvel, rtheta, rgoal,
                 reached, racc, hpos, hvel, hgoal, rewards, reached_now, collision, min_hd,
                 ep_min_hd, disc_steps, disc_sum, path_len, jerk_sum, reach_step, t, steps_done,
                 terminated, truncated):
    """Put env e at the start of a case: robots at rest facing their goals, counters cleared."""
    for i in range(rpos.shape[1]):
        rpos[e, i] = robot_pos[i]
        rgoal[e, i] = robot_goal[i]
        rtheta[e, i] = math.atan2(robot_goal[i, 1] - robot_pos[i, 1], robot_goal[i, 0] - robot_pos[i, 0])
        rvel[e, i] = 0.0
        racc[e, i] = 0.0
        reached[e, i] = False
        rewards[e, i] = 0.0
        reached_now[e, i] = False
        collision[e, i] = 0
        min_hd[e, i] = np.inf
        ep_min_hd[e, i] = np.inf
        disc_steps[e, i] = 0
        disc_sum[e, i] = 0.0
        path_len[e, i] = 0.0
        jerk_sum[e, i] = 0.0
        reach_step[e, i] = -1
    for j in range(hpos.shape[1]):
        hpos[e, j] = human_pos[j]
        hgoal[e, j] = human_goal[j]
        hvel[e, j] = 0.0
    t[e] = 0
    steps_done[e] = 0
    terminated[e] = False
    truncated[e] = False


class BatchedWorld:
    """E circle-crossing episodes of one config, stepped together (see module docstring)."""

    def __init__(self, cfg: EnvConfig, num_envs: int = 1, record: bool = False):
        self.cfg = cfg
        self.num_envs = E = int(num_envs)
        N, M, L = cfg.num_robots, cfg.num_humans, cfg.history
        self.params = kernel_params(cfg)
        self.action_dim = 2 if cfg.action_mode == "macro" else 3
        f = np.float64
        self.rpos = np.zeros((E, N, 2), f)
        self.rvel = np.zeros((E, N, 2), f)
        self.rtheta = np.zeros((E, N), f)
        self.rgoal = np.zeros((E, N, 2), f)
        self.rrad = np.full((E, N), cfg.robot_radius, f)
        self.rvpref = np.full((E, N), cfg.robot_v_pref, f)
        self.reached = np.zeros((E, N), np.bool_)
        self.racc = np.zeros((E, N, 2), f)
        self.hpos = np.zeros((E, M, 2), f)
        self.hvel = np.zeros((E, M, 2), f)
        self.hgoal = np.zeros((E, M, 2), f)
        self.hrad = np.full((E, M), cfg.human_radius, f)
        self.h_orca_r = np.full(M, cfg.human_orca_radius, f)
        self.h_vmax = np.full(M, cfg.human_v_pref, f)
        self.rng_state = np.zeros(E, np.uint64)
        self._pref = np.zeros((M, 2), f)
        self._tmp_pos = np.zeros((M, 2), f)
        self._tmp_vel = np.zeros((M, 2), f)
        self._scratch = make_orca_scratch(M, cfg.orca_max_neighbors, f)
        # per-decision outputs
        self.rewards = np.zeros((E, N), f)
        self.reached_now = np.zeros((E, N), np.bool_)
        self.min_human_distance = np.full((E, N), np.inf, f)
        self.steps_done = np.zeros(E, np.int64)
        self.terminated = np.zeros(E, np.bool_)
        self.truncated = np.zeros(E, np.bool_)
        # per-episode accumulators
        self.collision = np.zeros((E, N), np.int8)
        self.episode_min_human_distance = np.full((E, N), np.inf, f)
        self.discomfort_steps = np.zeros((E, N), np.int64)
        self.discomfort_distance_sum = np.zeros((E, N), f)  # Σ d over discomfort steps
        self.path_length = np.zeros((E, N), f)
        self.jerk_sum = np.zeros((E, N), f)
        self.reach_step = np.full((E, N), -1, np.int64)
        self.t = np.zeros(E, np.int64)
        self.obs = allocate_buffers(E, N, M, L)
        self.record = bool(record)
        S = cfg.max_steps + 1 if record else 1
        self.trace_robots = np.zeros((E, S, N, 5), f)
        self.trace_humans = np.zeros((E, S, M, 4), f)

    # ----------------------------------------------------------------- reset
    def reset_env(self, e: int, seed: int | None) -> None:
        cfg = self.cfg
        rng = np.random.default_rng(seed)
        case = sample_circle_crossing(
            rng, cfg.num_robots, cfg.num_humans, circle_radius=cfg.circle_radius,
            noise=cfg.spawn_noise, clearance=cfg.spawn_clearance,
            robot_radius=cfg.robot_radius, human_radius=cfg.human_radius)
        _reset_state(e, case.robot_pos, case.robot_goal, case.human_pos, case.human_goal,
                     self.rpos, self.rvel, self.rtheta, self.rgoal, self.reached, self.racc,
                     self.hpos, self.hvel, self.hgoal, self.rewards, self.reached_now,
                     self.collision, self.min_human_distance, self.episode_min_human_distance,
                     self.discomfort_steps, self.discomfort_distance_sum, self.path_length,
                     self.jerk_sum, self.reach_step, self.t, self.steps_done, self.terminated,
                     self.truncated)
        self.rng_state[e] = case.rng_state
        for key, buf in self.obs.items():
            if key != "global":
                buf[e] = 0.0
        P = self.params
        write_frame(e, self.rpos, self.rvel, self.rtheta, self.rgoal, self.rrad, self.rvpref,
                    self.reached, self.hpos, self.hvel, self.hrad, P[P_FOV_HALF], P[P_RANGE],
                    P[P_FULL] > 0.0, self.obs["self"], self.obs["self_mask"], self.obs["humans"],
                    self.obs["humans_mask"], self.obs["robots"], self.obs["robots_mask"],
                    self.obs["global"])
        if self.record:
            self.trace_robots[e] = 0.0
            self.trace_humans[e] = 0.0
            self.trace_robots[e, 0, :, :2] = self.rpos[e]
            self.trace_robots[e, 0, :, 4] = self.rtheta[e]
            self.trace_humans[e, 0, :, :2] = self.hpos[e]

    # ------------------------------------------------------------------ step
    def step(self, actions: np.ndarray, live: np.ndarray | None = None) -> None:
        """Advance every live env by one decision; results land in the output arrays."""
        actions = np.asarray(actions, dtype=np.float64)
        want = (self.num_envs, self.cfg.num_robots, self.action_dim)
        if actions.shape != want:
            raise ValueError(f"actions have shape {actions.shape}; expected {want} "
                             f"(envs, robots, {self.action_dim} for action_mode={self.cfg.action_mode!r})")
        if live is None:
            live = ~(self.terminated | self.truncated)
        check_finite_actions(actions)
        o = self.obs
        _step_kernel(self.params, actions, live,
                     self.rpos, self.rvel, self.rtheta, self.rgoal, self.rrad, self.rvpref,
                     self.reached, self.racc, self.hpos, self.hvel, self.hgoal, self.hrad,
                     self.h_orca_r, self.h_vmax, self.rng_state, self._pref, self._tmp_pos,
                     self._tmp_vel, *self._scratch,
                     self.rewards, self.reached_now, self.collision, self.min_human_distance,
                     self.discomfort_steps, self.discomfort_distance_sum, self.path_length, self.jerk_sum, self.reach_step,
                     self.t, self.terminated, self.truncated, self.steps_done,
                     o["self"], o["self_mask"], o["humans"], o["humans_mask"], o["robots"],
                     o["robots_mask"], o["global"], self.trace_robots, self.trace_humans, self.record)
        np.minimum(self.episode_min_human_distance, self.min_human_distance,
                   out=self.episode_min_human_distance)

    # ------------------------------------------------------------- accessors
    def goal_distances(self) -> np.ndarray:
        """[E, N]: each robot's centre distance to its goal now."""
        return np.hypot(self.rgoal[..., 0] - self.rpos[..., 0], self.rgoal[..., 1] - self.rpos[..., 1])

    def robot_states(self, e: int = 0) -> np.ndarray:
        """[N, 9]: px, py, vx, vy, radius, gx, gy, v_pref, theta."""
        return np.concatenate([self.rpos[e], self.rvel[e], self.rrad[e][:, None], self.rgoal[e],
                               self.rvpref[e][:, None], self.rtheta[e][:, None]], axis=1)

    def human_states(self, e: int = 0) -> np.ndarray:
        """[M, 5]: px, py, vx, vy, radius."""
        return np.concatenate([self.hpos[e], self.hvel[e], self.hrad[e][:, None]], axis=1)


def play_batch(cfg: EnvConfig, seeds, predict) -> tuple[BatchedWorld, np.ndarray, np.ndarray]:
    """Play every case of ``seeds`` to its end in one BatchedWorld.

    ``predict`` maps the robots' local observations (no ``global``; batch first, one row per
    robot of every episode still running) to actions [rows, act_dim]: one call per decision.
    Returns the
    finished world (its per-episode accumulators, plus ``closest_goal_distance`` [E, N]: each
    robot's closest approach to its goal at decision times), the undiscounted decision-reward
    sums [E, N] and the robots' start positions [E, N, 2].
    """
    E, N = len(seeds), cfg.num_robots
    world = BatchedWorld(cfg, E)
    for e, s in enumerate(seeds):
        world.reset_env(e, int(s))
    starts = world.rpos.copy()
    local = [k for k in world.obs if k != "global"]
    returns = np.zeros((E, N))
    world.closest_goal_distance = world.goal_distances()
    while True:
        live = ~(world.terminated | world.truncated)
        if not live.any():
            return world, returns, starts
        rows = np.repeat(live, N)  # only the robots of episodes still running are asked
        obs = {k: world.obs[k].reshape((E * N,) + world.obs[k].shape[2:])[rows] for k in local}
        actions = np.zeros((E * N, world.action_dim))
        actions[rows] = np.asarray(predict(obs), dtype=np.float64).reshape(-1, world.action_dim)
        world.step(actions.reshape(E, N, world.action_dim), live)
        returns[live] += world.rewards[live]
        np.minimum(world.closest_goal_distance, world.goal_distances(), out=world.closest_goal_distance)
