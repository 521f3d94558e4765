"""``mrsan table1``: the main job — evaluate every method on Table I's three configurations.

For each configuration (``configs/env/<config>.yaml``) and each method it runs
``mrsan eval`` on the 500-case test suite into ``results/eval/<method>_<config>/``, using
the shipped checkpoint ``results/checkpoints/<file>_<config>.{zip,pt}`` for learned
methods. A learned method without a shipped checkpoint is skipped and its cells say
"not trained yet"; nothing is ever retrained here. Finally ``mrsan table`` writes
``results/table1.{md,csv,tex}``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from mrsan.env.config import TABLE1_SETTINGS

# method -> checkpoint file stem (None: needs no checkpoint)
METHODS = {
    "orca": None, "orca-full": None,
    "cadrl": "cadrl", "cadrl-full": "cadrl",
    "samarl-ppo": "samarl_ppo", "samarl-srnn": "samarl_srnn", "samarl": "samarl",
}
CHECKPOINT_SUFFIXES = (".zip", ".pt")


def shipped_checkpoint(folder: Path, stem: str, config: str) -> Path | None:
    for suffix in CHECKPOINT_SUFFIXES:
        path = folder / f"{stem}_{config}{suffix}"
        if path.is_file():
            return path
    return None


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--episodes", type=int, default=500, help="test cases per configuration (default 500)")
    p.add_argument("--workers", type=int, default=2, help="evaluation worker processes (default 2)")
    p.add_argument("--methods", default=",".join(METHODS),
                   help="comma-separated subset of methods to (re)evaluate; the table shows all present")
    p.add_argument("--checkpoints", default="results/checkpoints", help="folder of shipped checkpoints")
    p.add_argument("--eval-dir", default="results/eval", help="where evaluation folders go")
    p.add_argument("--out", default="results/table1", help="table path without suffix")


def run(args: argparse.Namespace) -> int:
    from mrsan.cli import main as cli

    methods = [m for m in args.methods.split(",") if m]
    unknown = [m for m in methods if m not in METHODS]
    if unknown:
        raise ValueError(f"--methods has {unknown[0]!r}; Table I methods are {', '.join(METHODS)}")
    for config in TABLE1_SETTINGS:
        for method in methods:
            stem = METHODS[method]
            out = str(Path(args.eval_dir) / f"{method}_{config}")
            cmd = ["eval", "--method", method, "--config", f"configs/env/{config}.yaml",
                   "--episodes", str(args.episodes), "--workers", str(args.workers), "--out", out]
            if stem is not None:
                ckpt = shipped_checkpoint(Path(args.checkpoints), stem, config)
                if ckpt is None:
                    print(f"{method} on {config}: no shipped checkpoint in {args.checkpoints} -> not trained yet")
                    continue
                cmd += ["--checkpoint", str(ckpt)]
            code = cli(cmd)
            if code:
                return code
    # the table shows every Table I evaluation present, also those of earlier runs of this
    # command (``--methods`` only limits what is re-evaluated now)
    present = [str(Path(args.eval_dir) / f"{m}_{c}") for c in TABLE1_SETTINGS for m in METHODS
               if (Path(args.eval_dir) / f"{m}_{c}" / "run.json").is_file()]
    if not present:
        raise ValueError("nothing was evaluated")
    return cli(["table", *present, "--out", args.out])
