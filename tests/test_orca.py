"""mrsan.sim.orca against the RVO2 wheel (pyrvo): one-step states, full episodes, API contract."""

import numpy as np
import pytest
from numba import njit

from mrsan.sim.orca import make_orca_scratch, orca_crowd_step, orca_step



def _pyrvo():
    """The RVO2 reference; tests that compare against it skip where the wheel is missing."""
    return pytest.importorskip(
        "pyrvo", reason="pyrvo (RVO2 Python wheel) not installed: comparisons against RVO2 skipped"
    )


RADIUS = 0.46  # 0.3 body + 0.01 + 0.15 safety space (CrowdNav ORCA)
MAX_SPEED = 1.0
TIME_STEP = 0.25
NEIGHBOR_DIST = 10.0
MAX_NEIGHBORS = 10
TIME_HORIZON = 5.0
KW = dict(time_step=TIME_STEP, neighbor_dist=NEIGHBOR_DIST, max_neighbors=MAX_NEIGHBORS,
          time_horizon=TIME_HORIZON)


def _xy(a):
    return (float(a[0]), float(a[1]))


def _rvo_sim(pos, vel, radius=RADIUS, max_speed=MAX_SPEED, max_neighbors=MAX_NEIGHBORS):
    sim = _pyrvo().RVOSimulator()
    sim.set_time_step(TIME_STEP)
    sim.set_agent_defaults(NEIGHBOR_DIST, max_neighbors, TIME_HORIZON, TIME_HORIZON, radius, max_speed)
    for i in range(len(pos)):
        sim.add_agent(_xy(pos[i]))
        sim.set_agent_velocity(i, _xy(vel[i]))
    return sim


def _rvo_state(sim, m):
    p = np.array([sim.get_agent_position(i).to_tuple() for i in range(m)], np.float32)
    v = np.array([sim.get_agent_velocity(i).to_tuple() for i in range(m)], np.float32)
    return p, v


def _rvo_step(pos, vel, pref, **kw):
    sim = _rvo_sim(pos, vel, **kw)
    for i in range(len(pos)):
        sim.set_agent_pref_velocity(i, _xy(pref[i]))
    sim.do_step()
    return _rvo_state(sim, len(pos))


def _random_state(rng, separated):
    """Crowded random state. separated=True: no two agents overlap (min distance 2*RADIUS)."""
    m = int(rng.integers(5, 51))
    if separated:
        half = max(rng.uniform(2.0, 6.0), 0.8 * np.sqrt(m))
        pts = []
        while len(pts) < m:
            p = rng.uniform(-half, half, 2)
            if all(np.hypot(*(p - q)) >= 2 * RADIUS for q in pts):
                pts.append(p)
        pos = np.array(pts)
    else:
        half = rng.uniform(2.0, 6.0)
        pos = rng.uniform(-half, half, (m, 2))
    ang = rng.uniform(0, 2 * np.pi, m)
    speed = rng.uniform(0, MAX_SPEED, m)
    vel = np.stack([np.cos(ang) * speed, np.sin(ang) * speed], 1)
    pref = rng.uniform(-1.2, 1.2, (m, 2))
    return pos.astype(np.float32), vel.astype(np.float32), pref.astype(np.float32)


def test_one_step_matches_rvo2():
    """300 random crowded states: float32 equals RVO2 (to 1e-5, in practice bit for bit)."""
    rng = np.random.default_rng(12345)
    worst32 = worst_pos32 = worst64 = 0.0
    n_exact = 0
    n_states = 300
    for k in range(n_states):
        separated = k % 2 == 0
        pos, vel, pref = _random_state(rng, separated)
        ref_p, ref_v = _rvo_step(pos, vel, pref)

        p32, v32 = orca_step(pos, vel, pref, RADIUS, MAX_SPEED, **KW)
        assert p32.dtype == np.float32 and v32.dtype == np.float32
        d = float(np.abs(v32 - ref_v).max())
        worst32 = max(worst32, d)
        worst_pos32 = max(worst_pos32, float(np.abs(p32 - ref_p).max()))
        n_exact += bool(np.array_equal(v32, ref_v) and np.array_equal(p32, ref_p))

        if separated:
            # float64 is only well conditioned without overlaps: in overlapping
            # dense states (collision branch + linearProgram3) RVO2 itself moves
            # by up to ~0.2 m/s under a 1-ulp position change, so only the
            # float32 path can be compared there.
            p64, v64 = orca_step(pos.astype(np.float64), vel.astype(np.float64),
                                 pref.astype(np.float64), RADIUS, MAX_SPEED, **KW)
            assert v64.dtype == np.float64
            worst64 = max(worst64, float(np.abs(v64 - ref_v).max()))

    msg = (f"float32 max |dv| = {worst32:.3g}, max |dp| = {worst_pos32:.3g}, "
           f"bit-exact states {n_exact}/{n_states}; float64 (separated) max |dv| = {worst64:.3g}")
    print(msg)
    assert worst32 <= 1e-5, msg
    assert worst_pos32 <= 1e-5 * TIME_STEP + 1e-6, msg
    assert worst64 <= 1e-3, msg


