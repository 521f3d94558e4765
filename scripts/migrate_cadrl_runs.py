"""Move CADRL run folders of the layout before the common run folder into it (issue 30, item 3).

    .venv/bin/python scripts/migrate_cadrl_runs.py [--check] [FOLDER ...]   (default: results/runs)

Before, ``baselines.cadrl_train`` wrote a layout of its own: ``checkpoint.pt`` (the last
checkpoint), ``best.pt`` (the checkpoint of the best validation point), ``progress.csv`` and
``validation.csv``, and no run.json, config.yaml or policy metadata, so sweeps, reports and tables
had to read CADRL apart. Every folder below FOLDER holding a CADRL ``checkpoint.pt`` becomes the
run folder every trainer writes now (``mrsan.run_folder``)::

    checkpoint.pt    -> checkpoints/last.pt, and a copy final/policy.pt when the run had finished
                        (cadrl.rl_episodes reached); checkpoints/last_state.json from its counters
    best.pt          -> best/policy.pt
    final/policy.json, best/policy.json   from the checkpoints (``policy_metadata``, as the trainer
                        writes them; best/'s with that point's validation row, its
                        ``selected_from_env_steps`` the run's end)
    validation.csv   -> curve.csv in the curve's columns (episode -> updates, agent steps added; the
                        old log holds the joint collision rate only, so the human/robot split stays
                        empty); validation.csv itself is kept beside, unchanged, for that rate
    config.yaml      the resolved experiment the checkpoint recorded (env, cadrl)
    run.json         method, name, budget, experiment file, ``migrated`` (what was moved; the
                     segments' provenance was never recorded, so ``segments`` is empty; each
                     checkpoint's git hash is in its policy.json), and the finished run's summary
                     (``mrsan.run_folder.finish_run``: env steps, agent steps, wall seconds of the
                     last checkpoint)
    progress.csv     unchanged (CADRL's training log)

The moved ``.pt`` files keep their bytes (so do the shipped ``results/checkpoints/cadrl_*.pt``,
which this never touches). In a sweep cell (``<cell>/train``) ``done.json`` gains
``policy_env_steps`` (the env steps of the evaluated network, what the report shows for every
method; ``policy`` is set to ``final`` where the cell predates it), and an evaluation record
(``run.json`` with a ``checkpoint``) below FOLDER that names a moved file is pointed at its new
place, when its ``training_budget`` env steps are that file's (a record naming a file that has
since been replaced by another run is left as it is). Idempotent: a second run changes nothing.
``--check`` lists what would change (exit status 1 if anything would).
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path
from typing import Any

import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from baselines.cadrl import CHECKPOINT_KIND, read_checkpoint  # noqa: E402
from baselines.cadrl_train import checkpoint_state, policy_metadata  # noqa: E402
from mrsan.stored_paths import resolve_stored, stored_path  # noqa: E402
from mrsan.run_folder import CURVE_FIELDS, POLICY_META, RunFolder, finish_run, jsonable, read_json  # noqa: E402
from mrsan.run_info import repository_root, write_atomic, write_json  # noqa: E402

OLD_LAST, OLD_BEST, OLD_CURVE = "checkpoint.pt", "best.pt", "validation.csv"
NEW_LAST, NEW_POLICY = "checkpoints/last.pt", "policy.pt"


def old_run_folders(roots: list[Path]) -> list[Path]:
    """Every folder below ``roots`` holding a CADRL checkpoint of the old layout."""
    found = []
    for root in roots:
        for path in sorted(root.rglob(OLD_LAST)):
            try:
                if read_checkpoint(path).get("kind") == CHECKPOINT_KIND:
                    found.append(path.parent)
            except ValueError:
                continue
    return found


def experiment_file(train: Path, name: str | None) -> str | None:
    """The experiment file the run was trained from: its sweep cell's, else configs/<name>.yaml."""
    for candidate in (train.parent / "experiment.yaml" if train.name == "train" else None,
                      repository_root() / "configs" / f"{name}.yaml" if name else None):
        if candidate is not None and candidate.is_file():
            return stored_path(candidate)
    return None


def curve_rows(validation: Path, num_robots: int) -> list[dict[str, Any]]:
    """validation.csv's rows in the curve's columns."""
    if not validation.is_file():
        return []
    with validation.open(newline="") as fh:
        old = list(csv.DictReader(fh))
    shared = ("env_steps", "wall_s", "success_rate", "timeout_rate", "robot_goal_rate", "closest_goal_distance")
    return [{"updates": r["episode"], "agent_steps": int(float(r["env_steps"])) * num_robots,
             **{k: r[k] for k in shared}} for r in old]


def write_curve(path: Path, rows: list[dict[str, Any]]) -> None:
    lines = [",".join(CURVE_FIELDS)] + [",".join(str(r.get(k, "")) for k in CURVE_FIELDS) for r in rows]
    write_atomic(path, "\r\n".join(lines) + "\r\n")  # csv.DictWriter's line ends, as CurveWriter writes


