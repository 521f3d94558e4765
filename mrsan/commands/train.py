"""``mrsan train CONFIG [--env-steps N] [--out DIR] [--seed S]``: train or resume a method.

The experiment's ``method`` picks the trainer (:func:`trainer`): learned methods (``samarl``,
``samarl-ppo``, ``samarl-srnn`` and any config with a ``model`` section) use PPO/MAPPO
(``mrsan.marl.train``); ``cadrl`` uses the CADRL trainer (``baselines.cadrl_train``). Both
write the same run folder (``mrsan.run_folder``). Rerunning the same command on the same
``--out`` resumes.
"""

from __future__ import annotations

import argparse
import importlib
from dataclasses import dataclass
from pathlib import Path

from mrsan.typed_config import ConfigError

TRAINABLE = ("samarl", "samarl-ppo", "samarl-srnn", "cadrl")


@dataclass(frozen=True)
class Trainer:
    """A trainer: its module's ``train(exp, out, *, env_steps, seed, progress_bar)`` writes a run folder."""

    module: str
    #: takes ``train.init_actor_from`` (a sweep's curriculum starts it from another cell's policy)
    warm_starts: bool


PPO_TRAINER = Trainer("mrsan.marl.train", warm_starts=True)
#: methods with a trainer of their own; every other trainable method trains with PPO/MAPPO
TRAINERS = {"cadrl": Trainer("baselines.cadrl_train", warm_starts=False)}


def trainer(method: str) -> Trainer:
    """The trainer of ``method``."""
    return TRAINERS.get(method, PPO_TRAINER)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("config", help="experiment YAML (configs/*.yaml)")
    p.add_argument("--env-steps", type=int, help="budget in environment steps (overrides train.env_steps; "
                                                 "for CADRL a cap on top of cadrl.rl_episodes)")
    p.add_argument("--out", help="run folder (default runs/<config name>)")
    p.add_argument("--seed", type=int, help="training seed (overrides train.seed / cadrl.seed)")
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")


def run(args: argparse.Namespace) -> int:
    from mrsan.experiment import load_experiment

    exp = load_experiment(args.config)
    out = Path(args.out or Path("runs") / exp.name)
    if exp.method not in TRAINABLE and "model" not in exp.sections:
        raise ConfigError(f"{args.config}: method {exp.method!r} is not trained; trainable methods are "
                          f"{', '.join(TRAINABLE)} (or any config with a model section)")
    train = importlib.import_module(trainer(exp.method).module).train
    path = train(exp, out, env_steps=args.env_steps, seed=args.seed,
                 progress_bar=False if args.no_progress else None)
    print(f"run folder: {path}")
    return 0
