"""One sweep cell on disk: its folder, its state, and running it (``mrsan train`` then ``mrsan eval``).

A cell's folder ``<sweep>/<cell>/`` holds everything about it, so the sweep's state lives on
disk and a killed driver loses nothing::

    cell.json         the cell (method, configuration, seed, overrides, budget; its paths, like every
                      path these files store, relative to the repository: mrsan.stored_paths)
    experiment.yaml   the resolved experiment file the trainer reads (a curriculum cell's names the
                      policy of its source cell in train.init_actor_from)
    train/            the ``mrsan train`` run folder, the same for every trainer (mrsan.run_folder: run.json,
                      curve.csv, checkpoints/, final/ and best/ with policy.zip or policy.pt and policy.json)
    eval/             the ``mrsan eval`` folder on the test suite (episodes.csv, summary.json)
    eval_last/        the same for the last policy, where the evaluated one is another (``policy: best``)
    done.json         written last, when the evaluation has finished: the cell is done
    lock              pid and host of the process running the cell (stale when that pid is gone)
    cell.log          the output of every attempt
    error.txt         the tail of the last failed attempt's output

:func:`run_cell` is what a backend calls; it is idempotent: training resumes from its last
checkpoint and a done cell returns at once. The work (``mrsan train``, then ``mrsan eval``,
in one interpreter: :func:`main`) runs in a child process that gets SIGTERM when its parent
dies (Linux ``PR_SET_PDEATHSIG``), so killing a driver or a Ray worker never leaves a
training process writing into a folder the next attempt uses.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any

from mrsan.cli import INTERRUPTED
from mrsan.stored_paths import resolve_stored, stored_path, strip_checkout
from mrsan.run_folder import POLICY_FILES, POLICY_META, RunFolder
from mrsan.run_info import write_json
from mrsan.sweep.grid import Cell, write_cell

DONE_FILE, CELL_FILE, LOCK_FILE, ERROR_FILE = "done.json", "cell.json", "lock", "error.txt"
LAST_EVAL = "eval_last"  # the last policy's evaluation, where the evaluated point is another


class CellFailed(RuntimeError):
    """A cell's train or eval command exited with an error (the message has its output's tail)."""


class CellBusy(RuntimeError):
    """The cell is being run by another live process (another sweep on the same folder): not a failure."""


def is_done(folder: Path) -> bool:
    return (folder / DONE_FILE).is_file() and (folder / "eval" / "summary.json").is_file()


def env_steps_done(folder: Path) -> int:
    """Environment steps trained so far (from the run's state file or its curve; 0 if none)."""
    best = 0
    run = RunFolder(folder / "train")
    try:
        best = int(json.loads(run.state.read_text()).get("env_steps", 0))
    except (OSError, ValueError, TypeError):
        pass
    try:
        lines = run.curve.read_text().strip().splitlines()
        col = lines[0].split(",").index("env_steps")
        best = max(best, int(float(lines[-1].split(",")[col])))
    except (OSError, IndexError, ValueError):
        pass
    return best


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def holder(folder: Path) -> str | None:
    """Who runs the cell now ('pid@host'), or None if nobody (no lock, or its process is gone)."""
    try:
        pid, host = (folder / LOCK_FILE).read_text().split()[:2]
    except (OSError, ValueError):
        return None
    if host == socket.gethostname() and not _pid_alive(int(pid)):
        return None
    return f"{pid}@{host}"


def die_with_parent() -> None:
    """Ask Linux to SIGTERM this process when its parent dies (a no-op elsewhere)."""
    try:
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def _run(cmd: list[str], log: Path) -> None:
    """Run ``cmd`` with its output appended to ``log`` (the checkout's prefix then removed from what
    it wrote, tracebacks included: the log names files relative to the repository)."""
    with open(log, "ab") as out:
        start = out.tell()
        out.write(f"\n$ {strip_checkout(' '.join(cmd))}\n".encode())
        out.flush()
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        proc = subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT, env=env,
                                preexec_fn=die_with_parent if sys.platform.startswith("linux") else None)
        try:
            code = proc.wait()
        except BaseException:
            proc.terminate()
            proc.wait()
            raise
        finally:
            out.flush()
            _strip_log(log, start)
    if code:
        tail = log.read_text(errors="replace")[-2000:]
        raise CellFailed(f"`{' '.join(cmd[2:])}` exited with {code}:\n{tail}")


def _strip_log(log: Path, start: int) -> None:
    """Remove the checkout's prefix from what was appended to ``log`` after byte ``start``."""
    with open(log, "r+b") as fh:
        fh.seek(start)
        tail = fh.read()
        clean = strip_checkout(tail.decode("utf-8", "surrogateescape")).encode("utf-8", "surrogateescape")
        if clean != tail:
            fh.seek(start)
            fh.write(clean)
            fh.truncate()


