"""``mrsan table DIR... [--out results/table1]``: Table I from evaluation folders or sweep folders.

Each DIR is an evaluation folder (``mrsan eval --out``: its ``run.json`` names method and
configuration) or a sweep folder (``mrsan sweep``: every finished cell's evaluation, its
row named after the cell's method and hyperparameter variant). Writes ``OUT.md``,
``OUT.csv`` and ``OUT.tex`` (see :mod:`mrsan.eval.table`): success rate and social score per
method × configuration beside the paper's numbers — mean ± 95 % CI over seeds where a cell
has several — raw metrics with CIs per seed, and "not trained yet" / "not evaluated yet" for
every method with no evaluation. OUT defaults to ``<sweep>/table`` for one sweep folder,
else ``results/table1``.
"""

from __future__ import annotations

import argparse
from pathlib import Path


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("eval_dirs", nargs="+", metavar="DIR",
                   help="folders written by `mrsan eval --out`, or `mrsan sweep` folders")
    p.add_argument("--out", default=None,
                   help="output path without suffix (default: <sweep>/table for one sweep, else results/table1)")


def expand_dirs(dirs: list[str]) -> tuple[list[str], dict[str, tuple[str, str]], list[str]]:
    """Evaluation folders, their (row, column) names (sweep cells: the cell's group and grid
    configuration), and notes on unfinished cells."""
    from mrsan.sweep.run import is_sweep, sweep_cells

    folders, labels, notes = [], {}, []
    for d in dirs:
        if not is_sweep(d):
            folders.append(d)
            continue
        cells = sweep_cells(d)
        missing = [c["name"] for c in cells if not c["done"]]
        if missing:
            notes.append(f"{d}: {len(missing)} of {len(cells)} cells not finished yet ({', '.join(missing[:5])}"
                         + (", …" if len(missing) > 5 else "") + "); the table has the finished ones")
        for c in cells:
            if c["done"]:
                folder = str(Path(c["folder"]) / "eval")
                folders.append(folder)
                labels[folder] = (c["group"], c["config"])
    return folders, labels, notes


def run(args: argparse.Namespace) -> int:
    from mrsan.eval.table import build_table, write_table
    from mrsan.sweep.run import is_sweep

    folders, labels, notes = expand_dirs(args.eval_dirs)
    for note in notes:
        print(note)
    if not folders:
        raise ValueError("no finished evaluation in " + ", ".join(args.eval_dirs))
    out = args.out
    if out is None:
        sweeps = [d for d in args.eval_dirs if is_sweep(d)]
        out = str(Path(sweeps[0]) / "table") if len(args.eval_dirs) == 1 and sweeps else "results/table1"
    # a sweep's table shows only its own rows and columns; evaluation folders get the paper's layout
    table = build_table(folders, labels=labels, only_present=any(is_sweep(d) for d in args.eval_dirs))
    paths = write_table(table, out)
    print("wrote " + ", ".join(str(p) for p in paths))
    return 0
