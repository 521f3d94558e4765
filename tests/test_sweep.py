"""``mrsan sweep``: a tiny grid (2 methods × 1 configuration × 2 seeds) on both backends gives the
same table; a driver killed with SIGKILL loses nothing and a rerun finishes only what is left.
The Ray backend starts a local Ray instance (this machine's CPUs, 2 on CI) inside the test."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from mrsan.sweep.grid import expand, load_grid
from mrsan.typed_config import ConfigError

TINY = {"env": {"num_robots": 2, "num_humans": 2, "fov_deg": 360, "time_limit": 5.0},
        "train": {"env_steps": 200, "num_copies": 2, "eval_every_env_steps": 200, "eval_episodes": 2,
                  "checkpoint_minutes": 1e6},
        "ppo": {"n_steps": 8, "minibatches": 2, "n_epochs": 1}}


def tiny_grid(root: Path, **extra) -> Path:
    (root / "configs").mkdir(parents=True)
    (root / "pyproject.toml").write_text("")  # marks the grid's repository root
    for method, critic in (("samarl", True), ("samarl-ppo", False)):
        exp = dict(TINY, name=f"{method}_tiny", method=method, model={"extractor": "mlp", "centralized_critic": critic})
        (root / "configs" / f"{method.replace('-', '_')}_tiny.yaml").write_text(yaml.safe_dump(exp))
    grid = {"name": "tiny", "methods": ["samarl", "samarl-ppo"], "configs": ["tiny"], "seeds": [0, 1],
            "eval_episodes": 3, **extra}
    (root / "grid.yaml").write_text(yaml.safe_dump(grid))
    return root / "grid.yaml"


def test_grid_cells_are_seed_major_and_bad_grids_say_what_is_wrong(tmp_path):
    path = tiny_grid(tmp_path, grid={"ppo.minibatches": [1, 2]})
    cells = expand(load_grid(path), path)
    assert [c.name for c in cells][:4] == ["samarl_tiny_minibatches-1_s0", "samarl_tiny_minibatches-2_s0",
                                           "samarl-ppo_tiny_minibatches-1_s0", "samarl-ppo_tiny_minibatches-2_s0"]
    assert {c.seed for c in cells[:4]} == {0} and len(cells) == 8
    assert cells[1].overrides == {"ppo": {"minibatches": 2}} and cells[1].group == "samarl (ppo.minibatches=2)"
    bad = [({"method": ["x"]}, "method: unknown key; did you mean methods"), ({"grid": {"minibatches": [1]}}, "must be SECTION.KEY"),
           ({"grid": {"ppo.minibatches": 4}}, "non-empty list"), ({"seeds": []}, "at least one"),
           ({"configs": ["nope"]}, "samarl_nope.yaml, which does not exist")]
    for i, (change, message) in enumerate(bad):
        p = tiny_grid(tmp_path / str(i), **change)
        with pytest.raises(ConfigError, match=message):
            expand(load_grid(p), p)


def test_a_bad_override_fails_before_anything_runs(tmp_path):
    grid = tiny_grid(tmp_path, set={"ppo.minibatch": 4})
    done = subprocess.run([sys.executable, "-m", "mrsan.cli", "sweep", str(grid), "--out", str(tmp_path / "s")],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2 and "ppo.minibatch: unknown key" in done.stderr and "Traceback" not in done.stderr
    assert not list((tmp_path / "s").glob("*/train"))


def _sweep_killed_then_rerun(root: Path, backend: str) -> Path:
    """Start the sweep (one method, two seeds), SIGKILL its driver as soon as the first cell is
    done, rerun it to the end."""
    grid, out = tiny_grid(root, methods=["samarl"]), root / "sweep"
    cmd = [sys.executable, "-m", "mrsan.cli", "sweep", str(grid), "--out", str(out), "--backend", backend,
           "--max-parallel", "1"]
    driver = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.time() + 300
        while not list(out.glob("*/done.json")):
            assert driver.poll() is None and time.time() < deadline, "the sweep ended or stalled before a cell was done"
            time.sleep(0.1)
        driver.send_signal(signal.SIGKILL)
        driver.wait()
        first = list(out.glob("*/done.json"))
        assert len(first) == 1
        stamp = first[0].stat().st_mtime_ns
        time.sleep(2.0)  # the in-flight cell's processes die with the driver (SIGTERM via PR_SET_PDEATHSIG)
        for lock in out.glob("*/lock"):
            pid = int(lock.read_text().split()[0])
            with pytest.raises(ProcessLookupError):
                os.kill(pid, 0)
    finally:
        try:
            os.killpg(driver.pid, signal.SIGKILL)  # whatever a local Ray instance left behind
        except ProcessLookupError:
            pass
    again = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert again.returncode == 0, again.stdout[-2000:] + again.stderr[-2000:]
    assert "1 done, 0 running, 0 failed, 1 pending" in again.stdout  # the finished cell is not redone
    assert first[0].stat().st_mtime_ns == stamp
    assert len(list(out.glob("*/done.json"))) == 2
    for run in out.glob("*/train/run.json"):  # every run trained once, in one segment
        assert len(json.loads(run.read_text())["segments"]) == 1, run
    return out


@pytest.mark.slow
def test_both_backends_survive_a_killed_driver_and_give_the_same_table(tmp_path):
    tables = {}
    for backend in ("local", "ray"):
        out = _sweep_killed_then_rerun(tmp_path / backend, backend)
        done = subprocess.run([sys.executable, "-m", "mrsan.cli", "table", str(out)], capture_output=True,
                              text=True, timeout=120)
        assert done.returncode == 0, done.stderr
        tables[backend] = (out / "table.md").read_text()
    assert tables["local"] == tables["ray"]
    curves = subprocess.run([sys.executable, "-m", "mrsan.cli", "plot", "curves", str(out), "--out",
                             str(out / "curves.png")], capture_output=True, text=True, timeout=120)
    assert curves.returncode == 0 and (out / "curves.png").stat().st_size > 10_000, curves.stderr
    rows = [line for line in tables["local"].splitlines() if line.startswith("| SAMARL")]
    assert len(rows) == 1 + 2 and "(2)" in rows[0]  # one row of 2 seeds, two raw rows


def test_ray_backend_without_ray_says_how_to_install_it(tmp_path, monkeypatch):
    from mrsan.sweep.backends import run_ray

    monkeypatch.setitem(sys.modules, "ray", None)
    with pytest.raises(ValueError, match=r"pip install 'mrsan\[ray\]'"):
        run_ray([], tmp_path, address=None, max_parallel=None, retries=0, ship=None, report=lambda *a: None)


def test_a_cell_whose_process_dies_is_retried_and_finishes(tmp_path):
    """SIGKILL the cell's own process mid-run (the driver lives on): the local pool retries it."""
    import threading

    from mrsan.sweep.run import run_sweep

    grid = tiny_grid(tmp_path, methods=["samarl"], seeds=[0])
    lock = tmp_path / "s" / "samarl_tiny_s0" / "lock"
    killed = []

    def kill_first_attempt():
        deadline = time.time() + 120
        while time.time() < deadline and not killed:
            try:
                pid = int(lock.read_text().split()[0])
            except (OSError, ValueError, IndexError):
                time.sleep(0.05)
                continue
            time.sleep(1.0)  # let it get into training
            os.kill(pid, signal.SIGKILL)
            killed.append(pid)

    killer = threading.Thread(target=kill_first_attempt)
    killer.start()
    outcome = run_sweep(grid, out=tmp_path / "s", live=False, retries=1)
    killer.join()
    assert killed and outcome == {"samarl_tiny_s0": "done"}
    log = (tmp_path / "s" / "samarl_tiny_s0" / "cell.log").read_text()
    assert log.count("$ ") == 2  # two attempts, the second one finished


