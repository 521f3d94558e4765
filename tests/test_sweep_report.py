"""`mrsan sweep --status`: every run's state, budget, evaluated point, test result and wall time."""

import json
import os
import socket
from pathlib import Path

import pytest

from mrsan.cli import main as cli
from mrsan.sweep.report import runs_report, write_report


def _write(path: Path, data) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(data if isinstance(data, str) else json.dumps(data))


def _sweep(root: Path, with_odd: bool = False) -> Path:
    cells = {
        "samarl_a_s0": {"method": "samarl", "config": "a", "seed": 0, "env_steps": 500000, "init_from": None},
        "samarl_b_s0": {"method": "samarl", "config": "b", "seed": 0, "env_steps": 500000,
                        "init_from": "samarl_a_s0"},
        "samarl_a_s1": {"method": "samarl", "config": "a", "seed": 1, "env_steps": 500000, "init_from": None},
        "samarl_b_s1": {"method": "samarl", "config": "b", "seed": 1, "env_steps": 500000, "init_from": None},
        "samarl_c_s0": {"method": "samarl", "config": "c", "seed": 0, "env_steps": 500000, "init_from": None},
        "cadrl_a_s0": {"method": "cadrl", "config": "a", "seed": 0, "env_steps": None, "init_from": None},
    }
    odd = {  # a hyperparameter variant of samarl on b; a CADRL run whose curve is cut mid-line; a done.json with nulls
        "samarl_b_lr-1e-3_s1": {"method": "samarl", "group": "samarl[lr=1e-3]", "config": "b", "seed": 1,
                                "env_steps": 500000, "init_from": None},
        "cadrl_b_s0": {"method": "cadrl", "config": "b", "seed": 0, "env_steps": None, "init_from": None},
        "samarl_d_s0": {"method": "samarl", "config": "d", "seed": 0, "env_steps": 500000, "init_from": None},
    }
    cells.update(odd if with_odd else {})
    _write(root / "sweep.json", {"grid": "g.yaml", "name": "g", "cells": cells})
    done = root / "samarl_a_s0"  # finished after one resume: wall summed over both segments
    _write(done / "eval" / "summary.json", {"metrics": {"success_rate": {"value": 0.648},
                                                        "collision_human_rate": {"value": 0.252},
                                                        "collision_robot_rate": {"value": 0.05},
                                                        "timeout_rate": {"value": 0.0504}}})
    _write(done / "eval_last" / "summary.json", {"metrics": {"success_rate": {"value": 0.61}}})
    _write(done / "done.json", {"success_rate": 0.648, "env_steps": 500435, "host": "vm", "policy": "best",
                                "policy_env_steps": 356000})
    _write(done / "train" / "run.json", {"wall_s": 5400.0, "segments": [{}, {}], "env_steps": 500435})
    _write(done / "train" / "curve.csv", "env_steps,wall_s\n500435,5400\n")
    part = root / "samarl_b_s0"  # checkpointed part-way, nobody running it
    _write(part / "train" / "checkpoints" / "last_state.json", {"env_steps": 119008, "wall_s": 1800.0})
    _write(part / "train" / "run.json", {"wall_s": 600.0, "segments": [{}]})  # its first segment's end
    _write(root / "samarl_a_s1" / "error.txt", "cell failed: boom\n")
    _write(root / "samarl_c_s0" / "lock", f"{os.getpid()} {socket.gethostname()}\n")  # a live holder
    cadrl = root / "cadrl_a_s0"  # CADRL writes the same run folder: it is read as every other run
    _write(cadrl / "eval" / "summary.json", {"metrics": {"success_rate": {"value": 0.05}}})
    _write(cadrl / "done.json", {"success_rate": 0.05, "host": "vm", "policy": "best", "policy_env_steps": 62905})
    _write(cadrl / "train" / "run.json", {"wall_s": 1944.0, "segments": [{}], "env_steps": 73100})
    _write(cadrl / "train" / "checkpoints" / "last_state.json", {"env_steps": 73100, "wall_s": 1944.0})
    _write(cadrl / "train" / "curve.csv", "env_steps,wall_s\n51170,900\n73100,1940\n")
    _write(root / "samarl_a_s1" / "train" / "checkpoints" / "last_state.json", {"env_steps": 20000, "wall_s": 60.0})
    if with_odd:
        _write(root / "samarl_b_lr-1e-3_s1" / "train" / "checkpoints" / "last_state.json", {"env_steps": 30000})
        _write(root / "cadrl_b_s0" / "train" / "checkpoints" / "last_state.json", {"env_steps": 51170, "wall_s": 900.0})
        _write(root / "cadrl_b_s0" / "train" / "curve.csv", "env_steps,wall_s\n51170,900\n6")
        nulls = root / "samarl_d_s0"
        _write(nulls / "eval" / "summary.json", {"metrics": {"success_rate": {"value": None}}})
        _write(nulls / "done.json", {"success_rate": None, "policy": "best", "policy_env_steps": None})
    return root


