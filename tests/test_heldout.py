"""Held-out test cases (issue 28): the suite beyond the tables' 500 cases, the CI of the
difference by hand, and `mrsan heldout` on a real ORCA evaluation (cached on rerun)."""

import json
import math

import pytest

from mrsan import cli
from mrsan.env.config import EnvConfig, TABLE1_SETTINGS
from mrsan.eval.heldout import HELD_OUT_OFFSET, compare, held_out_suite, proportion_diff_ci
from mrsan.eval.suites import test_suite
from mrsan.run_info import repository_root

CONFIG = repository_root() / "configs" / "env" / "fov90_h10_r3.yaml"


def test_held_out_cases_continue_the_test_slot_and_never_meet_the_tables_cases():
    cfg = EnvConfig().replace(**TABLE1_SETTINGS["fov90_h10_r3"])
    tables = test_suite(cfg, 500).seeds
    held = held_out_suite(cfg, 300)
    assert HELD_OUT_OFFSET == 500 and held.kind == "held-out" and held.name == "fov90_h10_r3"
    assert held.seeds[0] == tables[-1] + 1 and len(held) == 300 and not set(held.seeds) & set(tables)
    other = held_out_suite(EnvConfig().replace(**TABLE1_SETTINGS["fov360_h10_r5"]), 300)
    assert not set(other.seeds) & set(held.seeds)
    with pytest.raises(ValueError, match="episodes=0 is not allowed"):
        held_out_suite(cfg, 0)


def test_difference_of_two_proportions_by_hand():
    d = proportion_diff_ci(0.8, 500, 0.8, 500)
    half = 1.959964 * math.sqrt(2 * 0.8 * 0.2 / 500)
    assert d["diff"] == 0.0 and d["ci_low"] == pytest.approx(-half) and d["ci_high"] == pytest.approx(half)
    d = proportion_diff_ci(0.9, 400, 0.7, 100)
    half = 1.959964 * math.sqrt(0.9 * 0.1 / 400 + 0.7 * 0.3 / 100)
    assert d["diff"] == pytest.approx(-0.2) and d["ci_high"] == pytest.approx(-0.2 + half)
    with pytest.raises(ValueError, match="1.5"):
        proportion_diff_ci(1.5, 10, 0.5, 10)
    summary = lambda p, n: {"episodes": n, "metrics": {"success_rate": {"value": p, "ci_low": p, "ci_high": p}}}
    assert compare(summary(0.8, 500), summary(0.78, 500))["verdict"] == "agrees"
    assert compare(summary(0.8, 500), summary(0.6, 500))["verdict"] == "differs"


def test_heldout_command_evaluates_caches_and_refuses_what_it_cannot_compare(tmp_path, capsys):
    test_dir = tmp_path / "eval" / "orca_fov90_h10_r3"
    assert cli.main(["eval", "--method", "orca", "--config", str(CONFIG), "--episodes", "3", "--out",
                     str(test_dir), "--no-progress"]) == 0
    args = ["heldout", str(test_dir), "--workers", "1", "--eval-dir", str(tmp_path / "held"),
            "--out", str(tmp_path / "held" / "cmp")]
    assert cli.main(args) == 0
    run = json.loads((tmp_path / "held" / "eval-orca_fov90_h10_r3" / "run.json").read_text())
    test_run = json.loads((test_dir / "run.json").read_text())
    assert run["suite"]["kind"] == "held-out" and run["suite"]["first_seed"] == test_run["suite"]["first_seed"] + 500
    rows = json.loads((tmp_path / "held" / "cmp.json").read_text())["rows"]
    assert len(rows) == 1 and rows[0]["held_out"]["episodes"] == 3 and rows[0]["verdict"] in ("agrees", "differs")
    assert "| ORCA | fov90_h10_r3 |" in (tmp_path / "held" / "cmp.md").read_text()
    capsys.readouterr()
    assert cli.main(args) == 0 and "cached" in capsys.readouterr().out
    # a table holds test-suite evaluations only; heldout compares only those
    held = str(tmp_path / "held" / "eval-orca_fov90_h10_r3")
    assert cli.main(["table", held]) == 2
    assert "evaluated on the held-out suite; a table holds test-suite evaluations only" in capsys.readouterr().err
    assert cli.main(["heldout", held, "--eval-dir", str(tmp_path / "x"), "--out", str(tmp_path / "x" / "c")]) == 2
    assert "evaluated on the held-out suite" in capsys.readouterr().err
