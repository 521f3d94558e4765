"""PettingZoo conformance for the three Table I configurations (and direct mode)."""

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
