"""The vec adapters (SuperSuit and native) fix every known SB3-bridge bug (mrsan/marl/vec.py)."""

import warnings

import numpy as np
import pytest
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

from mrsan.env.config import EnvConfig
from mrsan.env.parallel_env import CircleCrossingEnv
from mrsan.marl.vec import derive_seed
from mrsan.marl.vec_factory import make_vec_env

CFG = EnvConfig(num_robots=3, num_humans=4)
BACKENDS = ["supersuit", "native"]


def first_positions(venv):
    obs = venv.reset()
    return obs["self"][:, -1, :2].reshape(venv.num_copies, venv.num_robots, 2)


LAYOUTS = [("supersuit", 1), ("supersuit", 2), ("native", 1)]


@pytest.mark.parametrize("backend,num_cpus", LAYOUTS)
def test_seed_reaches_every_copy_and_copies_differ(backend, num_cpus):
    venv = make_vec_env(CFG, num_copies=4, num_cpus=num_cpus, backend=backend)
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


@pytest.mark.parametrize("backend", BACKENDS)
def test_unseeded_copies_differ(backend):
    venv = make_vec_env(CFG, num_copies=3, backend=backend)
    pos = first_positions(venv)
    assert len({tuple(p.ravel().round(5)) for p in pos}) == 3


@pytest.mark.parametrize("backend", BACKENDS)
def test_ppo_seed_works_and_is_reproducible(backend):
    def run():
        venv = make_vec_env(CFG, num_copies=2, backend=backend)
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


@pytest.mark.parametrize("backend", BACKENDS)
def test_time_limit_sets_truncated(backend):
    cfg = EnvConfig(num_robots=2, num_humans=0, time_limit=1.0)
    venv = make_vec_env(cfg, num_copies=1, backend=backend)
    _, dones, infos = run_until_done(venv, lambda v: np.zeros((v.num_envs, 2), np.float32))
    assert dones.all()
    assert all(info["TimeLimit.truncated"] for info in infos)
    # SB3 bootstraps a truncated episode from each robot's own terminal observation
    for i, info in enumerate(infos):
        term = info["terminal_observation"]
        assert set(term) == set(venv.observation_space.spaces)
        np.testing.assert_array_equal(term["global"][-2:], np.eye(2)[i % 2])


@pytest.mark.parametrize("backend", BACKENDS)
def test_collision_is_not_truncation_and_terminal_obs_are_per_robot(backend):
    venv = make_vec_env(EnvConfig(num_robots=3, num_humans=10), num_copies=1, backend=backend)
    rng = np.random.default_rng(0)
    _, dones, infos = run_until_done(venv, lambda v: rng.uniform(-1, 1, (v.num_envs, 2)).astype(np.float32))
    assert not any(info["TimeLimit.truncated"] for info in infos)
    assert len({id(i) for i in infos}) == len(infos)
    terminal = [info["terminal_observation"] for info in infos]
    for i, t in enumerate(terminal):
        np.testing.assert_array_equal(t["global"][-3:], np.eye(3)[i])  # robot i's own id
    assert not np.array_equal(terminal[0]["self"], terminal[1]["self"])


@pytest.mark.parametrize("backend", BACKENDS)
def test_vecmonitor_and_vecnormalize_wrap_cleanly(backend):
    venv = make_vec_env(CFG, num_copies=2, backend=backend)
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
    with pytest.raises(ValueError, match="robot_1 in env copy 1"):
        venv.step(a)


def test_native_and_supersuit_backends_replay_the_same_episodes():
    rng = np.random.default_rng(1)
    actions = rng.uniform(-1, 1, (120, 6, 2)).astype(np.float32)
    runs = []
    for backend in BACKENDS:
        venv = make_vec_env(CFG, num_copies=2, backend=backend)
        venv.seed(4)
        frames = [venv.reset()["self"]]
        rewards, dones = [], []
        for a in actions:
            obs, r, d, _ = venv.step(a)
            frames.append(obs["self"])
            rewards.append(r)
            dones.append(d)
        runs.append((np.array(frames), np.array(rewards), np.array(dones)))
        venv.close()
    assert runs[0][2].any()  # episodes ended and auto-reset in between
    for a, b in zip(*runs):
        np.testing.assert_allclose(a, b, rtol=1e-6, atol=1e-6)


def test_unknown_backend_is_a_clear_error():
    with pytest.raises(ValueError, match="'gpu'"):
        make_vec_env(CFG, backend="gpu")
