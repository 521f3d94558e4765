"""``run_sweep``: a grid file in, every cell trained and evaluated, state kept in the run folders.

The sweep folder holds ``sweep.json`` (the grid and its cells, written before anything
runs) and one folder per cell (:mod:`mrsan.sweep.cell`). A rerun skips the cells whose
``done.json`` exists and resumes the others, so killing the driver loses nothing.
:func:`sweep_cells` reads a sweep folder back for the table and the curves.
"""

from __future__ import annotations

import json
import sys
import time
from dataclasses import asdict
from pathlib import Path
from typing import Any

from mrsan.stored_paths import stored_path, stored_provenance
from mrsan.run_info import write_json
from mrsan.typed_config import ConfigError
from mrsan.sweep.cell import env_steps_done, holder, is_done, prepare, set_aside, stale_keys
from mrsan.sweep.grid import Cell, expand, load_grid, narrow, ship_dir

SWEEP_FILE = "sweep.json"


class Progress:
    """Live view of a sweep: cells done / running / failed / pending, env steps of running cells.

    On a terminal it is a ``rich`` live table; elsewhere (logs, CI) one line per change of state
    and, every ``every_s`` seconds, the env steps of the running cells.
    """

    def __init__(self, cells: list[Cell], root: Path, done: set[str], live: bool | None = None,
                 every_s: float = 300.0):
        self.cells, self.root = {c.name: c for c in cells}, root
        self.state = {c.name: ("done" if c.name in done else "pending") for c in cells}
        self.live_mode = sys.stdout.isatty() if live is None else live
        self._live = None
        self._last_draw = time.time()
        self.every_s = every_s  # without a terminal: env steps of the running cells this often

    def __enter__(self) -> "Progress":
        if self.live_mode:
            from rich.live import Live

            self._live = Live(self._render(), refresh_per_second=1, transient=False)
            self._live.__enter__()
        else:
            self._line(self._counts())
        return self

    def __exit__(self, *exc) -> None:
        if self._live is not None:
            self._live.update(self._render())
            self._live.__exit__(*exc)
        else:
            self._line(self._counts())

    def _counts(self) -> str:
        n = {s: 0 for s in ("done", "running", "failed", "pending")}
        for s in self.state.values():
            n["running" if s == "retrying" else s] = n.get(s, 0) + 1
        return ", ".join(f"{v} {k}" for k, v in n.items())

    def _line(self, text: str) -> None:
        print(f"[sweep {time.strftime('%H:%M:%S')}] {text}", flush=True)

    def _render(self):
        from rich.table import Table

        t = Table(title=f"mrsan sweep: {self._counts()}", expand=False)
        for col in ("cell", "state", "env steps"):
            t.add_column(col)
        for name, state in self.state.items():
            if state in ("running", "retrying", "failed"):
                budget = self.cells[name].env_steps
                steps = env_steps_done(self.root / name)
                t.add_row(name, state, f"{steps:,}" + (f" / {budget:,}" if budget else ""))
        return t

    def __call__(self, name: str, state: str, info: dict[str, Any]) -> None:
        if name:
            self.state[name] = state
            if not self.live_mode:
                extra = ""
                if state == "done":
                    extra = f": success {100 * info.get('success_rate', float('nan')):.1f} % in {info.get('wall_s', 0):.0f} s"
                elif info.get("error"):
                    extra = f": {info['error']}"
                self._line(f"{name} {state}{extra} ({self._counts()})")
        if self._live is not None and time.time() - self._last_draw > 1.0:
            self._live.update(self._render())
            self._last_draw = time.time()
        elif self._live is None and time.time() - self._last_draw > self.every_s:
            running = [n for n, s in self.state.items() if s in ("running", "retrying")]
            if running:
                self._line("; ".join(f"{n}: {env_steps_done(self.root / n):,} env steps" for n in running))
            self._last_draw = time.time()


def sweep_folder(grid_path: str | Path, out: str | Path | None) -> Path:
    if out:
        return Path(out)
    return Path("runs") / "sweeps" / load_grid(grid_path).name


