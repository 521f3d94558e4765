"""Where sweep cells run: a local pool of child processes (default) or Ray tasks.

Both backends call :func:`mrsan.sweep.cell.run_cell` for every cell that is not done, at most
``max_parallel`` at a time, retry a cell that fails or whose worker dies (``retries`` more
attempts; each resumes from the cell's last checkpoint), and report every change of state
to ``report(name, state, info)`` (``state``: running, done, retrying, failed, elsewhere: a cell
that another live process, e.g. a second sweep on the same folder, holds is left to it, not retried).

* ``local``: each cell runs in its own child process (``multiprocessing`` spawn context, one
  torch thread per cell); the pool is sized to the machine (CPU count − 1, at least 1).
* ``ray``: each cell is a Ray task with ``num_cpus``/``num_gpus`` per cell and Ray's own
  task retries (``max_retries``, ``retry_exceptions``); ``address`` is a running cluster
  (``auto`` or ``HOST:PORT``), or None for a local Ray instance. The sweep folder must be on
  storage every node sees (run folders are the sweep's state).
"""

from __future__ import annotations

import multiprocessing as mp
import os
import time
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Any, Callable

from mrsan.sweep.cell import CellBusy, CellFailed, cell_args, die_with_parent, pop_ready, run_cell
from mrsan.sweep.grid import Cell

Report = Callable[[str, str, dict[str, Any]], None]


def default_parallel() -> int:
    return max(1, (os.cpu_count() or 1) - 1)


def _pool(parallel: int, ctx) -> ProcessPoolExecutor:
    # workers die with the driver, and their commands with them (see mrsan.sweep.cell)
    return ProcessPoolExecutor(max_workers=parallel, mp_context=ctx, initializer=die_with_parent)


def run_local(cells: list[Cell], root: Path, *, max_parallel: int | None, retries: int, ship: str | None,
              report: Report) -> dict[str, str]:
    """Run ``cells`` in a local process pool; returns name -> 'done' | 'failed'."""
    parallel = max_parallel or default_parallel()
    pending = list(cells)
    attempts = {c.name: 0 for c in cells}
    outcome: dict[str, str] = {}
    ctx = mp.get_context("spawn")  # fresh interpreters: no forked torch/numba state
    pool = _pool(parallel, ctx)
    running: dict[Future, Cell] = {}
    try:
        while pending or running:
            while pending and len(running) < parallel:
                cell = pop_ready(pending, root, {c.name for c in running.values()})
                if cell is None:  # curriculum cells wait for their source cells
                    break
                attempts[cell.name] += 1
                try:
                    fut = pool.submit(run_cell, cell_args(cell), str(root / cell.name), ship)
                except BrokenProcessPool:  # a worker died: start a new pool for what is left
                    pool = _pool(parallel, ctx)
                    fut = pool.submit(run_cell, cell_args(cell), str(root / cell.name), ship)
                running[fut] = cell
                report(cell.name, "running", {"attempt": attempts[cell.name]})
            if not running:  # every pending cell waits on a source another process runs
                time.sleep(2.0)
            finished, _ = wait(list(running), timeout=2.0, return_when=FIRST_COMPLETED)
            for fut in finished:
                cell = running.pop(fut)
                # the command failed, or the worker process died: retry while attempts are left
                if _settle(cell, fut.result, attempts[cell.name] <= retries, outcome, report,
                           attempts[cell.name]) == "retry":
                    pending.append(cell)
            report("", "tick", {})
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
    return outcome


def run_ray(cells: list[Cell], root: Path, *, address: str | None, max_parallel: int | None, retries: int,
            ship: str | None, report: Report, cpus_per_cell: float = 1.0, gpus_per_cell: float = 0.0,
            ray_init: dict[str, Any] | None = None) -> dict[str, str]:
    """Run ``cells`` as Ray tasks (Ray retries a failed task or a dead worker ``retries`` times)."""
    try:
        import ray
    except ImportError:
        raise ValueError("--backend ray needs Ray, which is not installed: pip install 'mrsan[ray]' "
                         "(or pip install ray)") from None
    started_here = not ray.is_initialized()
    if started_here:
        init = dict(ray_init or {})
        init.setdefault("include_dashboard", False)
        init.setdefault("log_to_driver", False)
        if address:
            init["address"] = address
        ray.init(**init)
    task = ray.remote(num_cpus=cpus_per_cell, num_gpus=gpus_per_cell, max_retries=retries,
                      retry_exceptions=[CellFailed])(run_cell)  # never a CellBusy: that cell is left to its holder
    parallel = max_parallel or max(1, int(ray.cluster_resources().get("CPU", 1) // max(cpus_per_cell, 1e-9)))
    pending, running, outcome = list(cells), {}, {}
    try:
        while pending or running:
            while pending and len(running) < parallel:
                cell = pop_ready(pending, root, {c.name for c in running.values()})
                if cell is None:  # curriculum cells wait for their source cells
                    break
                running[task.remote(cell_args(cell), str(root / cell.name), ship)] = cell
                report(cell.name, "running", {})
            if not running:  # every pending cell waits on a source another process runs
                time.sleep(2.0)
                continue
            ready, _ = ray.wait(list(running), num_returns=1, timeout=2.0)
            for ref in ready:
                cell = running.pop(ref)
                _settle(cell, lambda: ray.get(ref), False, outcome, report)  # Ray has already retried
            report("", "tick", {})
    finally:
        if started_here:
            ray.shutdown()
    return outcome


def _settle(cell: Cell, result: Callable[[], dict[str, Any]], may_retry: bool, outcome: dict[str, str],
            report: Report, attempt: int = 0) -> str:
    """Record a finished attempt: 'done', 'failed', or 'retry' (reported, not recorded)."""
    try:
        info = result()
    except Exception as err:
        if _busy(err):  # another live process runs it (a second sweep on the folder): left to it
            outcome[cell.name] = "elsewhere"
            report(cell.name, "elsewhere", {"error": _first_line(err)})
            return "elsewhere"
        if may_retry:
            report(cell.name, "retrying", {"error": _first_line(err), "attempt": attempt})
            return "retry"
        outcome[cell.name] = "failed"
        report(cell.name, "failed", {"error": _first_line(err)})
        return "failed"
    outcome[cell.name] = "done"
    report(cell.name, "done", info)
    return "done"


def _busy(err: BaseException) -> bool:
    """A CellBusy, also when Ray wraps it in a RayTaskError (an instance of the cause's class, or with it as ``cause``)."""
    return isinstance(err, CellBusy) or isinstance(getattr(err, "cause", None), CellBusy)


def _first_line(err: BaseException) -> str:
    text = str(err).strip() or type(err).__name__
    lines = [line for line in text.splitlines() if line.strip()]
    return (lines[0] if lines else text)[:300]
