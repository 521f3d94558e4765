"""``make_vec_env``: the training vec env of one backend (``native`` or ``supersuit``).

The factory lives apart from both backends so that neither imports the other: the shared
base (:class:`~mrsan.marl.vec.TeamVecEnv`) and the native backend are in
:mod:`mrsan.marl.vec`, the SuperSuit backend in :mod:`mrsan.marl.supersuit_vec`.
"""

from __future__ import annotations

from typing import Literal

from mrsan.env.config import EnvConfig
from mrsan.marl.supersuit_vec import SuperSuitVecEnv
from mrsan.marl.vec import BatchedVecEnv, TeamVecEnv

Backend = Literal["native", "supersuit"]


def make_vec_env(cfg: EnvConfig, num_copies: int = 4, num_cpus: int = 1,
                 backend: Backend = "supersuit") -> TeamVecEnv:
    """Per-robot SB3 VecEnv with parameter sharing over ``num_copies`` env copies."""
    if backend == "native":
        if num_cpus != 1:
            raise ValueError(f"num_cpus={num_cpus}: the native backend runs in one process; use 1")
        return BatchedVecEnv(cfg, num_copies)
    if backend == "supersuit":
        return SuperSuitVecEnv(cfg, num_copies, num_cpus)
    raise ValueError(f"vec backend {backend!r} is not known; choose 'native' or 'supersuit'")