def _circle_crossing(seed, m, v_pref=1.0, circle=5.0, goal_radius=0.3, max_steps=400):
    """Run pyrvo and orca_step independently; return arrival steps and trajectories."""
    rng = np.random.default_rng(seed)
    ang = 2 * np.pi * np.arange(m) / m + rng.uniform(-0.1, 0.1, m)
    start = np.stack([np.cos(ang), np.sin(ang)], 1) * circle + rng.uniform(-0.05, 0.05, (m, 2))
    start = start.astype(np.float32)
    goal = (-start).astype(np.float32)

    def pref_of(p, arrived):
        to_goal = goal - p
        dist = np.linalg.norm(to_goal, axis=1)
        unit = to_goal / np.maximum(dist, np.float32(1e-12))[:, None]
        pref = np.where((dist > 1.0)[:, None], unit * np.float32(v_pref), to_goal)
        pref[arrived] = 0.0
        return pref.astype(np.float32), dist

    sim = _rvo_sim(start, np.zeros_like(start))
    p_ref = start.copy()
    p_ours, v_ours = start.copy(), np.zeros_like(start)
    arr_ref = np.full(m, -1)
    arr_ours = np.full(m, -1)
    max_dp = 0.0
    for step in range(max_steps):
        for arr, p in ((arr_ref, p_ref), (arr_ours, p_ours)):
            dist = np.linalg.norm(goal - p, axis=1)
            arr[(arr < 0) & (dist < goal_radius)] = step
        if (arr_ref >= 0).all() and (arr_ours >= 0).all():
            break
        pref_ref, _ = pref_of(p_ref, arr_ref >= 0)
        for i in range(m):
            sim.set_agent_pref_velocity(i, _xy(pref_ref[i]))
        sim.do_step()
        p_ref, _ = _rvo_state(sim, m)

        pref_ours, _ = pref_of(p_ours, arr_ours >= 0)
        p_ours, v_ours = orca_step(p_ours, v_ours, pref_ours, RADIUS, MAX_SPEED, **KW)
        max_dp = max(max_dp, float(np.abs(p_ours - p_ref).max()))
    return arr_ref, arr_ours, max_dp


@pytest.mark.parametrize("m", [5, 10])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_circle_crossing_episode_matches_rvo2(m, seed):
    arr_ref, arr_ours, max_dp = _circle_crossing(seed, m)
    assert (arr_ref >= 0).all(), f"RVO2 did not finish: {arr_ref}"
    assert np.array_equal(arr_ref, arr_ours), f"arrivals differ: {arr_ref} vs {arr_ours}, max |dp| {max_dp}"
    assert max_dp <= 1e-4, f"trajectories diverged: max |dp| = {max_dp}"


@pytest.mark.parametrize("m, max_neighbors", [(1, 10), (2, 10), (6, 0), (6, 1), (6, 3), (12, 40)])
def test_edge_cases_match_rvo2(m, max_neighbors):
    rng = np.random.default_rng(m * 100 + max_neighbors)
    pos = rng.uniform(-1.5, 1.5, (m, 2)).astype(np.float32)
    vel = rng.uniform(-0.7, 0.7, (m, 2)).astype(np.float32)
    pref = rng.uniform(-1.2, 1.2, (m, 2)).astype(np.float32)
    ref_p, ref_v = _rvo_step(pos, vel, pref, max_neighbors=max_neighbors)
    kw = dict(KW, max_neighbors=max_neighbors)
    p, v = orca_step(pos, vel, pref, RADIUS, MAX_SPEED, **kw)
    np.testing.assert_array_equal(v, ref_v)
    np.testing.assert_array_equal(p, ref_p)


