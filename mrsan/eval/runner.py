"""Run a method on a list of case seeds and collect one row per episode.

``evaluate(method, checkpoint, env_cfg, seeds)`` builds the method's policy through the
registry, makes the env in the policy's ``action_mode`` (with the method's env
overrides, e.g. ``perception: full``), and plays every seed: the policy sees only
``strip_global(obs)``. With ``workers > 1`` the seeds are split into contiguous chunks
played by a ``spawn`` process pool; every worker gets (method, checkpoint, env config
dict, chunk), never live objects, and the rows come back in the order of ``seeds``, so
any worker count gives the same table. Inside ``with shared_workers(n):`` every
``evaluate(..., workers=n)`` uses one pool kept for the whole block, so a command that
evaluates many cells (``mrsan table1``, ``mrsan heldout``) starts its workers, and imports
torch and numba in them, once instead of once per cell; a worker keeps the last policy it
loaded, as one process with ``workers=1`` keeps its policy for every seed.

Episode row (``ROW_COLUMNS`` then, for every robot i = 0 … N−1, ``ROBOT_COLUMNS``
suffixed ``_i``; a CSV holds one configuration so N is fixed):

* ``method``, ``config`` (suite name), ``seed``, ``outcome`` (success / collision_human /
  collision_robot / timeout), ``success`` (bool), ``steps`` (local steps), ``time``
  (steps · Δt, s), ``nav_time`` (time if success else NaN);
* ``reached_i`` (bool), ``collision_i`` ("" / "human" / "robot"), ``path_length_i`` (m),
  ``reach_time_i`` (s, NaN if not reached), ``t_min_i`` = |start − goal| / v_pref (s),
  ``min_human_dist_i`` (minimum surface distance to any human over the episode, m;
  negative = overlap, NaN without humans; the env counts parked steps too, so a robot
  that reached its goal can show a negative value from a human walking through it), ``discomfort_steps_i`` (non-parked steps with
  surface distance < ``discomfort_dist``), ``discomfort_dist_sum_i`` (Σ of those
  distances, m), ``jerk_i`` (Σ‖Δa‖/Δt over the episode / steps, m/s³).
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import sys
import multiprocessing as mp
from typing import Any, Iterable, Iterator, Sequence

import numpy as np
import pandas as pd

from mrsan.env.config import EnvConfig, make_env_config
from mrsan.env.world import COLL_HUMAN, COLL_ROBOT
from mrsan.eval.policy import Policy, strip_global
from mrsan.eval.registry import load_policy, method_env
from mrsan.eval.suites import config_name

ROW_COLUMNS = ("method", "config", "seed", "outcome", "success", "steps", "time", "nav_time")
ROBOT_COLUMNS = ("reached", "collision", "path_length", "reach_time", "t_min", "min_human_dist",
                 "discomfort_steps", "discomfort_dist_sum", "jerk")
OUTCOMES = ("success", "collision_human", "collision_robot", "timeout")


def robot_column(name: str, i: int) -> str:
    return f"{name}_{i}"


def columns(num_robots: int) -> list[str]:
    return list(ROW_COLUMNS) + [robot_column(c, i) for i in range(num_robots) for c in ROBOT_COLUMNS]


def num_robots_of(df: pd.DataFrame) -> int:
    """N from the flattened per-robot columns of an episodes table."""
    n = 0
    while robot_column("path_length", n) in df.columns:
        n += 1
    return n


def episode_env_config(method: str, env_cfg: EnvConfig, policy: Policy) -> EnvConfig:
    """The env config a method's episodes run in: its env overrides and what the policy
    requires (its action mode; ``Policy.required_env``)."""
    cfg = method_env(method, env_cfg)
    changes = {k: v for k, v in policy.required_env().items() if getattr(cfg, k) != v}
    return cfg.replace(**changes) if changes else cfg


def run_episode(policy: Policy, env, seed: int, method: str | None = None,
                config: str | None = None) -> dict[str, Any]:
    """Play test case ``seed`` to the end with ``policy``; return its row (see module doc)."""
    cfg: EnvConfig = env.unwrapped.cfg
    policy.check_env(cfg)
    policy.reset(cfg)
    obs, _ = env.reset(seed=int(seed))
    w = env.unwrapped.world
    start = w.robot_states(0)
    t_min = np.hypot(start[:, 5] - start[:, 0], start[:, 6] - start[:, 1]) / start[:, 7]
    infos: dict = {}
    while env.agents:
        actions = policy.act(strip_global(obs))
        obs, _, _, _, infos = env.step(actions)
    outcome = next(iter(infos.values()))["outcome"]
    return episode_row(w, 0, cfg, seed, t_min, outcome, method if method is not None else policy.name,
                       config if config is not None else config_name(cfg))


def episode_row(w, e: int, cfg: EnvConfig, seed: int, t_min: np.ndarray, outcome: str,
                method: str, config: str) -> dict[str, Any]:
    """The row of finished episode ``e`` of world ``w`` (columns: module docstring)."""
    dt = cfg.time_step
    steps = int(w.episode.t[e])
    time = steps * dt
    row: dict[str, Any] = {
        "method": method,
        "config": config,
        "seed": int(seed),
        "outcome": outcome,
        "success": outcome == "success",
        "steps": steps,
        "time": time,
        "nav_time": time if outcome == "success" else math.nan,
    }
    for i in range(cfg.num_robots):
        flags = int(w.episode.collision[e, i])
        reach = int(w.episode.reach_step[e, i])
        mind = float(w.episode.min_human_distance[e, i])
        row[robot_column("reached", i)] = bool(w.robots.reached[e, i])
        row[robot_column("collision", i)] = ("human" if flags & COLL_HUMAN else
                                             "robot" if flags & COLL_ROBOT else "")
        row[robot_column("path_length", i)] = float(w.episode.path_length[e, i])
        row[robot_column("reach_time", i)] = reach * dt if reach >= 0 else math.nan
        row[robot_column("t_min", i)] = float(t_min[i])
        row[robot_column("min_human_dist", i)] = mind if math.isfinite(mind) else math.nan
        row[robot_column("discomfort_steps", i)] = int(w.episode.discomfort_steps[e, i])
        row[robot_column("discomfort_dist_sum", i)] = float(w.episode.discomfort_distance_sum[e, i])
        row[robot_column("jerk", i)] = float(w.episode.jerk_sum[e, i]) / steps if steps else 0.0
    return row


BATCH_EPISODES = 50  # episodes per batched rollout: fixed, so rows never depend on --workers


def run_batch(policy: Policy, cfg: EnvConfig, seeds: Sequence[int], method: str,
              config: str) -> list[dict[str, Any]]:
    """Play ``seeds`` together in one BatchedWorld with ``policy.act_batch`` (one forward pass
    per decision for every robot of every episode); same rows as ``run_episode``."""
    from mrsan.env.parallel_env import episode_outcome
    from mrsan.env.world import play_batch

    policy.check_env(cfg)
    policy.reset(cfg)
    w, _, starts = play_batch(cfg, seeds, policy.act_batch)
    gap = w.robots.goal - starts
    t_min = np.hypot(gap[..., 0], gap[..., 1]) / w.robots.v_pref
    return [episode_row(w, e, cfg, s, t_min[e],
                        episode_outcome(w.episode.collision[e], bool(w.robots.reached[e].all())),
                        method, config) for e, s in enumerate(seeds)]


def make_eval_env(cfg: EnvConfig, render_mode: str | None = None):
    from mrsan.env.parallel_env import CircleCrossingEnv

    return CircleCrossingEnv(cfg, render_mode=render_mode)


def _one_torch_thread() -> None:
    """Policies evaluate small batches: one torch thread per process is fastest here, and
    torch's default (all cores) collapses when worker processes share the cores."""
    if "torch" in sys.modules:
        sys.modules["torch"].set_num_threads(1)


