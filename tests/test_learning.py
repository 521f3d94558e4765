"""A short real training run of each learned method reaches goals (S1-lite: 1 robot, 2 humans, 360°)."""

import pandas as pd
import pytest
import yaml

from mrsan.experiment import load_experiment
from mrsan.marl.train import train

METHODS = {
    "samarl": {"extractor": "st_transformer", "centralized_critic": True},
    "samarl-ppo": {"extractor": "st_transformer", "centralized_critic": False},
    "samarl-srnn": {"extractor": "srnn", "centralized_critic": True},
}

# success after 25k env steps (seed 1); SAMARL learns fastest at the default lr (S1 study),
# the other two must at least reach goals (a saturated or hovering actor reaches none)
MIN_SUCCESS = {"samarl": 0.4, "samarl-ppo": 0.03, "samarl-srnn": 0.03}


@pytest.mark.slow
@pytest.mark.parametrize("method", list(METHODS))
def test_short_training_reaches_goals(tmp_path, method):
    exp = {
        "name": f"learn_{method}", "method": method,
        "env": {"num_humans": 2, "num_robots": 1, "fov_deg": 360},
        "model": METHODS[method],
        "train": {"env_steps": 25_000, "eval_every_env_steps": 25_000, "eval_episodes": 32,
                  "checkpoint_minutes": 1e6, "progress_bar": False, "seed": 1, "vec_backend": "native"},
    }
    path = tmp_path / "exp.yaml"
    path.write_text(yaml.safe_dump(exp))
    out = train(load_experiment(path), tmp_path / "run")
    curve = pd.read_csv(out / "curve.csv")
    untrained, trained = curve.iloc[0], curve.iloc[-1]
    assert untrained["env_steps"] == 0 and trained["env_steps"] >= 25_000
    shown = curve[["env_steps", "success_rate", "timeout_rate", "collision_human_rate", "mean_return"]]
    # an untrained actor reaches no goal; a saturated or hovering actor would stay at 0 % too
    assert untrained["success_rate"] == 0.0, shown
    assert trained["success_rate"] >= MIN_SUCCESS[method], shown
    assert trained["mean_return"] > untrained["mean_return"] + 10.0, shown
