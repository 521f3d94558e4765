"""Experiment YAML files: every bad key or value is one line naming the file, the key and what
is allowed, before any work starts; a random config never crashes or runs with a changed value."""

from __future__ import annotations

import dataclasses
import math

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mrsan.env.config import ENV_KEYS, EnvConfig
from mrsan.experiment import load_experiment
from mrsan.marl.train_config import learned_method
from mrsan.typed_config import ConfigError


def _write(tmp_path, text: str):
    path = tmp_path / "x.yaml"
    path.write_text(text)
    return path


@pytest.mark.parametrize("text,message", [
    ("env:\n  num_human: 3\n", "{p}: env.num_human: unknown key; did you mean num_humans?"),
    ("methdo: samarl\n", "{p}: methdo: unknown key; did you mean method?"),
    ("ppo:\n  learnin_rate: 0.1\n", "{p}: ppo.learnin_rate: unknown key; did you mean learning_rate?"),
    ("train:\n  env_step: 5\n", "{p}: train.env_step: unknown key; did you mean env_steps?"),
    ("ppo:\n  n_steps: 1\n", "{p}: ppo.n_steps=1 must be >= 2"),
    ("env:\n  fov_deg: 400\n", "{p}: env.fov_deg=400.0 is not allowed; FOV must be in (0, 360] degrees"),
    ("env:\n  circle_radius: -1\n", "{p}: env.circle_radius=-1.0 is not allowed; must be > 0"),
    ("env:\n  decision_interval: 0\n", "{p}: env.decision_interval=0 is not allowed; must be >= 1"),
    ("env:\n  human_radius: -0.3\n", "{p}: env.human_radius=-0.3 is not allowed; must be > 0"),
    ("env: 3\n", "{p}: env: must be a mapping of keys, got 3"),
])
def test_config_errors_read_file_section_key(tmp_path, text, message):
    path = _write(tmp_path, "name: x\nmethod: samarl\n" + text)
    with pytest.raises(ConfigError) as err:
        learned_method(load_experiment(path))
    assert str(err.value) == message.format(p=path)


def test_yaml_exponent_without_dot_gets_a_hint(tmp_path):
    path = _write(tmp_path, "ppo:\n  learning_rate: 1e-3\n")
    with pytest.raises(ConfigError, match=r"ppo.learning_rate='1e-3' must be a number \(YAML reads it as a "
                                          r"string: write a decimal point and a signed exponent, e.g. 1.0e-3\)"):
        learned_method(load_experiment(path))
    assert learned_method(load_experiment(_write(tmp_path, "ppo:\n  learning_rate: 1.0e-3\n"))).ppo.learning_rate \
        == 1e-3


def test_more_agents_than_the_circle_holds_is_refused(tmp_path):
    path = _write(tmp_path, "env:\n  num_humans: 60\n")
    with pytest.raises(ConfigError, match="do not fit on a circle of radius 5.0 m"):
        load_experiment(path)


_FIELDS = {f.name: f for f in dataclasses.fields(EnvConfig)}
_values = st.one_of(st.integers(-5, 80), st.floats(allow_nan=True, allow_infinity=True, width=32),
                    st.booleans(), st.text(max_size=4), st.none(), st.sampled_from(["macro", "direct", "fov",
                                                                                  "full", "1e-3"]))
_keys = st.one_of(st.sampled_from(ENV_KEYS), st.sampled_from(["num_human", "fov", "gama", "seed"]))


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(env=st.dictionaries(_keys, _values, max_size=4))
def test_random_env_sections_either_load_unchanged_or_fail_in_one_line(tmp_path, env):
    path = _write(tmp_path, yaml.safe_dump({"name": "fuzz", "method": "samarl", "env": env}))
    try:
        exp = load_experiment(path)
    except ConfigError as err:
        msg = str(err)
        assert msg.startswith(f"{path}: ") and "\n" not in msg
        return
    for key, value in env.items():  # nothing silently changed: what was written is what runs
        got = getattr(exp.env, key)
        if isinstance(got, float) and not isinstance(value, bool):
            assert isinstance(value, (int, float)) and math.isfinite(value) and got == float(value)
        else:
            assert got == value and type(got) is type(value)


_TRAIN_KEYS = st.sampled_from(["learning_rate", "minibatches", "n_steps", "lr_schedule", "active_masks",
                               "clip_range", "preset", "minibatch"])


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(ppo=st.dictionaries(_TRAIN_KEYS, _values, max_size=3))
def test_random_ppo_sections_either_load_unchanged_or_fail_in_one_line(tmp_path, ppo):
    path = _write(tmp_path, yaml.safe_dump({"name": "fuzz", "method": "samarl", "ppo": ppo}))
    try:
        got = learned_method(load_experiment(path)).ppo
    except ConfigError as err:
        assert str(err).startswith(f"{path}: ppo.") and "\n" not in str(err)
        return
    for key, value in ppo.items():
        if key != "preset":
            assert getattr(got, key) == value
