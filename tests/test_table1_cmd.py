"""``mrsan table1``: configs from the repository wherever it runs, cells cached by what decides
them, stale folders never in the table, a user's own checkpoint via ``--checkpoint``."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pandas as pd

from mrsan import cli

ROOT = Path(__file__).resolve().parents[1]


def _table1(cwd, tmp_path, *extra):
    cmd = [sys.executable, "-m", "mrsan.cli", "table1", "--episodes", "2", "--workers", "1",
           "--checkpoints", str(tmp_path / "none"), "--eval-dir", str(tmp_path / "eval"),
           "--out", str(tmp_path / "t" / "table1"), *extra]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=600, cwd=cwd)
    assert done.returncode == 0, done.stderr[-3000:]
    return done.stdout


def test_table1_from_anywhere_caches_cells_and_takes_a_users_checkpoint(tmp_path):
    (tmp_path / "none").mkdir()
    mine = tmp_path / "my_samarl.zip"
    shutil.copy(ROOT / "results" / "checkpoints" / "samarl_fov90_h10_r3.zip", mine)
    shutil.copy(ROOT / "results" / "checkpoints" / "samarl_fov90_h10_r3.json", mine.with_suffix(".json"))
    args = ("--methods", "orca,samarl", "--checkpoint", f"samarl@fov90_h10_r3={mine}")
    out = _table1(tmp_path, tmp_path, *args)  # cwd outside the repository
    assert "samarl-srnn on fov90_h10_r3: no checkpoint" in out and "samarl on fov90_h10_r5: no checkpoint" in out
    table = pd.read_csv(tmp_path / "t" / "table1.csv")
    evaluated = set(table.loc[table["status"] == "evaluated", "method"] + "_" + table.loc[table["status"] == "evaluated", "config"])
    assert {"orca_fov90_h10_r3", "orca_fov360_h10_r5", "samarl_fov90_h10_r3"} <= evaluated
    cell = json.loads((tmp_path / "eval" / "samarl_fov90_h10_r3" / "cell.json").read_text())
    assert cell["episodes"] == 2 and len(cell["checkpoint_sha256"]) == 64 and cell["code"]
    first = (tmp_path / "t" / "table1.md").read_text()

    again = _table1(tmp_path, tmp_path, *args)  # nothing changed: nothing is evaluated
    assert again.count("cached") == 4 and "mrsan eval" not in again
    assert (tmp_path / "t" / "table1.md").read_text() == first
    fresh = _table1(tmp_path, tmp_path, "--fresh", *args[2:], "--methods", "orca")  # the cache can be ignored
    assert "orca on fov90_h10_r3: cached" not in fresh and "samarl on fov90_h10_r3: cached" in fresh

    # another checkpoint for that cell: its old folder is stale and stays out of the table
    mine.write_bytes(mine.read_bytes() + b"\0")
    stale = _table1(tmp_path, tmp_path, "--methods", "orca", "--checkpoint", f"samarl@fov90_h10_r3={mine}")
    assert "samarl on fov90_h10_r3:" in stale and "is stale" in stale
    table = pd.read_csv(tmp_path / "t" / "table1.csv")
    assert not ((table["method"] == "samarl") & (table["status"] == "evaluated")).any()


def test_table1_writes_the_v2_table_beside_the_strict_one_from_the_v2_checkpoints(tmp_path, capsys):
    """Learned v2 checkpoints in <checkpoints>/v2/: their rows evaluated into <eval>/v2/, the
    non-learned rows shared with the strict table (not evaluated again), the strict table unchanged."""
    ck = tmp_path / "ck"
    ck.mkdir()
    args = ("--methods", "orca,samarl", "--checkpoints", str(ck))
    _table1(tmp_path, tmp_path, *args)
    strict = (tmp_path / "t" / "table1.md").read_text()
    assert not (tmp_path / "t" / "table1_v2.md").exists()  # no v2 checkpoints: no v2 table
    (ck / "v2").mkdir()
    for suffix in (".zip", ".json"):
        shutil.copy(ROOT / "results" / "checkpoints" / f"samarl_fov90_h10_r3{suffix}", ck / "v2" / f"samarl_fov90_h10_r3{suffix}")
    out = _table1(tmp_path, tmp_path, *args)
    assert (tmp_path / "t" / "table1.md").read_text() == strict
    assert "samarl on fov90_h10_r5 (v2): no checkpoint" in out
    assert sorted(p.name for p in (tmp_path / "eval" / "v2").iterdir()) == ["samarl_fov90_h10_r3"]
    v2 = (tmp_path / "t" / "table1_v2.md").read_text()
    assert v2.startswith("# Table I v2: the learned rows on the 90° study's recipe\n\nThe learned rows")
    table = pd.read_csv(tmp_path / "t" / "table1_v2.csv")
    done = table[table["status"] == "evaluated"]
    assert set(done["method"] + "_" + done["config"]) == {"orca_fov90_h10_r3", "orca_fov90_h10_r5",
                                                           "orca_fov360_h10_r5", "orca-full_fov360_h10_r5",
                                                           "samarl_fov90_h10_r3"}
    assert set(done.loc[done["method"] == "orca", "folder"].map(lambda f: Path(f).parent.name)) == {"eval"}
    again = _table1(tmp_path, tmp_path, *args)
    assert again.count("(v2): no checkpoint") == 8 and again.count("(v2): cached") == 1
    # the same checkpoint bytes in the strict table: the v2 cell takes its episodes, not played again
    for suffix in (".zip", ".json"):
        shutil.copy(ck / "v2" / f"samarl_fov90_h10_r3{suffix}", ck / f"samarl_fov90_h10_r3{suffix}")
    shutil.rmtree(tmp_path / "eval" / "v2" / "samarl_fov90_h10_r3")
    out = _table1(tmp_path, tmp_path, *args)
    strict_cell, v2_cell = tmp_path / "eval" / "samarl_fov90_h10_r3", tmp_path / "eval" / "v2" / "samarl_fov90_h10_r3"
    assert f"samarl on fov90_h10_r3 (v2): same episodes as {strict_cell}" in out
    assert (v2_cell / "episodes.csv").read_bytes() == (strict_cell / "episodes.csv").read_bytes()
    assert json.loads((v2_cell / "run.json").read_text())["checkpoint"] == str(ck / "v2" / "samarl_fov90_h10_r3.zip")
    assert (tmp_path / "t" / "table1_v2.md").read_text() == v2
    assert _table1(tmp_path, tmp_path, *args).count("(v2): cached") == 1
    # such a copied cell is a row of its own for mrsan heldout (its own checkpoint file)
    assert cli.main(["heldout", str(v2_cell), "--episodes", "2", "--workers", "1", "--eval-dir",
                     str(tmp_path / "held"), "--out", str(tmp_path / "held" / "cmp")]) == 0
    held_run = json.loads((tmp_path / "held" / "v2-samarl_fov90_h10_r3" / "run.json").read_text())
    assert held_run["checkpoint"] == str(ck / "v2" / "samarl_fov90_h10_r3.zip")
    # a privileged row derived from its FOV row would repeat that row: refused, naming the row to pass
    assert cli.main(["heldout", str(tmp_path / "eval" / "orca-full_fov360_h10_r5"), "--workers", "1", "--eval-dir",
                     str(tmp_path / "held"), "--out", str(tmp_path / "held" / "cmp2")]) == 2
    assert "orca-full_fov360_h10_r5 is derived from" in capsys.readouterr().err


def test_table1_rejects_bad_checkpoint_overrides(tmp_path):
    for bad, msg in [("samarl", "expected METHOD[@CONFIG]=PATH"), ("orca=x", "takes no checkpoint"),
                     ("samarl@fov45=x", "unknown configuration 'fov45'"), ("samarl=/no/such", "does not exist")]:
        done = subprocess.run([sys.executable, "-m", "mrsan.cli", "table1", "--checkpoint", bad],
                              capture_output=True, text=True, timeout=120, cwd=tmp_path)
        assert done.returncode == 2 and msg in done.stderr and done.stderr.count("\n") == 1, done.stderr


def test_every_module_an_evaluation_runs_is_in_its_kinds_code_version(tmp_path):
    """``code_version(kind)`` hashes ``result_code(kind)`` only; that is sound only if ``mrsan eval``
    of each kind of method (ORCA, CADRL, transformer and SRNN checkpoints), each in a fresh
    interpreter, runs no other file of the package."""
    from mrsan.commands.table1 import method_kind
    from mrsan.run_info import ENTRY_POINTS, result_code

    ck = ROOT / "results" / "checkpoints"
    runs = [("orca", None), ("scripted", None), ("cadrl", ck / "cadrl_fov90_h10_r3.pt"),
            ("samarl", ck / "samarl_fov90_h10_r3.zip"),
            ("samarl-srnn", ck / "samarl_srnn_fov90_h10_r3.zip")]
    for i, (method, path) in enumerate(runs):
        args = ["eval", "--method", method, "--config", str(ROOT / "configs/env/fov90_h10_r3.yaml"),
                "--episodes", "1", "--workers", "1", "--out", str(tmp_path / str(i))]
        args += ["--checkpoint", str(path)] if path else []
        script = ["import sys", "from mrsan.cli import main", f"assert main({args!r}) == 0",
                  "print('\\n'.join(f.__file__ for m, f in list(sys.modules.items()) "
                  "if m.startswith(('mrsan', 'baselines')) and getattr(f, '__file__', None)))"]
        done = subprocess.run([sys.executable, "-c", "\n".join(script)], capture_output=True, text=True,
                              timeout=600, cwd=ROOT)
        assert done.returncode == 0, done.stderr[-3000:]
        loaded = {Path(f).resolve().relative_to(ROOT).as_posix() for f in done.stdout.split("\n") if f.endswith(".py")}
        assert "mrsan/env/world.py" in loaded
        kind = method_kind(method)
        unhashed = sorted(f for f in loaded if not f.startswith(result_code(kind) + ENTRY_POINTS))
        assert not unhashed, f"{method}: evaluation runs modules its code_version({kind!r}) does not hash: {unhashed}"


def test_every_shipped_seed_of_a_cell_is_found_and_knows_its_training_seed(tmp_path):
    from mrsan.commands.table1 import shipped_seeds
    from mrsan.eval.budget import training_seed

    for name in ("samarl_fov90_h10_r3.zip", "samarl_fov90_h10_r3_s2.zip", "samarl_fov90_h10_r3_s10.zip",
                 "samarl_fov90_h10_r3_s1.pt", "samarl_fov90_h10_r3_sx.zip", "samarl_fov90_h10_r5_s1.zip"):
        (tmp_path / name).write_bytes(b"x")
    (tmp_path / "samarl_fov90_h10_r3.json").write_text(json.dumps({"seed": 7}))
    found = shipped_seeds(tmp_path, "samarl", "fov90_h10_r3")
    assert [(suffix, p.name) for suffix, p in found] == [
        ("", "samarl_fov90_h10_r3.zip"), ("_s1", "samarl_fov90_h10_r3_s1.pt"), ("_s2", "samarl_fov90_h10_r3_s2.zip"),
        ("_s10", "samarl_fov90_h10_r3_s10.zip")]
    assert [training_seed(str(p)) for _, p in found] == [7, 1, 2, 10]  # metadata first, then the file name
    run = tmp_path / "run"
    (run / "final").mkdir(parents=True)
    (run / "config.yaml").write_text("train:\n  seed: 3\n")
    (run / "final" / "policy.zip").write_bytes(b"x")
    assert training_seed(str(run)) == 3 and training_seed(str(run / "final" / "policy.zip")) == 3
    assert training_seed(None) is None


def test_full_perception_at_360_degrees_plays_the_fov_rows_episodes(tmp_path):
    """Why `mrsan table1` derives orca-full / cadrl-full at 360° from the FOV row: same episodes."""
    from mrsan.cli import main

    for method in ("orca", "orca-full"):
        assert main(["eval", "--method", method, "--config", str(ROOT / "configs/env/fov360_h10_r5.yaml"),
                     "--episodes", "4", "--workers", "1", "--out", str(tmp_path / method)]) == 0
    fov, full = (pd.read_csv(tmp_path / m / "episodes.csv").drop(columns="method") for m in ("orca", "orca-full"))
    pd.testing.assert_frame_equal(fov, full)
