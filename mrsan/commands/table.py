"""``mrsan table DIR... [--out STEM]``: Table I from evaluation folders or sweep folders.

Each DIR is an evaluation folder (``mrsan eval --out``: its ``run.json`` names method and
configuration) or a sweep folder (``mrsan sweep``: every finished cell's evaluation, its
row named after the cell's method and hyperparameter variant). With ``--out STEM`` it writes
``STEM.md``, ``STEM.csv`` and ``STEM.tex`` (see :mod:`mrsan.eval.table`): success rate and
social score per method × configuration beside the paper's numbers — mean ± 95 % CI over
seeds where a cell has several — raw metrics with CIs per seed, and "not trained yet" / "not
evaluated yet" for the paper's methods with no evaluation. Columns are the configurations
that were evaluated, a custom one named by its config's ``name:``; ``--paper-grid`` draws the
paper's full grid instead.

Where it goes: one sweep folder writes ``<sweep>/table.*``; evaluation folders without
``--out`` print the Markdown table and write nothing, so a table of your own folders never
lands in a file you did not name. The repository's ``results/table1.{md,csv,tex}`` is the
shipped Table I, and ``results/table1_v2.{md,csv,tex}`` the v2 grid's: ``mrsan table1`` writes
both; an ``--out`` that points there is refused unless ``--overwrite-shipped`` is given.
``--title`` and ``--note`` head the Markdown (and the LaTeX caption and comments).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

SHIPPED_SUFFIXES = (".md", ".csv", ".tex")
SHIPPED_STEMS = ("table1", "table1_v2")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("eval_dirs", nargs="+", metavar="DIR",
                   help="folders written by `mrsan eval --out`, or `mrsan sweep` folders")
    p.add_argument("--out", default=None, metavar="STEM",
                   help="write STEM.md, STEM.csv and STEM.tex (a .md/.csv/.tex suffix is dropped). Default: "
                        "<sweep>/table for one sweep folder; for evaluation folders, print the Markdown "
                        "table to stdout and write nothing: run anywhere, even in the repository, it "
                        "replaces no file; the three files go only where you name them")
    p.add_argument("--paper-grid", action="store_true",
                   help="the paper's full grid: its three columns and every method, 'not trained yet' "
                        "where missing, other configurations in the raw metrics only (default: the "
                        "evaluated columns, custom ones named by their config's name:)")
    p.add_argument("--title", default=None,
                   help="the Markdown heading and LaTeX caption (default: Table I's)")
    p.add_argument("--note", action="append", default=[], metavar="TEXT",
                   help="a paragraph under the heading, before the table (repeatable): what sets it apart")
    p.add_argument("--overwrite-shipped", action="store_true",
                   help="allow --out to replace the repository's shipped results/table1{,_v2}.* (which "
                        "`mrsan table1` writes); refused without it")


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


def shipped_table_paths() -> list[Path]:
    """The repository's shipped tables, ``results/table1.{md,csv,tex}`` and Table I v2's
    ``results/table1_v2.{md,csv,tex}``."""
    from mrsan.run_info import repository_root

    return [repository_root() / "results" / f"{stem}{suffix}" for stem in SHIPPED_STEMS
            for suffix in SHIPPED_SUFFIXES]


def check_not_shipped(out_stem: str, allowed: bool) -> None:
    """A one-line error if ``OUT_STEM.{md,csv,tex}`` would replace the shipped table."""
    stem = Path(out_stem).expanduser()
    targets = {stem.with_name(stem.name + s).resolve() for s in SHIPPED_SUFFIXES}
    hit = [p for p in shipped_table_paths() if p.resolve() in targets]
    if hit and not allowed:
        raise ValueError(f"--out {out_stem} would overwrite the shipped Table I {hit[0].with_suffix('.*')} "
                         "(written by `mrsan table1`); choose another --out, or pass --overwrite-shipped")


def run(args: argparse.Namespace) -> int:
    from mrsan.eval.table import build_table, table_markdown, write_table
    from mrsan.sweep.run import is_sweep

    folders, labels, notes = expand_dirs(args.eval_dirs)
    out = args.out
    sweeps = [d for d in args.eval_dirs if is_sweep(d)]
    if out is None and len(args.eval_dirs) == 1 and sweeps:
        out = str(Path(sweeps[0]) / "table")
    if out is not None and Path(out).suffix in SHIPPED_SUFFIXES:  # --out t.md: the stem t
        out = str(Path(out).with_suffix(""))
    paper_grid = args.paper_grid  # `mrsan table1` passes it, with --overwrite-shipped
    if out is not None:
        check_not_shipped(out, args.overwrite_shipped)
    for note in notes:
        print(note, file=sys.stdout if out is not None else sys.stderr)  # stdout: the table alone
    if not folders:
        raise ValueError("no finished evaluation in " + ", ".join(args.eval_dirs))
    # a sweep's table shows only its own rows and columns; evaluation folders get the paper's rows
    from mrsan.eval.table import DEFAULT_TITLE

    table = build_table(folders, labels=labels, only_present=bool(sweeps) and not paper_grid, paper_grid=paper_grid,
                        title=args.title or DEFAULT_TITLE, notes=args.note)
    if out is None:
        sys.stdout.write(table_markdown(table))
        for w in table.warnings:
            print(f"mrsan table: warning: {w}", file=sys.stderr)
        print("mrsan table: printed only; --out STEM writes STEM.md, .csv and .tex", file=sys.stderr)
        return 0
    paths = write_table(table, out)
    print("wrote " + ", ".join(str(p) for p in paths))
    return 0