def source_policy(cell: Cell, folder: Path) -> Path | None:
    """Where the policy a curriculum cell starts from is (or will be): the source cell's
    evaluated policy, ``<sweep>/<source>/train/<best|final>`` (None for other cells)."""
    if not cell.init_from:
        return None
    source = folder.parent / cell.init_from
    policy = cell.policy
    if is_done(source):  # a source finished before `policy` existed evaluated its final policy
        policy = json.loads((source / DONE_FILE).read_text()).get("policy", "final")
    return source / "train" / policy


def _with_start(cell: Cell, folder: Path) -> Cell:
    """The cell with ``train.init_actor_from`` set to its curriculum source's policy (if any)."""
    start = source_policy(cell, folder)
    if start is None:
        return cell
    spelling = _start_spelling(stored_path(start.resolve()), folder)
    train = {**cell.overrides.get("train", {}), "init_actor_from": spelling}
    return replace(cell, overrides={**cell.overrides, "train": train})


def _start_spelling(start: str, folder: Path) -> str:
    """``start`` (the stored path of a curriculum cell's source policy), or the spelling the cell's
    unfinished training run already has for the same policy (an absolute path, written before
    paths were stored relative to the repository): ``mrsan train`` resumes a run only with the
    very settings it started with."""
    import yaml

    try:
        saved = (yaml.safe_load((folder / "train" / "config.yaml").read_text()) or {})["train"]["init_actor_from"]
    except (OSError, yaml.YAMLError, KeyError, TypeError):
        return start
    same = isinstance(saved, str) and resolve_stored(saved).resolve() == resolve_stored(start).resolve()
    return saved if same else start


