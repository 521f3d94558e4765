"""Fast validation rollouts during training: a fixed suite of cases stepped as one batch.

All validation episodes run together (``mrsan.env.world.play_batch``), so the policy gets
one forward pass per decision for every robot of every episode. The actor reads only
the local keys; outcomes follow the evaluation's definitions (SPEC §7).
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from mrsan.env.config import EnvConfig
from mrsan.env.seeds import suite_seeds
from mrsan.env.parallel_env import episode_outcome
from mrsan.env.world import play_batch

Predict = Callable[[dict[str, np.ndarray]], np.ndarray]


def validation_seeds(cfg: EnvConfig, n: int) -> np.ndarray:
    """The config's validation suite: disjoint from training and test seeds."""
    return np.asarray(suite_seeds(cfg, n, "validation"), dtype=np.int64)


def run_validation(predict: Predict, cfg: EnvConfig, seeds: np.ndarray) -> dict[str, float]:
    """Success/collision/timeout rates and mean per-robot (undiscounted) return over ``seeds``."""
    world, returns, _ = play_batch(cfg, seeds, predict)
    outcomes = np.array([episode_outcome(world.collision[e], bool(world.reached[e].all()))
                         for e in range(len(seeds))])
    success = outcomes == "success"
    rate = lambda o: float((outcomes == o).mean())  # noqa: E731
    return {"success_rate": rate("success"), "collision_human_rate": rate("collision_human"),
            "collision_robot_rate": rate("collision_robot"), "timeout_rate": rate("timeout"),
            "mean_return": float(returns.mean()),
            "mean_time_success": float((world.t[success] * cfg.time_step).mean()) if success.any() else float("nan")}