def test_a_learned_cell_evaluates_and_ships_the_policy_the_grid_names(tmp_path):
    from mrsan.sweep.cell import CellFailed, _checkpoint, cell_args, run_cell

    policy = "best"

    grid = tiny_grid(tmp_path, methods=["samarl"], seeds=[0], policy=policy,
                     set={"train.env_steps": 400})
    cell = expand(load_grid(grid), grid)[0]
    folder = tmp_path / "s" / cell.name
    done = run_cell(cell_args(cell), str(folder), ship=str(tmp_path / "ship"))
    chosen = folder / "train" / policy
    assert done["policy"] == policy
    assert done["policy_env_steps"] == json.loads((chosen / "policy.json").read_text())["env_steps"]
    assert (tmp_path / "ship" / "samarl_tiny.zip").read_bytes() == (chosen / "policy.zip").read_bytes()
    evaluated = json.loads((folder / "eval" / "run.json").read_text())  # the evaluation read that policy
    assert evaluated["checkpoint"] == str(chosen / "policy.zip") and evaluated["training_seed"] == 0
    assert evaluated["training_budget"]["env_steps"] == done["policy_env_steps"]
    last = json.loads((folder / "eval_last" / "run.json").read_text())  # and the last policy beside it
    assert last["checkpoint"] == str(folder / "train" / "final" / "policy.zip")
    assert last["suite"] == evaluated["suite"]
    assert _checkpoint(folder / "train", "final") == folder / "train" / "final" / "policy.zip"  # `policy: final`
    # a run without best/ (keep_best off) is refused with what to do
    grid = tiny_grid(tmp_path / "off", methods=["samarl"], seeds=[0],
                     set={"train.env_steps": 200, "train.keep_best": False})
    cell = expand(load_grid(grid), grid)[0]
    with pytest.raises(CellFailed, match="no best/policy.zip"):
        run_cell(cell_args(cell), str(tmp_path / "off" / "s" / cell.name))
    trained = tmp_path / "off" / "s" / cell.name / "train"
    assert (trained / "final" / "policy.zip").exists() and not (trained / "best").exists()