def test_zero_agents():
    for dt in (np.float32, np.float64):
        z = np.zeros((0, 2), dt)
        p, v = orca_step(z, z, z, RADIUS, MAX_SPEED, **KW)
        assert p.shape == (0, 2) and v.shape == (0, 2) and p.dtype == dt
        zb = np.zeros((3, 0, 2), dt)
        p, v = orca_step(zb, zb, zb, RADIUS, MAX_SPEED, **KW)
        assert p.shape == (3, 0, 2)


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_batch_radius_inputs_dtype(dtype):
    rng = np.random.default_rng(7)
    e, m = 4, 9
    pos = rng.uniform(-2, 2, (e, m, 2)).astype(dtype)
    vel = rng.uniform(-0.7, 0.7, (e, m, 2)).astype(dtype)
    pref = rng.uniform(-1.2, 1.2, (e, m, 2)).astype(dtype)
    copies = [a.copy() for a in (pos, vel, pref)]

    bp, bv = orca_step(pos, vel, pref, RADIUS, MAX_SPEED, **KW)
    assert bp.dtype == dtype and bv.dtype == dtype and bp.shape == (e, m, 2)
    for a, c in zip((pos, vel, pref), copies):
        np.testing.assert_array_equal(a, c)  # inputs not modified

    for k in range(e):
        p, v = orca_step(pos[k], vel[k], pref[k], RADIUS, MAX_SPEED, **KW)
        np.testing.assert_array_equal(p, bp[k])
        np.testing.assert_array_equal(v, bv[k])

    # scalar vs per-agent vs per-crowd-per-agent radius / max speed
    for r, s in ((np.full(m, RADIUS), np.full(m, MAX_SPEED)),
                 (np.full((e, m), RADIUS), np.full((e, m), MAX_SPEED))):
        p, v = orca_step(pos, vel, pref, r, s, **KW)
        np.testing.assert_array_equal(p, bp)
        np.testing.assert_array_equal(v, bv)

    # heterogeneous radius / speed reaches the kernel per agent
    r = rng.uniform(0.2, 0.5, m)
    s = rng.uniform(0.5, 1.5, m)
    p, v = orca_step(pos, vel, pref, r, s, **KW)
    assert not np.array_equal(v, bv)


def test_heterogeneous_agents_match_rvo2():
    rng = np.random.default_rng(3)
    m = 15
    pos = rng.uniform(-2.5, 2.5, (m, 2)).astype(np.float32)
    vel = rng.uniform(-0.7, 0.7, (m, 2)).astype(np.float32)
    pref = rng.uniform(-1.2, 1.2, (m, 2)).astype(np.float32)
    r = rng.uniform(0.2, 0.5, m).astype(np.float32)
    s = rng.uniform(0.5, 1.5, m).astype(np.float32)
    sim = _pyrvo().RVOSimulator()
    sim.set_time_step(TIME_STEP)
    for i in range(m):
        sim.add_agent(_xy(pos[i]), NEIGHBOR_DIST, MAX_NEIGHBORS, TIME_HORIZON, TIME_HORIZON,
                      float(r[i]), float(s[i]), _xy(vel[i]))
        sim.set_agent_pref_velocity(i, _xy(pref[i]))
    sim.do_step()
    ref_p, ref_v = _rvo_state(sim, m)
    p, v = orca_step(pos, vel, pref, r, s, **KW)
    np.testing.assert_array_equal(v, ref_v)
    np.testing.assert_array_equal(p, ref_p)


@njit(cache=True)
def _call_kernel_from_njit(pos, vel, pref, radius, max_speed, out_pos, out_vel, s_idx, s_dist, lines):
    ft = pos.dtype.type
    for _ in range(2):  # reuse the same scratch twice
        orca_crowd_step(pos, vel, pref, radius, max_speed, ft(TIME_STEP), ft(NEIGHBOR_DIST),
                        MAX_NEIGHBORS, ft(TIME_HORIZON), out_pos, out_vel, s_idx, s_dist, lines)


def test_kernel_called_from_njit():
    rng = np.random.default_rng(11)
    m = 20
    pos = rng.uniform(-3, 3, (m, 2)).astype(np.float32)
    vel = rng.uniform(-0.7, 0.7, (m, 2)).astype(np.float32)
    pref = rng.uniform(-1.2, 1.2, (m, 2)).astype(np.float32)
    radius = np.full(m, RADIUS, np.float32)
    max_speed = np.full(m, MAX_SPEED, np.float32)
    out_pos = np.empty_like(pos)
    out_vel = np.empty_like(vel)
    scratch = make_orca_scratch(m, MAX_NEIGHBORS, np.float32)
    _call_kernel_from_njit(pos, vel, pref, radius, max_speed, out_pos, out_vel, *scratch)
    p, v = orca_step(pos, vel, pref, RADIUS, MAX_SPEED, **KW)
    np.testing.assert_array_equal(out_pos, p)
    np.testing.assert_array_equal(out_vel, v)
