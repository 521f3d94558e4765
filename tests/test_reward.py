"""Reward (SPEC §5): one hand-computed case per branch, on the kernel and through the env."""

import math

import numpy as np
import pytest

from mrsan.env.config import EnvConfig
from mrsan.env.reward import robot_reward
from mrsan.env.world import BatchedWorld

C = EnvConfig()
ARGS = (C.reward_all_reached, C.reward_goal, C.reward_collision, C.discomfort_dist,
        C.discomfort_min_penalty, C.progress_weight)


def r(all_reached=False, reached_now=False, collided=False, parked=False, d=1.0, prev=5.0, now=4.8):
    return robot_reward(all_reached, reached_now, collided, parked, d, prev, now, *ARGS)


def test_branches_by_hand():
    assert r(all_reached=True, reached_now=True, collided=True) == 5.0   # 1 wins over all
    assert r(reached_now=True, collided=True) == 10.0                   # 2 wins over 3
    assert r(collided=True, d=0.1) == -20.0                              # 3 wins over 4
    assert r(parked=True, d=0.1) == 0.0                                  # parked: nothing more
    assert r(d=0.45) == pytest.approx(-1 / 0.45)                          # 4 at the boundary
    assert r(d=0.3) == pytest.approx(-1 / 0.3)
    assert r(d=0.1) == -5.0                                              # capped at −5
    assert r(d=0.46, prev=5.0, now=4.75) == pytest.approx(0.5)           # 5: 2·Δdist
    assert r(d=2.0, prev=4.0, now=4.1) == pytest.approx(-0.2)


def test_potential_shaping_by_hand():
    """progress_shaping: potential is w·(d_prev − γ·d_now): standing still 5 m away earns
    w·(1 − γ)·5 = +0.1 per step instead of 0, and it telescopes over any path."""
    g = C.gamma
    assert robot_reward(False, False, False, False, 1.0, 5.0, 5.0, *ARGS, g) == pytest.approx(2 * (1 - g) * 5.0)
    assert robot_reward(False, False, False, False, 1.0, 5.0, 4.75, *ARGS, g) == pytest.approx(2 * (5.0 - g * 4.75))
    # the discounted sum of shaping terms along a path depends only on its ends: Σγ^k F_k = w(d_0 − γ^K d_K)
    d = [5.0, 5.5, 6.0, 4.0, 2.0]
    total = sum(g ** k * robot_reward(False, False, False, False, 1.0, d[k], d[k + 1], *ARGS, g) for k in range(4))
    assert total == pytest.approx(2 * (d[0] - g ** 4 * d[-1]))


def test_potential_shaping_through_the_env():
    w = one_robot_world(progress_shaping="potential")
    place(w, (0.0, 0.0), (4.0, 0.0), (0.0, 8.0))
    w.step(np.array([[[1.0, 0.0, 0.0]]]))
    assert w.decision.rewards[0, 0] == pytest.approx(2 * (4.0 - C.gamma * 3.875))


def one_robot_world(**cfg):
    """A world with one robot and one human placed by hand, humans standing still."""
    c = EnvConfig(**{"num_robots": 1, "num_humans": 1, "action_mode": "direct", **cfg})
    w = BatchedWorld(c, 1)
    w.reset_env(0, 0)
    w.robots.vel[:] = 0.0
    w.robots.theta[:] = 0.0
    w.humans.vel[:] = 0.0
    return w


def place(w, robot, goal, human, human_goal=None):
    w.robots.pos[0, 0] = robot
    w.robots.goal[0, 0] = goal
    w.humans.pos[0, 0] = human
    w.humans.goal[0, 0] = human if human_goal is None else human_goal


def test_env_progress_reward():
    w = one_robot_world()
    place(w, (0.0, 0.0), (4.0, 0.0), (0.0, 8.0))
    w.step(np.array([[[1.0, 0.0, 0.0]]]))  # a = 5 m/s² → v = 1 m/s capped, x moves 0.125 m
    assert w.robots.pos[0, 0, 0] == pytest.approx(0.125)
    assert w.decision.rewards[0, 0] == pytest.approx(2 * 0.125)


