"""The waypoint keeps its direction: the env bounds it by its norm, SB3 never clips per axis,
and a scripted go-to-goal actor reaches its goal through the macro controller (solvability)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mrsan.env.config import make_env_config
from mrsan.env.seeds import suite_seeds
from mrsan.env.world import BatchedWorld, play_batch
from mrsan.marl.vec import BatchedVecEnv


def _one_decision(cfg, action, seed=3):
    w = BatchedWorld(cfg, 1)
    w.reset_env(0, seed)
    w.step(np.asarray(action, dtype=np.float64).reshape(1, cfg.num_robots, 2))
    return w.robots.pos.copy(), w.robots.vel.copy(), w.robots.theta.copy()


@settings(max_examples=25, deadline=None)
@given(angle=st.floats(-math.pi, math.pi), scale=st.floats(1.0, 1e4))
def test_long_waypoint_is_scaled_onto_the_disc_by_its_norm(angle, scale):
    cfg = make_env_config(num_robots=1, num_humans=2)
    unit = np.array([math.cos(angle), math.sin(angle)])
    a = _one_decision(cfg, unit * scale)
    b = _one_decision(cfg, unit)
    for x, y in zip(a, b):
        np.testing.assert_allclose(x, y, rtol=0, atol=1e-12)


def test_saturated_action_is_not_bent_to_the_diagonal():
    cfg = make_env_config(num_robots=1, num_humans=0)
    raw = np.array([6.0, 1.0])  # a per-axis clip would make this (1, 1): 45 degrees instead of 9.5
    kept = _one_decision(cfg, raw / np.linalg.norm(raw))
    bent = _one_decision(cfg, np.array([1.0, 1.0]) / math.sqrt(2.0))
    assert np.allclose(_one_decision(cfg, raw)[0], kept[0])
    assert not np.allclose(kept[0], bent[0])


def test_sb3_sees_an_action_box_it_never_clips():
    cfg = make_env_config(num_robots=2, num_humans=2)
    venv = BatchedVecEnv(cfg, 1)
    raw = np.array([[3.64, -0.2], [40.0, 12.0]], dtype=np.float32)
    # SB3's on-policy rollout clips like this before the env sees the action
    clipped = np.clip(raw, venv.action_space.low, venv.action_space.high)
    np.testing.assert_array_equal(clipped, raw)


def _go_to_goal(obs, scale=1.0):
    """Waypoint toward the goal in the robot's frame (scripted, privileged only to its own goal)."""
    s = obs["self"][:, -1]
    dx, dy, th = s[:, 5] - s[:, 0], s[:, 6] - s[:, 1], s[:, 8]
    c, si = np.cos(th), np.sin(th)
    return scale * np.stack([c * dx + si * dy, -si * dx + c * dy], axis=1)


@pytest.mark.parametrize("scale", [1.0, 50.0])
def test_scripted_go_to_goal_reaches_every_goal(scale):
    cfg = make_env_config(num_robots=1, num_humans=0, fov_deg=90)
    seeds = np.asarray(suite_seeds(cfg, 24, "validation"))
    world, _, _ = play_batch(cfg, seeds, lambda obs: _go_to_goal(obs, scale))
    reached = world.robots.reached
    assert reached.all(), f"{int((~reached).sum())} of {reached.size} robots never arrived"
    assert not world.episode.collision.any()
