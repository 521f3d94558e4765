"""``mrsan bench env|train|profile|learn|soak``: throughput, profile and learning benchmarks.

Results go to stdout (``--json``: JSON only, status lines on stderr). A file is written only
when asked: ``--out`` alone writes the repository's ``results/bench/<what>.json`` (found from
the package, not the current directory), ``--out PATH`` writes PATH.
"""

from __future__ import annotations

import argparse
import json
import sys

from mrsan.commands.bench_output import DEFAULT_OUT, resolve_out
from mrsan.run_info import repository_root


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("what", choices=["env", "train", "profile", "learn", "soak"],
                   help="env: simulator throughput; train: training env-steps/s per extractor; "
                        "profile: where one PPO iteration's time goes and the share of the CPU's "
                        "multiply-add rate it reaches (--config, default Table I's SAMARL at 90° 10&3); "
                        "learn: the learning ladder (validation success vs env steps); soak: random and "
                        "ORCA episodes of every Table I configuration with every physics invariant checked")
    p.add_argument("--json", action="store_true", help="print the results as JSON")
    p.add_argument("--episodes", type=int, default=10_000, help="soak: episodes per configuration and driver")
    p.add_argument("--seconds", type=float, default=3.0, help="measuring time per case (env)")
    p.add_argument("--out", nargs="?", const=DEFAULT_OUT,
                   help="write the results: --out alone writes the repository's results/bench/<what>.json, "
                        "--out PATH writes PATH (default: write nothing)")
    p.add_argument("--env-steps", type=int, help="budget per run (train: default 20000; learn: the stage's)")
    p.add_argument("--backends", default="supersuit,native", help="vec backends to measure (train)")
    p.add_argument("--threads", type=int, default=1, help="torch threads (train)")
    p.add_argument("--cases", help="train: comma-separated cases, from mlp, samarl, samarl-srnn, samarl-ppo (the strict "
                   "Table I configurations), samarl-v2, samarl-srnn-v2, samarl-ppo-v2 (the same as the v2 grid "
                   "trains them: configs/sweeps/table1_v2.yaml's set: and method_set: keys; the default: these "
                   "seven) and samarl-shared-view (SAMARL whose critic reads the actor's view features)")
    p.add_argument("--compile", action="store_true", help="train: with train.compile true (default: as mrsan train, eager)")
    p.add_argument("--config", help="profile: the experiment YAML to profile (default configs/samarl_fov90_h10_r3.yaml)")
    p.add_argument("--iterations", type=int, default=6, help="profile: rollout+update iterations timed")
    p.add_argument("--stages", help="learn: comma-separated stages (default S1,S2,S3,S4)")
    p.add_argument("--seeds", type=int, default=1, help="learn: seeds per stage")
    p.add_argument("--first-seed", type=int, default=0, help="learn: first training seed")
    p.add_argument("--method", default="samarl", help="learn: samarl, samarl-ppo, samarl-srnn or mlp")
    p.add_argument("--preset", help="learn: PPO preset (default or paper)")
    p.add_argument("--set", action="append", metavar="SECTION.KEY=VALUE",
                   help="learn: override a setting, e.g. --set ppo.minibatches=4 (repeatable); train: the same, for "
                        "every case but the MLP yardstick, which keeps the defaults")
    p.add_argument("--label", help="learn: name of this variant in learn.json (default: the preset)")
    p.add_argument("--eval-every", type=int, help="learn: validation interval in env steps (default: the stage's)")
    p.add_argument("--eval-episodes", type=int, default=64, help="learn: validation cases")
    p.add_argument("--runs", help="learn: folder of the run folders (default runs/bench_learn)")
    p.add_argument("--figure", help="learn: figure path (default with --out alone: the repository's "
                                    "results/figures/learning_ladder.png; else none)")
    p.add_argument("--report", action="store_true",
                   help="learn: print the seed-averaged summary of the results file as Markdown (and draw "
                        "--figure if given); train nothing")
    p.add_argument("--only", help="learn --report: comma-separated variant labels to include")


def _table(results: dict) -> str:
    lines = ["case            envs  env-steps/s  agent-steps/s"]
    for c in results["cases"]:
        name = f"{c['humans']}h&{c['robots']}r"
        for w in c["world"]:
            lines.append(f"world {name:9s} {w['num_envs']:4d} {w['env_steps_per_s']:12.0f} {w['agent_steps_per_s']:14.0f}")
        p = c["parallel_env"]
        lines.append(f"pettingzoo {name:4s} {1:4d} {p['env_steps_per_s']:12.0f} {p['agent_steps_per_s']:14.0f}")
        for o in c["orca"]:
            lines.append(f"orca {name:10s} {o['num_envs']:4d} {'':12s} {o['agent_steps_per_s']:14.0f}")
        if c["rvo2_do_step"]:
            lines.append(f"rvo2 doStep {name:3s} {1:4d} {'':12s} {c['rvo2_do_step']['agent_steps_per_s']:14.0f}")
            lines.append(f"  ratios to RVO2: world(16) {c['ratio_world16_to_rvo2']:.2f}x, "
                         f"orca(16) {c['ratio_orca16_to_rvo2']:.2f}x")
    lines.append(f"fresh-process start (warm cache): {results['startup_s']:.2f} s")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    if args.what == "learn" and args.out == DEFAULT_OUT and not args.figure:
        args.figure = str(repository_root() / "results" / "figures" / "learning_ladder.png")
    if args.what == "learn" and args.report:  # reads the results file: --out PATH, else the repository's
        args.out = resolve_out(args.out or DEFAULT_OUT, "learn")
    else:
        args.out = resolve_out(args.out, args.what)
    if args.what == "env":
        from mrsan.bench.env_bench import run_env_bench
        from mrsan.run_info import write_json

        results = run_env_bench(args.seconds)
        print(json.dumps(results, indent=2) if args.json else _table(results))
        if args.out:
            print(f"wrote {write_json(args.out, results)}", file=sys.stderr if args.json else sys.stdout)
        return 0
    if args.what == "soak":
        from mrsan.bench.soak import run_soak, soak_table
        from mrsan.run_info import write_json

        if args.episodes < 1:
            raise ValueError(f"--episodes={args.episodes} is not allowed; must be >= 1")
        results = run_soak(args.episodes)
        print(json.dumps(results, indent=2) if args.json else soak_table(results))
        if args.out:
            print(f"wrote {write_json(args.out, results)}", file=sys.stderr if args.json else sys.stdout)
        return 0
    if args.what == "profile":
        from mrsan.bench.train_profile import run_profile_bench

        return run_profile_bench(args)
    if args.what == "learn":
        from mrsan.bench.learn_bench import run_learn_bench

        return run_learn_bench(args)
    from mrsan.bench.train_bench import run_train_bench

    return run_train_bench(args)