def test_every_cell_gets_its_state_point_result_and_wall_time(tmp_path):
    rows = {r["cell"]: r for r in runs_report(_sweep(tmp_path))}
    assert list(rows) == ["samarl_a_s0", "samarl_b_s0", "samarl_a_s1", "samarl_b_s1", "samarl_c_s0", "cadrl_a_s0"]
    done = rows["samarl_a_s0"]
    assert (done["state"], done["env_steps"], done["evaluated_point"], done["test_success_pct"],
            done["train_wall_min"], done["segments"], done["eval_host"]) == (
        "done", 500435, "best: 3.56e+05 env steps", 64.8, 90.0, 2, "vm")
    assert (done["coll_human_pct"], done["coll_robot_pct"], done["timeout_pct"], done["last_success_pct"]) == (
        25.2, 5.0, 5.0, 61.0)  # failures by kind, and the last policy beside the best point
    assert rows["cadrl_a_s0"]["last_success_pct"] is None and rows["cadrl_a_s0"]["coll_human_pct"] is None
    part = rows["samarl_b_s0"]
    assert (part["state"], part["env_steps"], part["train_wall_min"], part["starts_from"],
            part["test_success_pct"]) == ("part-way", 119008, 30.0, "samarl_a_s0", None)
    assert rows["samarl_a_s1"]["state"] == "failed" and rows["samarl_a_s1"]["env_steps"] == 20000
    assert rows["samarl_b_s1"]["state"] == "pending" and rows["samarl_b_s1"]["env_steps"] is None
    assert rows["samarl_c_s0"]["state"] == "running"
    cadrl = rows["cadrl_a_s0"]
    assert (cadrl["state"], cadrl["env_steps"], cadrl["evaluated_point"], cadrl["train_wall_min"],
            cadrl["segments"]) == ("done", 73100, "best: 6.29e+04 env steps", 32.4, 1)


def test_status_writes_runs_md_and_csv_and_trains_nothing(tmp_path, capsys):
    root = _sweep(tmp_path / "sweep")
    before = sorted(p.relative_to(root) for p in root.rglob("*"))
    assert cli(["sweep", "grid-not-read.yaml", "--out", str(root), "--status"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("6 cells: 2 done, 1 running, 1 part-way, 1 pending, 1 failed.")
    assert "| samarl_b_s0 | samarl | b | 0 | part-way | samarl_a_s0 | — | 1.19e+05 | 5e+05 |" in out
    after = sorted(p.relative_to(root) for p in root.rglob("*"))
    assert sorted(set(after) - set(before)) == [Path("runs.csv"), Path("runs.md")]
    assert "| method | config | seed 0 | seed 1 |" in out
    assert "| samarl | a | 64.8 % (90 min) | failed, 2e+04 env steps |" in out
    assert "| samarl | b | part-way, 1.19e+05 env steps | — |" in out
    assert "| samarl | c | running, 0 env steps |  |" in out  # no seed-1 cell in the grid
    assert "| cadrl | a | 5.0 % (32 min) |  |" in out
    csv_lines = (root / "runs.csv").read_text().splitlines()
    assert csv_lines[0].startswith("cell,method,config,seed,state") and len(csv_lines) == 7
    md, _, text = write_report(root)
    assert md.read_text() == text


def test_status_of_a_folder_that_is_no_sweep_says_so(tmp_path):
    with pytest.raises(FileNotFoundError, match="no readable sweep.json"):
        runs_report(tmp_path)


@pytest.mark.parametrize("grid_file", sorted((Path(__file__).resolve().parents[1] / "configs" / "sweeps").glob("*.yaml")),
                         ids=lambda p: p.name)
def test_every_committed_grid_file_expands_into_valid_cell_experiments(grid_file, tmp_path):
    from mrsan.sweep.grid import expand, load_grid, write_cell

    cells = expand(load_grid(grid_file), grid_file)
    assert cells
    for cell in cells:
        write_cell(cell, tmp_path / cell.name)  # raises a ConfigError naming the bad key


def test_variants_cut_lines_and_nulls_are_reported_not_crashed_on(tmp_path):
    root = _sweep(tmp_path, with_odd=True)
    rows = {r["cell"]: r for r in runs_report(root)}
    cut = rows["cadrl_b_s0"]  # the checkpoint's state, not a curve line cut short
    assert (cut["state"], cut["env_steps"], cut["train_wall_min"]) == ("part-way", 51170, 15.0)
    assert (rows["samarl_d_s0"]["state"], rows["samarl_d_s0"]["evaluated_point"],
            rows["samarl_d_s0"]["test_success_pct"]) == ("done", None, None)
    _, _, text = write_report(root)
    assert "| samarl | b | part-way, 1.19e+05 env steps | — |" in text  # the variant keeps a line of its own
    assert "| samarl[lr=1e-3] | b |  | part-way, 3e+04 env steps |" in text


def test_status_refuses_a_narrowed_grid(tmp_path, capsys):
    root = _sweep(tmp_path / "sweep")
    assert cli(["sweep", "g.yaml", "--out", str(root), "--status", "--seeds", "1"]) == 2
    assert "--status reports every cell of the sweep folder; drop --seeds" in capsys.readouterr().err