def _flat(mapping: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in mapping.items():
        if isinstance(value, dict) and value:
            out.update(_flat(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def stale_keys(cell: Cell, folder: Path) -> list[str]:
    """What a done cell's experiment file says differently from the grid now (``[]``: it is current).

    A done cell trained with other settings (say a config file edited since) would otherwise be
    reported as the grid's result. The curriculum source is compared by the sweep-relative part of
    its path (``<source cell>/train/<policy>``), so a clone in another folder is not stale. A
    learned method's ``model`` keys are compared as the trainer reads them, completed from the
    method's architecture (:func:`mrsan.table1_definition.with_method_model`): a config file that
    stopped repeating its method's model keys trains the same run. A grid that sets the budget
    (``env_steps``) passes it on the command line, so the file's ``train.env_steps`` is not compared."""
    import yaml

    from mrsan.sweep.grid import cell_experiment
    from mrsan.table1_definition import method_model, with_method_model

    try:
        saved = yaml.safe_load((folder / "experiment.yaml").read_text()) or {}
    except (OSError, yaml.YAMLError):
        return ["experiment.yaml (missing or unreadable)"]
    now = cell_experiment(_with_start(cell, folder))

    def normal(exp: dict[str, Any]) -> dict[str, Any]:
        if method_model(exp.get("method")):
            exp = {**exp, "model": with_method_model(exp.get("method"), exp.get("model"))}
        flat = _flat(exp)
        if cell.env_steps is not None:  # the grid's budget is passed as --env-steps: the file's is unused
            flat.pop("train.env_steps", None)
        start = flat.get("train.init_actor_from")
        if start:
            flat["train.init_actor_from"] = "/".join(Path(str(start)).parts[-3:])
        return flat

    saved, now = normal(saved), normal(now)
    return [f"{k}: {saved.get(k, '(unset)')!r} -> {now.get(k, '(unset)')!r}"
            for k in sorted(set(saved) | set(now)) if saved.get(k) != now.get(k)]


def set_aside(folder: Path) -> Path:
    """Rename a cell folder ``<cell>.stale-<time>`` (nothing deleted), so that the cell runs anew."""
    aside = folder.with_name(f"{folder.name}.stale-{time.strftime('%Y%m%d-%H%M%S')}")
    folder.rename(aside)
    return aside


def prepare(cell: Cell, folder: Path) -> None:
    """Write the cell's description and experiment file (checked, so a bad override fails here)."""
    folder.mkdir(parents=True, exist_ok=True)
    cell = _with_start(cell, folder)
    write_json(folder / CELL_FILE, {"name": cell.name, "method": cell.method, "config": cell.config,
                                    "seed": cell.seed, "variant": cell.variant, "group": cell.group,
                                    "experiment": stored_path(cell.experiment), "overrides": cell.overrides,
                                    "env_steps": cell.env_steps, "eval_episodes": cell.eval_episodes,
                                    "policy": cell.policy, "init_from": cell.init_from,
                                    "reuse_from": cell.reuse_from})
    write_cell(cell, folder)


def run_cell(cell_dict: dict[str, Any], folder: str, ship: str | None = None) -> dict[str, Any]:
    """Train, then evaluate, one cell in ``folder`` (resuming whatever is there); returns done.json.

    Takes plain data (``dataclasses.asdict(cell)``) so that it can run in a Ray worker. The work
    runs in one child process (:func:`main`), which dies with the caller.
    """
    cell = Cell(**{**cell_dict, "experiment": Path(cell_dict["experiment"])})
    out = Path(folder)
    if is_done(out):
        return json.loads((out / DONE_FILE).read_text())
    other = holder(out)
    if other is not None:
        raise CellBusy(f"{cell.name} is being run by {other}; left to it (rerun once it ends)")
    prepare(cell, out)
    cmd = [sys.executable, "-m", "mrsan.sweep.cell", str(out)] + (["--ship", str(ship)] if ship else [])
    try:
        _run(cmd, out / "cell.log")
    except CellFailed as err:
        (out / ERROR_FILE).write_text(str(err) + "\n")
        raise
    return json.loads((out / DONE_FILE).read_text())


def main(argv: list[str] | None = None) -> int:
    """``python -m mrsan.sweep.cell FOLDER [--ship DIR]``: train and evaluate a prepared cell."""
    import argparse

    from mrsan.cli import main as cli

    p = argparse.ArgumentParser(prog="python -m mrsan.sweep.cell")
    p.add_argument("folder")
    p.add_argument("--ship", default=None)
    args = p.parse_args(argv)
    out = Path(args.folder)
    saved = json.loads((out / CELL_FILE).read_text())
    cell = Cell(**{k: saved[k] for k in ("name", "method", "config", "seed", "variant", "overrides", "env_steps",
                                         "eval_episodes")}, experiment=resolve_stored(saved["experiment"]),
                policy=saved.get("policy", "final"),  # cells written before `policy` existed: final
                init_from=saved.get("init_from"), reuse_from=saved.get("reuse_from"))
    (out / LOCK_FILE).write_text(f"{os.getpid()} {socket.gethostname()}\n")
    started = time.time()
    try:
        if cell.init_from and not is_done(out.parent / cell.init_from):
            raise CellFailed(f"{cell.name} starts from the policy of {cell.init_from}, which is not done yet")
        if cell.reuse_from:
            take_training(cell, out)
        else:
            _set_aside_unresumable(out / "train")
            train = ["train", str(out / "experiment.yaml"), "--out", str(out / "train"), "--seed", str(cell.seed),
                     "--no-progress"] + (["--env-steps", str(cell.env_steps)] if cell.env_steps is not None else [])
            if _interrupted(cli(train), train, cell):
                return INTERRUPTED
        # the evaluated point, then the last policy too where that is another (policy: best)
        for policy, folder in [(cell.policy, "eval")] + ([("final", LAST_EVAL)] if cell.policy != "final" else []):
            (out / folder / "summary.json").unlink(missing_ok=True)  # a half-written evaluation is redone
            evaluate = ["eval", "--method", cell.method, "--config", str(out / "experiment.yaml"), "--checkpoint",
                        str(_checkpoint(out / "train", policy)), "--episodes", str(cell.eval_episodes),
                        "--workers", "1", "--out", str(out / folder)]
            if _interrupted(cli(evaluate), evaluate, cell):
                return INTERRUPTED
        summary = json.loads((out / "eval" / "summary.json").read_text())
        done = {"name": cell.name, "success_rate": summary["metrics"]["success_rate"]["value"],
                "env_steps": env_steps_done(out), "wall_s": round(time.time() - started, 1),
                "host": socket.gethostname()}
        meta = json.loads(_checkpoint(out / "train", cell.policy).with_name(POLICY_META).read_text())
        done.update(policy=cell.policy, policy_env_steps=meta["env_steps"])
        if cell.reuse_from:
            done["reused_from"] = cell.reuse_from
        if args.ship:
            done["shipped"] = ship_policy(cell, out, Path(args.ship))
        write_json(out / DONE_FILE, done)
        (out / ERROR_FILE).unlink(missing_ok=True)
    finally:
        (out / LOCK_FILE).unlink(missing_ok=True)
    return 0


def take_training(cell: Cell, out: Path) -> None:
    """Copy the done training run of ``cell.reuse_from`` (another sweep's cell of the same experiment)
    into ``out/train``; what ``out/train`` held before, if it is another run, is kept beside it as
    ``train.replaced-<time>``. A source not done, or trained with other settings than its cell's
    experiment now, is a CellFailed that says what to run."""
    source = resolve_stored(cell.reuse_from)
    if not is_done(source):
        raise CellFailed(f"{cell.name} reuses the training run of {cell.reuse_from}, which is not done: run the "
                         "sweep of the grid that `reuse` names into that folder first")
    stale = stale_keys(cell, source)
    if stale:
        raise CellFailed(f"{cell.reuse_from} was trained with other settings than its grid gives now "
                         f"({'; '.join(stale)}): it cannot stand for {cell.name}")
    train = out / "train"
    run_json = RunFolder(source / "train").run_json
    if train.exists():
        mine = RunFolder(train).run_json
        if mine.is_file() and mine.read_bytes() == run_json.read_bytes():
            return
        train.rename(train.with_name(f"train.replaced-{time.strftime('%Y%m%d-%H%M%S')}"))
    partial = out / "train.copying"
    shutil.rmtree(partial, ignore_errors=True)
    shutil.copytree(source / "train", partial, ignore=shutil.ignore_patterns("checkpoints", "events.out.tfevents.*"))
    partial.rename(train)


def _interrupted(status: int, command: list[str], cell: Cell) -> bool:
    """True (after saying so) when a ``mrsan`` command was interrupted; a failure raises."""
    if status == INTERRUPTED:
        print(f"{cell.name}: interrupted; everything written so far is kept, and the same sweep command "
              "resumes it", file=sys.stderr)
        return True
    if status:
        raise CellFailed(f"mrsan {' '.join(command)} failed (exit status {status})")
    return False


def _set_aside_unresumable(train_dir: Path) -> None:
    """A run killed hard (SIGKILL, out of memory) after writing curve rows but before its first
    checkpoint cannot resume, and ``mrsan train`` rightly refuses to overwrite it. In a sweep the
    cell starts over: the old folder is renamed ``train.unresumable-<time>``, not deleted."""
    if not train_dir.is_dir():
        return
    run = RunFolder(train_dir)
    if run.has_checkpoint() or run.final.is_dir() or not run.curve.is_file():
        return
    aside = train_dir.with_name(f"train.unresumable-{time.strftime('%Y%m%d-%H%M%S')}")
    train_dir.rename(aside)
    print(f"{train_dir} had no resumable checkpoint; kept as {aside.name}, training starts over", flush=True)


def _checkpoint(train_dir: Path, policy: str = "final") -> Path:
    """The policy file of a run folder's ``best/`` or ``final/`` (``policy.zip`` or ``policy.pt``)."""
    path = RunFolder(train_dir).policy(policy)
    if path is None:
        raise CellFailed(f"{train_dir} has no {policy}/{' or '.join(POLICY_FILES)} after training (a best point "
                         "needs validation: train.keep_best, cadrl.validation_interval > 0; or set `policy: final` "
                         "in the grid file)")
    return path


def ship_policy(cell: Cell, folder: Path, ship: Path) -> str:
    """Copy the cell's policy to ``ship`` under the name ``mrsan table1`` looks for."""
    from mrsan.table1_definition import checkpoint_stem  # the stem `mrsan table1` reads

    stem = checkpoint_stem(cell.method)
    suffix = "" if cell.seed == 0 else f"_s{cell.seed}"
    ship.mkdir(parents=True, exist_ok=True)
    src = _checkpoint(folder / "train", cell.policy)
    dst = ship / f"{stem}_{cell.config}{suffix}{src.suffix}"
    shutil.copy2(src, dst)
    shutil.copy2(src.with_name(POLICY_META), dst.with_suffix(".json"))
    return stored_path(dst)


def pop_ready(pending: list[Cell], root: Path, running: set[str]) -> Cell | None:
    """Take the first pending cell that may start now, or None while every one waits.

    A curriculum cell waits while its source cell is pending or running (``running``: names), here
    or in another live process (a second sweep on the folder holds its lock); once the source is
    done it may start, and if the source failed (or is in no sweep) it starts and fails at once,
    saying which source it needs."""
    waiting = running | {c.name for c in pending}
    for i, cell in enumerate(pending):
        source = cell.init_from
        if not source or is_done(root / source) or (source not in waiting and holder(root / source) is None):
            return pending.pop(i)
    return None


def cell_args(cell: Cell) -> dict[str, Any]:
    """A cell as plain data for :func:`run_cell` (picklable, JSON-able)."""
    d = asdict(cell)
    d["experiment"] = str(cell.experiment)
    return d


if __name__ == "__main__":
    try:
        sys.exit(main())
    except CellFailed as err:  # one line for cell.log / error.txt, no traceback
        print(f"cell failed: {err}", file=sys.stderr)
        sys.exit(1)
