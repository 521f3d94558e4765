"""``mrsan/CircleCrossing-v0``: the PettingZoo ParallelEnv of robots crossing an ORCA crowd.

Agents are ``robot_0 … robot_{N-1}``; all stay in ``env.agents`` until the episode ends
(any collision or all robots at goal terminates, the time limit truncates), then all
leave together. Observations are the Dict of ``mrsan.env.observations`` (the robot's own
view only); the joint state is ``env.state()`` / ``env.state_space`` (PettingZoo's
convention), never part of an agent's observation. Actions are
``Box(-1, 1, (2,))`` waypoints in macro mode or ``Box(-1, 1, (3,))`` =
[a_x/a_max, a_y/a_max, Δθ/Δθ_max] in direct mode. Finite values outside the box are
accepted: a waypoint (and a direct-mode acceleration) longer than 1 is scaled onto the unit
disc by its norm, keeping its direction (SPEC §2, §3); Δθ is clamped. The simulation itself lives in
``BatchedWorld`` (here with one env).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from mrsan.env.config import EnvConfig, make_env_config
from mrsan.env.observations import observation_space, state_dim, state_space
from mrsan.env.seeds import TRAIN_SEED_LIMIT
from mrsan.env.world import COLL_HUMAN, COLL_ROBOT, BatchedWorld

ENV_ID = "mrsan/CircleCrossing-v0"


def episode_outcome(collision: np.ndarray, all_reached: bool) -> str:
    """success / collision_human / collision_robot / timeout for one finished episode."""
    if (collision & COLL_HUMAN).any():
        return "collision_human"
    if (collision & COLL_ROBOT).any():
        return "collision_robot"
    return "success" if all_reached else "timeout"


def collision_kind(flags: int) -> str | None:
    if flags & COLL_HUMAN:
        return "human"
    if flags & COLL_ROBOT:
        return "robot"
    return None


class CircleCrossingEnv(ParallelEnv):
    metadata = {"name": ENV_ID, "render_modes": ["rgb_array"], "render_fps": 8,
                "is_parallelizable": True}

    def __init__(self, config: EnvConfig | None = None, render_mode: str | None = None):
        self.cfg = config or EnvConfig()
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"render_mode={render_mode!r} is not supported; use None or 'rgb_array'")
        self.render_mode = render_mode
        n = self.cfg.num_robots
        self.possible_agents = [f"robot_{i}" for i in range(n)]
        self.agents: list[str] = []
        self.world = BatchedWorld(self.cfg, 1, record=render_mode is not None)
        self._obs_spaces = {a: observation_space(n, self.cfg.num_humans, self.cfg.history,
                                                 perception=self.cfg.perception)
                            for a in self.possible_agents}
        self.state_space = state_space(n, self.cfg.num_humans)
        self._state_dim = state_dim(n, self.cfg.num_humans)
        self._act_spaces = {a: spaces.Box(-1.0, 1.0, (self.world.action_dim,), dtype=np.float32)
                            for a in self.possible_agents}
        self._seed_rng = np.random.default_rng()
        self.case_seed: int | None = None
        self._renderer = None

    # PettingZoo API --------------------------------------------------------------
    def observation_space(self, agent: str) -> spaces.Dict:
        return self._obs_spaces[agent]

    def action_space(self, agent: str) -> spaces.Box:
        return self._act_spaces[agent]

    def state(self) -> np.ndarray:
        """The joint state: every robot's 9-vector and at-goal flag, then every human's 5-vector."""
        return self.world.obs["global"][0, 0, :self._state_dim].copy()

    def reset(self, seed: int | None = None, options: dict | None = None):
        """Start an episode. ``seed`` fixes the test case; without it the next case seed is
        drawn (below ``TRAIN_SEED_LIMIT``, so never a test case) from the stream of the
        last seed given, or from entropy."""
        if seed is not None:
            self._seed_rng = np.random.default_rng(seed)
            case_seed = int(seed)
        else:
            case_seed = int(self._seed_rng.integers(0, TRAIN_SEED_LIMIT))
        self.case_seed = case_seed
        self.world.reset_env(0, case_seed)
        self.agents = list(self.possible_agents)
        obs = self._observations()
        infos = {a: {"case_seed": case_seed} for a in self.agents}
        return obs, infos

    def step(self, actions: dict[str, Any]):
        if not self.agents:
            raise RuntimeError("step() called on a finished episode; call reset() first")
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise ValueError(f"actions are missing for {missing}; every live agent "
                             f"({self.agents}) needs one")
        want = (self.world.action_dim,)
        batch = np.empty((1, len(self.possible_agents), want[0]), dtype=np.float64)
        for i, agent in enumerate(self.possible_agents):
            a = np.asarray(actions[agent], dtype=np.float64)
            if a.shape != want:
                raise ValueError(f"action for {agent} has shape {a.shape}; expected {want} "
                                 f"for action_mode={self.cfg.action_mode!r}")
            batch[0, i] = a
        w = self.world
        w.step(batch)
        terminated = bool(w.decision.terminated[0])
        truncated = bool(w.decision.truncated[0])
        obs = self._observations()
        rewards = {a: float(w.decision.rewards[0, i]) for i, a in enumerate(self.possible_agents)}
        terms = {a: terminated for a in self.possible_agents}
        truncs = {a: truncated for a in self.possible_agents}
        infos = {}
        for i, a in enumerate(self.possible_agents):
            flags = int(w.episode.collision[0, i])
            info = {
                "reached_goal": bool(w.decision.reached_now[0, i]),
                "at_goal": bool(w.robots.reached[0, i]),
                "collision": collision_kind(flags),
                "collision_human": bool(flags & COLL_HUMAN),
                "collision_robot": bool(flags & COLL_ROBOT),
                # min surface distance to any human during this decision, while navigating
                # (inf once parked: humans walk through parked robots)
                "min_human_distance": float(w.decision.min_human_distance[0, i]),
                "env_steps": int(w.decision.steps_done[0]),
            }
            if terminated or truncated:
                info["outcome"] = episode_outcome(w.episode.collision[0], bool(w.robots.reached[0].all()))
            infos[a] = info
        if terminated or truncated:
            self.agents = []
        return obs, rewards, terms, truncs, infos

    def render(self):
        if self.render_mode is None:
            return None
        from mrsan.env.render import render_frame

        return render_frame(self)

    def close(self):
        self._renderer = None

    # helpers ---------------------------------------------------------------------
    def _observations(self) -> dict[str, dict[str, np.ndarray]]:
        o = self.world.obs
        return {a: {k: buf[0, i].copy() for k, buf in o.items() if k != "global"}
                for i, a in enumerate(self.possible_agents)}

    @property
    def unwrapped(self) -> "CircleCrossingEnv":
        return self

    def robot_states(self) -> np.ndarray:
        """[N, 9] px, py, vx, vy, radius, gx, gy, v_pref, theta at the current step."""
        return self.world.robot_states(0)

    def human_states(self) -> np.ndarray:
        """[M, 5] px, py, vx, vy, radius at the current step."""
        return self.world.human_states(0)


def make_env(render_mode: str | None = None, config: EnvConfig | None = None, **overrides: Any):
    """``mrsan.make_env``: YAML-key overrides on top of ``config`` (or the defaults)."""
    if config is not None:
        cfg = config.replace(**overrides) if overrides else config
    else:
        cfg = make_env_config(overrides)
    return CircleCrossingEnv(cfg, render_mode=render_mode)