def test_an_interrupted_or_failed_cell_says_so_in_one_line(tmp_path, monkeypatch, capsys):
    import mrsan.cli
    from mrsan.sweep.cell import INTERRUPTED, main, prepare

    grid = tiny_grid(tmp_path, methods=["samarl"], seeds=[0])
    cell = expand(load_grid(grid), grid)[0]
    folder = tmp_path / "s" / cell.name
    prepare(cell, folder)
    monkeypatch.setattr(mrsan.cli, "main", lambda argv: INTERRUPTED)  # `mrsan train` interrupted
    assert main([str(folder)]) == INTERRUPTED
    assert "interrupted; everything written so far is kept" in capsys.readouterr().err
    assert not (folder / "done.json").exists() and not (folder / "lock").exists()
    # a cell that cannot start fails with one line, no traceback (the child process's stderr is cell.log)
    folder.joinpath("cell.json").write_text(folder.joinpath("cell.json").read_text().replace(
        '"init_from": null', '"init_from": "missing_s0"'))
    run = subprocess.run([sys.executable, "-m", "mrsan.sweep.cell", str(folder)], capture_output=True, text=True,
                         timeout=120)
    assert run.returncode == 1 and "Traceback" not in run.stderr, run.stderr
    assert run.stderr.strip().splitlines()[-1].startswith("cell failed: ") and "missing_s0" in run.stderr


CADRL_TINY = {"env": {"num_robots": 2, "num_humans": 2, "fov_deg": 360, "time_limit": 5.0, "action_mode": "direct"},
              "cadrl": {"il_episodes": 2, "il_epochs": 1, "rl_episodes": 3, "train_batches": 2, "batch_size": 8,
                        "log_interval": 1, "epsilon_decay": 2, "capacity": 500, "validation_interval": 2,
                        "validation_episodes": 2}}


