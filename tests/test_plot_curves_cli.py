"""`mrsan plot curves` on sweep cells: the seeds of one method × configuration are one band
(mean ± 95 % CI) without LABEL=DIR, and a sweep cell folder is a DIR."""

import json

import numpy as np
import pandas as pd
import pytest

from mrsan import cli
from mrsan.commands.plot import curve_rows
from mrsan.eval.curves import group_curves, load_run


def fake_sweep(root, seeds=(0, 1), configs=("tiny",)):
    """A sweep folder whose cells each hold cell.json, train/curve.csv and train/run.json (named
    with its seed, as a sweep names its runs), done.json and eval/summary.json."""
    cells = {}
    for config in configs:
        for k in seeds:
            name = f"samarl_{config}_s{k}"
            cell = {"name": name, "method": "samarl", "config": config, "seed": k, "group": "samarl"}
            cells[name] = cell
            train = root / name / "train"
            train.mkdir(parents=True)
            (root / name / "cell.json").write_text(json.dumps(cell))
            pd.DataFrame({"env_steps": [0, 1000, 2000], "success_rate": [0.0, 0.2 + 0.2 * k, 0.4 + 0.4 * k],
                          "collision_human_rate": 0.1, "collision_robot_rate": 0.0,
                          "mean_return": [0.0, 1.0, 2.0]}).to_csv(train / "curve.csv", index=False)
            (train / "run.json").write_text(json.dumps({"name": name}))
            (root / name / "done.json").write_text(json.dumps({"name": name}))
            (root / name / "eval").mkdir()
            (root / name / "eval" / "summary.json").write_text("{}")
    (root / "sweep.json").write_text(json.dumps({"name": "s", "cells": cells}))
    return root


def _groups(items):
    return {name: g["n"] for name, g in group_curves([load_run(i) for i in items], "success_rate", 3).items()}


def test_cell_folders_group_their_seeds_without_labels(tmp_path):
    sweep = fake_sweep(tmp_path / "s")
    cells = [str(sweep / "samarl_tiny_s0"), str(sweep / "samarl_tiny_s1" / "train")]  # a cell, or its train/
    items = curve_rows(cells)
    assert items == [f"samarl on tiny={sweep / 'samarl_tiny_s0' / 'train'}",
                     f"samarl on tiny={sweep / 'samarl_tiny_s1' / 'train'}"]
    g = group_curves([load_run(i) for i in items], "success_rate", points=3)
    assert list(g) == ["samarl on tiny"] and g["samarl on tiny"]["n"] == 2
    np.testing.assert_allclose(g["samarl on tiny"]["mean"], [0.0, 0.3, 0.6])
    # before: grouped by run name, which carries the seed: one line per seed
    assert _groups([str(sweep / "samarl_tiny_s0" / "train"), str(sweep / "samarl_tiny_s1" / "train")]) == \
        {"samarl_tiny_s0": 1, "samarl_tiny_s1": 1}
    # LABEL=CELL names the group; other runs are passed on as given
    other = sweep / "samarl_tiny_s1" / "train"
    assert curve_rows([f"mine={sweep / 'samarl_tiny_s0'}", f"x={other}", "plain"]) == \
        [f"mine={sweep / 'samarl_tiny_s0' / 'train'}", f"x={other}", "plain"]


def test_cells_with_their_sweep_are_each_seed_once_per_configuration_row(tmp_path):
    sweep = fake_sweep(tmp_path / "s", configs=("tiny", "big"))
    rows = curve_rows([str(sweep), str(sweep / "samarl_tiny_s0")])  # the cell also inside its sweep
    assert list(rows) == ["big", "tiny"] and {k: _groups(v) for k, v in rows.items()} == \
        {"big": {"samarl": 2}, "tiny": {"samarl": 2}}
    with pytest.raises(ValueError, match="a sweep folder takes no LABEL="):
        curve_rows([f"x={sweep}"])


def test_plot_curves_cli_draws_sweep_cell_folders(tmp_path, capsys):
    sweep = fake_sweep(tmp_path / "s", configs=("tiny", "big"))
    out = tmp_path / "c.png"
    args = ["plot", "curves", str(sweep / "samarl_tiny_s0"), str(sweep / "samarl_tiny_s1"),
            str(sweep / "samarl_big_s0"), "--out", str(out)]
    assert cli.main(args) == 0 and out.stat().st_size > 10_000
    assert cli.main(["plot", "curves", str(tmp_path / "nothing"), "--out", str(out)]) == 2
    assert "has no curve.csv" in capsys.readouterr().err
