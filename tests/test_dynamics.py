"""Robot dynamics (SPEC §2): no limit is ever broken, whatever the action sequence."""

import math

import numpy as np
from hypothesis import given, settings, strategies as st

import mrsan
from mrsan.env.config import EnvConfig
from mrsan.sim.dynamics import heading_limit, robot_step, track_velocity, wrap_angle

CFG = EnvConfig()
EPS = 1e-9
finite = st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False)
action = st.tuples(finite, finite, st.floats(-20, 20, allow_nan=False))


def step(state, a, cfg=CFG):
    px, py, vx, vy, th = state
    return robot_step(px, py, vx, vy, th, a[0], a[1], a[2], cfg.robot_v_pref, cfg.max_accel,
                      cfg.max_turn, cfg.min_turn_radius, cfg.time_step, cfg.rotate_in_place_speed)


def check_transition(s0, s1, cfg=CFG):
    px, py, vx, vy, th = s0
    npx, npy, nvx, nvy, nth = s1
    dt = cfg.time_step
    speed0 = math.hypot(vx, vy)
    speed1 = math.hypot(nvx, nvy)
    assert speed1 <= cfg.robot_v_pref + EPS
    dth = abs(wrap_angle(nth - th))
    assert dth <= cfg.max_turn + EPS
    if speed0 >= cfg.rotate_in_place_speed:
        assert dth <= speed0 * dt / cfg.min_turn_radius + EPS
    # the acceleration actually applied (after rotating the speed) never exceeds a_max
    vrx, vry = speed0 * math.cos(nth), speed0 * math.sin(nth)
    assert math.hypot(nvx - vrx, nvy - vry) / dt <= cfg.max_accel + 1e-7
    # trapezoid position update with the rotated and the capped new velocity
    assert math.isclose(npx, px + 0.5 * (vrx + nvx) * dt, abs_tol=1e-9)
    assert math.isclose(npy, py + 0.5 * (vry + nvy) * dt, abs_tol=1e-9)
    # so the robot never moves farther than v_pref·Δt in one step
    assert math.hypot(npx - px, npy - py) <= cfg.robot_v_pref * dt + 1e-9


@settings(max_examples=200, deadline=None)
@given(st.lists(action, min_size=1, max_size=60), st.floats(-math.pi, math.pi))
def test_random_action_sequences_respect_every_limit(actions, theta0):
    s = (0.0, 0.0, 0.0, 0.0, theta0)
    for a in actions:
        s1 = step(s, a)
        check_transition(s, s1)
        s = s1


@settings(max_examples=100, deadline=None)
@given(st.lists(st.tuples(st.floats(-3, 3), st.floats(-3, 3)), min_size=1, max_size=40))
def test_velocity_tracking_respects_limits(targets):
    s = (0.0, 0.0, 0.0, 0.0, 0.0)
    for dvx, dvy in targets:
        ax, ay, thc = track_velocity(s[2], s[3], s[4], dvx, dvy, CFG.max_accel, CFG.max_turn,
                                     CFG.min_turn_radius, CFG.time_step, CFG.rotate_in_place_speed)
        assert math.hypot(ax, ay) <= CFG.max_accel + 1e-9
        s1 = step(s, (ax, ay, thc))
        check_transition(s, s1)
        s = s1


def test_rotation_in_place_only_near_standstill():
    lim_stopped = heading_limit(0.0, CFG.max_turn, CFG.min_turn_radius, CFG.time_step, 0.05)
    lim_slow = heading_limit(0.2, CFG.max_turn, CFG.min_turn_radius, CFG.time_step, 0.05)
    lim_fast = heading_limit(1.0, CFG.max_turn, CFG.min_turn_radius, CFG.time_step, 0.05)
    assert lim_stopped == CFG.max_turn
    assert math.isclose(lim_slow, 0.2 * 0.25 / 1.0)
    assert math.isclose(lim_fast, min(CFG.max_turn, 0.25))


def test_acceleration_is_scaled_not_clipped_per_axis():
    s1 = step((0.0, 0.0, 0.0, 0.0, 0.0), (100.0, 100.0, 0.0), CFG.replace(robot_v_pref=100.0))
    # direction of the scaled acceleration is kept (45°)
    assert math.isclose(s1[2], s1[3])
    assert math.isclose(math.hypot(s1[2], s1[3]), CFG.max_accel * CFG.time_step)


def test_env_limits_hold_over_random_direct_episodes():
    env = mrsan.make_env(action_mode="direct")
    rng = np.random.default_rng(0)
    for seed in range(3):
        env.reset(seed=seed)
        prev = env.robot_states().copy()
        while env.agents:
            acts = {a: (rng.uniform(-1, 1, 3) * rng.choice([1.0, 1e3])).astype(np.float32) for a in env.agents}
            env.step(acts)
            cur = env.robot_states()
            for i in range(cur.shape[0]):
                check_transition(prev[i, [0, 1, 2, 3, 8]], cur[i, [0, 1, 2, 3, 8]])
            prev = cur.copy()
