"""``mrsan diagnose collisions|behaviour --method M [--checkpoint P] --config C [--episodes N] [--out F]``.

Plays the method on the first N cases of the configuration's test suite and reports every
collision with what the robot had seen (see :mod:`mrsan.eval.collisions`): how many colliding
humans were in the robot's current view, in its history, or never seen; from which bearing
they came; how fast the robot was driving; where in the circle. ``--out`` writes the records
and the summary as JSON.

``behaviour`` (see :mod:`mrsan.eval.behaviour`): where the robots drive (distance from the
circle's centre while travelling, share of robot-time in the humans' band), collisions in the
first second against the start floor (robots standing still on the same cases), human
collisions by whether the human had been seen, timeouts, and where the decisions aim relative
to the heading. Default 100 test cases; ``--out`` writes the summary and the per-episode (with
whether it is a start-floor case) and per-robot records as JSON.
"""

from __future__ import annotations

import argparse
import json


def add_arguments(p: argparse.ArgumentParser) -> None:
    sub = p.add_subparsers(dest="what", required=True, metavar="WHAT")
    c = sub.add_parser("collisions", help="every collision on the test suite, with what the robot saw")
    c.add_argument("--method", required=True, help="registry name (orca, cadrl, samarl, ...)")
    c.add_argument("--checkpoint", default=None, help="checkpoint or run folder (learned methods, CADRL)")
    c.add_argument("--config", required=True, help="experiment YAML with an env: section")
    c.add_argument("--episodes", type=int, default=500, help="test cases (default 500: the whole suite)")
    c.add_argument("--out", default=None, help="write records and summary as JSON here")
    b = sub.add_parser("behaviour", help="where the robots drive, first-second collisions vs the start floor, "
                                         "unseen hits, waypoint directions")
    b.add_argument("--method", required=True, help="registry name (orca, cadrl, samarl, ...)")
    b.add_argument("--checkpoint", default=None, help="checkpoint or run folder (learned methods, CADRL)")
    b.add_argument("--config", required=True, help="experiment YAML with an env: section")
    b.add_argument("--episodes", type=int, default=100, help="test cases (default 100)")
    b.add_argument("--suite", choices=["test", "validation"], default="test", help="which cases (default test)")
    b.add_argument("--out", default=None, help="write summary and records as JSON here")


def run(args: argparse.Namespace) -> int:
    if args.what == "behaviour":
        return run_behaviour(args)
    from mrsan.eval.collisions import collision_records, summarize_collisions
    from mrsan.eval.suites import make_suite
    from mrsan.experiment import load_experiment
    from mrsan.stored_paths import stored_path, stored_provenance
    from mrsan.run_info import write_json

    env_cfg = load_experiment(args.config).env
    suite = make_suite(env_cfg, args.episodes, "test")
    records = collision_records(args.method, args.checkpoint, env_cfg, list(suite.seeds))
    summary = summarize_collisions(records, len(suite), env_cfg.fov_deg)
    print(json.dumps(summary, indent=2))
    if args.out:
        write_json(args.out, {"method": args.method, "checkpoint": stored_path(args.checkpoint), "config": suite.name,
                              "summary": summary, "records": records, "provenance": stored_provenance()})
        print(f"wrote {args.out}")
    return 0


def run_behaviour(args: argparse.Namespace) -> int:
    import math

    from mrsan.eval.behaviour import diagnose_behaviour, format_behaviour
    from mrsan.eval.suites import make_suite
    from mrsan.experiment import load_experiment
    from mrsan.stored_paths import stored_path, stored_provenance
    from mrsan.run_info import write_json

    env_cfg = load_experiment(args.config).env
    suite = make_suite(env_cfg, args.episodes, args.suite)
    rec, summary = diagnose_behaviour(args.method, args.checkpoint, env_cfg, list(suite.seeds))
    print(format_behaviour(summary, f"{args.method} on {suite.name} ({suite.kind} cases)"))
    if args.out:
        clean = lambda df: [{k: (None if isinstance(v, float) and math.isnan(v) else v)  # noqa: E731
                             for k, v in row.items()} for row in df.to_dict(orient="records")]
        write_json(args.out, {"method": args.method, "checkpoint": stored_path(args.checkpoint), "config": suite.name,
                              "suite": suite.kind, "summary": summary, "episodes": clean(rec.episodes),
                              "robots": clean(rec.robots), "provenance": stored_provenance()})
        print(f"wrote {args.out}")
    return 0
