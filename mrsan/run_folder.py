"""The run folder every trainer writes, learned methods (``mrsan.marl.train``) and CADRL
(``baselines.cadrl_train``) alike, so that sweeps, reports and tables read one layout::

    config.yaml                  the resolved experiment the trainer read (defaults filled in)
    run.json                     method, name, budget, experiment file, the provenance of every
                                 segment (git hash, command line, start); at the end: finished,
                                 env steps, agent steps, wall time
    curve.csv                    the validation curve, one row per validation point (CURVE_FIELDS)
    checkpoints/last.<ext>       the resumable checkpoint (learned: last.zip + last_vecnormalize.pkl;
                                 CADRL: last.pt, networks, optimizer and counters)
    checkpoints/last_state.json  its counters (env_steps, wall_s, ...), written after it
    final/policy.<ext>           the deployable policy at the end of the budget, and policy.json
    best/policy.<ext>            the policy of the best validation point, and policy.json (with
                                 that point's validation numbers)

A policy file is one of :data:`POLICY_FILES`; its metadata ``policy.json`` holds at least
``method``, ``name``, ``env``, ``seed``, ``env_steps``, ``agent_steps``, ``wall_s`` and ``git``.
A trainer keeps its own extras beside these (learned: ``sb3/segment_K/`` and the full SB3
state in ``final/``; CADRL: its training log ``progress.csv``). Every file is written
through :mod:`mrsan.run_info` (temporary name, fsync, rename), the curve row by row.
"""

from __future__ import annotations

import csv
import json
import math
import os
from pathlib import Path
from typing import Any

from mrsan.stored_paths import stored_path, stored_provenance
from mrsan.run_info import write_json
from mrsan.typed_config import ConfigError

CURVE_FIELDS = ("env_steps", "agent_steps", "updates", "wall_s", "success_rate",
                "collision_human_rate", "collision_robot_rate", "timeout_rate", "mean_return",
                "mean_time_success", "train_success_rate", "robot_goal_rate", "closest_goal_distance",
                "final_goal_distance", "discomfort_fraction", "policy_std", "approx_kl", "clip_fraction",
                "explained_variance", "active_fraction")
#: the deployable policy of ``best/`` or ``final/``: an SB3 policy (learned methods) or a torch
#: checkpoint (CADRL, what ``baselines.cadrl.load_policy`` reads)
POLICY_FILES = ("policy.zip", "policy.pt")
POLICY_META = "policy.json"
#: what every temporary name in a run folder holds (``mrsan.run_info.write_atomic``, the
#: checkpoint's ``.last.tmp.zip``, the curve's ``curve.csv.tmp``, ...)
TEMPORARY_MARK = ".tmp"


class RunFolder:
    """Paths of one run folder (see the module docstring)."""

    def __init__(self, out: str | Path):
        self.out = Path(out)
        self.ckpt = self.out / "checkpoints"
        self.state = self.ckpt / "last_state.json"
        self.curve = self.out / "curve.csv"
        self.config = self.out / "config.yaml"
        self.run_json = self.out / "run.json"
        self.final = self.out / "final"
        self.best = self.out / "best"

    def has_checkpoint(self) -> bool:
        """A resumable checkpoint: ``checkpoints/last.<ext>`` and its state file."""
        return self.state.is_file() and any(p.is_file() for p in self.ckpt.glob("last.*"))

    def policy(self, which: str) -> Path | None:
        """The policy file of ``best/`` or ``final/`` (None when there is none)."""
        return policy_file(self.out / which)

    def remove_stale_temporaries(self) -> list[Path]:
        """Delete the half-written files a killed writer left (:data:`TEMPORARY_MARK` in the name;
        every writer here renames its temporary over the target when it is complete, so a
        temporary found when a segment opens the folder belongs to a writer that died). Call it
        only from the one process that owns the folder; returns what was removed."""
        stale = [p for p in self.out.rglob(f"*{TEMPORARY_MARK}*") if p.is_file()]
        for p in stale:
            p.unlink(missing_ok=True)
        return stale