def test_env_discomfort_reward():
    w = one_robot_world()
    place(w, (0.0, 0.0), (0.0, -4.0), (0.95, 0.0))  # surface distance 0.95 − 0.6 = 0.35
    w.step(np.array([[[0.0, 0.0, 0.0]]]))
    assert w.decision.rewards[0, 0] == pytest.approx(-1 / 0.35)
    assert w.decision.min_human_distance[0, 0] == pytest.approx(0.35)


def test_env_collision_reward_and_termination():
    w = one_robot_world()
    place(w, (0.0, 0.0), (4.0, 0.0), (0.65, 0.0))  # robot moves 0.125 → centre distance 0.525 < 0.6
    w.step(np.array([[[1.0, 0.0, 0.0]]]))
    assert w.decision.rewards[0, 0] == -20.0
    assert w.decision.terminated[0] and w.episode.collision[0, 0] == 1


def test_env_goal_and_all_reached_rewards():
    c = EnvConfig(num_robots=2, num_humans=0, action_mode="direct")
    w = BatchedWorld(c, 1)
    w.reset_env(0, 0)
    w.robots.vel[:] = 0.0
    w.robots.theta[:] = 0.0
    w.robots.pos[0] = [(0.0, 0.0), (0.0, 3.0)]
    w.robots.goal[0] = [(0.3, 0.0), (5.0, 3.0)]  # robot 0 is 0.3 m from its goal: 0.125 m step reaches it
    w.step(np.array([[[1.0, 0.0, 0.0], [1.0, 0.0, 0.0]]]))
    assert w.decision.reached_now[0, 0] and w.decision.rewards[0, 0] == 10.0
    assert w.decision.rewards[0, 1] == pytest.approx(0.25)
    assert not w.decision.terminated[0]
    # the parked robot brakes and gets nothing while the other still drives
    w.step(np.array([[[1.0, 0.0, 0.0], [1.0, 0.0, 0.0]]]))
    assert w.decision.rewards[0, 0] == 0.0
    assert math.hypot(*w.robots.vel[0, 0]) < 1e-9
    # place robot 1 next to its goal: every robot gets +5 on the step all are at goal
    w.robots.pos[0, 1] = (4.8, 3.0)
    w.step(np.array([[[1.0, 0.0, 0.0], [1.0, 0.0, 0.0]]]))
    assert w.decision.terminated[0]
    np.testing.assert_allclose(w.decision.rewards[0], [5.0, 5.0])


def test_macro_reward_is_discounted_sum_of_local_rewards():
    w = one_robot_world(action_mode="macro", decision_interval=2)
    place(w, (0.0, 0.0), (4.0, 0.0), (0.0, 8.0))
    w.step(np.array([[[1.0, 0.0]]]))  # waypoint 0.5 m ahead: two local steps
    x1 = 0.125                     # step 1: 0 → 1 m/s, moves 0.125 m (reward 2·0.125)
    x2 = w.robots.pos[0, 0, 0]           # step 2: tracks the waypoint
    expected = 2 * x1 + C.gamma * 2 * (x2 - x1)
    assert w.decision.steps_done[0] == 2
    assert w.decision.rewards[0, 0] == pytest.approx(expected)


def test_parked_robot_is_invisible_to_collisions_with_humans():
    w = one_robot_world(num_robots=2)
    w.robots.pos[0] = [(0.0, 0.0), (0.0, 4.0)]
    w.robots.goal[0] = [(0.0, 0.0), (0.0, -4.0)]
    w.robots.reached[0, 0] = True
    w.humans.pos[0, 0] = (0.3, 0.0)  # a human walks right through the parked robot
    w.humans.goal[0, 0] = (0.3, 0.0)
    w.step(np.zeros((1, 2, 3)))
    assert w.episode.collision[0, 0] == 0 and not w.decision.terminated[0]
    # ... but a moving robot still collides with it
    w.robots.pos[0, 1] = (-0.5, 0.1)
    w.step(np.zeros((1, 2, 3)))
    assert w.decision.terminated[0] and w.episode.collision[0, 0] == 2 and w.episode.collision[0, 1] == 2
    assert w.decision.rewards[0, 0] == -20.0