def test_a_cadrl_cell_runs_through_the_same_run_folder_as_a_learned_one(tmp_path):
    """No CADRL branch in the sweep: its cell trains, evaluates and ships the run folder's best/policy.pt
    (and policy.json) as a learned cell does its best/policy.zip; the report reads it alike; a
    curriculum does not apply (its trainer takes no warm start)."""
    from mrsan.sweep.cell import CellFailed, _checkpoint, cell_args, env_steps_done, run_cell
    from mrsan.sweep.report import cell_row

    grid = tiny_grid(tmp_path, methods=["samarl", "cadrl"], seeds=[0], configs=["tiny", "tiny3"],
                     curriculum={"tiny3": "tiny"})
    for config in ("tiny", "tiny3"):
        exp = dict(CADRL_TINY, name=f"cadrl_{config}", method="cadrl")
        (tmp_path / "configs" / f"cadrl_{config}.yaml").write_text(yaml.safe_dump(exp))
        exp = dict(TINY, name=f"samarl_{config}", method="samarl", model={"extractor": "mlp"})
        (tmp_path / "configs" / f"samarl_{config}.yaml").write_text(yaml.safe_dump(exp))
    cells = {c.name: c for c in expand(load_grid(grid), grid)}
    assert cells["samarl_tiny3_s0"].init_from == "samarl_tiny_s0" and cells["cadrl_tiny3_s0"].init_from is None
    cell = cells["cadrl_tiny_s0"]
    folder = tmp_path / "s" / cell.name
    done = run_cell(cell_args(cell), str(folder), ship=str(tmp_path / "ship"))
    train = folder / "train"
    for name in ("run.json", "config.yaml", "curve.csv", "checkpoints/last.pt", "checkpoints/last_state.json",
                 "best/policy.pt", "best/policy.json", "final/policy.pt", "final/policy.json"):
        assert (train / name).is_file(), name
    best = json.loads((train / "best" / "policy.json").read_text())
    assert done["policy"] == "best" and done["policy_env_steps"] == best["env_steps"] > 0
    assert done["env_steps"] == env_steps_done(folder) == json.loads((train / "run.json").read_text())["env_steps"]
    assert (tmp_path / "ship" / "cadrl_tiny.pt").read_bytes() == (train / "best" / "policy.pt").read_bytes()
    assert json.loads((tmp_path / "ship" / "cadrl_tiny.json").read_text()) == best
    evaluated = json.loads((folder / "eval" / "run.json").read_text())
    assert evaluated["checkpoint"] == str(train / "best" / "policy.pt") and evaluated["training_seed"] == 0
    assert evaluated["training_budget"]["env_steps"] == done["policy_env_steps"]
    row = cell_row(cell.name, {"method": "cadrl", "config": "tiny", "seed": 0}, folder)
    assert (row["state"], row["evaluated_point"], row["segments"]) == (
        "done", f"best: {best['env_steps']:.3g} env steps", 1)
    assert row["train_wall_min"] is not None
    assert _checkpoint(train, "final") == train / "final" / "policy.pt"
    (train / "best" / "policy.pt").unlink()
    with pytest.raises(CellFailed, match=r"no best/policy.zip or policy.pt .*cadrl\.validation_interval"):
        _checkpoint(train, "best")


def test_a_curriculum_cell_waits_for_its_source_and_starts_from_its_evaluated_policy(tmp_path):
    from mrsan.sweep.run import run_sweep

    grid = tiny_grid(tmp_path, methods=["samarl"], seeds=[0], configs=["tiny3", "tiny"],
                     curriculum={"tiny3": "tiny"}, curriculum_set={"ppo.critic_warmup_env_steps": 100})
    small = {"extractor": "st_transformer", "extractor_kwargs": {"d_model": 8, "features_dim": 16}}
    for config, robots in (("tiny", 2), ("tiny3", 3)):
        exp = dict(TINY, name=f"samarl_{config}", method="samarl", model=small,
                   env=dict(TINY["env"], num_robots=robots))
        (tmp_path / "configs" / f"samarl_{config}.yaml").write_text(yaml.safe_dump(exp))
    assert [c.name for c in expand(load_grid(grid), grid)] == ["samarl_tiny_s0", "samarl_tiny3_s0"]
    outcome = run_sweep(grid, out=tmp_path / "s", live=False, max_parallel=2)
    assert outcome == {"samarl_tiny_s0": "done", "samarl_tiny3_s0": "done"}
    source, target = tmp_path / "s" / "samarl_tiny_s0", tmp_path / "s" / "samarl_tiny3_s0"
    started = json.loads((target / "train" / "run.json").read_text())["init_actor_from"]
    assert started["source"] == str((source / "train" / "best").resolve())
    assert started["source_env"]["num_robots"] == 2
    assert json.loads((source / "train" / "run.json").read_text())["segments"][-1]["start_env_steps"] == 0
    experiments = {c: yaml.safe_load((tmp_path / "s" / f"samarl_{c}_s0" / "experiment.yaml").read_text())
                   for c in ("tiny", "tiny3")}
    assert experiments["tiny3"]["ppo"]["critic_warmup_env_steps"] == 100
    assert "critic_warmup_env_steps" not in experiments["tiny"]["ppo"]
    assert "init_actor_from" not in experiments["tiny"]["train"]
    # the target started only once its source was done
    assert (source / "done.json").stat().st_mtime < (target / "train" / "config.yaml").stat().st_mtime