class _SharedPool:
    """The pool a ``shared_workers`` block lends its evaluations, started at its first use."""

    def __init__(self, workers: int):
        self.workers = workers
        self.pool = None

    def get(self):
        if self.pool is None:
            self.pool = mp.get_context("spawn").Pool(self.workers)
        return self.pool


#: the open ``shared_workers`` block's pool (None: no block is open)
_SHARED_POOL: _SharedPool | None = None
#: a worker's last loaded policy: (its key, the policy, the env config it plays)
_WORKER_POLICY: tuple[tuple, Policy, EnvConfig] | None = None


@contextlib.contextmanager
def shared_workers(workers: int) -> Iterator[None]:
    """Keep one ``spawn`` pool of ``workers`` processes, started when first needed, for every
    ``evaluate(..., workers=workers)`` inside the block (nested blocks use the outer pool).
    Rows are the same as with a fresh pool per call: each job still carries (method,
    checkpoint, env config, seeds)."""
    global _SHARED_POOL
    if workers <= 1 or _SHARED_POOL is not None:
        yield
        return
    _SHARED_POOL = shared = _SharedPool(workers)
    try:
        yield
    finally:
        _SHARED_POOL = None
        if shared.pool is not None:
            shared.pool.terminate()  # as ``with Pool()`` does: every job of the block has returned
            shared.pool.join()


