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
    """Outcome rates and diagnostics over ``seeds`` (one episode each).

    Joint outcomes (SPEC §7): ``success_rate``, ``collision_human_rate``,
    ``collision_robot_rate``, ``timeout_rate``. Per robot: ``robot_goal_rate`` (robots at their
    goal at the end), ``closest_goal_distance`` (closest approach to the goal, m, mean),
    ``final_goal_distance`` (distance at the end, m, mean; 0 for robots that arrived),
    ``discomfort_fraction`` (local steps within the discomfort distance of a human, over
    navigating steps), ``mean_return`` (undiscounted decision rewards), ``mean_time_success``.
    A collapse into hovering shows as timeouts with a small ``closest_goal_distance``.
    """
    world, returns, _ = play_batch(cfg, seeds, predict)
    outcomes = np.array([episode_outcome(world.episode.collision[e], bool(world.robots.reached[e].all()))
                         for e in range(len(seeds))])
    success = outcomes == "success"
    rate = lambda o: float((outcomes == o).mean())  # noqa: E731
    final = np.where(world.robots.reached, 0.0, world.goal_distances())
    ep = world.episode
    navigating = np.where(ep.reach_step >= 0, ep.reach_step, ep.t[:, None])
    return {"success_rate": rate("success"), "collision_human_rate": rate("collision_human"),
            "collision_robot_rate": rate("collision_robot"), "timeout_rate": rate("timeout"),
            "robot_goal_rate": float(world.robots.reached.mean()),
            "closest_goal_distance": float(np.where(world.robots.reached, 0.0,
                                                     world.closest_goal_distance).mean()),
            "final_goal_distance": float(final.mean()),
            "discomfort_fraction": float(world.episode.discomfort_steps.sum() / max(int(navigating.sum()), 1)),
            "mean_return": float(returns.mean()),
            "mean_time_success": (float((world.episode.t[success] * cfg.time_step).mean())
                                  if success.any() else float("nan"))}