def test_a_curriculum_naming_an_unknown_source_or_a_cycle_is_refused(tmp_path):
    grid = tiny_grid(tmp_path, methods=["samarl"], curriculum={"tiny": "elsewhere"})
    with pytest.raises(ConfigError, match="curriculum: source 'elsewhere' is not one of configs"):
        load_grid(grid)
    raw = yaml.safe_load(grid.read_text()) | {"configs": ["a", "b", "c"], "curriculum": {"a": "b", "b": "c", "c": "a"}}
    grid.write_text(yaml.safe_dump(raw))
    with pytest.raises(ConfigError, match="curriculum: a -> b -> c -> a is a cycle"):
        load_grid(grid)
    for budgets, message in (({"nope": 10}, "budgets: configuration 'nope' is not one of configs"),
                             ({"a": 0}, "budgets: a=0 must be an integer >= 1")):
        grid.write_text(yaml.safe_dump(raw | {"curriculum": {}, "budgets": budgets}))
        with pytest.raises(ConfigError, match=message):
            load_grid(grid)


def test_a_curriculum_chain_runs_source_by_source_with_each_configuration_its_own_budget(tmp_path):
    grid = tiny_grid(tmp_path, methods=["samarl"], seeds=[0, 1], configs=["c", "b", "a"],
                     curriculum={"c": "b", "b": "a"}, env_steps=300, budgets={"a": 100})
    for config in ("a", "b", "c"):
        exp = dict(TINY, name=f"samarl_{config}", method="samarl", model={"extractor": "mlp"})
        (tmp_path / "configs" / f"samarl_{config}.yaml").write_text(yaml.safe_dump(exp))
    cells = expand(load_grid(grid), grid)
    assert [c.name for c in cells] == ["samarl_a_s0", "samarl_b_s0", "samarl_c_s0",
                                       "samarl_a_s1", "samarl_b_s1", "samarl_c_s1"]
    assert [c.init_from for c in cells[:3]] == [None, "samarl_a_s0", "samarl_b_s0"]
    assert [c.env_steps for c in cells[:3]] == [100, 300, 300]


def test_pop_ready_holds_a_curriculum_cell_only_while_its_source_may_still_finish(tmp_path):
    from dataclasses import replace

    from mrsan.sweep.cell import pop_ready

    grid = tiny_grid(tmp_path, methods=["samarl"], seeds=[0])
    base = expand(load_grid(grid), grid)[0]
    source, target = replace(base, name="src"), replace(base, name="dst", init_from="src")
    pending = [target, source]
    assert pop_ready(pending, tmp_path, running=set()) is source  # the source goes first
    assert pop_ready(pending, tmp_path, running={"src"}) is None  # held while the source runs
    (tmp_path / "src").mkdir()
    (tmp_path / "src" / "lock").write_text(f"{os.getpid()} {__import__('socket').gethostname()}\n")
    assert pop_ready(pending, tmp_path, running=set()) is None  # held while another live process runs it
    (tmp_path / "src" / "lock").unlink()
    assert pop_ready(pending, tmp_path, running=set()) is target  # source gone (failed): it runs and says so


def test_curves_of_a_sweep_leave_out_cells_still_training(tmp_path):
    from mrsan.commands.plot import curve_rows

    cells = {f"samarl_tiny_s{k}": {"method": "samarl", "config": "tiny", "seed": k, "group": "samarl"} for k in (0, 1)}
    (tmp_path / "sweep.json").write_text(json.dumps({"name": "tiny", "cells": cells}))
    for name in cells:
        (tmp_path / name / "train").mkdir(parents=True)
        (tmp_path / name / "train" / "curve.csv").write_text("env_steps,success_rate\n0,0.0\n100,0.5\n")
    (tmp_path / "samarl_tiny_s0" / "done.json").write_text(json.dumps({"name": "samarl_tiny_s0"}))
    (tmp_path / "samarl_tiny_s0" / "eval").mkdir()
    (tmp_path / "samarl_tiny_s0" / "eval" / "summary.json").write_text("{}")
    assert curve_rows([str(tmp_path)]) == {"tiny": [f"samarl={tmp_path / 'samarl_tiny_s0' / 'train'}"]}


