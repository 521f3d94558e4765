"""ORCA crowd step: a numba port of RVO2's agent step (agents only, no obstacles).

This module owns the reciprocal-velocity-obstacle (ORCA) update used to move
the simulated humans. It is a line-by-line port of RVO2 2.0.3
(``Agent::computeNeighbors``, ``Agent::computeNewVelocity``,
``linearProgram1/2/3``, ``Agent::insertAgentNeighbor``, ``Agent::update`` and
``RVOSimulator::doStep``) so that, in float32, it reproduces the RVO2 wheel
(``pyrvo``) bit for bit on states without exact distance ties.

Faithfulness rules kept throughout (do not "simplify" them away):

* every constant is built in the array dtype (``ft(0.5)``), so float32 state is
  computed in float32 exactly like RVO2's ``float`` arithmetic;
* C++ operation order is kept, including RVO2's multiply-by-reciprocal
  (``Vector2::operator/`` computes ``1.0F / s`` then multiplies;
  ``invTimeHorizon = 1.0F / timeHorizon``), while plain ``float / float``
  divisions stay divisions;
* ``RVO_EPSILON = 1e-5`` in the array dtype, no fastmath, numpy error model
  (division by zero yields inf/nan like C++ instead of raising).

Neighbour search is a brute-force scan in agent index order with RVO2's
insertion semantics (strict ``distSq < rangeSq``, stable insertion sort, at
most ``max_neighbors`` kept, range shrinking to the farthest kept once full).
It matches RVO2's kd-tree query except for the order of agents at exactly
equal distances. As in ``RVOSimulator::doStep`` all new velocities are
computed from the old state before any agent moves.

Public API: :func:`orca_step` (numpy, [M,2] or [E,M,2]) and the njit kernel
:func:`orca_crowd_step` (one crowd, preallocated outputs, see
:func:`make_orca_scratch`).
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["orca_step", "orca_crowd_step", "make_orca_scratch"]

_JIT = dict(cache=True, error_model="numpy")


# --------------------------------------------------------------------------
# Linear programs (Agent.cc, anonymous namespace). A line is a row
# (point.x, point.y, direction.x, direction.y) of a [K, 4] array; only the
# first ``num_lines`` rows are used.
# --------------------------------------------------------------------------
@njit(**_JIT)
def _linear_program1(lines, line_no, radius, opt_x, opt_y, direction_opt, res_x, res_y):
    """RVO2 linearProgram1. Returns (ok, result.x, result.y); result unchanged if not ok."""
    ft = lines.dtype.type
    zero = ft(0.0)
    eps = ft(1e-5)  # RVO_EPSILON
    px = lines[line_no, 0]
    py = lines[line_no, 1]
    dx = lines[line_no, 2]
    dy = lines[line_no, 3]

    dot_product = px * dx + py * dy
    discriminant = dot_product * dot_product + radius * radius - (px * px + py * py)

    if discriminant < zero:
        # Max speed circle fully invalidates line lineNo.
        return False, res_x, res_y

    sqrt_discriminant = np.sqrt(discriminant)
    t_left = -dot_product - sqrt_discriminant
    t_right = -dot_product + sqrt_discriminant

    for i in range(line_no):
        pix = lines[i, 0]
        piy = lines[i, 1]
        dix = lines[i, 2]
        diy = lines[i, 3]
        # denominator = det(lines[lineNo].direction, lines[i].direction)
        denominator = dx * diy - dy * dix
        # numerator = det(lines[i].direction, lines[lineNo].point - lines[i].point)
        numerator = dix * (py - piy) - diy * (px - pix)

        if abs(denominator) <= eps:
            # Lines lineNo and i are (almost) parallel.
            if numerator < zero:
                return False, res_x, res_y
            continue

        t = numerator / denominator

        if denominator >= zero:
            # Line i bounds line lineNo on the right: std::min(tRight, t).
            if t < t_right:
                t_right = t
        else:
            # Line i bounds line lineNo on the left: std::max(tLeft, t).
            if t_left < t:
                t_left = t

        if t_left > t_right:
            return False, res_x, res_y

    if direction_opt:
        # Optimize direction.
        if opt_x * dx + opt_y * dy > zero:
            # Take right extreme.
            return True, px + t_right * dx, py + t_right * dy
        # Take left extreme.
        return True, px + t_left * dx, py + t_left * dy

    # Optimize closest point.
    t = dx * (opt_x - px) + dy * (opt_y - py)
    if t < t_left:
        return True, px + t_left * dx, py + t_left * dy
    if t > t_right:
        return True, px + t_right * dx, py + t_right * dy
    return True, px + t * dx, py + t * dy


@njit(**_JIT)
def _linear_program2(lines, num_lines, radius, opt_x, opt_y, direction_opt):
    """RVO2 linearProgram2. Returns (lineFail, result.x, result.y); lineFail == num_lines on success."""
    ft = lines.dtype.type
    zero = ft(0.0)
    one = ft(1.0)
    if direction_opt:
        # Optimize direction; optVelocity is of unit length in this case.
        res_x = opt_x * radius
        res_y = opt_y * radius
    elif opt_x * opt_x + opt_y * opt_y > radius * radius:
        # Optimize closest point and outside circle: normalize(optVelocity) * radius.
        inv = one / np.sqrt(opt_x * opt_x + opt_y * opt_y)
        res_x = (opt_x * inv) * radius
        res_y = (opt_y * inv) * radius
    else:
        # Optimize closest point and inside circle.
        res_x = opt_x
        res_y = opt_y

    for i in range(num_lines):
        # det(lines[i].direction, lines[i].point - result) > 0
        if lines[i, 2] * (lines[i, 1] - res_y) - lines[i, 3] * (lines[i, 0] - res_x) > zero:
            # Result does not satisfy constraint i. Compute new optimal result.
            ok, new_x, new_y = _linear_program1(
                lines, i, radius, opt_x, opt_y, direction_opt, res_x, res_y
            )
            if not ok:
                # result = tempResult
                return i, res_x, res_y
            res_x = new_x
            res_y = new_y

    return num_lines, res_x, res_y


@njit(**_JIT)
def _linear_program3(lines, num_lines, num_obst_lines, begin_line, radius, res_x, res_y, proj_lines):
    """RVO2 linearProgram3. ``proj_lines`` is a [K, 4] work array (K >= num_lines). Returns result."""
    ft = lines.dtype.type
    zero = ft(0.0)
    one = ft(1.0)
    half = ft(0.5)
    eps = ft(1e-5)  # RVO_EPSILON
    distance = zero

    for i in range(begin_line, num_lines):
        pix = lines[i, 0]
        piy = lines[i, 1]
        dix = lines[i, 2]
        diy = lines[i, 3]
        if dix * (piy - res_y) - diy * (pix - res_x) > distance:
            # Result does not satisfy constraint of line i.
            # projLines = obstacle lines (copied) + projected agent lines.
            for k in range(num_obst_lines):
                for c in range(4):
                    proj_lines[k, c] = lines[k, c]
            num_proj = num_obst_lines

            for j in range(num_obst_lines, i):
                pjx = lines[j, 0]
                pjy = lines[j, 1]
                djx = lines[j, 2]
                djy = lines[j, 3]
                # determinant = det(lines[i].direction, lines[j].direction)
                determinant = dix * djy - diy * djx

                if abs(determinant) <= eps:
                    # Line i and line j are parallel.
                    if dix * djx + diy * djy > zero:
                        # Line i and line j point in the same direction.
                        continue
                    # Line i and line j point in opposite direction.
                    lpx = half * (pix + pjx)
                    lpy = half * (piy + pjy)
                else:
                    # point = lines[i].point + (det(lines[j].direction,
                    #         lines[i].point - lines[j].point) / determinant) * lines[i].direction
                    s = (djx * (piy - pjy) - djy * (pix - pjx)) / determinant
                    lpx = pix + s * dix
                    lpy = piy + s * diy

                # direction = normalize(lines[j].direction - lines[i].direction)
                vx = djx - dix
                vy = djy - diy
                inv = one / np.sqrt(vx * vx + vy * vy)
                proj_lines[num_proj, 0] = lpx
                proj_lines[num_proj, 1] = lpy
                proj_lines[num_proj, 2] = vx * inv
                proj_lines[num_proj, 3] = vy * inv
                num_proj += 1

            fail, new_x, new_y = _linear_program2(proj_lines, num_proj, radius, -diy, dix, True)
            if fail >= num_proj:
                res_x = new_x
                res_y = new_y
            # else: should in principle not happen (floating point error); the
            # current result is kept (result = tempResult).

            distance = dix * (piy - res_y) - diy * (pix - res_x)

    return res_x, res_y


# --------------------------------------------------------------------------
# One crowd step (RVOSimulator::doStep without the kd-tree).
# --------------------------------------------------------------------------
@njit(**_JIT)
def orca_crowd_step(
    pos,
    vel,
    pref_vel,
    radius,
    max_speed,
    time_step,
    neighbor_dist,
    max_neighbors,
    time_horizon,
    out_pos,
    out_vel,
    scratch_idx,
    scratch_dist,
    lines,
):
    """One RVO2 ``doStep`` for one crowd of M agents, written into ``out_pos``/``out_vel``.

    pos, vel, pref_vel, out_pos, out_vel: [M, 2] arrays of one float dtype.
    radius, max_speed: [M] arrays. Scalars are cast to the array dtype.
    scratch_idx int64[K], scratch_dist [K], lines [2, K, 4] with
    K >= min(max_neighbors, M - 1); get them from :func:`make_orca_scratch`.
    ``out_pos``/``out_vel`` must not alias the inputs (new velocities are
    computed from the old state of every agent, as in RVO2).
    """
    ft = pos.dtype.type
    zero = ft(0.0)
    one = ft(1.0)
    half = ft(0.5)
    ts = ft(time_step)
    nd = ft(neighbor_dist)
    th = ft(time_horizon)
    m = pos.shape[0]

    cap = max_neighbors
    if cap > m - 1:
        cap = m - 1  # the list can never hold more than the other M-1 agents
    if cap < 0:
        cap = 0
    if cap > scratch_idx.shape[0] or cap > scratch_dist.shape[0] or cap > lines.shape[1]:
        raise ValueError("orca_crowd_step: scratch arrays too small for max_neighbors")
    orca_lines = lines[0]
    proj_lines = lines[1]

    # const float invTimeHorizon = 1.0F / timeHorizon_;
    inv_time_horizon = one / th
    # const float invTimeStep = 1.0F / timeStep;
    inv_time_step = one / ts

    for a in range(m):
        sx = pos[a, 0]
        sy = pos[a, 1]
        svx = vel[a, 0]
        svy = vel[a, 1]
        s_radius = ft(radius[a])

        # ---- Agent::computeNeighbors / insertAgentNeighbor (brute force) ----
        n = 0
        if max_neighbors > 0:
            range_sq = nd * nd
            for b in range(m):
                if b == a:
                    continue
                ddx = sx - pos[b, 0]
                ddy = sy - pos[b, 1]
                dist_sq = ddx * ddx + ddy * ddy
                if dist_sq < range_sq:
                    if n < cap:
                        n += 1
                    i = n - 1
                    while i != 0 and dist_sq < scratch_dist[i - 1]:
                        scratch_dist[i] = scratch_dist[i - 1]
                        scratch_idx[i] = scratch_idx[i - 1]
                        i -= 1
                    scratch_dist[i] = dist_sq
                    scratch_idx[i] = b
                    if n == cap:
                        range_sq = scratch_dist[n - 1]

        # ---- Agent::computeNewVelocity: agent ORCA lines ----
        for k in range(n):
            o = scratch_idx[k]
            rpx = pos[o, 0] - sx  # relativePosition
            rpy = pos[o, 1] - sy
            rvx = svx - vel[o, 0]  # relativeVelocity
            rvy = svy - vel[o, 1]
            dist_sq = rpx * rpx + rpy * rpy
            combined_radius = s_radius + ft(radius[o])
            combined_radius_sq = combined_radius * combined_radius

            if dist_sq > combined_radius_sq:
                # No collision. w: vector from cutoff center to relative velocity.
                wx = rvx - inv_time_horizon * rpx
                wy = rvy - inv_time_horizon * rpy
                w_length_sq = wx * wx + wy * wy
                dot_product = wx * rpx + wy * rpy

                if dot_product < zero and dot_product * dot_product > combined_radius_sq * w_length_sq:
                    # Project on cut-off circle.
                    w_length = np.sqrt(w_length_sq)
                    inv = one / w_length  # unitW = w / wLength
                    uwx = wx * inv
                    uwy = wy * inv
                    dir_x = uwy
                    dir_y = -uwx
                    su = combined_radius * inv_time_horizon - w_length
                    ux = su * uwx
                    uy = su * uwy
                else:
                    # Project on legs.
                    leg = np.sqrt(dist_sq - combined_radius_sq)
                    inv = one / dist_sq
                    if rpx * wy - rpy * wx > zero:
                        # Project on left leg.
                        dir_x = (rpx * leg - rpy * combined_radius) * inv
                        dir_y = (rpx * combined_radius + rpy * leg) * inv
                    else:
                        # Project on right leg.
                        dir_x = -((rpx * leg + rpy * combined_radius) * inv)
                        dir_y = -((-rpx * combined_radius + rpy * leg) * inv)
                    # u = (relativeVelocity * line.direction) * line.direction - relativeVelocity
                    dp = rvx * dir_x + rvy * dir_y
                    ux = dp * dir_x - rvx
                    uy = dp * dir_y - rvy
            else:
                # Collision. Project on cut-off circle of time timeStep.
                wx = rvx - inv_time_step * rpx
                wy = rvy - inv_time_step * rpy
                w_length = np.sqrt(wx * wx + wy * wy)
                inv = one / w_length
                uwx = wx * inv
                uwy = wy * inv
                dir_x = uwy
                dir_y = -uwx
                su = combined_radius * inv_time_step - w_length
                ux = su * uwx
                uy = su * uwy

            # line.point = velocity_ + 0.5F * u
            orca_lines[k, 0] = svx + half * ux
            orca_lines[k, 1] = svy + half * uy
            orca_lines[k, 2] = dir_x
            orca_lines[k, 3] = dir_y

        s_max_speed = ft(max_speed[a])
        line_fail, nvx, nvy = _linear_program2(
            orca_lines, n, s_max_speed, pref_vel[a, 0], pref_vel[a, 1], False
        )
        if line_fail < n:
            nvx, nvy = _linear_program3(
                orca_lines, n, 0, line_fail, s_max_speed, nvx, nvy, proj_lines
            )

        # ---- Agent::update (outputs are separate arrays, so this is phase 2) ----
        out_vel[a, 0] = nvx
        out_vel[a, 1] = nvy
        out_pos[a, 0] = sx + nvx * ts
        out_pos[a, 1] = sy + nvy * ts


def make_orca_scratch(num_agents, max_neighbors, dtype=np.float32):
    """Work arrays for :func:`orca_crowd_step`: (scratch_idx, scratch_dist, lines)."""
    k = max(1, min(int(max_neighbors), int(num_agents) - 1))
    dtype = np.dtype(dtype)
    return (
        np.zeros(k, dtype=np.int64),
        np.zeros(k, dtype=dtype),
        np.zeros((2, k, 4), dtype=dtype),
    )


@njit(**_JIT)
def _orca_batch(pos, vel, pref_vel, radius, max_speed, time_step, neighbor_dist,
                max_neighbors, time_horizon, out_pos, out_vel, scratch_idx, scratch_dist, lines):
    for e in range(pos.shape[0]):
        orca_crowd_step(pos[e], vel[e], pref_vel[e], radius[e], max_speed[e], time_step,
                        neighbor_dist, max_neighbors, time_horizon, out_pos[e], out_vel[e],
                        scratch_idx, scratch_dist, lines)


def orca_step(pos, vel, pref_vel, radius, max_speed, *, time_step, neighbor_dist,
              max_neighbors, time_horizon, time_horizon_obst=None):
    """One RVO2 step -> (new_pos, new_vel).

    pos/vel/pref_vel: [M,2] or [E,M,2] (E independent crowds). radius/max_speed:
    scalar or array broadcastable to [..., M]. dtype float32 or float64: the
    output dtype is pos's dtype and all math is done in it (float32 reproduces
    RVO2). ``time_horizon_obst`` is accepted for RVO2 parity and unused (no
    obstacles). Inputs are not modified.
    """
    pos = np.asarray(pos)
    dtype = pos.dtype
    if dtype not in (np.float32, np.float64):
        raise TypeError(f"orca_step: pos must be float32 or float64, got {dtype}")
    if pos.ndim not in (2, 3) or pos.shape[-1] != 2:
        raise ValueError(f"orca_step: pos must be [M,2] or [E,M,2], got {pos.shape}")
    single = pos.ndim == 2
    shape = pos.shape if not single else (1,) + pos.shape
    e, m = shape[0], shape[1]

    def prep(x, shp):
        return np.ascontiguousarray(np.broadcast_to(np.asarray(x, dtype=dtype), shp))

    p = prep(pos.reshape(shape), shape)
    v = prep(np.asarray(vel).reshape(shape), shape)
    pv = prep(np.asarray(pref_vel).reshape(shape), shape)
    r_shape = pos.shape[:-1]
    r = prep(radius, r_shape).reshape(e, m)
    ms = prep(max_speed, r_shape).reshape(e, m)

    out_pos = np.empty(shape, dtype=dtype)
    out_vel = np.empty(shape, dtype=dtype)
    max_neighbors = int(max_neighbors)
    scratch = make_orca_scratch(m, max_neighbors, dtype)
    ft = dtype.type
    _orca_batch(p, v, pv, r, ms, ft(time_step), ft(neighbor_dist), max_neighbors,
                ft(time_horizon), out_pos, out_vel, *scratch)
    if single:
        return out_pos[0], out_vel[0]
    return out_pos, out_vel
