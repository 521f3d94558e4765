"""Every run of a sweep folder in one table: its state, budget, evaluated point, test result and wall time.

Besides the test success of the evaluated point: its failures by kind (``eval/summary.json``)
and the last policy's success (``eval_last/``, which a cell of ``policy: best`` also evaluates).

``mrsan sweep GRID --out DIR --status`` writes it as ``DIR/runs.md`` and ``DIR/runs.csv``
(and prints the Markdown): first one line per (method, configuration) with a column per
seed (test success and training minutes, or how far the run is), then one row per cell of
``sweep.json`` with everything known about it, done or not, read from what
the cell left on disk (a cell of a grid's ``reuse`` names the other sweep's training run it took) — ``done.json`` (test success, evaluated point, the evaluating host), the training run's
``run.json`` (wall seconds summed over its resumed segments) or, part-way, its last
checkpoint's state, and the env steps trained so far: the run folder every trainer writes
(``mrsan.run_folder``), so every method is read alike.
Nothing is trained or evaluated.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

from mrsan.run_folder import RunFolder, read_json
from mrsan.sweep.cell import DONE_FILE, ERROR_FILE, LAST_EVAL, env_steps_done, holder, is_done

COLUMNS = ("cell", "method", "config", "seed", "state", "starts_from", "reused_from", "env_steps", "budget",
           "evaluated_point", "test_success_pct", "coll_human_pct", "coll_robot_pct", "timeout_pct",
           "last_success_pct", "train_wall_min", "segments", "eval_host")
#: failure kinds of the evaluated point (its eval/summary.json metric -> column)
FAILURES = {"collision_human_rate": "coll_human_pct", "collision_robot_rate": "coll_robot_pct",
            "timeout_rate": "timeout_pct"}


def _number(value: Any) -> float | None:
    return float(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else None


def _pct(fraction: Any) -> float | None:
    value = _number(fraction)
    return None if value is None else round(100 * value, 1)


STATES = ("done", "running", "part-way", "pending", "failed")


def _state(folder: Path, env_steps: int) -> str:
    if is_done(folder):
        return "done"
    if holder(folder) is not None:
        return "running"
    if (folder / ERROR_FILE).is_file():
        return "failed"
    return "part-way" if env_steps > 0 else "pending"


def cell_row(name: str, cell: dict[str, Any], folder: Path) -> dict[str, Any]:
    """One cell's row (see COLUMNS); missing facts are None."""
    env_steps = env_steps_done(folder)
    done = read_json(folder / DONE_FILE)
    train = RunFolder(folder / "train")
    run = read_json(train.run_json)
    segments = run.get("segments") or []
    # cumulative in both: run.json at the end of a segment, last_state.json at each checkpoint
    walls = [w for w in (_number(run.get("wall_s")), _number(read_json(train.state).get("wall_s"))) if w is not None]
    wall_s = max(walls) if walls else None
    steps = _number(done.get("policy_env_steps"))
    point = None if steps is None else f"{steps:.3g} env steps"
    if point is not None and done.get("policy"):
        point = f"{done['policy']}: {point}"
    success = _number(done.get("success_rate"))
    metrics = read_json(folder / "eval" / "summary.json").get("metrics", {}) if done else {}
    last = read_json(folder / LAST_EVAL / "summary.json").get("metrics", {}).get("success_rate", {}) if done else {}
    return {
        "cell": name, "group": cell.get("group") or cell.get("method"), "method": cell.get("method"), "config": cell.get("config"), "seed": cell.get("seed"),
        "state": _state(folder, env_steps), "starts_from": cell.get("init_from"),
        "reused_from": cell.get("reuse_from"),
        "env_steps": env_steps or None, "budget": cell.get("env_steps"), "evaluated_point": point,
        "test_success_pct": None if success is None else round(100 * float(success), 1),
        **{column: _pct(metrics.get(metric, {}).get("value")) for metric, column in FAILURES.items()},
        "last_success_pct": _pct(last.get("value")),
        "train_wall_min": None if wall_s is None else round(float(wall_s) / 60, 1),
        "segments": len(segments) or None, "eval_host": done.get("host") or None,
    }


def runs_report(root: str | Path) -> list[dict[str, Any]]:
    """The rows of every cell in the sweep folder ``root``, in the order of its ``sweep.json``."""
    root = Path(root)
    try:
        cells = json.loads((root / "sweep.json").read_text())["cells"]
    except (OSError, ValueError, KeyError):
        raise FileNotFoundError(f"{root} has no readable sweep.json; is it a `mrsan sweep` folder?") from None
    return [cell_row(name, cell, root / name) for name, cell in cells.items()]


def _cell_text(value: Any) -> str:
    if value is None:
        return "—"
    if isinstance(value, int) and not isinstance(value, bool) and value >= 10_000:
        return f"{value:.3g}"
    return str(value)


def _seed_entry(row: dict[str, Any]) -> str:
    if row["state"] == "done":
        wall = "" if row["train_wall_min"] is None else f" ({row['train_wall_min']:.0f} min)"
        return f"{_cell_text(row['test_success_pct'])} %{wall}"
    if row["state"] in ("running", "part-way") or (row["state"] == "failed" and row["env_steps"]):
        return f"{row['state']}, {_cell_text(row['env_steps'] or 0)} env steps"
    return "—" if row["state"] == "pending" else row["state"]


def by_seed_markdown(rows: list[dict[str, Any]]) -> str:
    """One line per (method or hyperparameter variant, configuration), one column per seed: test
    success and training minutes of a done run, how far a running, part-way or failed one is."""
    seeds = sorted({r["seed"] for r in rows if r["seed"] is not None})
    lines = ["| method | config | " + " | ".join(f"seed {k}" for k in seeds) + " |",
             "|---|---|" + "---|" * len(seeds)]
    cells: dict[tuple[Any, Any], dict[Any, dict[str, Any]]] = {}
    for r in rows:
        cells.setdefault((r["group"], r["config"]), {})[r["seed"]] = r
    for (method, config), by_seed in cells.items():
        entries = [_seed_entry(by_seed[k]) if k in by_seed else "" for k in seeds]
        lines.append(f"| {method} | {config} | " + " | ".join(entries) + " |")
    return "\n".join(lines) + "\n"


def to_markdown(rows: list[dict[str, Any]]) -> str:
    states = [r["state"] for r in rows]
    lines = ["| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    lines += ["| " + " | ".join(_cell_text(r[c]) for c in COLUMNS) + " |" for r in rows]
    summary = ", ".join(f"{states.count(s)} {s}" for s in STATES if s in states)
    return (f"{len(rows)} cells: {summary}. Test success on the test suite of the evaluated point, "
            "its failures by kind (collisions with humans, between robots, timeouts) and the last "
            "policy's success where the evaluated point is another; minutes: wall time of training summed over resumed segments (other runs may have shared "
            "the cores).\n\n" + by_seed_markdown(rows) + "\n" + "\n".join(lines) + "\n")


def write_report(root: str | Path) -> tuple[Path, Path, str]:
    """Write ``runs.md`` and ``runs.csv`` into the sweep folder; returns their paths and the Markdown."""
    root = Path(root)
    rows = runs_report(root)
    text = to_markdown(rows)
    md, csv_path = root / "runs.md", root / "runs.csv"
    md.write_text(text)
    with csv_path.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=COLUMNS, extrasaction="ignore")
        writer.writeheader()
        writer.writerows({c: ("" if r[c] is None else r[c]) for c in COLUMNS} for r in rows)
    return md, csv_path, text
