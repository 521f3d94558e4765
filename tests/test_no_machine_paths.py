"""No tracked file names the checkout's absolute path; paths are written relative to the repository
root (``mrsan.stored_paths``) and read back against it, absolute ones of old files too."""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from mrsan import stored_paths
from mrsan.stored_paths import (checkout_roots, resolve_stored, stored_path, stored_strings,
                                         strip_checkout)
from mrsan.run_info import repository_root

ROOT = repository_root()
SHIPPED = "results/checkpoints/samarl_fov90_h10_r3.zip"  # a shipped policy whose actor started from another


def test_no_tracked_file_names_the_checkouts_absolute_path():
    """``git grep`` (text files, working tree) for the checkout's path, then the exact check on each hit
    (a sibling folder that merely starts with the same name is no hit). Fix with
    ``scripts/relativize_paths.py``; a writer that stores absolute paths needs ``stored_path``."""
    if not (ROOT / ".git").exists():
        pytest.skip("not a git checkout")
    hits = set()
    for root in checkout_roots():
        done = subprocess.run(["git", "grep", "-I", "-l", "-F", "-e", root], cwd=ROOT, capture_output=True, text=True)
        assert done.returncode in (0, 1), done.stderr
        hits |= set(done.stdout.split())
    named = sorted(f for f in hits if strip_checkout((ROOT / f).read_text(errors="replace")) !=
                   (ROOT / f).read_text(errors="replace"))
    assert not named, (f"{len(named)} tracked file(s) name the checkout {ROOT} (run scripts/relativize_paths.py): "
                       + ", ".join(named[:10]))


# --- the helpers -----------------------------------------------------------------------------------

def test_a_path_inside_the_checkout_is_stored_relative_to_its_root_wherever_the_command_ran(monkeypatch):
    assert stored_path(ROOT / "configs" / "env" / "fov90_h10_r3.yaml") == "configs/env/fov90_h10_r3.yaml"
    assert stored_path(ROOT) == "."
    assert stored_path(None) is None
    monkeypatch.chdir(ROOT / "configs")  # a relative path is the command line's: relative to the current folder
    assert stored_path("env/fov90_h10_r3.yaml") == "configs/env/fov90_h10_r3.yaml"
    assert stored_path(Path("../results/checkpoints")) == "results/checkpoints"


def test_a_path_outside_the_checkout_is_stored_absolute(tmp_path, monkeypatch):
    assert stored_path(tmp_path / "x.zip") == str(tmp_path / "x.zip")
    monkeypatch.chdir(tmp_path)
    assert stored_path("runs/x") == str(tmp_path / "runs" / "x")  # never a relative path that means another file
    sibling = str(ROOT) + "2/x.zip"  # starts like the checkout, is not in it
    assert stored_path(sibling) == sibling


