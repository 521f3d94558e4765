"""``mrsan heldout EVAL_DIR... [--out STEM]``: re-evaluate test-suite results on held-out cases.

Each EVAL_DIR is an ``mrsan eval`` folder of the test suite (``results/eval/...``). Its method,
checkpoint and configuration (its ``run.json``) are evaluated again on as many held-out cases
(the test slot's cases from 500 on, :mod:`mrsan.eval.heldout`) into
``<eval-dir>/<parent>-<name>/``, cached like ``mrsan table1``'s cells (same checkpoint, config,
episodes and code: nothing is evaluated again). ``STEM.md`` and ``STEM.json`` set the two success
rates side by side with the CI of their difference.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("eval_dirs", nargs="+", metavar="EVAL_DIR", help="`mrsan eval` folders of the test suite")
    p.add_argument("--episodes", type=int, default=None,
                   help="held-out cases per folder (default: as many as its test evaluation)")
    p.add_argument("--workers", type=int, default=2, help="evaluation worker processes (default 2)")
    p.add_argument("--eval-dir", default="results/heldout", help="where the held-out evaluations go")
    p.add_argument("--out", default="results/heldout/heldout", help="comparison table path without suffix")


def run(args: argparse.Namespace) -> int:
    from mrsan.eval.runner import shared_workers

    with shared_workers(args.workers):  # the workers start once for every cell, not once per cell
        return _run(args)


def _run(args: argparse.Namespace) -> int:
    from mrsan.cli import main as cli
    from mrsan.commands.table1 import CELL_FILE, cached, cell_key
    from mrsan.eval import heldout as heldout_module
    from mrsan.eval.heldout import compare, heldout_markdown
    from mrsan.run_info import file_sha256, write_atomic, write_json
    from mrsan.stored_paths import resolve_stored

    rows = []
    for d in map(Path, args.eval_dirs):
        if not (d / "run.json").is_file() or not (d / "summary.json").is_file():
            raise FileNotFoundError(f"{d}: no run.json / summary.json; is it an `mrsan eval --out` folder?")
        run_info = json.loads((d / "run.json").read_text())
        kind = run_info.get("suite", {}).get("kind", "test")
        if kind != "test":
            raise ValueError(f"{d} was evaluated on the {kind} suite; mrsan heldout compares test-suite evaluations")
        if run_info.get("derived_from") and run_info.get("privileged"):
            # a privileged row derived from its FOV row (360°) would repeat that row's episodes; a cell
            # copied from the same checkpoint bytes (table1's copy_evaluation) is evaluated as itself
            raise ValueError(f"{d} is derived from {run_info['derived_from']['folder']}; pass that folder instead")
        test = json.loads((d / "summary.json").read_text())
        episodes = args.episodes or int(test["episodes"])
        config = resolve_stored(run_info["config_path"])
        ckpt = resolve_stored(run_info["checkpoint"]) if run_info.get("checkpoint") else None
        folder = Path(args.eval_dir) / f"{d.resolve().parent.name}-{d.name}"
        key = cell_key(run_info["method"], Path(config), episodes, ckpt) | {
            "suite": "held-out", "suite_code": file_sha256(heldout_module.__file__)}
        if cached(folder, key):
            print(f"{d}: cached ({folder}; same checkpoint, config, cases and code)")
        else:
            cmd = ["eval", "--method", run_info["method"], "--config", str(config), "--suite", "held-out",
                   "--episodes", str(episodes), "--workers", str(args.workers), "--out", str(folder)]
            cmd += ["--checkpoint", str(ckpt)] if ckpt else []
            (folder / CELL_FILE).unlink(missing_ok=True)
            code = cli(cmd)
            if code:
                return code
            write_json(folder / CELL_FILE, key)
        row = compare(test, json.loads((folder / "summary.json").read_text()))
        row.update(label=run_info.get("label", run_info["method"]), method=run_info["method"],
                   config=run_info["config"], seed=run_info.get("training_seed"), test_folder=str(d),
                   held_out_folder=str(folder))
        rows.append(row)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(out.with_name(out.name + ".md"), heldout_markdown(rows))
    write_json(out.with_name(out.name + ".json"), {"rows": rows})
    print(heldout_markdown(rows))
    print(f"wrote {out}.md, {out}.json")
    return 0
