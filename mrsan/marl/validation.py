"""Fast validation rollouts during training: a fixed suite of cases stepped as one batch.

All validation episodes run together in one ``BatchedWorld`` (E = episodes), so the policy
gets one forward pass per decision for every robot of every episode. The actor reads only
the local keys; outcomes follow the evaluation's definitions (SPEC §7).
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from mrsan.env.config import EnvConfig
from mrsan.env.seeds import suite_seeds
from mrsan.env.world import COLL_HUMAN, COLL_ROBOT, BatchedWorld

Predict = Callable[[dict[str, np.ndarray]], np.ndarray]


def validation_seeds(cfg: EnvConfig, n: int) -> np.ndarray:
    """The config's validation suite: disjoint from training and test seeds."""
    return np.asarray(suite_seeds(cfg, n, "validation"), dtype=np.int64)


def run_validation(predict: Predict, cfg: EnvConfig, seeds: np.ndarray) -> dict[str, float]:
    """Success/collision/timeout rates and mean per-robot (undiscounted) return over ``seeds``."""
    E, N = len(seeds), cfg.num_robots
    world = BatchedWorld(cfg, E)
    for e, s in enumerate(seeds):
        world.reset_env(e, int(s))
    returns = np.zeros((E, N))
    while True:
        live = ~(world.terminated | world.truncated)
        if not live.any():
            break
        obs = {k: v.reshape((E * N,) + v.shape[2:]) for k, v in world.obs.items()}
        actions = np.asarray(predict(obs), dtype=np.float64).reshape(E, N, world.action_dim)
        world.step(actions, live)
        returns[live] += world.rewards[live]
    coll = world.collision
    human = (coll & COLL_HUMAN).any(axis=1)
    robot = (coll & COLL_ROBOT).any(axis=1) & ~human
    success = world.reached.all(axis=1) & ~human & ~robot
    timeout = ~success & ~human & ~robot
    return {"success_rate": float(success.mean()), "collision_human_rate": float(human.mean()),
            "collision_robot_rate": float(robot.mean()), "timeout_rate": float(timeout.mean()),
            "mean_return": float(returns.mean()),
            "mean_time_success": float((world.t[success] * cfg.time_step).mean()) if success.any() else float("nan")}
