"""Parameter-sharing vectorization: the ParallelEnv → a per-robot SB3 ``VecEnv``.

The only module that imports SuperSuit. SuperSuit's own SB3 bridge is broken with SB3 2.x
in ways that silently hurt learning, so ``make_vec_env`` uses SuperSuit's gymnasium-side
machinery (``pettingzoo_env_to_vec_env_v1`` per env copy, concatenated in one process or
across ``num_cpus`` processes) and ``SharedPolicyVecEnv`` is our own SB3 ``VecEnv`` on top:

- ``PPO(seed=N)`` works: ``seed()`` is implemented, and every env copy k derives its case
  stream from (seed, k), so no two copies ever share a stream, with one process or many
  (SuperSuit hands ``seed + process + env`` to each, which collides across processes, so
  the base seed travels in the reset options instead and the layout does not matter);
  without a seed, one entropy seed is drawn so copies still differ;
- time-limit truncation sets ``TimeLimit.truncated`` so SB3 bootstraps the final value;
- each robot's ``terminal_observation`` is its own (the env returns a fresh dict per robot);
- ``dones`` are bool, infos are per-robot dicts, ``get_attr("render_mode")`` works for
  VecMonitor and VecNormalize.

VecEnv index = copy · N + robot. Replace SuperSuit by swapping ``_supersuit_vector`` only.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np
from gymnasium import spaces
from pettingzoo.utils.wrappers import BaseParallelWrapper
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices

from mrsan.env.config import EnvConfig
from mrsan.env.parallel_env import CircleCrossingEnv
from mrsan.env.seeds import TRAIN_SEED_LIMIT


def derive_seed(seed: int, copy_index: int) -> int:
    """Case seed of env copy ``copy_index`` when the vector env is reset with ``seed``."""
    state = np.random.SeedSequence([int(seed) % 2**63, int(copy_index)]).generate_state(1, np.uint64)[0]
    return int(state % np.uint64(TRAIN_SEED_LIMIT))


BASE_SEED_OPTION = "mrsan_base_seed"


class _CopySeeding(BaseParallelWrapper):
    """Makes env copy k's case stream a function of (reset seed, k)."""

    def __init__(self, env: CircleCrossingEnv, copy_index: int):
        super().__init__(env)
        self.copy_index = copy_index

    def reset(self, seed: int | None = None, options: dict | None = None):
        options = dict(options or {})
        base = options.pop(BASE_SEED_OPTION, None)
        if base is not None:  # ignore SuperSuit's per-process offsets: layout-independent seeds
            seed = derive_seed(base, self.copy_index)
        return self.env.reset(seed=seed, options=options or None)


class _CopyFactory:
    """Picklable constructor of env copy k (SuperSuit calls it, possibly in a subprocess)."""

    def __init__(self, cfg: EnvConfig, copy_index: int):
        self.cfg = cfg
        self.copy_index = copy_index

    def __call__(self):
        import supersuit as ss

        return ss.pettingzoo_env_to_vec_env_v1(_CopySeeding(CircleCrossingEnv(self.cfg), self.copy_index))


def _supersuit_vector(cfg: EnvConfig, num_copies: int, num_cpus: int, obs_space, act_space):
    from supersuit.vector import MakeCPUAsyncConstructor

    fns = [_CopyFactory(cfg, k) for k in range(num_copies)]
    return MakeCPUAsyncConstructor(min(num_cpus, num_copies))(fns, obs_space, act_space)


class SharedPolicyVecEnv(VecEnv):
    """SB3 VecEnv over ``num_copies`` env copies × N robots (see module docstring)."""

    def __init__(self, cfg: EnvConfig, num_copies: int = 1, num_cpus: int = 1):
        if num_copies < 1:
            raise ValueError(f"num_copies={num_copies} must be >= 1")
        self.cfg = cfg
        self.num_copies = num_copies
        self.num_robots = cfg.num_robots
        template = CircleCrossingEnv(cfg)
        agent = template.possible_agents[0]
        obs_space: spaces.Dict = template.observation_space(agent)
        act_space: spaces.Box = template.action_space(agent)
        self.render_mode = template.render_mode
        self.venv = _supersuit_vector(cfg, num_copies, num_cpus, obs_space, act_space)
        super().__init__(num_copies * cfg.num_robots, obs_space, act_space)
        self._pending_seed: int | None = None
        self._actions: np.ndarray | None = None

    # --- seeding / reset -------------------------------------------------------
    def seed(self, seed: int | None = None) -> Sequence[None | int]:
        self._pending_seed = None if seed is None else int(seed)
        return [self._pending_seed] * self.num_envs

    def reset(self):
        seed = self._pending_seed
        if seed is None:  # never let the copies start as identical clones
            seed = int(np.random.SeedSequence().generate_state(1)[0])
        self._pending_seed = None
        obs, infos = self.venv.reset(seed=seed, options={BASE_SEED_OPTION: seed})
        self.reset_infos = [dict(i) for i in infos]
        return self._copy_obs(obs)

    # --- stepping --------------------------------------------------------------
    def step_async(self, actions: np.ndarray) -> None:
        actions = np.asarray(actions, dtype=np.float32)
        if not np.all(np.isfinite(actions)):
            bad = int(np.argwhere(~np.isfinite(actions))[0][0])
            raise ValueError(f"action {actions[bad].tolist()!r} for vec index {bad} (copy {bad // self.num_robots}, "
                             f"robot {bad % self.num_robots}) is not finite")
        self._actions = actions

    def step_wait(self):
        obs, rewards, terms, truncs, infos = self.venv.step(self._actions)
        terms = np.asarray(terms, dtype=bool)
        truncs = np.asarray(truncs, dtype=bool)
        dones = terms | truncs
        out_infos = []
        for i, info in enumerate(infos):
            info = dict(info)
            if dones[i]:
                info["TimeLimit.truncated"] = bool(truncs[i] and not terms[i])
            out_infos.append(info)
        return self._copy_obs(obs), np.asarray(rewards, dtype=np.float32), dones, out_infos

    def _copy_obs(self, obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        return {k: np.array(v, dtype=np.float32, copy=True) for k, v in obs.items()}

    # --- VecEnv plumbing -------------------------------------------------------
    def close(self) -> None:
        self.venv.close()

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        n = len(self._get_indices(indices))
        if attr_name == "render_mode":
            return [self.render_mode] * n
        if attr_name in ("cfg", "num_robots"):
            return [getattr(self, attr_name)] * n
        raise AttributeError(f"get_attr({attr_name!r}) is not available on the shared-policy vec env; "
                             "available: render_mode, cfg, num_robots")

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        raise AttributeError(f"set_attr({attr_name!r}) is not supported: env copies are built from one config")

    def env_method(self, method_name: str, *args, indices: VecEnvIndices = None, **kwargs) -> list[Any]:
        raise AttributeError(f"env_method({method_name!r}) is not supported on the shared-policy vec env")

    def env_is_wrapped(self, wrapper_class, indices: VecEnvIndices = None) -> list[bool]:
        return [False] * len(self._get_indices(indices))

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [None] * self.num_envs


def make_vec_env(cfg: EnvConfig, num_copies: int = 4, num_cpus: int = 1) -> SharedPolicyVecEnv:
    """Per-robot SB3 VecEnv with parameter sharing over ``num_copies`` env copies."""
    return SharedPolicyVecEnv(cfg, num_copies, num_cpus)
