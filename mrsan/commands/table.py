"""``mrsan table EVAL_DIR... [--out results/table1]``: Table I from evaluation folders.

Reads each folder's ``run.json`` (method, configuration) and ``summary.json`` and writes
``OUT.md``, ``OUT.csv`` and ``OUT.tex`` (see :mod:`mrsan.eval.table`): success rate and
social score per method × configuration beside the paper's numbers, raw metrics with
CIs, and "not trained yet" / "not evaluated yet" for every method with no evaluation.
"""

from __future__ import annotations

import argparse


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("eval_dirs", nargs="+", metavar="EVAL_DIR", help="folders written by `mrsan eval --out`")
    p.add_argument("--out", default="results/table1", help="output path without suffix (default results/table1)")


def run(args: argparse.Namespace) -> int:
    from mrsan.eval.table import build_table, write_table

    table = build_table(args.eval_dirs)
    paths = write_table(table, args.out)
    print("wrote " + ", ".join(str(p) for p in paths))
    return 0