def migrate_run(train: Path, log: list[str]) -> dict[Path, Path]:
    """Move one run folder into the common layout; returns {old file: new file}."""
    run = RunFolder(train)
    last = read_checkpoint(train / OLD_LAST)
    best = read_checkpoint(train / OLD_BEST) if (train / OLD_BEST).is_file() else None
    cadrl, env = dict(last["cadrl_config"]), dict(last["env_config"])
    finished = int(last.get("rl_episode", 0)) >= int(cadrl.get("rl_episodes", 0))
    moved: dict[Path, Path] = {}

    rows = curve_rows(train / OLD_CURVE, int(env["num_robots"]))
    write_curve(run.curve, rows)
    write_atomic(run.config, yaml.safe_dump({"name": last.get("experiment"), "method": "cadrl", "env": env,
                                             "cadrl": cadrl}, sort_keys=False))
    if best is not None:
        row = next((r for r in reversed(rows) if int(r["updates"]) == int(best["rl_episode"])), {})
        meta = policy_metadata(best) | {"selected": "best validation point", "validation": jsonable(row)}
        if finished:
            meta["selected_from_env_steps"] = int(last["env_steps"])
        write_json(run.best / POLICY_META, meta)
        write_atomic(run.best / NEW_POLICY, (train / OLD_BEST).read_bytes())
        moved[train / OLD_BEST] = run.best / NEW_POLICY
    if finished:
        write_json(run.final / POLICY_META, policy_metadata(last))
        write_atomic(run.final / NEW_POLICY, (train / OLD_LAST).read_bytes())
    write_json(run.state, checkpoint_state(last))
    write_atomic(train / NEW_LAST, (train / OLD_LAST).read_bytes())
    moved[train / OLD_LAST] = run.final / NEW_POLICY if finished else train / NEW_LAST
    info = {"segments": [], "method": "cadrl", "name": last.get("experiment"), "budget_env_steps": None,
            "config": experiment_file(train, last.get("experiment")), "budget_rl_episodes": cadrl.get("rl_episodes"),
            "migrated": {"by": "scripts/migrate_cadrl_runs.py",
                         "from": [n for n in (OLD_LAST, OLD_BEST, OLD_CURVE) if (train / n).exists()],
                         "note": "trained before CADRL wrote the common run folder: its segments' git hash and "
                                 "command line were not recorded (each checkpoint's git hash is in its policy.json)"}}
    write_json(run.run_json, info)
    if finished:
        steps = int(last["env_steps"])
        finish_run(run, env_steps=steps, agent_steps=steps * int(env["num_robots"]), wall_s=float(last["wall_s"]))
    log.append(f"{stored_path(train)}: {', '.join(f'{a.name} -> {b.relative_to(train)}' for a, b in moved.items())}"
               f", curve.csv ({len(rows)} rows), run.json, config.yaml{', final/' if finished else ''}")
    if train.name == "train" and (train.parent / "done.json").is_file():
        update_done(train.parent / "done.json", last, best, log)
    for name in (OLD_LAST, OLD_BEST):  # last: a run interrupted before this is migrated again from the start
        (train / name).unlink(missing_ok=True)
    return moved


def update_done(path: Path, last: dict, best: dict | None, log: list[str]) -> None:
    """``policy_env_steps`` (and ``policy``) in a sweep cell's done.json."""
    done = json.loads(path.read_text())
    policy = done.get("policy", "final")
    evaluated = best if policy == "best" else last
    if evaluated is None or "policy_env_steps" in done:
        return
    done.update(policy=policy, policy_env_steps=int(evaluated["env_steps"]))
    write_json(path, done)
    log.append(f"{stored_path(path)}: policy_env_steps {done['policy_env_steps']}")


#: where a file of the old layout is now: checkpoint.pt -> final/ (a finished run) or checkpoints/
NEW_PLACES = {OLD_BEST: (f"best/{NEW_POLICY}",), OLD_LAST: (f"final/{NEW_POLICY}", NEW_LAST)}


def repoint_records(roots: list[Path], log: list[str]) -> None:
    """Evaluation records naming a moved file (gone from its old place) name its new place, when
    that holds the very network the record evaluated (its training_budget env steps)."""
    for root in roots:
        for path in sorted(root.rglob("run.json")):
            record = read_json(path)
            stored = record.get("checkpoint")
            if not isinstance(stored, str) or Path(stored).name not in NEW_PLACES:
                continue
            old = resolve_stored(stored)
            budget = (record.get("training_budget") or {}).get("env_steps")
            if old.exists() or not isinstance(budget, int):
                continue
            new = next((old.parent / n for n in NEW_PLACES[old.name] if (old.parent / n).is_file()), None)
            if new is None or int(read_checkpoint(new)["env_steps"]) != budget:
                continue
            record["checkpoint"] = stored_path(new)
            write_json(path, record)
            log.append(f"{stored_path(path)}: checkpoint {stored} -> {record['checkpoint']}")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="scripts/migrate_cadrl_runs.py", description=__doc__.split("\n")[0])
    p.add_argument("folders", nargs="*", help="folders to search (default: results/runs of the repository)")
    p.add_argument("--check", action="store_true", help="only list the run folders that would be migrated")
    args = p.parse_args(argv)
    roots = [Path(f) for f in args.folders] or [repository_root() / "results" / "runs"]
    found = old_run_folders(roots)
    if args.check:
        print("\n".join(stored_path(f) for f in found) or "nothing to migrate")
        return 1 if found else 0
    log: list[str] = []
    for train in found:
        migrate_run(train, log)
    repoint_records(roots, log)
    print("\n".join(log) or "nothing to migrate")
    return 0


if __name__ == "__main__":
    sys.exit(main())