def test_methods_and_configs_run_only_that_part_of_the_grid_and_bad_names_say_what_is_allowed(tmp_path):
    from mrsan.sweep.grid import narrow

    path = tiny_grid(tmp_path)
    grid = load_grid(path)
    assert [c.name for c in expand(narrow(grid, methods=["samarl-ppo"], seeds=[1]), path)] == ["samarl-ppo_tiny_s1"]
    assert narrow(grid, methods=["samarl-ppo", "samarl"]).methods == ("samarl", "samarl-ppo")  # the file's order
    assert narrow(grid, configs=["tiny"]) == grid
    with pytest.raises(ConfigError, match=r"--methods cadrl: cadrl not in the grid file's methods \(choose from samarl, samarl-ppo\)"):
        narrow(grid, methods=["cadrl"])
    done = subprocess.run([sys.executable, "-m", "mrsan.cli", "sweep", str(path), "--configs", "tiny,big",
                           "--out", str(tmp_path / "s")], capture_output=True, text=True, timeout=120)
    assert done.returncode == 2 and "--configs tiny,big: big not in the grid file's configs" in done.stderr
    assert "Traceback" not in done.stderr and not (tmp_path / "s").exists()


def _fake_done(folder: Path) -> None:
    """Mark a prepared cell done without training it (what the sweep reads to skip it)."""
    (folder / "eval").mkdir(parents=True, exist_ok=True)
    (folder / "eval" / "summary.json").write_text(json.dumps({"metrics": {"success_rate": {"value": 0.5}}}))
    (folder / "done.json").write_text(json.dumps({"name": folder.name, "success_rate": 0.5}))


def test_a_done_cell_trained_with_other_settings_is_refused_then_set_aside_and_retrained(tmp_path):
    from mrsan.sweep.cell import prepare, stale_keys
    from mrsan.sweep.run import run_sweep

    grid = tiny_grid(tmp_path, methods=["samarl"], seeds=[0])
    cell = expand(load_grid(grid), grid)[0]
    folder = tmp_path / "s" / cell.name
    prepare(cell, folder)
    _fake_done(folder)
    assert stale_keys(cell, folder) == []
    trained_with = (folder / "experiment.yaml").read_text()
    config = tmp_path / "configs" / "samarl_tiny.yaml"  # the experiment file is edited after the cell ran
    config.write_text(config.read_text().replace("n_epochs: 1", "n_epochs: 2"))
    cell = expand(load_grid(grid), grid)[0]
    assert stale_keys(cell, folder) == ["ppo.n_epochs: 1 -> 2"]
    cmd = [sys.executable, "-m", "mrsan.cli", "sweep", str(grid), "--out", str(tmp_path / "s")]
    refused = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert refused.returncode == 2 and "Traceback" not in refused.stderr, refused.stderr
    assert "samarl_tiny_s0: ppo.n_epochs: 1 -> 2" in refused.stderr and "--retrain-stale" in refused.stderr
    assert (folder / "experiment.yaml").read_text() == trained_with  # the done cell's record is untouched
    outcome = run_sweep(grid, out=tmp_path / "s", live=False, retrain_stale=True)
    assert outcome == {cell.name: "done"}
    aside = list((tmp_path / "s").glob(f"{cell.name}.stale-*"))
    assert len(aside) == 1 and (aside[0] / "experiment.yaml").read_text() == trained_with  # kept, not deleted
    assert yaml.safe_load((folder / "experiment.yaml").read_text())["ppo"]["n_epochs"] == 2
    assert stale_keys(cell, folder) == []


def test_a_curriculum_cell_in_another_clone_is_not_stale(tmp_path):
    """The source policy's absolute path differs between clones; only its sweep-relative part counts."""
    from mrsan.sweep.cell import prepare, stale_keys

    grid = tiny_grid(tmp_path, methods=["samarl"], seeds=[0], configs=["tiny3", "tiny"], curriculum={"tiny3": "tiny"})
    (tmp_path / "configs" / "samarl_tiny3.yaml").write_text((tmp_path / "configs" / "samarl_tiny.yaml").read_text())
    source, target = expand(load_grid(grid), grid)
    for cell in (source, target):
        prepare(cell, tmp_path / "s" / cell.name)
        _fake_done(tmp_path / "s" / cell.name)
    text = (tmp_path / "s" / target.name / "experiment.yaml").read_text()
    assert str(tmp_path / "s" / source.name / "train") in text
    (tmp_path / "s" / target.name / "experiment.yaml").write_text(text.replace(str(tmp_path), "/elsewhere/clone"))
    assert stale_keys(target, tmp_path / "s" / target.name) == []


