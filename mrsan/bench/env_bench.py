"""Env throughput: our whole env step, our ORCA alone, and RVO2's bare ``doStep`` in one run.

Counts: an *env step* is one Δt of a whole team; *agent-steps* = env steps × agents moved
(humans + robots for the env, humans for ORCA/RVO2), so the ratio to RVO2 reads off directly.
"""

from __future__ import annotations

import os
import platform
import subprocess
import sys
import time

import numpy as np

from mrsan.env.config import EnvConfig
from mrsan.env.world import BatchedWorld


def _world_rate(cfg: EnvConfig, num_envs: int, seconds: float) -> dict:
    w = BatchedWorld(cfg, num_envs)
    rng = np.random.default_rng(0)
    for e in range(num_envs):
        w.reset_env(e, e)
    actions = rng.uniform(-1, 1, (64, num_envs, cfg.num_robots, w.action_dim))
    w.step(actions[0])  # compile / warm
    env_steps = 0
    decisions = 0
    next_seed = num_envs
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        for k in range(64):
            w.step(actions[k])
            env_steps += int(w.decision.steps_done.sum())
            decisions += num_envs
            done = np.flatnonzero(w.decision.terminated | w.decision.truncated)
            for e in done:
                w.reset_env(int(e), next_seed)
                next_seed += 1
    dt = time.perf_counter() - t0
    agents = cfg.num_humans + cfg.num_robots
    return {"num_envs": num_envs, "env_steps_per_s": env_steps / dt,
            "agent_steps_per_s": env_steps * agents / dt,
            "robot_decisions_per_s": decisions * cfg.num_robots / dt, "seconds": dt}


def _parallel_env_rate(cfg: EnvConfig, seconds: float) -> dict:
    from mrsan.env.parallel_env import CircleCrossingEnv

    env = CircleCrossingEnv(cfg)
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    env_steps = 0
    t0 = time.perf_counter()
    seed = 1
    while time.perf_counter() - t0 < seconds:
        if not env.agents:
            env.reset(seed=seed)
            seed += 1
        _, _, _, _, infos = env.step({a: rng.uniform(-1, 1, 2).astype(np.float32) for a in env.agents})
        env_steps += next(iter(infos.values()))["env_steps"]
    dt = time.perf_counter() - t0
    return {"num_envs": 1, "env_steps_per_s": env_steps / dt,
            "agent_steps_per_s": env_steps * (cfg.num_humans + cfg.num_robots) / dt}


def _crowd(m: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    ang = np.sort(rng.uniform(0, 2 * np.pi, m))
    pos = np.stack([5 * np.cos(ang), 5 * np.sin(ang)], 1)
    return pos, -pos


def _pref(pos, goal):
    d = goal - pos
    n = np.linalg.norm(d, axis=1, keepdims=True)
    return np.where(n > 1.0, d / np.maximum(n, 1e-9), d)


def _rvo2_rate(cfg: EnvConfig, steps: int = 4000) -> dict | None:
    try:
        import pyrvo
    except ImportError:
        return None
    m = cfg.num_humans
    r = cfg.human_orca_radius
    done = 0
    busy = 0.0
    while done < steps:
        pos, goal = _crowd(m, done)
        sim = pyrvo.RVOSimulator()
        sim.set_time_step(cfg.time_step)
        sim.set_agent_defaults(cfg.orca_neighbor_dist, cfg.orca_max_neighbors, cfg.orca_time_horizon,
                               cfg.orca_time_horizon_obst, r, cfg.human_v_pref)
        for p in pos:
            sim.add_agent((float(p[0]), float(p[1])))
        for _ in range(200):
            cur = np.array([sim.get_agent_position(j).to_tuple() for j in range(m)])
            pv = _pref(cur, goal)
            for j in range(m):
                sim.set_agent_pref_velocity(j, (float(pv[j, 0]), float(pv[j, 1])))
            t0 = time.perf_counter()
            sim.do_step()
            busy += time.perf_counter() - t0
            done += 1
    return {"agent_steps_per_s": done * m / busy, "steps_per_s": done / busy}


def _orca_rate(cfg: EnvConfig, num_envs: int, seconds: float) -> dict:
    from mrsan.sim.orca import orca_step

    m = cfg.num_humans
    pos = np.stack([_crowd(m, e)[0] for e in range(num_envs)])
    goal = -pos
    vel = np.zeros_like(pos)
    kw = dict(time_step=cfg.time_step, neighbor_dist=cfg.orca_neighbor_dist,
              max_neighbors=cfg.orca_max_neighbors, time_horizon=cfg.orca_time_horizon)
    orca_step(pos, vel, -pos * 0.1, cfg.human_orca_radius, cfg.human_v_pref, **kw)
    steps = 0
    busy = 0.0
    t_end = time.perf_counter() + seconds
    while time.perf_counter() < t_end:
        d = goal - pos
        n = np.linalg.norm(d, axis=2, keepdims=True)
        pv = np.where(n > 1.0, d / np.maximum(n, 1e-9), d)
        t0 = time.perf_counter()
        pos, vel = orca_step(pos, vel, pv, cfg.human_orca_radius, cfg.human_v_pref, **kw)
        busy += time.perf_counter() - t0
        steps += 1
        if steps % 200 == 0:
            pos = np.stack([_crowd(m, e + steps)[0] for e in range(num_envs)])
            goal, vel = -pos, np.zeros_like(pos)
    return {"num_envs": num_envs, "agent_steps_per_s": steps * num_envs * m / busy}


def _startup_seconds() -> float:
    """Wall time of a fresh process that imports mrsan and steps the env once (warm numba cache)."""
    code = ("import numpy as np, mrsan; e = mrsan.make_env(); e.reset(seed=0); "
            "e.step({a: np.zeros(2, np.float32) for a in e.agents})")
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", code], check=True)
    return time.perf_counter() - t0


def run_env_bench(seconds: float = 3.0) -> dict:
    results: dict = {"machine": {"python": platform.python_version(), "cpu_count": os.cpu_count(),
                                 "platform": platform.platform()}, "cases": []}
    for humans, robots in ((10, 3), (10, 5)):
        cfg = EnvConfig(num_humans=humans, num_robots=robots)
        rvo2 = _rvo2_rate(cfg)
        case = {"humans": humans, "robots": robots, "action_mode": cfg.action_mode,
                "world": [_world_rate(cfg, e, seconds) for e in (1, 16)],
                "parallel_env": _parallel_env_rate(cfg, seconds),
                "orca": [_orca_rate(cfg, e, seconds) for e in (1, 16)],
                "rvo2_do_step": rvo2}
        if rvo2:
            base = rvo2["agent_steps_per_s"]
            case["ratio_world16_to_rvo2"] = case["world"][1]["agent_steps_per_s"] / base
            case["ratio_orca16_to_rvo2"] = case["orca"][1]["agent_steps_per_s"] / base
        results["cases"].append(case)
    results["startup_s"] = _startup_seconds()
    return results
