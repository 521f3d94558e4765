"""``mrsan eval``: evaluate one method on one configuration's fixed test suite.

    mrsan eval --method orca --config configs/env/fov90_h10_r3.yaml --out results/eval/orca_fov90_h10_r3

CONFIG is an experiment YAML (``mrsan.experiment``); its ``env:`` section is the
configuration, its ``method:`` the default for ``--method`` and its optional ``eval:``
section (keys: ``episodes``, ``workers``, ``suite``) the defaults for those flags.
Writes, each atomically (temporary file + rename, so an interrupted run never leaves a
half-written file over an older one):

* ``OUT/episodes.csv`` — one row per test case (columns: ``mrsan.eval.runner``);
* ``OUT/summary.json`` and ``OUT/summary.md`` — raw metrics with 95 % bootstrap CIs and
  the social score "F_SC (reconstruction)" (``mrsan.eval.metrics``);
* ``OUT/run.json`` — method, checkpoint, configuration name, requested and resolved env
  config, suite seeds, git commit, command line, wall time, training budget of the
  checkpoint (if its metadata says); its paths relative to the repository root when inside
  the checkout (``mrsan.stored_paths``).
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime as dt
import platform
import shlex
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from mrsan.stored_paths import stored_path, strip_checkout
from mrsan.eval.budget import training_budget, training_seed
from mrsan.run_info import git_info, write_atomic, write_json
from mrsan.typed_config import ConfigError, from_mapping


@dataclass(frozen=True)
class EvalSection:
    """The ``eval:`` section of an experiment file (CLI flags override it)."""

    episodes: int = 500
    workers: int = 1
    suite: Literal["test", "validation", "held-out"] = "test"

    def validate(self) -> None:
        if self.episodes < 1:
            raise ConfigError(f"episodes={self.episodes} is not allowed; must be >= 1")
        if self.workers < 1:
            raise ConfigError(f"workers={self.workers} is not allowed; must be >= 1")


def machine_info() -> dict:
    """The CPU and numeric libraries behind an evaluation. Episodes are bit-identical on the
    same CPU model; another CPU (other SIMD kernels in torch, other libm) can change the
    last bits of a value and with them a few of 500 episodes (README, Interpretations)."""
    import numba  # here, not at the top: the CLI parses arguments before loading torch
    import numpy
    import torch

    cpu = platform.processor() or ""
    try:
        with open("/proc/cpuinfo") as fh:
            cpu = next((line.split(":", 1)[1].strip() for line in fh if line.startswith("model name")), cpu)
    except OSError:
        pass
    return {"cpu": cpu, "torch_cpu_capability": torch.backends.cpu.get_cpu_capability(),
            "torch": torch.__version__, "numpy": numpy.__version__, "numba": numba.__version__}


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--method", help="registry name (orca, orca-full, cadrl, cadrl-full, samarl-ppo, "
                   "samarl-srnn, samarl, or a registered one); default: the config's method")
    p.add_argument("--checkpoint", default=None, help="checkpoint of a learned method")
    p.add_argument("--config", required=True, help="experiment YAML with an env: section")
    p.add_argument("--episodes", type=int, default=None, help="test cases (default 500 or eval.episodes)")
    p.add_argument("--workers", type=int, default=None, help="worker processes (default 1 or eval.workers)")
    p.add_argument("--suite", choices=("test", "validation", "held-out"), default=None,
                   help="which fixed seed suite (default test; held-out: the test cases from 500 on, "
                        "which no table evaluates)")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    from mrsan.eval import registry
    from mrsan.eval.metrics import summarize, summary_markdown
    from mrsan.eval.runner import episode_env_config, evaluate
    from mrsan.eval.suites import make_suite
    from mrsan.experiment import load_experiment

    exp = load_experiment(args.config)
    section = exp.parse("eval", lambda s: from_mapping(EvalSection, s, prefix="eval."))
    method = args.method or exp.method
    if not method:
        raise ValueError(f"no method: pass --method or set method: in {args.config}")
    spec = registry.get(method)
    episodes = args.episodes if args.episodes is not None else section.episodes
    workers = args.workers if args.workers is not None else section.workers
    kind = args.suite or section.suite
    if episodes < 1 or workers < 1:
        raise ValueError("--episodes and --workers must be >= 1")
    if kind == "held-out":  # the test cases from 500 on (mrsan heldout)
        from mrsan.eval.heldout import held_out_suite

        suite = held_out_suite(exp.env, episodes)
    else:
        suite = make_suite(exp.env, episodes, kind)
    out = Path(args.out)

    started = dt.datetime.now(dt.timezone.utc)
    t0 = time.perf_counter()
    policy = registry.load_policy(method, args.checkpoint, exp.env)
    resolved = episode_env_config(method, exp.env, policy)
    df = evaluate(method, args.checkpoint, exp.env, suite.seeds, workers=workers,
                  progress=not args.no_progress, policy=policy if workers == 1 else None)
    wall = time.perf_counter() - t0
    summary = summarize(df, t_max=resolved.time_limit, d_u=resolved.discomfort_dist)
    summary["method"] = method
    summary["config"] = suite.name
    title = f"{spec.display} on {suite.name} ({kind} suite)"

    budget = training_budget(args.checkpoint, policy)
    if budget and budget.get("source") != "policy":  # the metadata file it was read from
        budget["source"] = stored_path(budget["source"])
    path_args = ("checkpoint", "config", "out")
    run_meta = {
        "method": method,
        "label": spec.display,
        "learned": spec.learned,
        "privileged": spec.privileged,
        "checkpoint": stored_path(args.checkpoint),
        "training_budget": budget,
        "training_seed": training_seed(args.checkpoint),
        "config": suite.name,
        "config_path": stored_path(args.config),
        "experiment": exp.name,
        "suite": {"kind": kind, "index": suite.index, "episodes": len(suite),
                  "first_seed": suite.seeds[0], "last_seed": suite.seeds[-1]},
        "env": dataclasses.asdict(exp.env),
        "resolved_env": dataclasses.asdict(resolved),
        "workers": workers,
        "git": git_info(),
        "command": strip_checkout(shlex.join(sys.argv)),
        "args": {k: stored_path(v) if k in path_args else v for k, v in vars(args).items() if not k.startswith("_")},
        "python": platform.python_version(),
        "machine": machine_info(),
        "started_utc": started.isoformat(timespec="seconds"),
        "wall_time_s": round(wall, 3),
    }
    write_atomic(out / "episodes.csv", df.to_csv(index=False))
    write_json(out / "summary.json", summary)
    write_atomic(out / "summary.md", summary_markdown(summary, title))
    write_json(out / "run.json", run_meta)
    m = summary["metrics"]
    sc = summary["social_score"]
    print(f"{title}: success {100 * m['success_rate']['value']:.1f}%  "
          f"{sc['label']} {sc['value'] if sc['value'] is None else round(sc['value'], 1)}  "
          f"({len(df)} episodes, {wall:.1f} s) -> {out}")
    return 0