def policy_file(folder: str | Path) -> Path | None:
    """The policy file (one of :data:`POLICY_FILES`) in ``folder`` (None when there is none)."""
    return next((Path(folder) / n for n in POLICY_FILES if (Path(folder) / n).is_file()), None)


def read_json(path: Path) -> dict[str, Any]:
    """A JSON object from ``path``, or {} when it is missing, unreadable or not an object."""
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}


def refuse_other_run(run: RunFolder) -> None:
    """Refuse to start a run in a folder that holds another one (never destroy a finished run):
    run files there and no resumable checkpoint. A run killed before its first checkpoint (at
    most the curve's first row) holds nothing to keep and may be started over."""
    existing = [p.name for p in (run.curve, run.run_json, run.config, run.final) if p.exists()]
    never_checkpointed = (not run.final.exists() and curve_rows(run.curve) <= 1
                          and not (run.run_json.exists() and json.loads(run.run_json.read_text()).get("finished")))
    if existing and not never_checkpointed:
        raise ConfigError(f"{run.out} already holds a run ({', '.join(existing)}) without a resumable "
                          "checkpoint; choose another --out (nothing was changed)")


def record_segment(run: RunFolder, exp, *, budget_env_steps: int | None, start_env_steps: int,
                   **extra: Any) -> dict:
    """Append this segment's provenance (git hash, command line, start) to run.json, with the
    run's method, name, budget and experiment file; ``extra`` keys (not None) are set too."""
    info = json.loads(run.run_json.read_text()) if run.run_json.exists() else {"segments": []}
    info.update(method=exp.method, name=exp.name, budget_env_steps=budget_env_steps, config=stored_path(exp.path))
    info["segments"].append(dict(stored_provenance(), start_env_steps=start_env_steps))
    info.update({k: v for k, v in extra.items() if v is not None})
    write_json(run.run_json, info)
    return info


def finish_run(run: RunFolder, *, env_steps: int, agent_steps: int, wall_s: float) -> dict:
    """run.json's summary at the end of the budget."""
    info = json.loads(run.run_json.read_text())
    info.update(finished=True, env_steps=env_steps, agent_steps=agent_steps,
                wall_s=round(wall_s, 1), env_steps_per_s=env_steps / max(wall_s, 1e-9))
    write_json(run.run_json, info)
    return info


class CurveWriter:
    """Append-only ``curve.csv``; on resume, rows past the checkpoint are dropped first."""

    def __init__(self, path: Path, keep_until_env_steps: int | None = None):
        self.path = Path(path)
        if keep_until_env_steps is not None and self.path.exists():
            with self.path.open() as fh:
                rows = [r for r in csv.DictReader(fh) if int(float(r["env_steps"])) <= keep_until_env_steps]
            self._rewrite(rows)
        elif not self.path.exists() or keep_until_env_steps is None:
            self._rewrite([])

    def _rewrite(self, rows) -> None:
        tmp = self.path.with_name(self.path.name + ".tmp")
        with tmp.open("w", newline="") as fh:
            w = csv.DictWriter(fh, CURVE_FIELDS)
            w.writeheader()
            w.writerows(rows)
        os.replace(tmp, self.path)

    def append(self, row: dict) -> None:
        with self.path.open("a", newline="") as fh:
            csv.DictWriter(fh, CURVE_FIELDS).writerow({k: row.get(k, "") for k in CURVE_FIELDS})
            fh.flush()
            os.fsync(fh.fileno())


def curve_rows(path: Path) -> int:
    return max(len(path.read_text().strip().splitlines()) - 1, 0) if path.exists() else 0


def jsonable(row: dict) -> dict:
    """A curve row with numbers as numbers (rows read back from curve.csv hold strings) and
    no NaN (None instead)."""
    out = {}
    for k, v in row.items():
        try:
            x = float(v) if v not in ("", None) else None
        except (TypeError, ValueError):
            out[k] = v
            continue
        out[k] = None if x is None or not math.isfinite(x) else x
    return out
