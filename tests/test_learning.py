"""A short real training run reaches goals (S1-lite: 1 robot, 2 humans, 360°).

SAMARL only: the SRNN actor and the local critic (SAMARL-PPO) train through the same loop,
covered by tests/test_policies.py (learn, save, load per extractor) and tests/test_train.py;
their learning itself is measured by `mrsan bench learn`, not in the 10-minute test suite.
"""

import pandas as pd
import pytest
import yaml

from mrsan.experiment import load_experiment
from mrsan.marl.train import train

METHODS = {"samarl": {"extractor": "st_transformer", "centralized_critic": True}}

# success after 25k env steps (seed 1); a saturated or hovering actor reaches no goal
MIN_SUCCESS = {"samarl": 0.4}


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
