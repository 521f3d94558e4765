"""Bad input gets a one-line error naming the bad value and what is allowed."""

import numpy as np
import pytest

import mrsan
from mrsan.env.world import BatchedWorld
from mrsan.env.config import EnvConfig


def test_unknown_config_key_names_key_and_suggests_the_close_one():
    with pytest.raises(ValueError) as err:
        mrsan.make_env(num_robot=3)
    msg = str(err.value)
    assert msg == "num_robot: unknown key; did you mean num_robots?"
    with pytest.raises(ValueError, match="unknown key; valid keys are: action_mode, "):
        mrsan.make_env(zzzz=3)


@pytest.mark.parametrize("key,value,fragment", [
    ("fov_deg", 0.0, "fov_deg"), ("fov_deg", 400.0, "fov_deg"),
    ("action_mode", "teleport", "macro"), ("num_humans", 2.5, "integer"),
    ("time_step", float("nan"), "finite"),
])
def test_bad_config_values(key, value, fragment):
    with pytest.raises(ValueError, match=fragment):
        mrsan.make_env(**{key: value})


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_action_raises_and_does_not_move(bad):
    env = mrsan.make_env()
    env.reset(seed=0)
    before = env.robot_states().copy()
    humans_before = env.human_states().copy()
    actions = {a: np.zeros(2, np.float32) for a in env.agents}
    actions["robot_1"] = np.array([bad, 0.0], np.float32)
    with pytest.raises(ValueError, match="robot_1"):
        env.step(actions)
    np.testing.assert_array_equal(env.robot_states(), before)
    np.testing.assert_array_equal(env.human_states(), humans_before)


def test_wrong_action_shape_and_missing_agent():
    env = mrsan.make_env()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        env.step({a: np.zeros(3) for a in env.agents})
    with pytest.raises(ValueError, match="missing"):
        env.step({"robot_0": np.zeros(2)})


def test_world_rejects_non_finite_batch():
    w = BatchedWorld(EnvConfig(), num_envs=2)
    w.reset_env(0, 0)
    w.reset_env(1, 1)
    a = np.zeros((2, 3, 2))
    a[1, 2, 0] = np.nan
    with pytest.raises(ValueError, match="robot_2 in env copy 1"):
        w.step(a)