def run_sweep(grid_path: str | Path, *, out: str | Path | None = None, backend: str = "local",
              address: str | None = None, max_parallel: int | None = None, retries: int = 2,
              seeds: list[int] | None = None, methods: list[str] | None = None,
              configs: list[str] | None = None, live: bool | None = None,
              ray_init: dict[str, Any] | None = None, retrain_stale: bool = False) -> dict[str, str]:
    """Run (or resume) the sweep of ``grid_path``; returns cell name -> 'done' | 'failed' | 'elsewhere'
    (being run by another live process). ``seeds`` replaces the grid file's; ``methods`` and
    ``configs`` run only that part of it. A done cell whose experiment file differs from what the
    grid gives now is a ConfigError, unless ``retrain_stale`` sets it aside and retrains it."""
    grid = narrow(load_grid(grid_path), seeds=seeds, methods=methods, configs=configs)
    root = sweep_folder(grid_path, out)
    cells = expand(grid, grid_path)
    root.mkdir(parents=True, exist_ok=True)
    stale = {c.name: keys for c in cells if is_done(root / c.name) and (keys := stale_keys(c, root / c.name))}
    if stale and not retrain_stale:
        first, *others = stale
        also = f"; also {', '.join(others)}" if others else ""
        raise ConfigError(f"{len(stale)} done cell(s) of {root} were trained with other settings than the grid's now "
                          f"({first}: {'; '.join(stale[first])}{also}): rerun with --retrain-stale to set them aside "
                          "(renamed <cell>.stale-<time>) and retrain them, or restore the settings they were trained with")
    for name in stale:
        print(f"{name}: trained with other settings; kept as {set_aside(root / name).name}, retraining", flush=True)
    done = {c.name for c in cells if is_done(root / c.name)}
    for cell in cells:  # every experiment file written and checked before anything runs (done cells kept as run)
        if cell.name not in done:
            prepare(cell, root / cell.name)
    known = _known_cells(root)
    known.update({c.name: {k: v for k, v in asdict(c).items() if k != "experiment"} | {"group": c.group}
                  for c in cells})
    write_json(root / SWEEP_FILE, {"grid": stored_path(grid_path), "name": grid.name, "cells": known,
                                   "provenance": stored_provenance()})
    busy = {c.name: h for c in cells if c.name not in done and (h := holder(root / c.name))}
    for name, who in busy.items():
        print(f"{name}: being run by {who}; left to it", flush=True)
    todo = [c for c in cells if c.name not in done and c.name not in busy]
    outcome = {name: "done" for name in done} | {name: "elsewhere" for name in busy}
    ship = None if grid.ship is None else str(ship_dir(grid, grid_path))
    with Progress(cells, root, done, live) as progress:
        if backend == "local":
            from mrsan.sweep.backends import run_local

            outcome |= run_local(todo, root, max_parallel=max_parallel, retries=retries, ship=ship,
                                 report=progress)
        elif backend == "ray":
            from mrsan.sweep.backends import run_ray

            outcome |= run_ray(todo, root, address=address, max_parallel=max_parallel, retries=retries,
                               ship=ship, report=progress, cpus_per_cell=grid.cpus_per_cell,
                               gpus_per_cell=grid.gpus_per_cell, ray_init=ray_init)
        else:
            raise ValueError(f"--backend {backend!r} is not known; choose local or ray")
    return outcome


def _known_cells(root: Path) -> dict[str, Any]:
    try:
        return dict(json.loads((root / SWEEP_FILE).read_text()).get("cells", {}))
    except (OSError, ValueError):
        return {}


def is_sweep(folder: str | Path) -> bool:
    return (Path(folder) / SWEEP_FILE).is_file()


def sweep_cells(folder: str | Path) -> list[dict[str, Any]]:
    """The cells of a sweep folder (name, method, config, seed, group, folder), done or not."""
    root = Path(folder)
    try:
        cells = json.loads((root / SWEEP_FILE).read_text())["cells"]
    except (OSError, ValueError, KeyError):
        raise FileNotFoundError(f"{root} has no readable {SWEEP_FILE}; is it a `mrsan sweep` folder?") from None
    return [dict(c, name=name, folder=str(root / name), done=is_done(root / name)) for name, c in cells.items()]
