"""The one policy interface every method plugs into (learned, ORCA, CADRL, user methods).

Execution is decentralized: ``act`` receives each robot's *own* observation (the env's
Dict without the critic-only ``global`` key) and returns each robot's action in the
env's action space. A policy declares the ``action_mode`` it acts in; baselines that
choose a desired velocity use ``direct`` mode and ``velocity_action`` so the velocity goes
through the same robot dynamics as every other method (SPEC §3).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Mapping

import numpy as np

from mrsan.env.config import EnvConfig
from mrsan.sim.dynamics import track_velocity

LocalObs = Mapping[str, np.ndarray]


def strip_global(observations: Mapping[str, Mapping[str, np.ndarray]]) -> dict[str, dict[str, np.ndarray]]:
    """Per-robot observations with the critic-only ``global`` key removed."""
    return {a: {k: v for k, v in o.items() if k != "global"} for a, o in observations.items()}


class Policy(ABC):
    """A method that drives every robot from its own observation."""

    name: str = "policy"
    action_mode: str = "macro"
    #: True if ``act_batch`` is implemented: the runner then plays many episodes at once
    supports_batch: bool = False

    def reset(self, env_cfg: EnvConfig) -> None:
        """Called before every episode with the env's config (default: remember it)."""
        self.env_cfg = env_cfg

    @abstractmethod
    def act(self, observations: Mapping[str, LocalObs]) -> dict[str, np.ndarray]:
        """One action per robot id, from that robot's own observation only."""

    def act_batch(self, observations: Mapping[str, np.ndarray]) -> np.ndarray:
        """Actions [B, act_dim] for a batch of robots' own observations (local keys, batch first).

        Each row depends only on that robot's observation (decentralized execution)."""
        raise NotImplementedError(f"{self.name} does not act on batches")

    def required_env(self) -> dict:
        """EnvConfig keys this policy must act under: its action mode (a learned policy adds
        the action-space keys it was trained with). The runner applies them to every episode."""
        return {"action_mode": self.action_mode}

    def check_env(self, env_cfg: EnvConfig) -> None:
        """Raise a one-line ValueError if this policy cannot drive an env of ``env_cfg``."""
        if env_cfg.action_mode != self.action_mode:
            raise ValueError(f"{self.name} acts in action_mode={self.action_mode!r} but the env "
                             f"uses {env_cfg.action_mode!r}")


def velocity_action(self_obs: np.ndarray, desired_velocity: np.ndarray, cfg: EnvConfig) -> np.ndarray:
    """Direct-mode action [a_x/a_max, a_y/a_max, Δθ/Δθ_max] tracking a desired velocity.

    ``self_obs`` is the robot's current self vector (px, py, vx, vy, ρ, gx, gy, v_pref, θ).
    """
    vx, vy, theta = float(self_obs[2]), float(self_obs[3]), float(self_obs[8])
    ax, ay, theta_cmd = track_velocity(vx, vy, theta, float(desired_velocity[0]),
                                       float(desired_velocity[1]), cfg.max_accel, cfg.max_turn,
                                       cfg.min_turn_radius, cfg.time_step, cfg.rotate_in_place_speed)
    turn = (theta_cmd - theta + np.pi) % (2 * np.pi) - np.pi
    return np.array([ax / cfg.max_accel, ay / cfg.max_accel,
                     np.clip(turn / cfg.max_turn, -1.0, 1.0)], dtype=np.float32)
