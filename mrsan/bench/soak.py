"""``mrsan bench soak``: many episodes of random and ORCA robots, every physics invariant checked.

Each Table I configuration is played in direct action mode (one env step = one local step
of Δt, so every limit of SPEC §2 can be checked between consecutive states) with two
drivers: uniformly random actions (a quarter of them scaled ×1000, to hit the limits) and
decentralized ORCA. Episodes run in batches of ``BATCH`` in one ``BatchedWorld``. After every
step the soak counts, per invariant, the robot (or human) steps that break it:

* ``speed``: robot speed ≤ v_pref, human speed ≤ human v_pref;
* ``accel``: the applied acceleration (after rotating the speed) ≤ a_max;
* ``turn``: |Δθ| ≤ Δθ_max, and ≤ ‖v‖Δt/R_min while moving;
* ``displacement``: no agent moves farther than its v_pref·Δt in one step;
* ``bounds``: every agent stays within ``circle_radius + spawn_noise·√2 + BOUNDS_MARGIN`` of
  the centre for humans, and within ``v_pref·time_limit`` of its start for robots;
* ``finite``: positions, velocities, headings, rewards and every observation array are finite;
* ``episode_length``: no episode outlives the time limit.

Parked robots are skipped (they hold still by design). Counts, episodes, steps and wall
time go to stdout (and to ``--out`` when asked).
"""

from __future__ import annotations

import math
import time
from typing import Callable

import numpy as np

from mrsan.env.config import TABLE1_SETTINGS, EnvConfig, make_env_config
from mrsan.env.world import BatchedWorld

BATCH = 100
BOUNDS_MARGIN = 1.0  # m beyond the spawn ring a human may be pushed by ORCA avoidance
EPS = 1e-6
INVARIANTS = ("speed", "accel", "turn", "displacement", "bounds", "finite", "episode_length")


def _random_driver(rng: np.random.Generator) -> Callable:
    def act(world: BatchedWorld) -> np.ndarray:
        a = rng.uniform(-1.0, 1.0, (world.num_envs, world.cfg.num_robots, 3))
        return a * np.where(rng.random(a.shape[:2] + (1,)) < 0.25, 1e3, 1.0)
    return act


def _orca_driver(cfg: EnvConfig) -> Callable:
    from baselines.orca import ORCAPolicy
    from mrsan.env.observations import LOCAL_KEYS

    policy = ORCAPolicy(cfg)

    def act(world: BatchedWorld) -> np.ndarray:
        out = np.zeros((world.num_envs, cfg.num_robots, 3))
        for e in range(world.num_envs):
            actions = policy.act({i: {k: world.obs[k][e, i] for k in LOCAL_KEYS} for i in range(cfg.num_robots)})
            out[e] = [actions[i] for i in range(cfg.num_robots)]
        return out
    return act


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + math.pi) % (2 * math.pi) - math.pi


def check_step(cfg: EnvConfig, before: dict, w: BatchedWorld, moved: np.ndarray, counts: dict) -> None:
    """Add this step's violations to ``counts``; ``moved`` [E, N]: robots that were driving."""
    dt = cfg.time_step
    v0 = np.hypot(before["rvel"][..., 0], before["rvel"][..., 1])
    v1 = np.hypot(w.robots.vel[..., 0], w.robots.vel[..., 1])
    dth = np.abs(_wrap(w.robots.theta - before["rtheta"]))
    lim = np.where(v0 >= cfg.rotate_in_place_speed, np.minimum(cfg.max_turn, v0 * dt / max(cfg.min_turn_radius, 1e-12)),
                   cfg.max_turn) if cfg.min_turn_radius > 0 else np.full_like(v0, cfg.max_turn)
    vr = np.stack([v0 * np.cos(w.robots.theta), v0 * np.sin(w.robots.theta)], -1)
    acc = np.hypot(*(w.robots.vel - vr).transpose(2, 0, 1)) / dt
    disp = np.hypot(*(w.robots.pos - before["rpos"]).transpose(2, 0, 1))
    start_dist = np.hypot(*(w.robots.pos - before["start"]).transpose(2, 0, 1))
    counts["speed"] += int(((v1 > cfg.robot_v_pref + EPS) & moved).sum())
    counts["accel"] += int(((acc > cfg.max_accel + 1e-5) & moved).sum())
    counts["turn"] += int(((dth > lim + EPS) & moved).sum())
    counts["displacement"] += int(((disp > cfg.robot_v_pref * dt + EPS) & moved).sum())
    counts["bounds"] += int(((start_dist > cfg.robot_v_pref * cfg.time_limit + EPS) & moved).sum())
    if cfg.num_humans:
        live = before["live"][:, None]
        hv = np.hypot(w.humans.vel[..., 0], w.humans.vel[..., 1])
        hd = np.hypot(*(w.humans.pos - before["hpos"]).transpose(2, 0, 1))
        hr = np.hypot(w.humans.pos[..., 0], w.humans.pos[..., 1])
        ring = cfg.circle_radius + cfg.spawn_noise * math.sqrt(2) + BOUNDS_MARGIN
        counts["speed"] += int(((hv > cfg.human_v_pref + EPS) & live).sum())
        counts["displacement"] += int(((hd > cfg.human_v_pref * dt + EPS) & live).sum())
        counts["bounds"] += int(((hr > ring) & live).sum())
    arrays = [w.robots.pos, w.robots.vel, w.robots.theta, w.humans.pos, w.humans.vel,
              w.decision.rewards, *w.obs.values()]
    counts["finite"] += int(sum((~np.isfinite(a)).sum() for a in arrays))


