"""``mrsan train CONFIG [--env-steps N] [--out DIR] [--seed S]``: train or resume a method.

The experiment's ``method`` picks the trainer: learned methods (``samarl``, ``samarl-ppo``,
``samarl-srnn`` and any config with a ``model`` section) use PPO/MAPPO; ``cadrl`` uses
the CADRL trainer. Rerunning the same command on the same ``--out`` resumes.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from mrsan.typed_config import ConfigError

TRAINABLE = ("samarl", "samarl-ppo", "samarl-srnn", "cadrl")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("config", help="experiment YAML (configs/*.yaml)")
    p.add_argument("--env-steps", type=int, help="budget in environment steps (overrides train.env_steps)")
    p.add_argument("--out", help="run folder (default runs/<config name>)")
    p.add_argument("--seed", type=int, help="training seed (overrides train.seed)")
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")


def run(args: argparse.Namespace) -> int:
    from mrsan.experiment import load_experiment

    exp = load_experiment(args.config)
    out = Path(args.out or Path("runs") / exp.name)
    if exp.method not in TRAINABLE and "model" not in exp.sections:
        raise ConfigError(f"{args.config}: method {exp.method!r} is not trained; trainable methods are "
                          f"{', '.join(TRAINABLE)} (or any config with a model section)")
    if exp.method == "cadrl":
        from baselines.cadrl_train import train as train_cadrl

        path = train_cadrl(exp, out, env_steps=args.env_steps, seed=args.seed)
    else:
        from mrsan.marl.train import train

        path = train(exp, out, env_steps=args.env_steps, seed=args.seed,
                     progress_bar=False if args.no_progress else None)
    print(f"run folder: {path}")
    return 0
