"""The SuperSuit → SB3 adapter fixes every known bridge bug (see mrsan/marl/vec.py)."""

import warnings

import numpy as np
import pytest
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

from mrsan.env.config import EnvConfig
from mrsan.env.parallel_env import CircleCrossingEnv
from mrsan.marl.vec import derive_seed, make_vec_env

CFG = EnvConfig(num_robots=3, num_humans=4)


def first_positions(venv):
    obs = venv.reset()
    return obs["self"][:, -1, :2].reshape(venv.num_copies, venv.num_robots, 2)


@pytest.mark.parametrize("num_cpus", [1, 2])
def test_seed_reaches_every_copy_and_copies_differ(num_cpus):
    venv = make_vec_env(CFG, num_copies=4, num_cpus=num_cpus)
    try:
        venv.seed(11)
        pos = first_positions(venv)
        for k in range(4):
            env = CircleCrossingEnv(CFG)
            env.reset(seed=derive_seed(11, k))
            np.testing.assert_allclose(pos[k], env.robot_states()[:, :2], rtol=1e-6)
        assert len({tuple(p.ravel().round(5)) for p in pos}) == 4
    finally:
        venv.close()


def test_unseeded_copies_differ():
    venv = make_vec_env(CFG, num_copies=3)
    pos = first_positions(venv)
    assert len({tuple(p.ravel().round(5)) for p in pos}) == 3


def test_ppo_seed_works_and_is_reproducible():
    def run():
        venv = make_vec_env(CFG, num_copies=2)
        model = PPO("MultiInputPolicy", venv, seed=5, n_steps=16, batch_size=32, n_epochs=1, device="cpu")
        model.learn(32)
        return model.policy.state_dict()["action_net.weight"].clone()
    np.testing.assert_array_equal(run().numpy(), run().numpy())


def run_until_done(venv, actions_fn):
    venv.seed(0)
    venv.reset()
    for _ in range(500):
        obs, rew, dones, infos = venv.step(actions_fn(venv))
        assert dones.dtype == bool
        if dones.any():
            return obs, dones, infos
    raise AssertionError("episode did not end")


def test_time_limit_sets_truncated():
    cfg = EnvConfig(num_robots=2, num_humans=0, time_limit=1.0)
    venv = make_vec_env(cfg, num_copies=1)
    _, dones, infos = run_until_done(venv, lambda v: np.zeros((v.num_envs, 2), np.float32))
    assert dones.all()
    assert all(info["TimeLimit.truncated"] for info in infos)


def test_collision_is_not_truncation_and_terminal_obs_are_per_robot():
    venv = make_vec_env(EnvConfig(num_robots=3, num_humans=10), num_copies=1)
    rng = np.random.default_rng(0)
    _, dones, infos = run_until_done(venv, lambda v: rng.uniform(-1, 1, (v.num_envs, 2)).astype(np.float32))
    assert not any(info["TimeLimit.truncated"] for info in infos)
    assert len({id(i) for i in infos}) == len(infos)
    terminal = [info["terminal_observation"] for info in infos]
    for i, t in enumerate(terminal):
        np.testing.assert_array_equal(t["global"][-3:], np.eye(3)[i])  # robot i's own id
    assert not np.array_equal(terminal[0]["self"], terminal[1]["self"])


def test_vecmonitor_and_vecnormalize_wrap_cleanly():
    venv = make_vec_env(CFG, num_copies=2)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        wrapped = VecNormalize(VecMonitor(venv), norm_obs_keys=["self", "humans", "robots", "global"])
    assert wrapped.get_attr("render_mode") == [None] * venv.num_envs
    wrapped.reset()
    wrapped.step(np.zeros((venv.num_envs, 2), np.float32))


def test_non_finite_action_is_a_clear_error():
    venv = make_vec_env(CFG, num_copies=2)
    venv.reset()
    a = np.zeros((venv.num_envs, 2), np.float32)
    a[4, 1] = np.nan
    with pytest.raises(ValueError, match="copy 1, robot 1"):
        venv.step(a)
