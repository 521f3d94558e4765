"""Learning-curve aggregation across seeds and the figure."""

import json

import numpy as np
import pandas as pd
import pytest

from mrsan.eval.curves import curves_figure, group_curves, load_run, t975


def fake_run(folder, name, success):
    folder.mkdir(parents=True)
    steps = np.array([0, 1000, 2000])
    pd.DataFrame({"env_steps": steps, "success_rate": success, "mean_return": np.array(success) * 10,
                  "collision_human_rate": 0.1, "collision_robot_rate": 0.0}).to_csv(folder / "curve.csv", index=False)
    (folder / "run.json").write_text(json.dumps({"name": name}))
    return folder


def test_seeds_are_grouped_with_a_t_interval(tmp_path):
    a = fake_run(tmp_path / "a", "m", [0.0, 0.2, 0.4])
    b = fake_run(tmp_path / "b", "m", [0.0, 0.4, 0.8])
    g = group_curves([load_run(a), load_run(b)], "success_rate", points=3)["m"]
    assert g["n"] == 2
    np.testing.assert_allclose(g["mean"], [0.0, 0.3, 0.6])
    half = t975(1) * np.std([0.4, 0.8], ddof=1) / np.sqrt(2)
    assert g["hi"][-1] == pytest.approx(0.6 + half)


def test_figure_and_missing_curve_error(tmp_path):
    a = fake_run(tmp_path / "a", "m", [0.0, 0.2, 0.4])
    out = curves_figure([a], tmp_path / "c.png")
    assert out.stat().st_size > 1000
    with pytest.raises(FileNotFoundError, match="curve.csv"):
        load_run(tmp_path / "nothing")


def test_label_prefix_names_the_group(tmp_path):
    from mrsan.eval.curves import load_run

    run = tmp_path / "run"
    run.mkdir()
    (run / "curve.csv").write_text("env_steps,success_rate,collision_human_rate,collision_robot_rate,mean_return\n"
                                   "0,0.0,1.0,0.0,-20\n100,0.5,0.5,0.0,-5\n")
    assert load_run(f"paper preset={run}").name == "paper preset"
    assert load_run(str(run)).name == "run"