def test_a_cell_another_live_process_holds_is_left_to_it_not_failed(tmp_path):
    from mrsan.sweep.backends import _settle
    from mrsan.sweep.cell import CellBusy, cell_args, prepare, run_cell

    grid = tiny_grid(tmp_path, methods=["samarl"], seeds=[0])
    cell = expand(load_grid(grid), grid)[0]
    folder = tmp_path / "s" / cell.name
    prepare(cell, folder)
    (folder / "lock").write_text(f"{os.getpid()} {__import__('socket').gethostname()}\n")  # a live holder
    with pytest.raises(CellBusy, match="being run by"):  # locked while this sweep was already running
        run_cell(cell_args(cell), str(folder))
    outcome, seen = {}, []
    state = _settle(cell, lambda: run_cell(cell_args(cell), str(folder)), True, outcome,
                    lambda name, st, info: seen.append(st))
    assert state == "elsewhere" and outcome == {cell.name: "elsewhere"} and seen == ["elsewhere"]  # not retried
    # locked before the sweep starts: left to its holder, and the sweep exits 0 saying so
    done = subprocess.run([sys.executable, "-m", "mrsan.cli", "sweep", str(grid), "--out", str(tmp_path / "s")],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert f"running in another process: {cell.name} (rerun once it ends)" in done.stdout
    assert not (folder / "train").exists()


def test_the_files_budget_is_not_compared_where_the_grid_sets_the_budget(tmp_path):
    """A grid's env_steps goes to `mrsan train --env-steps`, so a config that stops naming a budget
    of its own (the column configs dropped train.env_steps: 1e7) leaves its done cells current."""
    from mrsan.sweep.cell import prepare, stale_keys

    for env_steps, stale in ((200, []), (None, ["train.env_steps: 200 -> '(unset)'"])):
        root = tmp_path / str(env_steps)
        grid = tiny_grid(root, methods=["samarl"], seeds=[0], **({"env_steps": env_steps} if env_steps else {}))
        cell = expand(load_grid(grid), grid)[0]
        folder = root / "s" / cell.name
        prepare(cell, folder)
        _fake_done(folder)
        config = root / "configs" / "samarl_tiny.yaml"
        data = yaml.safe_load(config.read_text())
        del data["train"]["env_steps"]
        config.write_text(yaml.safe_dump(data))
        assert stale_keys(expand(load_grid(grid), grid)[0], folder) == stale


def test_method_and_config_set_give_their_cells_their_keys_under_the_curriculum_and_the_grid(tmp_path):
    grid = tiny_grid(tmp_path, methods=["samarl", "samarl-ppo"], seeds=[0], configs=["tiny", "tiny3"],
                     set={"ppo.n_epochs": 2, "ppo.clip_range": 0.1, "ppo.gae_lambda": 0.9},
                     method_set={"samarl": {"ppo.gae_lambda": 0.8, "ppo.n_epochs": 4}},
                     config_set={"tiny3": {"ppo.n_epochs": 3, "ppo.ent_coef": 0.0, "ppo.critic_warmup_env_steps": 7}},
                     curriculum={"tiny3": "tiny"}, curriculum_set={"ppo.critic_warmup_env_steps": 100},
                     grid={"ppo.clip_range": [0.3]})
    for name in ("samarl_tiny3", "samarl_ppo_tiny", "samarl_ppo_tiny3"):
        (tmp_path / "configs" / f"{name}.yaml").write_text((tmp_path / "configs" / "samarl_tiny.yaml").read_text())
    cells = {(c.method, c.config): c for c in expand(load_grid(grid), grid)}
    assert cells["samarl-ppo", "tiny"].overrides == {"ppo": {"n_epochs": 2, "clip_range": 0.3, "gae_lambda": 0.9}}
    assert cells["samarl", "tiny"].overrides == {"ppo": {"n_epochs": 4, "clip_range": 0.3, "gae_lambda": 0.8}}
    assert cells["samarl", "tiny3"].overrides == {"ppo": {"n_epochs": 3, "clip_range": 0.3, "gae_lambda": 0.8,
                                                          "ent_coef": 0.0, "critic_warmup_env_steps": 100}}
    raw = yaml.safe_load(grid.read_text())
    for field_name, value, message in (
            ("config_set", {"nope": {"ppo.n_epochs": 1}}, r"config_set: configuration 'nope' is not one of configs \['tiny'"),
            ("config_set", {"tiny": {"n_epochs": 1}}, "config_set: tiny: key 'n_epochs' must be SECTION.KEY"),
            ("config_set", {"tiny": 3}, "config_set: tiny: must be a mapping"),
            ("method_set", {"cadrl": {"ppo.n_epochs": 1}}, r"method_set: method 'cadrl' is not one of methods \['samarl'"),
            ("method_set", {"samarl": {"epochs": 1}}, "method_set: samarl: key 'epochs' must be SECTION.KEY")):
        grid.write_text(yaml.safe_dump(raw | {field_name: value}))
        with pytest.raises(ConfigError, match=message):
            load_grid(grid)


def test_a_reused_configuration_takes_the_other_grids_done_training_and_evaluates_it_here(tmp_path):
    from mrsan.sweep.report import runs_report
    from mrsan.sweep.run import run_sweep

    source = tiny_grid(tmp_path, methods=["samarl"], seeds=[0])
    assert run_sweep(source, out=tmp_path / "a", live=False) == {"samarl_tiny_s0": "done"}
    trained = tmp_path / "a" / "samarl_tiny_s0"
    # the second grid sets 2 epochs for every cell: its reused cells keep the source grid's 1
    raw = {"name": "second", "methods": ["samarl"], "configs": ["tiny"], "seeds": [0], "eval_episodes": 4,
           "policy": "best", "set": {"ppo.n_epochs": 2}, "ship": "shipped",
           "reuse": {"tiny": {"grid": "grid.yaml", "runs": "a"}}}
    second = tmp_path / "second.yaml"
    second.write_text(yaml.safe_dump(raw))
    (cell,) = expand(load_grid(second), second)
    assert cell.overrides == {} and cell.eval_episodes == 4 and Path(cell.reuse_from).name == "samarl_tiny_s0"
    assert run_sweep(second, out=tmp_path / "b", live=False) == {"samarl_tiny_s0": "done"}
    reused = tmp_path / "b" / "samarl_tiny_s0"
    for f in ("run.json", "curve.csv", "best/policy.zip", "final/policy.zip"):  # the same run, not retrained
        assert (reused / "train" / f).read_bytes() == (trained / "train" / f).read_bytes()
    assert yaml.safe_load((reused / "experiment.yaml").read_text())["ppo"]["n_epochs"] == 1
    done = json.loads((reused / "done.json").read_text())
    assert Path(done["reused_from"]).name == "samarl_tiny_s0"
    assert json.loads((reused / "eval" / "summary.json").read_text())["episodes"] == 4  # evaluated here
    assert (tmp_path / "shipped" / "samarl_tiny.zip").read_bytes() == (trained / "train" / "best" / "policy.zip").read_bytes()
    (row,) = runs_report(tmp_path / "b")
    assert row["state"] == "done" and Path(row["reused_from"]).name == "samarl_tiny_s0"
    # a source that is not done fails the cell with what to run; a bad reuse entry is a one-line error
    raw["seeds"] = [1]
    second.write_text(yaml.safe_dump(raw))
    assert run_sweep(second, out=tmp_path / "b", live=False, retries=0) == {"samarl_tiny_s1": "failed"}
    assert "which is not done" in (tmp_path / "b" / "samarl_tiny_s1" / "error.txt").read_text()
    for reuse, message in (({"nope": {"grid": "grid.yaml", "runs": "a"}}, "reuse: configuration 'nope' is not one of"),
                           ({"tiny": {"grid": "grid.yaml"}}, r"reuse: tiny: must be \{grid"),
                           ({"tiny": {"grid": "missing.yaml", "runs": "a"}}, "grid file missing.yaml does not exist")):
        second.write_text(yaml.safe_dump(raw | {"reuse": reuse}))
        with pytest.raises(ConfigError, match=message):
            expand(load_grid(second), second)
