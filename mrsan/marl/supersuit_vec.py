"""SuperSuit backend of the shared-policy vec env: the only module that imports SuperSuit.

SuperSuit's own SB3 bridge is broken with SB3 2.x in ways that silently hurt learning, so
this uses SuperSuit's gymnasium-side machinery only (``pettingzoo_env_to_vec_env_v1`` per
env copy, concatenated in one process or across ``num_cpus`` processes) under our own SB3
``VecEnv`` (``TeamVecEnv`` in ``mrsan.marl.vec``), which fixes:

- seeding: every env copy k derives its case stream from (seed, k). SuperSuit hands
  ``seed + process + env`` to each copy, which collides across processes, so the base seed
  travels in the reset options instead and the process layout does not matter;
- time-limit truncation sets ``TimeLimit.truncated`` so SB3 bootstraps the final value;
- ``dones`` are bool; infos are per-robot dicts (each robot's ``terminal_observation`` is its
  own because the env returns a fresh dict per robot); ``get_attr("render_mode")`` works.
"""

from __future__ import annotations

import numpy as np
from pettingzoo.utils.wrappers import BaseParallelWrapper

from mrsan.env.config import EnvConfig
from mrsan.env.parallel_env import CircleCrossingEnv
from mrsan.marl.vec import JointStateObservations, TeamVecEnv, derive_seed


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

        env = JointStateObservations(_CopySeeding(CircleCrossingEnv(self.cfg), self.copy_index))
        return ss.pettingzoo_env_to_vec_env_v1(env)


def _supersuit_vector(cfg: EnvConfig, num_copies: int, num_cpus: int, obs_space, act_space):
    from supersuit.vector import MakeCPUAsyncConstructor

    fns = [_CopyFactory(cfg, k) for k in range(num_copies)]
    return MakeCPUAsyncConstructor(min(num_cpus, num_copies))(fns, obs_space, act_space)


def _own_copy(obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """float32 copies: SuperSuit reuses its buffers between steps."""
    return {k: np.array(v, dtype=np.float32, copy=True) for k, v in obs.items()}


class SuperSuitVecEnv(TeamVecEnv):
    """``num_copies`` ParallelEnv copies through SuperSuit; VecEnv index = copy · N + robot."""

    def __init__(self, cfg: EnvConfig, num_copies: int = 1, num_cpus: int = 1):
        super().__init__(cfg, num_copies)
        self.venv = _supersuit_vector(cfg, num_copies, num_cpus, self.observation_space, self.action_space)

    def _reset_all(self, seed: int) -> dict[str, np.ndarray]:
        obs, infos = self.venv.reset(seed=seed, options={BASE_SEED_OPTION: seed})
        self.reset_infos = [dict(i) for i in infos]
        return _own_copy(obs)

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
        return _own_copy(obs), np.asarray(rewards, dtype=np.float32), dones, out_infos

    def close(self) -> None:
        self.venv.close()