def _policy_key(method: str, checkpoint: str | None, cfg_dict: dict) -> tuple:
    """What decides a loaded policy: method, env config and the checkpoint file's identity
    (path, size, modification time: a file rewritten under the same name is loaded again)."""
    stat = None
    if checkpoint is not None and os.path.exists(checkpoint):
        st = os.stat(checkpoint)
        stat = (st.st_size, st.st_mtime_ns)
    return method, checkpoint, stat, json.dumps(cfg_dict, sort_keys=True, default=str)


def _run_chunk(job: tuple[str, str | None, dict, Sequence[int], str]) -> list[dict[str, Any]]:
    """Worker entry point: (method, checkpoint, env cfg dict, seeds, config name) -> rows."""
    global _WORKER_POLICY
    method, checkpoint, cfg_dict, seeds, name = job
    key = _policy_key(method, checkpoint, cfg_dict)
    if _WORKER_POLICY is None or _WORKER_POLICY[0] != key:
        _WORKER_POLICY = None  # drop the old policy before loading the next
        env_cfg = make_env_config(cfg_dict)
        policy = load_policy(method, checkpoint, env_cfg)
        _WORKER_POLICY = (key, policy, episode_env_config(method, env_cfg, policy))
    _one_torch_thread()
    _, policy, cfg = _WORKER_POLICY
    return _play(policy, cfg, seeds, method, name)


def _play(policy: Policy, cfg: EnvConfig, seeds: Sequence[int], method: str, name: str) -> list[dict[str, Any]]:
    """Rows of ``seeds``: batched when the policy can act on a batch, else one episode at a time."""
    if getattr(policy, "supports_batch", False):
        return [row for c in _chunks(list(seeds), BATCH_EPISODES) for row in run_batch(policy, cfg, c, method, name)]
    env = make_eval_env(cfg)
    return [run_episode(policy, env, s, method, name) for s in seeds]


def _chunks(seeds: Sequence[int], size: int) -> list[list[int]]:
    return [list(seeds[i: i + size]) for i in range(0, len(seeds), size)]


def evaluate(method: str, checkpoint: str | None, env_cfg: EnvConfig, seeds: Iterable[int],
             workers: int = 1, progress: bool = True, policy: Policy | None = None) -> pd.DataFrame:
    """One row per seed (in the order given) of ``method`` on ``env_cfg``.

    ``env_cfg`` is the *evaluated configuration* (before the method's overrides); its
    suite name fills the ``config`` column. ``policy`` (one process only) skips the
    registry and uses that object.
    """
    seeds = [int(s) for s in seeds]
    name = config_name(env_cfg)
    workers = max(1, int(workers))
    bar = _progress(len(seeds), f"{method} on {name}", progress)
    rows: list[dict[str, Any]] = []
    try:
        if workers == 1 or len(seeds) <= 1 or policy is not None:
            pol = policy if policy is not None else load_policy(method, checkpoint, env_cfg)
            _one_torch_thread()
            cfg = episode_env_config(method, env_cfg, pol)
            step = BATCH_EPISODES if getattr(pol, "supports_batch", False) else 1
            for c in _chunks(seeds, step):
                rows.extend(_play(pol, cfg, c, method, name))
                bar.update(len(c))
        else:
            import dataclasses

            # fail fast (in this process, one clear line) if the method cannot load
            probe = load_policy(method, checkpoint, env_cfg)
            cfg_dict = dataclasses.asdict(env_cfg)
            size = max(1, min(25, math.ceil(len(seeds) / (workers * 4))))
            if getattr(probe, "supports_batch", False):
                size = BATCH_EPISODES  # the same batches as with one worker
            del probe
            jobs = [(method, checkpoint, cfg_dict, c, name) for c in _chunks(seeds, size)]
            with contextlib.ExitStack() as stack:
                if _SHARED_POOL is not None and _SHARED_POOL.workers == workers:
                    pool = _SHARED_POOL.get()
                else:
                    pool = stack.enter_context(mp.get_context("spawn").Pool(min(workers, len(jobs))))
                for chunk_rows in pool.imap(_run_chunk, jobs):  # imap keeps the job order
                    rows.extend(chunk_rows)
                    bar.update(len(chunk_rows))
    finally:
        bar.close()
    return pd.DataFrame(rows, columns=columns(env_cfg.num_robots))


class _NoBar:
    def update(self, n: int) -> None:
        pass

    def close(self) -> None:
        pass


def _progress(total: int, desc: str, enabled: bool):
    if not enabled:
        return _NoBar()
    from tqdm.auto import tqdm

    return tqdm(total=total, desc=desc, unit="ep", dynamic_ncols=True)
