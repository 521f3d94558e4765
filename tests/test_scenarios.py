"""Scenarios (SPEC §1): reproducible from (config, seed), clear of each other, varied by seed."""

import itertools

import numpy as np

import mrsan
from mrsan.env.config import EnvConfig
from mrsan.sim.scenarios import sample_circle_crossing


def run_episode(seed, **overrides):
    env = mrsan.make_env(**overrides)
    env.reset(seed=seed)
    rng = np.random.default_rng(123)
    frames = [np.concatenate([env.robot_states().ravel(), env.human_states().ravel()])]
    rewards = []
    while env.agents:
        _, r, _, _, _ = env.step({a: rng.uniform(-1, 1, 2).astype(np.float32) for a in env.agents})
        rewards.append(list(r.values()))
        frames.append(np.concatenate([env.robot_states().ravel(), env.human_states().ravel()]))
    return np.array(frames), np.array(rewards)


def test_same_seed_same_episode():
    a = run_episode(7)
    b = run_episode(7)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])


def test_different_seeds_differ():
    starts = {tuple(run_episode(s)[0][0].round(6)) for s in range(5)}
    assert len(starts) == 5


def test_starts_and_goals_are_clear():
    c = EnvConfig(num_robots=5, num_humans=10)
    for seed in range(20):
        case = sample_circle_crossing(np.random.default_rng(seed), 5, 10, circle_radius=5.0, noise=0.5,
                                      clearance=0.2, robot_radius=0.3, human_radius=0.3)
        for pts in (np.vstack([case.robot_pos, case.human_pos]), np.vstack([case.robot_goal, case.human_goal])):
            for i, j in itertools.combinations(range(len(pts)), 2):
                assert np.linalg.norm(pts[i] - pts[j]) >= 0.3 + 0.3 + 0.2 - 1e-12
            radii = np.linalg.norm(pts, axis=1)
            assert np.all(np.abs(radii - c.circle_radius) <= 0.5 * np.sqrt(2) + 1e-9)


def test_humans_get_new_goals_and_keep_moving():
    env = mrsan.make_env(num_robots=1, num_humans=4)
    env.reset(seed=2)
    w = env.unwrapped.world
    goals0 = w.humans.goal[0].copy()
    # park the robot far away so the episode runs to the time limit
    w.robots.pos[0, 0] = (50.0, 50.0)
    w.robots.goal[0, 0] = (80.0, 80.0)
    w.robots.reached[0, 0] = False
    while env.agents:
        env.step({"robot_0": np.zeros(2, np.float32)})
    assert not np.allclose(w.humans.goal[0], goals0)
    assert np.linalg.norm(w.humans.vel[0], axis=1).max() > 0.1


def test_too_crowded_circle_is_a_clear_error():
    import pytest
    with pytest.raises(ValueError, match="could not place agent"):
        sample_circle_crossing(np.random.default_rng(0), 5, 60, circle_radius=1.0, noise=0.1,
                               clearance=0.2, robot_radius=0.3, human_radius=0.3)
