"""ORCA baseline (SPEC §6, Table I row "ORCA"): every robot runs ORCA on what it observes.

Each robot, independently and from its own observation only, builds an ORCA crowd in
its current frame (history slot L−1) out of

* itself at the origin, with its own velocity from ``self`` (px, py, vx, vy, ρ, gx, gy,
  v_pref, θ) and a preferred velocity toward its goal at v_pref, slowing down linearly
  within 1 m of it (CrowdNav's ORCA);
* every *visible* human and robot (mask = 1): relative position, world-frame velocity,
  radius (columns 0–4 of its row). Under ``perception: belief`` the mask is 1 for a
  believed entity too (seen before, not forgotten), so ORCA also avoids where it believes
  an unseen agent to be, at its last seen velocity.

Everyone gets the ORCA radius r + 0.01 + safety_space (0.15 m) and the humans' ORCA
parameters (``orca_neighbor_dist``, ``orca_max_neighbors``, ``orca_time_horizon``); the
robot's max speed is its v_pref. One step of the numba RVO2 port
(:func:`mrsan.sim.orca.orca_crowd_step`) gives the robot's new ORCA velocity, which is
its *desired* velocity: :func:`mrsan.eval.policy.velocity_action` turns it into a
direct-mode action, so the SPEC §2 dynamics limits apply as to every other method.

With ``perception: fov`` a robot only avoids what its FOV shows; the ``orca-full``
registry variant sets ``perception: full`` (privileged reference row, SPEC §6).
ORCA assumes reciprocity: it takes half the avoidance effort, while humans (who cannot
see robots) take none — that is the method as specified, not tuned here.
"""

from __future__ import annotations

import math
from typing import Mapping

import numpy as np
from numba import njit

from mrsan.env.config import EnvConfig
from mrsan.eval.policy import LocalObs, Policy, velocity_action
from mrsan.sim.orca import make_orca_scratch, orca_crowd_step

ORCA_RADIUS_PAD = 0.01  # CrowdNav's ORCA radius = r + 0.01 + safety_space


@njit(cache=True)
def _append_visible(entities, mask, pad, v_pref, pos, vel, pref, radius, max_speed, n):
    """Append the visible rows of ``entities`` ([K, D] relative, D = 5 or 7; columns 0–4
    read) as ORCA agents from slot n; their preferred velocity is their current one.
    Returns the next free slot."""
    for j in range(entities.shape[0]):
        if mask[j] > 0.5:
            pos[n, 0] = entities[j, 0]
            pos[n, 1] = entities[j, 1]
            vel[n, 0] = entities[j, 2]
            vel[n, 1] = entities[j, 3]
            pref[n, 0] = entities[j, 2]
            pref[n, 1] = entities[j, 3]
            radius[n] = entities[j, 4] + pad
            max_speed[n] = v_pref  # others' new velocities are not used
            n += 1
    return n


@njit(cache=True)
def orca_desired_velocity(self_vec, humans, humans_mask, robots, robots_mask, pad,
                          neighbor_dist, max_neighbors, time_horizon, time_step,
                          pos, vel, pref, radius, max_speed, out_pos, out_vel,
                          s_idx, s_dist, s_lines):
    """New ORCA velocity (vx, vy) of the robot whose current frame is given.

    self_vec [9]; humans [M, D], humans_mask [M]; robots [K, D], robots_mask [K] (one
    frame, relative positions; D = 5, or 7 under ``belief``). pos … out_vel are [1+M+K, 2] / [1+M+K] work arrays,
    s_* the ORCA scratch; nothing is allocated here.
    """
    v_pref = self_vec[7]
    gx = self_vec[5] - self_vec[0]
    gy = self_vec[6] - self_vec[1]
    d = math.hypot(gx, gy)
    pos[0, 0] = 0.0
    pos[0, 1] = 0.0
    vel[0, 0] = self_vec[2]
    vel[0, 1] = self_vec[3]
    if d > 1.0:
        pref[0, 0] = gx / d * v_pref
        pref[0, 1] = gy / d * v_pref
    else:  # slow down over the last metre (CrowdNav)
        pref[0, 0] = gx * v_pref
        pref[0, 1] = gy * v_pref
    radius[0] = self_vec[4] + pad
    max_speed[0] = v_pref
    n = _append_visible(humans, humans_mask, pad, v_pref, pos, vel, pref, radius, max_speed, 1)
    n = _append_visible(robots, robots_mask, pad, v_pref, pos, vel, pref, radius, max_speed, n)
    orca_crowd_step(pos[:n], vel[:n], pref[:n], radius[:n], max_speed[:n], time_step,
                    neighbor_dist, max_neighbors, time_horizon, out_pos[:n], out_vel[:n],
                    s_idx, s_dist, s_lines)
    return out_vel[0, 0], out_vel[0, 1]


class ORCAPolicy(Policy):
    """Decentralized ORCA for every robot, in direct action mode (see module docstring)."""

    name = "orca"
    action_mode = "direct"

    def __init__(self, env_cfg: EnvConfig | None = None):
        self.env_cfg: EnvConfig | None = None
        self._shape: tuple[int, int] | None = None
        if env_cfg is not None:
            self.reset(env_cfg)

    def reset(self, env_cfg: EnvConfig) -> None:
        cfg = env_cfg.replace(action_mode=self.action_mode) if env_cfg.action_mode != self.action_mode else env_cfg
        self.env_cfg = cfg
        self._pad = ORCA_RADIUS_PAD + cfg.orca_safety_space
        shape = (cfg.num_humans, max(cfg.num_robots - 1, 1))
        if shape != self._shape:
            self._shape = shape
            n = 1 + shape[0] + shape[1]
            f = np.float64
            self._work = (np.zeros((n, 2), f), np.zeros((n, 2), f), np.zeros((n, 2), f),
                          np.zeros(n, f), np.zeros(n, f), np.zeros((n, 2), f), np.zeros((n, 2), f))
            self._scratch = make_orca_scratch(n, cfg.orca_max_neighbors, f)

    def desired_velocity(self, obs: LocalObs) -> tuple[float, float]:
        cfg = self.env_cfg
        return orca_desired_velocity(
            obs["self"][-1], obs["humans"][-1], obs["humans_mask"][-1], obs["robots"][-1],
            obs["robots_mask"][-1], self._pad, cfg.orca_neighbor_dist, cfg.orca_max_neighbors,
            cfg.orca_time_horizon, cfg.time_step, *self._work, *self._scratch)

    def act(self, observations: Mapping[str, LocalObs]) -> dict[str, np.ndarray]:
        if self.env_cfg is None:
            raise RuntimeError("ORCAPolicy.act() before reset(env_cfg)")
        cfg = self.env_cfg
        actions = {}
        for agent, obs in observations.items():
            v = self.desired_velocity(obs)
            actions[agent] = velocity_action(obs["self"][-1], v, cfg)
        return actions


def load_policy(checkpoint: str | None, env_cfg: EnvConfig) -> ORCAPolicy:
    """Registry loader: ORCA has no parameters to load, so ``checkpoint`` is ignored."""
    return ORCAPolicy(env_cfg)