def test_a_stored_path_is_read_against_the_repository_root_and_an_old_absolute_one_as_it_is(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert resolve_stored(SHIPPED) == ROOT / SHIPPED and resolve_stored(SHIPPED).is_file()
    assert resolve_stored(str(ROOT / SHIPPED)) == ROOT / SHIPPED  # written before the rule
    (tmp_path / "mine.zip").write_text("x")  # a record written relative to the folder it ran in
    assert resolve_stored("mine.zip") == Path("mine.zip")
    assert resolve_stored("nowhere/x.zip") == ROOT / "nowhere" / "x.zip"


def test_command_lines_and_logs_lose_only_the_checkouts_prefix():
    root = str(ROOT)
    assert strip_checkout(f"{root}/.venv/bin/python -m mrsan.sweep.cell {root}/results/runs/t/c --ship "
                          f"{root}/results/checkpoints") == \
        ".venv/bin/python -m mrsan.sweep.cell results/runs/t/c --ship results/checkpoints"
    assert strip_checkout(f'  File "{root}/mrsan/sweep/cell.py", line 3') == '  File "mrsan/sweep/cell.py", line 3'
    assert strip_checkout(f"cd {root} && make") == "cd . && make"
    assert strip_checkout(f"{root}2/x {root}.bak/y /mnt{root}/z") == f"{root}2/x {root}.bak/y /mnt{root}/z"
    assert strip_checkout("/old/checkout/results/x and /old/checkoutX", ["/old/checkout"]) == \
        "results/x and /old/checkoutX"
    data = {"a": [f"{root}/x", 1, None, {"b": f"run {root}/y"}], f"{root}": True}
    assert stored_strings(data) == {"a": ["x", 1, None, {"b": "run y"}], f"{root}": True}  # keys are not rewritten


# --- the writers and readers --------------------------------------------------------------------------

def _fake_checkout(tmp_path, monkeypatch) -> Path:
    """``tmp_path`` as the checkout (a sweep writing into it stores paths relative to it)."""
    monkeypatch.setattr(stored_paths, "repository_root", lambda: tmp_path)
    (tmp_path / "configs").mkdir()
    for name in ("samarl_fov90_h10_r3.yaml", "samarl_fov360_h5_r1.yaml"):
        (tmp_path / "configs" / name).write_text((ROOT / "configs" / name).read_text())
    return tmp_path


def test_a_sweep_cell_stores_its_experiment_and_curriculum_source_relative_and_reads_them_back(tmp_path, monkeypatch):
    from mrsan.sweep.cell import CELL_FILE, prepare, stale_keys
    from mrsan.sweep.grid import Cell

    root = _fake_checkout(tmp_path, monkeypatch)
    sweep = root / "results" / "runs" / "grid"
    cell = Cell("samarl_fov90_h10_r3_s0", "samarl", "fov90_h10_r3", 0, {},
                root / "configs" / "samarl_fov90_h10_r3.yaml", {}, 1000, 4, "best", init_from="samarl_fov360_h5_r1_s0")
    prepare(cell, sweep / cell.name)
    saved = json.loads((sweep / cell.name / CELL_FILE).read_text())
    assert saved["experiment"] == "configs/samarl_fov90_h10_r3.yaml"
    assert resolve_stored(saved["experiment"]) == root / "configs" / "samarl_fov90_h10_r3.yaml"
    start = "results/runs/grid/samarl_fov360_h5_r1_s0/train/best"
    assert saved["overrides"]["train"]["init_actor_from"] == start
    exp = yaml.safe_load((sweep / cell.name / "experiment.yaml").read_text())
    assert exp["train"]["init_actor_from"] == start
    assert stale_keys(cell, sweep / cell.name) == []

    # an unfinished run that started from the same policy under its absolute name keeps that name
    # (mrsan train resumes a run only with the settings it started with)
    (sweep / cell.name / "train").mkdir()
    old = str(root / start)
    (sweep / cell.name / "train" / "config.yaml").write_text(yaml.safe_dump({"train": {"init_actor_from": old}}))
    prepare(cell, sweep / cell.name)
    assert yaml.safe_load((sweep / cell.name / "experiment.yaml").read_text())["train"]["init_actor_from"] == old


def test_a_shipped_policy_is_recorded_relative_to_the_repository(tmp_path, monkeypatch):
    from mrsan.sweep.cell import ship_policy
    from mrsan.sweep.grid import Cell

    root = _fake_checkout(tmp_path, monkeypatch)
    best = root / "sweep" / "samarl_fov90_h10_r3_s1" / "train" / "best"
    best.mkdir(parents=True)
    for ext in ("zip", "json"):
        (best / f"policy.{ext}").write_bytes((ROOT / SHIPPED).with_suffix(f".{ext}").read_bytes())
    cell = Cell("samarl_fov90_h10_r3_s1", "samarl", "fov90_h10_r3", 1, {}, root / "configs" / "x.yaml", {}, 1, 1,
                "best")
    assert ship_policy(cell, best.parent.parent, root / "results" / "checkpoints") == \
        "results/checkpoints/samarl_fov90_h10_r3_s1.zip"


def test_a_cells_log_names_files_relative_to_the_repository(tmp_path, monkeypatch):
    from mrsan.sweep.cell import CellFailed, _run

    root = _fake_checkout(tmp_path, monkeypatch)
    log = root / "cell.log"
    log.write_text("earlier attempt: kept as it was\n")
    script = f"import sys; print({str(root)!r} + '/results/x'); raise SystemExit({str(root)!r} + '/mrsan/y.py')"
    with pytest.raises(CellFailed):
        _run([sys.executable, "-c", script, str(root / "results")], log)
    text = log.read_text()
    assert str(root) not in text, text
    assert text.startswith("earlier attempt: kept as it was\n") and "results/x\nmrsan/y.py\n" in text


def test_a_warm_started_actor_records_its_source_relative_to_the_repository():
    from mrsan.marl.checkpoint import load_policy_checkpoint
    from mrsan.marl.warm_start import init_actor_from

    policy, meta = load_policy_checkpoint(ROOT / SHIPPED)
    assert init_actor_from(policy, str(ROOT / SHIPPED), meta["model"])["source"] == SHIPPED


def test_a_training_run_records_its_experiment_file_and_commands_relative(tmp_path, monkeypatch):
    from mrsan.experiment import load_experiment
    from mrsan.marl.callbacks import TrainingState
    from mrsan.marl.train import _record_segment, _Run
    from mrsan.marl.train_config import learned_method

    exp = load_experiment(ROOT / "configs" / "samarl_fov90_h10_r3.yaml")
    monkeypatch.setattr(sys, "argv", [str(ROOT / ".venv/bin/mrsan"), "train", str(ROOT / "configs/x.yaml"),
                                      "--out", str(ROOT / "runs/x")])
    _record_segment(_Run(tmp_path), exp, learned_method(exp).train, TrainingState(), None)
    info = json.loads((tmp_path / "run.json").read_text())
    assert info["config"] == "configs/samarl_fov90_h10_r3.yaml"
    assert info["segments"][0]["command"] == "mrsan train configs/x.yaml --out runs/x"


def test_an_evaluation_records_its_paths_relative_and_a_table_reads_them_from_anywhere(tmp_path, monkeypatch):
    from mrsan.cli import main
    from mrsan.eval.table import Entry, _warm_start

    out = tmp_path / "eval"
    assert main(["eval", "--method", "orca", "--config", str(ROOT / "configs/env/fov90_h10_r3.yaml"),
                 "--episodes", "1", "--workers", "1", "--out", str(out), "--no-progress"]) == 0
    run = json.loads((out / "run.json").read_text())
    assert run["config_path"] == run["args"]["config"] == "configs/env/fov90_h10_r3.yaml"
    assert run["args"]["out"] == str(out) and run["checkpoint"] is None  # outside the checkout: absolute
    assert str(ROOT) not in run["command"]

    monkeypatch.chdir(tmp_path)  # a table made elsewhere still finds the checkpoint a run.json names
    for stored in (SHIPPED, str(ROOT / SHIPPED)):
        entry = Entry("samarl", "fov90_h10_r3", str(out), {"checkpoint": stored}, {})
        assert entry.checkpoint == str(ROOT / SHIPPED) and entry.seed == 0
        assert _warm_start(entry.checkpoint).startswith("a 360° 5&1 policy")


# --- the migration ------------------------------------------------------------------------------------

def _migration():
    spec = importlib.util.spec_from_file_location("relativize_paths", ROOT / "scripts" / "relativize_paths.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_migration_rewrites_fields_structurally_keeps_the_format_and_is_idempotent(tmp_path):
    mig = _migration()
    old = "/old/checkout"
    files = {
        "a/cell.json": json.dumps({"experiment": f"{old}/configs/x.yaml", "note": "90\u00b0", "n": 1.5,
                                   "overrides": {"train": {"init_actor_from": f"{old}/results/r/train/best"}}},
                                  indent=2) + "\n",
        "a/experiment.yaml": yaml.safe_dump({"name": "x", "train": {"init_actor_from": f"{old}/results/r/train/best",
                                                                    "seed": 0}}, sort_keys=False),
        "a/cell.log": f"$ {old}/.venv/bin/python -m mrsan.sweep.cell {old}/results/a\n  File \"{old}/mrsan/c.py\"\n",
        "a/sweep.json": json.dumps({"command": f"mrsan sweep --out {old}/results/a"}, indent=2),  # no final newline
        "a/odd.json": json.dumps({"p": f"{old}/x"}) + "\n",  # not in write_json's format: left alone
        "results/eval/orca_x/cell.json": json.dumps({"p": f"{old}/x"}, indent=2) + "\n",  # a table1 cache key
        "a/plain.json": json.dumps({"p": "results/x"}, indent=2) + "\n",
    }
    for name, text in files.items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text(text)
    changed, refused = mig.migrate(tmp_path, sorted(files), (old,))
    assert sorted(changed) == ["a/cell.json", "a/cell.log", "a/experiment.yaml", "a/sweep.json"]
    assert sorted(r.split(":")[0] for r in refused) == ["a/odd.json", "results/eval/orca_x/cell.json"]
    cell = json.loads((tmp_path / "a/cell.json").read_text())
    assert cell == {"experiment": "configs/x.yaml", "note": "90\u00b0", "n": 1.5,
                    "overrides": {"train": {"init_actor_from": "results/r/train/best"}}}
    assert (tmp_path / "a/cell.json").read_text() == json.dumps(cell, indent=2) + "\n"
    assert yaml.safe_load((tmp_path / "a/experiment.yaml").read_text())["train"] == \
        {"init_actor_from": "results/r/train/best", "seed": 0}
    assert (tmp_path / "a/cell.log").read_text() == \
        "$ .venv/bin/python -m mrsan.sweep.cell results/a\n  File \"mrsan/c.py\"\n"
    assert (tmp_path / "a/sweep.json").read_text() == json.dumps({"command": "mrsan sweep --out results/a"}, indent=2)
    for name in ("a/odd.json", "results/eval/orca_x/cell.json", "a/plain.json"):
        assert (tmp_path / name).read_text() == files[name]
    assert mig.migrate(tmp_path, sorted(files), (old,))[0] == []  # idempotent


def test_the_migration_finds_nothing_left_in_this_checkout():
    if not (ROOT / ".git").exists():
        pytest.skip("not a git checkout")
    done = subprocess.run([sys.executable, str(ROOT / "scripts" / "relativize_paths.py"), "--check", "results"],
                          cwd=ROOT, capture_output=True, text=True, timeout=300, env=dict(os.environ))
    assert done.returncode == 0 and "would rewrite 0 file(s)" in done.stdout, done.stdout + done.stderr
