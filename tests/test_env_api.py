"""PettingZoo conformance for the three Table I configurations (and direct mode)."""

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test, parallel_seed_test

import mrsan
from mrsan.env.config import TABLE1_SETTINGS

CASES = [dict(s) for s in TABLE1_SETTINGS.values()] + [
    dict(TABLE1_SETTINGS["fov90_h10_r3"], action_mode="direct")]
IDS = list(TABLE1_SETTINGS) + ["fov90_h10_r3-direct"]


@pytest.mark.parametrize("overrides", CASES, ids=IDS)
def test_parallel_api(overrides):
    parallel_api_test(mrsan.make_env(**overrides), num_cycles=300)


@pytest.mark.parametrize("overrides", CASES, ids=IDS)
def test_parallel_seed(overrides):
    parallel_seed_test(lambda: mrsan.make_env(**overrides), num_cycles=200)


def test_spaces_are_cached_and_float32():
    env = mrsan.make_env()
    a = env.possible_agents[0]
    assert env.observation_space(a) is env.observation_space(a)
    assert env.action_space(a) is env.action_space(a)
    obs, _ = env.reset(seed=3)
    for key, value in obs[a].items():
        assert value.dtype.name == "float32", key
        assert env.observation_space(a)[key].contains(value), key
    assert env.metadata["name"] == "mrsan/CircleCrossing-v0"


def test_infos_are_fresh_dicts_per_agent():
    env = mrsan.make_env()
    env.reset(seed=0)
    _, _, _, _, infos = env.step({a: env.action_space(a).sample() for a in env.agents})
    ids = {id(v) for v in infos.values()}
    assert len(ids) == len(infos)
    for info in infos.values():
        assert set(info) >= {"reached_goal", "collision", "min_human_distance"}


def test_state_accessors_shapes():
    env = mrsan.make_env(num_robots=5, num_humans=7)
    env.reset(seed=1)
    assert env.unwrapped.robot_states().shape == (5, 9)
    assert env.unwrapped.human_states().shape == (7, 5)


def test_joint_state_is_env_state_never_an_agents_observation():
    """PettingZoo's convention: the joint state is env.state(); agents see only their own view."""
    from stable_baselines3.common.torch_layers import CombinedExtractor

    from mrsan.env.observations import LOCAL_KEYS

    env = mrsan.make_env(num_robots=3, num_humans=4)
    obs, _ = env.reset(seed=1)
    for agent in env.possible_agents:
        assert set(env.observation_space(agent).spaces) == set(obs[agent]) == set(LOCAL_KEYS)
        # a stock SB3 policy built on the env's own space has no input for the joint state
        assert set(CombinedExtractor(env.observation_space(agent)).extractors) == set(LOCAL_KEYS)
    state = env.state()
    assert env.state_space.contains(state) and state.shape == (3 * 10 + 4 * 5,)
    np.testing.assert_allclose(state[:2], env.robot_states()[0, :2], rtol=1e-6)  # robot 0's position
    np.testing.assert_allclose(state[30:32], env.human_states()[0, :2], rtol=1e-6)  # human 0's position
    env.step({a: np.zeros(2, np.float32) for a in env.agents})
    assert not np.array_equal(env.state(), state)


@pytest.mark.parametrize("backend", ["supersuit", "native"])
def test_training_adapter_adds_global_as_state_plus_id(backend):
    from mrsan.marl.vec_factory import make_vec_env

    cfg = mrsan.make_env(num_robots=3, num_humans=4).cfg
    venv = make_vec_env(cfg, num_copies=2, backend=backend)
    venv.seed(3)
    obs = venv.reset()
    env = mrsan.make_env(config=cfg)
    from mrsan.marl.vec import derive_seed
    env.reset(seed=derive_seed(3, 1))  # copy 1's first case
    for i in range(3):
        np.testing.assert_allclose(obs["global"][3 + i], np.concatenate([env.state(), np.eye(3)[i]]), rtol=1e-6)
