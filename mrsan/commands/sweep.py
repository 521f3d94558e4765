"""``mrsan sweep GRID.yaml [--backend local|ray] [--address ADDR] [--max-parallel K] [--seeds S]
[--methods M] [--configs C] [--retrain-stale] [--status]``: a grid of runs (or the part of it that ``--methods``/``--configs`` name).

Every cell of the grid file (methods × configurations × seeds × hyperparameter lists, see
:mod:`mrsan.sweep.grid`) is one ``mrsan train`` run followed by its ``mrsan eval`` on the
test suite, in ``<out>/<cell>/``. Rerunning the command skips finished cells and resumes the
others. Read the results with ``mrsan table OUT`` and ``mrsan plot curves OUT``; ``--status``
trains nothing and writes every run's state, budget, evaluated point, test success and wall
time to ``OUT/runs.md`` and ``OUT/runs.csv`` (:mod:`mrsan.sweep.report`).
"""

from __future__ import annotations

import argparse


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("grid", help="grid file (configs/sweeps/*.yaml)")
    p.add_argument("--backend", choices=("local", "ray"), default="local",
                   help="local: a process pool on this machine (default); ray: one Ray task per cell")
    p.add_argument("--address", default=None,
                   help="ray: a running cluster ('auto' or HOST:PORT); default: a local Ray instance")
    p.add_argument("--max-parallel", type=int, default=None,
                   help="cells at once (default: local CPUs - 1; ray: the cluster's CPUs per cell)")
    p.add_argument("--retries", type=int, default=2, help="attempts after a failure or a dead worker (default 2)")
    p.add_argument("--seeds", default=None, help="comma-separated seeds, replacing the grid file's (e.g. 0,1,2)")
    p.add_argument("--methods", default=None,
                   help="comma-separated methods: run only these of the grid file's (e.g. samarl-srnn,samarl-ppo)")
    p.add_argument("--configs", default=None,
                   help="comma-separated configurations: run only these of the grid file's")
    p.add_argument("--out", default=None, help="sweep folder (default runs/sweeps/<grid name>)")
    p.add_argument("--retrain-stale", action="store_true",
                   help="done cells trained with other settings than the grid's now (an edited config file): "
                        "rename them <cell>.stale-<time> and retrain them (default: refuse, saying which)")
    p.add_argument("--status", action="store_true",
                   help="train nothing: write every run's state, env steps, evaluated point, test success and "
                        "wall time to <out>/runs.md and runs.csv, and print it")


def _seeds(text: str | None) -> list[int] | None:
    if text is None:
        return None
    try:
        seeds = [int(s) for s in text.replace(" ", ",").split(",") if s]
    except ValueError:
        raise ValueError(f"--seeds {text!r} must be comma-separated integers, e.g. 0,1,2") from None
    if not seeds:
        raise ValueError("--seeds names no seed")
    return seeds


def _names(text: str | None) -> list[str] | None:
    return None if text is None else [n for n in text.replace(" ", ",").split(",") if n]


def run(args: argparse.Namespace) -> int:
    from mrsan.sweep.run import run_sweep, sweep_folder

    if args.status:
        from mrsan.sweep.report import write_report

        narrowed = [f for f in ("seeds", "methods", "configs") if getattr(args, f) is not None]
        if narrowed:
            raise ValueError(f"--status reports every cell of the sweep folder; drop --{narrowed[0]}")

        md, csv_path, text = write_report(sweep_folder(args.grid, args.out))
        print(text + f"wrote {md}, {csv_path}")
        return 0
    if args.max_parallel is not None and args.max_parallel < 1:
        raise ValueError(f"--max-parallel {args.max_parallel} must be >= 1")
    if args.retries < 0:
        raise ValueError(f"--retries {args.retries} must be >= 0")
    outcome = run_sweep(args.grid, out=args.out, backend=args.backend, address=args.address,
                        max_parallel=args.max_parallel, retries=args.retries, seeds=_seeds(args.seeds),
                        methods=_names(args.methods), configs=_names(args.configs),
                        retrain_stale=args.retrain_stale)
    failed = sorted(n for n, s in outcome.items() if s == "failed")
    elsewhere = sorted(n for n, s in outcome.items() if s == "elsewhere")
    folder = sweep_folder(args.grid, args.out)
    print(f"sweep {folder}: {sum(s == 'done' for s in outcome.values())} of {len(outcome)} cells done"
          + (f"; running in another process: {', '.join(elsewhere)} (rerun once it ends)" if elsewhere else "")
          + (f"; failed: {', '.join(failed)} (see <cell>/error.txt; rerun to retry)" if failed else "")
          + f"\nresults: mrsan table {folder}; curves: mrsan plot curves {folder} --out curves.png")
    return 1 if failed else 0
