"""Training throughput: what Table I trains, beside an MLP, for a fixed env-step budget.

Runs ``mrsan.marl.train.train`` on 90° 10&3 (no validation, no mid-run checkpoints) in one
process for the MLP extractor (the default model with ``extractor: mlp``: the yardstick)
and for each learned method's Table I configuration as it is trained (its
``configs/<method>_fov90_h10_r3.yaml``: SAMARL with its ST critic, SAMARL-SRNN, SAMARL-PPO),
and each one as the v2 grid trains it (:data:`V2_CASES`: the grid file's ``set:`` and
``method_set:`` keys over that config; its 90° recipe of ``config_set:`` — the clone, the
behaviour-cloning term — is not a throughput setting and is left out),
plus, on request (``--cases``), variants of them (:data:`CASE_MODEL`), with the defaults of ``mrsan train``
(``--compile`` sets ``train.compile``), and reports env-steps/s (one Δt of the team)
after the first rollout and update (the rate a long run trains at; one-time costs such as
compiling are left out, and the whole-run rate is given beside it), agent-steps/s and the
ratio to the MLP of the same run. Both vec backends can be measured (``--backends``).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
from pathlib import Path

import yaml

from mrsan.bench.learn_bench import parse_set
from mrsan.run_info import write_json

#: case -> the Table I config it trains (None: the default model with the MLP extractor)
CASES = {"mlp": None, "samarl": "configs/samarl_fov90_h10_r3.yaml",
         "samarl-srnn": "configs/samarl_srnn_fov90_h10_r3.yaml", "samarl-ppo": "configs/samarl_ppo_fov90_h10_r3.yaml",
         "samarl-shared-view": "configs/samarl_fov90_h10_r3.yaml"}
#: model keys a case sets over its config (a variant, measured beside the config as trained)
CASE_MODEL = {
    # issue 29: the critic reads the actor's view features (detached) instead of running an
    # ST-transformer of its own over the same view
    "samarl-shared-view": {"critic_kwargs": {"local_extractor": "actor"}},
}
#: the v2 grid (issue 28) and the cases that measure its settings: case -> the method whose
#: Table I config it trains with the grid's ``set:`` and ``method_set:`` keys over it
V2_GRID = "configs/sweeps/table1_v2.yaml"
V2_CASES = {"samarl-v2": "samarl", "samarl-srnn-v2": "samarl-srnn", "samarl-ppo-v2": "samarl-ppo"}
CASES |= {case: CASES[method] for case, method in V2_CASES.items()}
#: the cases a run measures when ``--cases`` is not given: the Table I configurations, strict and v2
DEFAULT_CASES = ("mlp", "samarl", "samarl-srnn", "samarl-ppo", *V2_CASES)


def extractor_of(exp) -> str:
    """The features extractor an experiment trains (its model section over its method's architecture)."""
    from mrsan.table1_definition import with_method_model

    return with_method_model(exp.method, exp.sections.get("model")).get("extractor", "st_transformer")


def v2_settings(case: str) -> dict[str, dict]:
    """section -> keys that the v2 grid's ``set:`` and ``method_set:`` give a v2 case's method."""
    from mrsan.run_info import repository_root
    from mrsan.sweep.grid import load_grid

    grid = load_grid(repository_root() / V2_GRID)
    out: dict[str, dict] = {}
    for key, value in {**grid.set, **grid.method_set.get(V2_CASES[case], {})}.items():
        section, _, name = key.partition(".")
        out.setdefault(section, {})[name] = value
    return out


def _experiment(case: str, env_steps: int, backend: str, threads: int, tmp: Path, compiled: bool = False,
                overrides: dict[str, dict] | None = None):
    from mrsan.experiment import load_experiment
    from mrsan.run_info import repository_root

    if CASES[case] is None:
        data = {"name": f"bench_{case}", "method": "samarl",
                "env": {"fov_deg": 90, "num_humans": 10, "num_robots": 3},
                "model": {"extractor": "mlp", "centralized_critic": True}}
    else:
        data = yaml.safe_load((repository_root() / CASES[case]).read_text())
    if case in CASE_MODEL:
        data["model"] = dict(data.get("model") or {}) | CASE_MODEL[case]
    for section, keys in (v2_settings(case) if case in V2_CASES else {}).items():
        data[section] = dict(data.get(section) or {}) | keys
    data["train"] = dict(data.get("train") or {}) | {
        "env_steps": env_steps, "eval_episodes": 0, "checkpoint_minutes": 1e6, "progress_bar": False,
        "vec_backend": backend, "torch_threads": threads}
    if compiled:  # otherwise train.compile keeps its default (what `mrsan train` does)
        data["train"]["compile"] = True
    if CASES[case] is not None:  # --set: the MLP yardstick keeps the defaults
        for section, keys in (overrides or {}).items():
            data[section] = dict(data.get(section) or {}) | keys
    path = tmp / f"{case}_{backend}.yaml"
    path.write_text(yaml.safe_dump(data))
    return load_experiment(path)


def steady_env_steps_per_s(progress_csv: Path) -> float | None:
    """Env-steps/s from SB3's log rows after the first rollout and update, i.e. without the
    one-time costs (imports, building, compiling). None for a run of fewer than 3 rollouts.

    The elapsed time of a row is ``time/total_timesteps / time/fps``: SB3 computes ``fps``
    from nanosecond timers, so this is precise to about 1/fps, whereas ``time/time_elapsed``
    is whole seconds (a 10 s run would be off by up to 10 %). Logs without those two
    columns fall back to ``time/time_elapsed``. Both read one ``learn`` call (a bench run makes
    one; SB3 restarts its clock at each call)."""
    import pandas as pd

    log = pd.read_csv(progress_csv)
    if {"time/fps", "time/total_timesteps"} <= set(log.columns):
        log = log[["time/env_steps", "time/total_timesteps", "time/fps"]].dropna()
        log = log[log["time/fps"] > 0]
        elapsed = log["time/total_timesteps"] / log["time/fps"]
    else:
        log = log[["time/env_steps", "time/time_elapsed"]].dropna()
        elapsed = log["time/time_elapsed"]
    if len(log) < 3:
        return None
    steps = log["time/env_steps"]
    return float((steps.iloc[-1] - steps.iloc[1]) / max(elapsed.iloc[-1] - elapsed.iloc[1], 1e-9))


def run_train_bench(args: argparse.Namespace) -> int:
    from mrsan.marl.train import train

    env_steps = int(getattr(args, "env_steps", None) or 20_000)
    backends = [b for b in (getattr(args, "backends", None) or "supersuit,native").split(",") if b]
    threads = int(getattr(args, "threads", None) or 1)
    compiled = bool(getattr(args, "compile", False))
    overrides = parse_set(getattr(args, "set", None))
    cases = [c for c in (getattr(args, "cases", None) or ",".join(DEFAULT_CASES)).split(",") if c]
    unknown = [c for c in cases if c not in CASES]
    if unknown:
        raise ValueError(f"--cases: {unknown[0]!r} is not a case; choose from {', '.join(CASES)}")
    status = sys.stderr if getattr(args, "json", False) else sys.stdout  # --json: stdout is JSON only
    results = {"machine": {"python": platform.python_version(), "cpu_count": os.cpu_count()},
               "env": "fov90_h10_r3", "env_steps": env_steps, "torch_threads": threads,
               "compile": compiled, "configs": {k: v for k, v in CASES.items() if v and k in cases},
               "model_overrides": {k: v for k, v in CASE_MODEL.items() if k in cases},
               "v2_settings": {k: v2_settings(k) for k in V2_CASES if k in cases},
               "set": overrides, "runs": []}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for backend in backends:
            rates = {}
            for case in cases:
                exp = _experiment(case, env_steps, backend, threads, tmp, compiled, overrides)
                out = train(exp, tmp / f"run_{case}_{backend}", progress_bar=False)
                info = json.loads((out / "run.json").read_text())
                steady = steady_env_steps_per_s(out / "sb3" / "segment_1" / "progress.csv")
                if steady is None:  # too short to leave the first update out
                    print(f"{case}: fewer than 3 rollouts; the rate below is over the whole run "
                          "(raise --env-steps)", file=status)
                    steady = info["env_steps_per_s"]
                rates[case] = steady
                results["runs"].append({"case": case, "config": CASES[case], "model_overrides": CASE_MODEL.get(case),
                                        "extractor": extractor_of(exp),
                                        "backend": backend,
                                        "env_steps": info["env_steps"], "wall_s": info["wall_s"],
                                        "env_steps_per_s": steady, "agent_steps_per_s": steady * 3,
                                        "whole_run_env_steps_per_s": info["env_steps_per_s"]})
                print(f"{backend:9s} {case:18s} {steady:8.0f} env-steps/s after the first update "
                      f"({info['env_steps_per_s']:.0f} over the whole run of {info['wall_s']:.1f} s)",
                      flush=True, file=status)
            for r in results["runs"]:
                if r["backend"] == backend:
                    r["ratio_to_mlp"] = r["env_steps_per_s"] / rates["mlp"] if "mlp" in rates else None
    if getattr(args, "json", False):
        print(json.dumps(results, indent=2))
    if getattr(args, "out", None):
        print(f"wrote {write_json(args.out, results)}", file=status)
    return 0
