"""The batched world: E independent circle-crossing episodes stepped by one numba call.

``BatchedWorld`` owns every state array ([E, N, ·] robots, [E, M, ·] humans), the
observation buffers and the per-decision event arrays. ``step(actions)`` advances every
live env by one decision (T local steps in macro mode, one in direct mode): humans move
by ORCA (robots are invisible to them), robots by SPEC §2 dynamics, then collisions,
goals, rewards and the next observation frame are computed — all inside ``_step_kernel``.
The PettingZoo env wraps one of these with E = 1; benchmarks and batched adapters use E > 1.

The state lives in named containers (``typing.NamedTuple``s of arrays, one per role), the
world's attributes: ``world.robots``, ``world.humans``, ``world.decision`` (per-decision
outputs), ``world.episode`` (per-episode accumulators), ``world.scratch`` (ORCA work arrays),
``world.trace`` (recorded trajectories) and ``world.belief`` (each robot's belief state
about the others under ``perception: belief``); ``world.obs`` keeps the observation buffers
keyed like the observation space, and the kernels see them as ``Observations``.
``RobotScratch`` holds the per-call work arrays ``_step_kernel`` allocates itself.
Python hands the containers to the kernels as plain tuples (``world._kernel_args``, a
``KernelState`` of them; ``_step_kernel`` takes ``world._kernel_state``, the same as one
plain nested tuple): numba types plain tuples of arrays on its fast path, while NamedTuple
arguments would add about 15 µs to every ``_step_kernel`` call (~0.35 µs per field,
measured), 15–30 % of an E = 1 step. Each kernel entry point re-wraps the tuples as the
NamedTuples at its top (free in compiled code); kernels pass containers to each other and
bind the fields they use to local names, by name, once at their top, so the hot loops
index plain arrays as before.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from mrsan.env.actions import check_finite_actions
from mrsan.env.config import EnvConfig
from mrsan.env.observations import (BELIEF_STATE_DIM, allocate_buffers, robot_slots, write_belief,
                                    write_frame)
from mrsan.env.reward import robot_reward
from mrsan.sim.dynamics import brake_and_turn, robot_step, track_velocity, waypoint_velocity
from mrsan.sim.orca import make_orca_scratch, orca_crowd_step
from mrsan.sim.scenarios import new_human_goal, sample_circle_crossing

# Indices into the float64 parameter vector handed to the kernels.
(P_DT, P_AMAX, P_MAXTURN, P_RMIN, P_ROTSPEED, P_HUM_VPREF, P_HUM_ORCA_R, P_NDIST, P_MAXN,
 P_THORIZON, P_CIRCLE, P_NOISE, P_GOALCHG, P_FOV_HALF, P_RANGE, P_FULL, P_GAMMA, P_R_ALL,
 P_R_GOAL, P_R_COLL, P_DISC, P_DISC_MIN, P_PROG, P_WP_R, P_MAX_STEPS, P_T, P_MACRO,
 P_BELIEF, P_FORGET, P_BCLAMP, P_TURN_ZONE, P_PROG_DISC, N_PARAMS) = range(33)

#: Margin (m) beyond circle_radius + spawn_noise within which a human's believed position is
#: kept (``perception: belief``): humans walk between points of the spawn circle.
BELIEF_CLAMP_MARGIN = 0.25

# collision flags per robot
COLL_HUMAN = 1
COLL_ROBOT = 2


# Kernel state containers (E envs, N robots, M humans, L history frames,
# K = max(N−1, 1) other-robot slots, G = N·10 + M·5 + N, S = trace length,
# Kn = ORCA neighbour slots). float64 unless noted.
class Robots(NamedTuple):
    """Robot state: ``pos``, ``vel``, ``acc`` (last realised acceleration) [E, N, 2];
    ``theta``, ``radius``, ``v_pref`` [E, N]; ``goal`` [E, N, 2]; ``reached`` [E, N] bool."""
    pos: np.ndarray
    vel: np.ndarray
    theta: np.ndarray
    goal: np.ndarray
    radius: np.ndarray
    v_pref: np.ndarray
    reached: np.ndarray
    acc: np.ndarray


class Humans(NamedTuple):
    """Human state: ``pos``, ``vel``, ``goal`` [E, M, 2]; ``radius`` [E, M]; ORCA's
    ``orca_radius`` and ``v_max`` [M]; ``rng_state`` [E] uint64 (goal-change stream)."""
    pos: np.ndarray
    vel: np.ndarray
    goal: np.ndarray
    radius: np.ndarray
    orca_radius: np.ndarray
    v_max: np.ndarray
    rng_state: np.ndarray


class Observations(NamedTuple):
    """The float32 observation buffers, one per ``world.obs`` key (``self_`` is "self",
    ``global_`` is "global"): ``self_`` [E, N, L, 9], ``self_mask`` [E, N, L],
    ``humans`` [E, N, L, M, D], ``humans_mask`` [E, N, L, M], ``robots`` [E, N, L, K, D],
    ``robots_mask`` [E, N, L, K], ``global_`` [E, N, G]; D = 5, or 7 under ``belief``."""
    self_: np.ndarray
    self_mask: np.ndarray
    humans: np.ndarray
    humans_mask: np.ndarray
    robots: np.ndarray
    robots_mask: np.ndarray
    global_: np.ndarray


class Belief(NamedTuple):
    """Each robot's belief state (``perception: belief``; kept at zero otherwise):
    ``humans`` [E, N, M, 7] about every human, ``robots`` [E, N, K, 7] about every other
    robot (slot k as in ``robots``), columns ``B_*`` of :mod:`mrsan.env.observations`."""
    humans: np.ndarray
    robots: np.ndarray


class Decision(NamedTuple):
    """Per-decision outputs: ``rewards`` [E, N] (discounted sum over the local steps),
    ``reached_now`` [E, N] bool, ``min_human_distance`` [E, N]; ``steps_done`` [E] int64,
    ``terminated``, ``truncated`` [E] bool."""
    rewards: np.ndarray
    reached_now: np.ndarray
    min_human_distance: np.ndarray
    steps_done: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray


class Episode(NamedTuple):
    """Per-episode accumulators: ``collision`` [E, N] int8 (COLL_* flags),
    ``min_human_distance``, ``discomfort_distance_sum``, ``path_length``, ``jerk_sum``
    [E, N]; ``discomfort_steps``, ``reach_step`` [E, N] int64; ``t`` [E] int64 (local steps)."""
    collision: np.ndarray
    min_human_distance: np.ndarray
    discomfort_steps: np.ndarray
    discomfort_distance_sum: np.ndarray
    path_length: np.ndarray
    jerk_sum: np.ndarray
    reach_step: np.ndarray
    t: np.ndarray


class CrowdScratch(NamedTuple):
    """ORCA work arrays, reused for every env: ``pref``, ``tmp_pos``, ``tmp_vel`` [M, 2];
    ``idx`` [Kn] int64, ``dist`` [Kn], ``lines`` [2, Kn, 4] (``make_orca_scratch``)."""
    pref: np.ndarray
    tmp_pos: np.ndarray
    tmp_vel: np.ndarray
    idx: np.ndarray
    dist: np.ndarray
    lines: np.ndarray


class Trace(NamedTuple):
    """Recorded trajectories (only written when ``record``; S = max_steps + 1, else 1):
    ``robots`` [E, S, N, 5] = px, py, vx, vy, θ; ``humans`` [E, S, M, 4] = px, py, vx, vy."""
    robots: np.ndarray
    humans: np.ndarray


class RobotScratch(NamedTuple):
    """Per-call work arrays ``_step_kernel`` allocates: ``waypoints`` [N, 2]; the local
    step's ``reward``, ``goal_prev``, ``human_dist`` [N] and ``parked``, ``reached_now`` [N] bool;
    with ``macro_turn_zone`` > 0, ``turn_only`` [N] bool (this decision turns in place) and
    ``turn_heading`` [N] (toward the waypoint's direction)."""
    waypoints: np.ndarray
    reward: np.ndarray
    parked: np.ndarray
    goal_prev: np.ndarray
    reached_now: np.ndarray
    human_dist: np.ndarray
    turn_only: np.ndarray
    turn_heading: np.ndarray


class KernelState(NamedTuple):
    """Every container a decision touches, each as a plain tuple of its arrays. The world
    hands ``_step_kernel`` this as one plain tuple (``world._kernel_state``), which the
    kernel re-wraps (``KernelState(*state)``, then ``Robots(*st.robots)`` …)."""
    robots: tuple
    humans: tuple
    observations: tuple
    decision: tuple
    episode: tuple
    crowd_scratch: tuple
    trace: tuple
    belief: tuple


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
    p[P_TURN_ZONE] = cfg.macro_turn_zone
    p[P_PROG_DISC] = cfg.gamma if cfg.progress_shaping == "potential" else 1.0
    p[P_BELIEF] = 1.0 if cfg.perception == "belief" else 0.0
    p[P_FORGET] = cfg.belief_forget_s
    p[P_BCLAMP] = cfg.circle_radius + cfg.spawn_noise + BELIEF_CLAMP_MARGIN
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
def _local_step(e, P, actions, rob, hum, crowd, work, dec, ep):
    """One Δt for env e. Writes work.reward[N], work.reached_now[N], ep.collision[e, :];
    returns (any_collision, all_reached). ``work.parked``, ``.goal_prev`` and ``.human_dist``
    are [N] scratch; ``work.waypoints`` are the decision's macro waypoints."""
    # the fields under the kernel's local names (bound once; the loops below index these)
    rpos, rvel, rtheta, rgoal, rrad = rob.pos, rob.vel, rob.theta, rob.goal, rob.radius
    rvpref, reached, racc = rob.v_pref, rob.reached, rob.acc
    hpos, hvel, hgoal, hrad = hum.pos, hum.vel, hum.goal, hum.radius
    h_orca_r, h_vmax, rng_state = hum.orca_radius, hum.v_max, hum.rng_state
    pref, tmp_pos, tmp_vel = crowd.pref, crowd.tmp_pos, crowd.tmp_vel
    s_idx, s_dist, s_lines = crowd.idx, crowd.dist, crowd.lines
    waypoints, r_local, parked = work.waypoints, work.reward, work.parked
    goal_prev, reached_now, hd = work.goal_prev, work.reached_now, work.human_dist
    min_hd = dec.min_human_distance
    coll, disc_steps, disc_sum = ep.collision, ep.discomfort_steps, ep.discomfort_distance_sum
    path_len, jerk_sum, reach_step, t = ep.path_length, ep.jerk_sum, ep.reach_step, ep.t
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
        elif P[P_MACRO] > 0.0 and work.turn_only[i]:
            ax, ay, thc = brake_and_turn(vx, vy, th, work.turn_heading[i], P[P_AMAX], P[P_MAXTURN],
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
                                  P[P_DISC], P[P_DISC_MIN], P[P_PROG], P[P_PROG_DISC])
    return any_coll, all_reached


@njit(cache=True)
def _step_kernel(P, actions, live, state, record):
    """One decision for every live env. ``state`` is ``KernelState`` as plain tuples
    (``BatchedWorld._kernel_state``); it is re-wrapped into the named containers here."""
    st = KernelState(*state)
    rob = Robots(*st.robots)
    hum = Humans(*st.humans)
    obs = Observations(*st.observations)
    dec = Decision(*st.decision)
    ep = Episode(*st.episode)
    crowd = CrowdScratch(*st.crowd_scratch)
    tr = Trace(*st.trace)
    rpos, rvel, rtheta = rob.pos, rob.vel, rob.theta
    hpos, hvel = hum.pos, hum.vel
    rewards, reached_dec, min_hd_dec = dec.rewards, dec.reached_now, dec.min_human_distance
    terminated, truncated, steps_done = dec.terminated, dec.truncated, dec.steps_done
    t = ep.t
    trace_r, trace_h = tr.robots, tr.humans
    E = rpos.shape[0]
    N = rpos.shape[1]
    T = int(P[P_T])
    gamma = P[P_GAMMA]
    max_steps = int(P[P_MAX_STEPS])
    work = RobotScratch(waypoints=np.zeros((N, 2)), reward=np.zeros(N),
                        parked=np.zeros(N, dtype=np.bool_), goal_prev=np.zeros(N),
                        reached_now=np.zeros(N, dtype=np.bool_), human_dist=np.zeros(N),
                        turn_only=np.zeros(N, dtype=np.bool_), turn_heading=np.zeros(N))
    waypoints, r_local, reached_now = work.waypoints, work.reward, work.reached_now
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
                    n = 1.0
                zone = P[P_TURN_ZONE]
                if zone > 0.0:
                    # macro_turn_zone: a waypoint inside the zone turns the robot in place toward
                    # it (brake, then rotate); outside it the rest of the disc maps onto the whole
                    # disc, so every speed stays reachable
                    work.turn_only[i] = n < zone
                    work.turn_heading[i] = rtheta[e, i] + (math.atan2(uy, ux) if n > 1e-9 else 0.0)
                    if n >= zone:
                        scale = (n - zone) / ((1.0 - zone) * n)
                        ux *= scale
                        uy *= scale
                ux *= P[P_WP_R]
                uy *= P[P_WP_R]
                c = math.cos(rtheta[e, i])
                s = math.sin(rtheta[e, i])
                waypoints[i, 0] = rpos[e, i, 0] + c * ux - s * uy
                waypoints[i, 1] = rpos[e, i, 1] + s * ux + c * uy
        disc = 1.0
        steps_done[e] = 0
        for k in range(T):
            any_coll, all_reached = _local_step(e, P, actions, rob, hum, crowd, work, dec, ep)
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
        write_frame(e, rob.pos, rob.vel, rob.theta, rob.goal, rob.radius, rob.v_pref, rob.reached,
                    hum.pos, hum.vel, hum.radius, P[P_FOV_HALF], P[P_RANGE], P[P_FULL] > 0.0,
                    obs.self_, obs.self_mask, obs.humans, obs.humans_mask, obs.robots,
                    obs.robots_mask, obs.global_)
        if P[P_BELIEF] > 0.0:
            bel = Belief(*st.belief)
            write_belief(e, t[e], P[P_DT], P[P_FORGET], P[P_BCLAMP], P[P_FOV_HALF], P[P_RANGE],
                         rob.pos, rob.vel, rob.theta, rob.radius, hum.pos, hum.vel, hum.radius,
                         obs.humans, obs.humans_mask, obs.robots, obs.robots_mask,
                         bel.humans, bel.robots)


@njit(cache=True)
def _reset_state(e, robot_pos, robot_goal, human_pos, human_goal, robots, humans, decision, episode):
    """Put env e at the start of a case: robots at rest facing their goals, counters cleared.
    The containers arrive as plain tuples (fields of ``world._kernel_args``)."""
    rob = Robots(*robots)
    hum = Humans(*humans)
    dec = Decision(*decision)
    ep = Episode(*episode)
    rpos, rvel, rtheta, rgoal, reached, racc = rob.pos, rob.vel, rob.theta, rob.goal, rob.reached, rob.acc
    hpos, hvel, hgoal = hum.pos, hum.vel, hum.goal
    rewards, reached_now, min_hd = dec.rewards, dec.reached_now, dec.min_human_distance
    steps_done, terminated, truncated = dec.steps_done, dec.terminated, dec.truncated
    collision, ep_min_hd, disc_steps = ep.collision, ep.min_human_distance, ep.discomfort_steps
    disc_sum, path_len, jerk_sum = ep.discomfort_distance_sum, ep.path_length, ep.jerk_sum
    reach_step, t = ep.reach_step, ep.t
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
        self.robots = rob = Robots(
            pos=np.zeros((E, N, 2), f), vel=np.zeros((E, N, 2), f), theta=np.zeros((E, N), f),
            goal=np.zeros((E, N, 2), f), radius=np.full((E, N), cfg.robot_radius, f),
            v_pref=np.full((E, N), cfg.robot_v_pref, f), reached=np.zeros((E, N), np.bool_),
            acc=np.zeros((E, N, 2), f))
        self.humans = hum = Humans(
            pos=np.zeros((E, M, 2), f), vel=np.zeros((E, M, 2), f), goal=np.zeros((E, M, 2), f),
            radius=np.full((E, M), cfg.human_radius, f),
            orca_radius=np.full(M, cfg.human_orca_radius, f),
            v_max=np.full(M, cfg.human_v_pref, f), rng_state=np.zeros(E, np.uint64))
        idx, dist, lines = make_orca_scratch(M, cfg.orca_max_neighbors, f)
        self.scratch = CrowdScratch(pref=np.zeros((M, 2), f), tmp_pos=np.zeros((M, 2), f),
                                    tmp_vel=np.zeros((M, 2), f), idx=idx, dist=dist, lines=lines)
        self.decision = dec = Decision(
            rewards=np.zeros((E, N), f), reached_now=np.zeros((E, N), np.bool_),
            min_human_distance=np.full((E, N), np.inf, f), steps_done=np.zeros(E, np.int64),
            terminated=np.zeros(E, np.bool_), truncated=np.zeros(E, np.bool_))
        self.episode = ep = Episode(
            collision=np.zeros((E, N), np.int8), min_human_distance=np.full((E, N), np.inf, f),
            discomfort_steps=np.zeros((E, N), np.int64),
            discomfort_distance_sum=np.zeros((E, N), f),  # Σ d over discomfort steps
            path_length=np.zeros((E, N), f), jerk_sum=np.zeros((E, N), f),
            reach_step=np.full((E, N), -1, np.int64), t=np.zeros(E, np.int64))
        self.obs = o = allocate_buffers(E, N, M, L, cfg.perception)  # keyed like the observation space
        obs_view = Observations(
            self_=o["self"], self_mask=o["self_mask"], humans=o["humans"],
            humans_mask=o["humans_mask"], robots=o["robots"], robots_mask=o["robots_mask"],
            global_=o["global"])
        self.record = bool(record)
        S = cfg.max_steps + 1 if record else 1
        self.trace = Trace(robots=np.zeros((E, S, N, 5), f), humans=np.zeros((E, S, M, 4), f))
        self.belief = Belief(humans=np.zeros((E, N, M, BELIEF_STATE_DIM), f),
                             robots=np.zeros((E, N, robot_slots(N), BELIEF_STATE_DIM), f))
        self._kernel_args = KernelState(
            robots=tuple(self.robots), humans=tuple(self.humans),
            observations=tuple(obs_view), decision=tuple(self.decision),
            episode=tuple(self.episode), crowd_scratch=tuple(self.scratch),
            trace=tuple(self.trace), belief=tuple(self.belief))
        self._kernel_state = tuple(self._kernel_args)  # what _step_kernel takes

    # ----------------------------------------------------------------- reset
    def reset_env(self, e: int, seed: int | None) -> None:
        cfg = self.cfg
        rng = np.random.default_rng(seed)
        case = sample_circle_crossing(
            rng, cfg.num_robots, cfg.num_humans, circle_radius=cfg.circle_radius,
            noise=cfg.spawn_noise, clearance=cfg.spawn_clearance,
            robot_radius=cfg.robot_radius, human_radius=cfg.human_radius)
        k = self._kernel_args
        _reset_state(e, case.robot_pos, case.robot_goal, case.human_pos, case.human_goal,
                     k.robots, k.humans, k.decision, k.episode)
        self.humans.rng_state[e] = case.rng_state
        for key, buf in self.obs.items():
            if key != "global":
                buf[e] = 0.0
        P, r, h, o = self.params, self.robots, self.humans, Observations(*k.observations)
        write_frame(e, r.pos, r.vel, r.theta, r.goal, r.radius, r.v_pref, r.reached, h.pos, h.vel,
                    h.radius, P[P_FOV_HALF], P[P_RANGE], P[P_FULL] > 0.0, o.self_, o.self_mask,
                    o.humans, o.humans_mask, o.robots, o.robots_mask, o.global_)
        if P[P_BELIEF] > 0.0:
            b = self.belief
            b.humans[e] = 0.0
            b.robots[e] = 0.0
            write_belief(e, self.episode.t[e], P[P_DT], P[P_FORGET], P[P_BCLAMP], P[P_FOV_HALF],
                         P[P_RANGE], r.pos, r.vel, r.theta, r.radius, h.pos, h.vel, h.radius,
                         o.humans, o.humans_mask, o.robots, o.robots_mask, b.humans, b.robots)
        if self.record:
            self.trace.robots[e] = 0.0
            self.trace.humans[e] = 0.0
            self.trace.robots[e, 0, :, :2] = self.robots.pos[e]
            self.trace.robots[e, 0, :, 4] = self.robots.theta[e]
            self.trace.humans[e, 0, :, :2] = self.humans.pos[e]

    # ------------------------------------------------------------------ step
    def step(self, actions: np.ndarray, live: np.ndarray | None = None) -> None:
        """Advance every live env by one decision; results land in the output arrays."""
        actions = np.asarray(actions, dtype=np.float64)
        want = (self.num_envs, self.cfg.num_robots, self.action_dim)
        if actions.shape != want:
            raise ValueError(f"actions have shape {actions.shape}; expected {want} "
                             f"(envs, robots, {self.action_dim} for action_mode={self.cfg.action_mode!r})")
        if live is None:
            live = ~(self.decision.terminated | self.decision.truncated)
        check_finite_actions(actions)
        _step_kernel(self.params, actions, live, self._kernel_state, self.record)
        np.minimum(self.episode.min_human_distance, self.decision.min_human_distance,
                   out=self.episode.min_human_distance)

    # ------------------------------------------------------------- accessors
    def goal_distances(self) -> np.ndarray:
        """[E, N]: each robot's centre distance to its goal now."""
        gap = self.robots.goal - self.robots.pos
        return np.hypot(gap[..., 0], gap[..., 1])

    def robot_states(self, e: int = 0) -> np.ndarray:
        """[N, 9]: px, py, vx, vy, radius, gx, gy, v_pref, theta."""
        r = self.robots
        return np.concatenate([r.pos[e], r.vel[e], r.radius[e][:, None], r.goal[e],
                               r.v_pref[e][:, None], r.theta[e][:, None]], axis=1)

    def human_states(self, e: int = 0) -> np.ndarray:
        """[M, 5]: px, py, vx, vy, radius."""
        h = self.humans
        return np.concatenate([h.pos[e], h.vel[e], h.radius[e][:, None]], axis=1)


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
    starts = world.robots.pos.copy()
    local = [k for k in world.obs if k != "global"]
    returns = np.zeros((E, N))
    world.closest_goal_distance = world.goal_distances()
    while True:
        live = ~(world.decision.terminated | world.decision.truncated)
        if not live.any():
            return world, returns, starts
        rows = np.repeat(live, N)  # only the robots of episodes still running are asked
        obs = {k: world.obs[k].reshape((E * N,) + world.obs[k].shape[2:])[rows] for k in local}
        actions = np.zeros((E * N, world.action_dim))
        actions[rows] = np.asarray(predict(obs), dtype=np.float64).reshape(-1, world.action_dim)
        world.step(actions.reshape(E, N, world.action_dim), live)
        returns[live] += world.decision.rewards[live]
        np.minimum(world.closest_goal_distance, world.goal_distances(), out=world.closest_goal_distance)
