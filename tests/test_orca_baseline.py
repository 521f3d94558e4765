"""ORCA baseline: legal direct-mode actions, sensible behaviour on easy cases."""

import numpy as np

from baselines.orca import ORCAPolicy, load_policy
from mrsan.env.config import EnvConfig
from mrsan.env.parallel_env import CircleCrossingEnv
from mrsan.eval.policy import strip_global


def play(cfg, seed, check=None):
    env = CircleCrossingEnv(cfg)
    pol = load_policy(None, cfg)
    pol.reset(cfg)
    obs, _ = env.reset(seed=seed)
    info = {}
    while env.agents:
        acts = pol.act(strip_global(obs))
        if check:
            check(env, acts)
        obs, _, _, _, info = env.step(acts)
    return env, info["robot_0"]["outcome"]


def test_episode_runs_and_actions_are_legal():
    cfg = EnvConfig(action_mode="direct", num_robots=3, num_humans=10, fov_deg=90.0)
    seen = []

    def check(env, acts):
        assert set(acts) == set(env.agents)
        for a in acts.values():
            assert a.shape == (3,) and a.dtype == np.float32
            assert np.all(np.isfinite(a)) and np.all(np.abs(a) <= 1.0 + 1e-6)
            assert np.hypot(a[0], a[1]) <= 1.0 + 1e-6  # ‖a‖ ≤ a_max
        seen.append(1)

    for seed in range(3):
        env, outcome = play(cfg, seed, check)
        assert outcome in ("success", "collision_human", "collision_robot", "timeout")
    assert seen


def test_alone_reaches_goal():
    cfg = EnvConfig(action_mode="direct", num_robots=1, num_humans=0, time_limit=30.0)
    for seed in range(3):
        env, outcome = play(cfg, seed)
        assert outcome == "success"
        # roughly a straight line: path ≤ 1.2 × start-goal distance
        assert env.world.episode.path_length[0, 0] < 1.2 * 2 * (cfg.circle_radius + cfg.spawn_noise)


def test_robots_avoid_each_other_with_full_view():
    cfg = EnvConfig(action_mode="direct", num_robots=3, num_humans=0, fov_deg=360.0, time_limit=30.0)
    outcomes = [play(cfg, seed)[1] for seed in range(5)]
    assert outcomes.count("success") >= 4


def test_nothing_visible_means_straight_to_goal():
    cfg = EnvConfig(action_mode="direct", num_robots=2, num_humans=3)
    pol = ORCAPolicy(cfg)
    L, M, K = cfg.history, cfg.num_humans, 1
    obs = {"self": np.zeros((L, 9), np.float32), "humans": np.zeros((L, M, 5), np.float32),
           "humans_mask": np.zeros((L, M), np.float32), "robots": np.zeros((L, K, 5), np.float32),
           "robots_mask": np.zeros((L, K), np.float32), "self_mask": np.ones(L, np.float32)}
    obs["self"][-1] = [1.0, 2.0, 0.0, 0.0, 0.3, 4.0, 6.0, 1.0, 0.0]  # goal 5 m away along (3, 4)
    vx, vy = pol.desired_velocity(obs)
    assert np.allclose([vx, vy], [0.6, 0.8], atol=1e-9)
    obs["self"][-1] = [1.0, 2.0, 0.0, 0.0, 0.3, 1.3, 2.4, 1.0, 0.0]  # 0.5 m away: slows to 0.5 m/s
    vx, vy = pol.desired_velocity(obs)
    assert np.allclose([vx, vy], [0.3, 0.4], atol=1e-9)
    # a visible human right ahead on a collision course changes the velocity
    obs["self"][-1] = [0.0, 0.0, 1.0, 0.0, 0.3, 8.0, 0.0, 1.0, 0.0]
    obs["humans"][-1, 0] = [1.5, 0.0, -1.0, 0.0, 0.3]
    obs["humans_mask"][-1, 0] = 1.0
    vx, vy = pol.desired_velocity(obs)
    assert abs(vy) > 0.05
