"""Parameter-sharing vectorization: N robots × E env copies as one per-robot SB3 ``VecEnv``.

``TeamVecEnv`` is the SB3 side shared by both backends: VecEnv index = copy · N + robot,
``seed()`` for ``PPO(seed=N)``, an unbounded action Box (the env bounds waypoints by their
norm, SB3 must not clip per axis), bool ``dones``, per-robot info dicts with
``TimeLimit.truncated`` on truncation and each robot's own ``terminal_observation``, and
``get_attr("render_mode")`` for VecMonitor/VecNormalize. Backends:

- ``supersuit`` (``mrsan.marl.supersuit_vec``): ParallelEnv copies through SuperSuit's
  ``pettingzoo_env_to_vec_env_v1`` + concatenation, optionally across processes;
- ``native`` (``BatchedVecEnv`` here): all copies in one ``BatchedWorld``, one numba call per
  step — the same episodes for the same seed, without the per-step dict plumbing.

``make_vec_env`` (``mrsan.marl.vec_factory``) picks the backend; it lives apart so that
neither backend module imports the other.

Env copy k's case stream is a function of (reset seed, k) in both, so copies never share a
stream; without a seed one entropy seed is drawn.

Each robot's training observation is the env's own (local) observation plus ``global`` =
the env's joint state (``env.state()``) and the robot's one-hot id, for the centralized
critic (``JointStateObservations``; the native backend reads the same numbers from the
world's buffers). The env itself never puts the joint state into an agent's observation.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np
from gymnasium import spaces
from pettingzoo.utils.wrappers import BaseParallelWrapper
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices

from mrsan.env.actions import check_finite_actions
from mrsan.env.config import EnvConfig
from mrsan.env.observations import observation_space
from mrsan.env.parallel_env import CircleCrossingEnv, collision_kind, episode_outcome
from mrsan.env.seeds import TRAIN_SEED_LIMIT
from mrsan.env.world import BatchedWorld

def derive_seed(seed: int, copy_index: int) -> int:
    """Case seed of env copy ``copy_index`` when the vector env is reset with ``seed``."""
    state = np.random.SeedSequence([int(seed) % 2**63, int(copy_index)]).generate_state(1, np.uint64)[0]
    return int(state % np.uint64(TRAIN_SEED_LIMIT))


#: Bound of the action Box that SB3 sees (SB3 requires finite bounds).
TRAINING_ACTION_BOUND = 1e6


def unbounded_action_space(space: spaces.Box) -> spaces.Box:
    """The env's action Box widened to ±1e6, as SB3 sees it.

    SB3 clips Box actions per component to the space's bounds before the env sees them;
    for a waypoint that the env then scales onto the disc by its norm, a per-axis clip bends
    its direction (both components saturated make an exact diagonal). With bounds no Gaussian
    policy reaches, SB3's clip is a no-op and the env's norm projection is the only bound
    (SPEC §3).
    """
    return spaces.Box(-TRAINING_ACTION_BOUND, TRAINING_ACTION_BOUND, space.shape, dtype=np.float32)


class JointStateObservations(BaseParallelWrapper):
    """Adds ``global`` = ``env.state()`` + the agent's one-hot id to every agent's observation."""

    def __init__(self, env):
        super().__init__(env)
        cfg = env.unwrapped.cfg
        self._ids = np.eye(cfg.num_robots, dtype=np.float32)
        self._index = {a: i for i, a in enumerate(env.possible_agents)}
        self._space = observation_space(cfg.num_robots, cfg.num_humans, cfg.history, with_global=True,
                                        perception=cfg.perception)

    def observation_space(self, agent):
        return self._space

    def _with_state(self, obs: dict) -> dict:
        state = self.env.state().astype(np.float32)
        return {a: {**o, "global": np.concatenate([state, self._ids[self._index[a]]])} for a, o in obs.items()}

    def reset(self, seed: int | None = None, options: dict | None = None):
        obs, infos = self.env.reset(seed=seed, options=options)
        return self._with_state(obs), infos

    def step(self, actions):
        obs, rewards, terms, truncs, infos = self.env.step(actions)
        return self._with_state(obs), rewards, terms, truncs, infos


class TeamVecEnv(VecEnv):
    """SB3 VecEnv of ``num_copies`` teams of N robots (see module docstring)."""

    def __init__(self, cfg: EnvConfig, num_copies: int):
        if num_copies < 1:
            raise ValueError(f"num_copies={num_copies} must be >= 1")
        self.cfg = cfg
        self.num_copies = num_copies
        self.num_robots = cfg.num_robots
        template = CircleCrossingEnv(cfg)
        agent = template.possible_agents[0]
        self.render_mode = None
        super().__init__(num_copies * cfg.num_robots,
                         observation_space(cfg.num_robots, cfg.num_humans, cfg.history, with_global=True,
                                           perception=cfg.perception),
                         unbounded_action_space(template.action_space(agent)))
        self._pending_seed: int | None = None
        self._actions: np.ndarray | None = None

    # subclasses implement these two
    def _reset_all(self, seed: int) -> dict[str, np.ndarray]:
        raise NotImplementedError

    def step_wait(self):
        raise NotImplementedError

    def seed(self, seed: int | None = None) -> Sequence[None | int]:
        self._pending_seed = None if seed is None else int(seed)
        return [self._pending_seed] * self.num_envs

    def reset(self):
        seed = self._pending_seed
        if seed is None:  # never let the copies start as identical clones
            seed = int(np.random.SeedSequence().generate_state(1)[0])
        self._pending_seed = None
        return self._reset_all(seed)

    def step_async(self, actions: np.ndarray) -> None:
        actions = np.asarray(actions, dtype=np.float32).reshape(self.num_envs, -1)
        check_finite_actions(actions.reshape(self.num_envs // self.num_robots, self.num_robots, -1))
        self._actions = actions

    def close(self) -> None:
        pass

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        n = len(self._get_indices(indices))
        if attr_name in ("render_mode", "cfg", "num_robots"):
            return [getattr(self, attr_name)] * n
        raise AttributeError(f"get_attr({attr_name!r}) is not available on the team vec env; "
                             "available: render_mode, cfg, num_robots")

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        raise AttributeError(f"set_attr({attr_name!r}) is not supported: env copies are built from one config")

    def env_method(self, method_name: str, *args, indices: VecEnvIndices = None, **kwargs) -> list[Any]:
        raise AttributeError(f"env_method({method_name!r}) is not supported on the team vec env")

    def env_is_wrapped(self, wrapper_class, indices: VecEnvIndices = None) -> list[bool]:
        return [False] * len(self._get_indices(indices))

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [None] * self.num_envs


class BatchedVecEnv(TeamVecEnv):
    """All env copies in one BatchedWorld; copy k replays the ParallelEnv's episodes for
    ``reset(seed=derive_seed(seed, k))`` and the case seeds that follow it."""

    def __init__(self, cfg: EnvConfig, num_copies: int = 1):
        super().__init__(cfg, num_copies)
        self.world = BatchedWorld(cfg, num_copies)
        self._streams: list[np.random.Generator] = []

    def _obs(self) -> dict[str, np.ndarray]:
        return {k: v.reshape((self.num_envs,) + v.shape[2:]).copy() for k, v in self.world.obs.items()}

    def _reset_all(self, seed: int) -> dict[str, np.ndarray]:
        self._streams = []
        for k in range(self.num_copies):
            s = derive_seed(seed, k)
            self._streams.append(np.random.default_rng(s))
            self.world.reset_env(k, s)
        self.reset_infos = [{} for _ in range(self.num_envs)]
        return self._obs()

    def step_wait(self):
        w, N = self.world, self.num_robots
        w.step(self._actions.reshape(self.num_copies, N, -1).astype(np.float64))
        done_copies = w.decision.terminated | w.decision.truncated
        rewards = w.decision.rewards.reshape(-1).astype(np.float32)
        dones = np.repeat(done_copies, N)
        infos = [{"env_steps": int(w.decision.steps_done[i // N])} for i in range(self.num_envs)]
        obs = self._obs()
        for k in np.flatnonzero(done_copies):
            outcome = episode_outcome(w.episode.collision[k], bool(w.robots.reached[k].all()))
            truncated = bool(w.decision.truncated[k] and not w.decision.terminated[k])
            for i in range(N):
                info = infos[k * N + i]
                info["outcome"] = outcome
                info["collision"] = collision_kind(int(w.episode.collision[k, i]))
                info["TimeLimit.truncated"] = truncated
                info["terminal_observation"] = {key: v[k * N + i].copy() for key, v in obs.items()}
            w.reset_env(int(k), int(self._streams[k].integers(0, TRAIN_SEED_LIMIT)))
        if done_copies.any():
            fresh = self._obs()
            for key in obs:
                rows = np.repeat(done_copies, N)
                obs[key][rows] = fresh[key][rows]
        return obs, rewards, dones, infos