def soak_config(cfg: EnvConfig, driver: str, episodes: int, seed: int = 0) -> dict:
    """Play ``episodes`` of ``cfg`` (direct mode) with ``driver`` ('random' or 'orca')."""
    cfg = cfg.replace(action_mode="direct")
    rng = np.random.default_rng(seed)
    act = _random_driver(rng) if driver == "random" else _orca_driver(cfg)
    counts = dict.fromkeys(INVARIANTS, 0)
    steps = played = 0
    outcomes = {"success": 0, "collision": 0, "timeout": 0}
    t0 = time.perf_counter()
    while played < episodes:
        n = min(BATCH, episodes - played)
        w = BatchedWorld(cfg, n)
        for e in range(n):
            w.reset_env(e, int(rng.integers(0, 2**30)))
        start = w.robots.pos.copy()
        while True:
            live = ~(w.decision.terminated | w.decision.truncated)
            if not live.any():
                break
            before = dict(rpos=w.robots.pos.copy(), rvel=w.robots.vel.copy(),
                          rtheta=w.robots.theta.copy(), hpos=w.humans.pos.copy(),
                          start=start, live=live)
            moved = live[:, None] & ~w.robots.reached
            w.step(act(w), live)
            check_step(cfg, before, w, moved, counts)
            steps += int(live.sum())
        counts["episode_length"] += int((w.episode.t > cfg.max_steps).sum())
        collided = (w.episode.collision != 0).any(1)
        outcomes["success"] += int((w.robots.reached.all(1) & ~collided).sum())
        outcomes["collision"] += int(collided.sum())
        outcomes["timeout"] += int((~collided & ~w.robots.reached.all(1)).sum())
        played += n
    return {"driver": driver, "episodes": played, "env_steps": steps, "violations": counts,
            "outcomes": outcomes, "wall_s": round(time.perf_counter() - t0, 2)}


def run_soak(episodes: int, configs: list[str] | None = None, drivers=("random", "orca")) -> dict:
    rows = []
    for name in configs or list(TABLE1_SETTINGS):
        cfg = make_env_config(TABLE1_SETTINGS[name])
        for driver in drivers:
            rows.append({"config": name, **soak_config(cfg, driver, episodes)})
    return {"episodes_per_case": episodes, "invariants": list(INVARIANTS), "runs": rows,
            "total_violations": int(sum(sum(r["violations"].values()) for r in rows))}


def soak_table(results: dict) -> str:
    head = "| config | driver | episodes | env steps | " + " | ".join(INVARIANTS) + " | outcomes (S/C/T) | wall s |"
    lines = [head, "|" + "---|" * (len(INVARIANTS) + 6)]
    for r in results["runs"]:
        o = r["outcomes"]
        lines.append(f"| {r['config']} | {r['driver']} | {r['episodes']} | {r['env_steps']:,} | "
                     + " | ".join(str(r["violations"][k]) for k in INVARIANTS)
                     + f" | {o['success']}/{o['collision']}/{o['timeout']} | {r['wall_s']} |")
    return "\n".join(lines)
