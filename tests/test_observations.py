"""Observations (SPEC §4): FOV/range masks at the edges, zeroed invisible slots, history, global."""

import math

import numpy as np
import pytest

from mrsan.env.config import EnvConfig
from mrsan.env.observations import global_dim, in_view
from mrsan.env.world import BatchedWorld


@pytest.mark.parametrize("fov_deg", [90.0, 180.0])
def test_wedge_edges(fov_deg):
    half = math.radians(fov_deg) / 2
    theta = 0.3
    for sign in (-1, 1):
        inside = theta + sign * (half - 1e-6)
        outside = theta + sign * (half + 1e-6)
        assert in_view(5 * math.cos(inside), 5 * math.sin(inside), theta, half, 10.0, False)
        assert not in_view(5 * math.cos(outside), 5 * math.sin(outside), theta, half, 10.0, False)
        # full perception ignores the wedge but not the range
        assert in_view(5 * math.cos(outside), 5 * math.sin(outside), theta, half, 10.0, True)


def test_range_edges_and_360():
    half = math.pi  # 360°
    assert in_view(-10.0 + 1e-9, 0.0, 0.0, half, 10.0, False)  # behind, just inside range
    assert not in_view(-10.0 - 1e-6, 0.0, 0.0, half, 10.0, False)
    assert not in_view(10.0 + 1e-6, 0.0, 0.0, math.pi / 4, 10.0, True)


def hand_world(fov_deg=90.0, **kw):
    w = BatchedWorld(EnvConfig(num_robots=2, num_humans=3, fov_deg=fov_deg, **kw), 1)
    w.reset_env(0, 0)
    return w


def rewrite(w):
    from mrsan.env.observations import write_frame
    from mrsan.env.world import P_FOV_HALF, P_FULL, P_RANGE
    o, P = w.obs, w.params
    r, h = w.robots, w.humans
    write_frame(0, r.pos, r.vel, r.theta, r.goal, r.radius, r.v_pref, r.reached, h.pos, h.vel,
                h.radius, P[P_FOV_HALF], P[P_RANGE], P[P_FULL] > 0, o["self"], o["self_mask"],
                o["humans"], o["humans_mask"], o["robots"], o["robots_mask"], o["global"])


def test_masks_and_zeroed_slots_in_env_frame():
    w = hand_world()
    w.robots.pos[0] = [(0.0, 0.0), (0.0, -3.0)]  # robot 1 is behind/right of robot 0's wedge
    w.robots.theta[0] = [0.0, math.pi / 2]  # robot 1 looks up at robot 0
    half = math.pi / 4
    w.humans.pos[0] = [(3 * math.cos(half - 1e-4), 3 * math.sin(half - 1e-4)),   # just inside
                 (3 * math.cos(half + 1e-4), 3 * math.sin(half + 1e-4)),   # just outside
                 (10.0 + 1e-3, 0.0)]                                        # just beyond range
    w.humans.vel[0] = [(0.1, 0.2), (0.3, 0.4), (0.5, 0.6)]
    rewrite(w)
    o = w.obs
    np.testing.assert_array_equal(o["humans_mask"][0, 0, -1], [1.0, 0.0, 0.0])
    np.testing.assert_allclose(o["humans"][0, 0, -1, 0],
                               [3 * math.cos(half - 1e-4), 3 * math.sin(half - 1e-4), 0.1, 0.2, 0.3], rtol=1e-6)
    assert not o["humans"][0, 0, -1, 1:].any()          # invisible slots are zero
    assert o["robots_mask"][0, 0, -1, 0] == 0.0          # robot 0 cannot see robot 1
    assert o["robots_mask"][0, 1, -1, 0] == 1.0          # robot 1 sees robot 0 straight ahead
    np.testing.assert_allclose(o["robots"][0, 1, -1, 0, :2], [0.0, 3.0])


def test_history_shifts_and_pads():
    w = hand_world()
    o = w.obs
    np.testing.assert_array_equal(o["self_mask"][0, 0], [0, 0, 0, 0, 1])
    assert not o["self"][0, 0, :-1].any() and not o["humans"][0, 0, :-1].any()
    first = o["self"][0, 0, -1].copy()
    w.step(np.zeros((1, 2, 2)))
    np.testing.assert_array_equal(o["self_mask"][0, 0], [0, 0, 0, 1, 1])
    np.testing.assert_array_equal(o["self"][0, 0, -2], first)


def test_global_state_layout():
    w = hand_world(fov_deg=30.0)
    g = w.obs["global"][0]
    assert g.shape == (2, global_dim(2, 3))
    np.testing.assert_allclose(g[0, :9], w.robot_states()[0], rtol=1e-6)
    np.testing.assert_allclose(g[0, 20:25], w.human_states()[0], rtol=1e-6)
    np.testing.assert_array_equal(g[:, -2:], np.eye(2))
    np.testing.assert_array_equal(g[0, :-2], g[1, :-2])   # same joint state, different id
