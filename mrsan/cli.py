"""The ``mrsan`` command line: one subcommand per job, each implemented in its own module.

Every command module exposes ``add_arguments(parser)`` and ``run(args) -> int``. Config and
input errors print one line (``mrsan: error: …``) and exit 2, never a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from mrsan.typed_config import ConfigError

# name -> (module, help)
COMMANDS = {
    "render": ("mrsan.commands.render", "write an animated GIF of one episode"),
    "bench": ("mrsan.commands.bench", "throughput benchmarks (results/bench/)"),
    "train": ("mrsan.commands.train", "train or resume a method from an experiment YAML"),
    "eval": ("mrsan.commands.eval", "evaluate a method on a configuration's fixed test suite"),
    "table1": ("mrsan.commands.table1", "the main job: evaluate every method on Table I and build it"),
    "heldout": ("mrsan.commands.heldout", "check test-suite results on held-out test cases no table evaluates"),
    "table": ("mrsan.commands.table", "build Table I from evaluation folders or a sweep folder"),
    "sweep": ("mrsan.commands.sweep", "train and evaluate a grid of runs (local process pool or Ray)"),
    "diagnose": ("mrsan.commands.diagnose", "why episodes fail: every collision with what the robot had seen"),
    "plot": ("mrsan.commands.plot", "figures: trajectories of one test case, learning curves with seed CIs"),
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="mrsan", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    for name, (module, help_text) in COMMANDS.items():
        p = sub.add_parser(name, help=help_text)
        p.set_defaults(_module=module)
        importlib.import_module(module).add_arguments(p)
    return parser


INTERRUPTED = 130  # the exit status of an interrupted command (SIGINT / SIGTERM), as shells report it


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(importlib.import_module(args._module).run(args) or 0)
    except (ConfigError, ValueError, FileNotFoundError) as err:
        print(f"mrsan: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("mrsan: interrupted; everything written so far is kept", file=sys.stderr)
        return INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
