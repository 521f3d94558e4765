"""Learned checkpoints behind the policy interface: batched evaluation, layout checks."""

import pandas as pd
import pytest
import yaml

from mrsan.env.config import make_env_config
from mrsan.eval.registry import load_policy
from mrsan.eval.runner import evaluate
from mrsan.experiment import load_experiment
from mrsan.marl.train import train

ENV = {"num_humans": 3, "num_robots": 2, "fov_deg": 90}


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("learned")
    exp = {"name": "tiny", "method": "samarl", "env": ENV, "model": {"extractor": "mlp"},
           "ppo": {"n_steps": 16},
           "train": {"env_steps": 300, "num_copies": 2, "eval_episodes": 0, "progress_bar": False}}
    path = tmp / "exp.yaml"
    path.write_text(yaml.safe_dump(exp))
    return str(train(load_experiment(path), tmp / "run") / "final" / "policy.zip")


def test_batched_rows_do_not_depend_on_workers(checkpoint):
    cfg = make_env_config(ENV)
    seeds = list(range(2**31 - 60, 2**31 - 60 + 55))  # more than one batch of 50
    one = evaluate("samarl", checkpoint, cfg, seeds, workers=1, progress=False)
    two = evaluate("samarl", checkpoint, cfg, seeds, workers=2, progress=False)
    pd.testing.assert_frame_equal(one, two)
    assert list(one["seed"]) == seeds
    assert set(one["outcome"]) <= {"success", "collision_human", "collision_robot", "timeout"}


def test_checkpoint_layout_mismatch_is_one_line(checkpoint):
    with pytest.raises(ValueError, match="num_humans=3 but the env has num_humans=10"):
        load_policy("samarl", checkpoint, make_env_config({"num_robots": 2}))
    with pytest.raises(FileNotFoundError, match="no policy checkpoint"):
        load_policy("samarl", "/nonexistent/run", make_env_config(ENV))


def test_training_checkpoint_evaluates_like_the_exported_policy(checkpoint):
    import numpy as np

    from pathlib import Path

    cfg = make_env_config(ENV)
    last = Path(checkpoint).parent.parent / "checkpoints" / "last.zip"
    exported, training = load_policy("samarl", checkpoint, cfg), load_policy("samarl", str(last), cfg)
    seeds = list(range(2**31 - 60, 2**31 - 50))
    a = evaluate("samarl", checkpoint, cfg, seeds, workers=1, progress=False)
    b = evaluate("samarl", str(last), cfg, seeds, workers=1, progress=False)
    pd.testing.assert_frame_equal(a, b)
    assert np.isfinite(exported.meta["env_steps"]) and training.meta["env_steps"] == exported.meta["env_steps"]


def test_truncated_checkpoint_is_named_as_such(checkpoint, tmp_path):
    data = open(checkpoint, "rb").read()
    bad = tmp_path / "policy.zip"
    bad.write_bytes(data[: len(data) // 2])
    with pytest.raises(ValueError, match="corrupt or truncated checkpoint"):
        load_policy("samarl", str(bad), make_env_config(ENV))


def test_an_episode_alone_matches_its_batched_row(checkpoint):
    """`mrsan plot trajectories` plays one episode alone (2 robots: 2 rows per forward pass);
    `mrsan eval` / `table1` play it in a batch of 50. Their rows must agree exactly."""
    from mrsan.eval.runner import make_eval_env, run_episode

    cfg = make_env_config(ENV)
    seeds = list(range(2**31 - 60, 2**31 - 56))
    batched = evaluate("samarl", checkpoint, cfg, seeds, workers=1, progress=False)
    policy, env = load_policy("samarl", checkpoint, cfg), make_eval_env(cfg)
    alone = pd.DataFrame([run_episode(policy, env, s, method="samarl") for s in seeds])
    pd.testing.assert_frame_equal(alone[batched.columns], batched, check_dtype=False)
