"""Why episodes fail: every collision of a method on a test suite, with what the robot saw.

:func:`collision_records` plays a method on the fixed cases of a configuration, one episode
at a time through the PettingZoo env, and records each robot's collision: with whom (the
human or robot in contact), when, where (distance from the circle's centre), how fast the
robot was driving, the bearing of the other agent from the robot's heading, and whether
the robot had seen a colliding human in its current frame, anywhere in its L-frame
history, or ever in the episode (humans do not see robots, so an unseen human walking
into a robot is the FOV's doing). :func:`summarize_collisions` turns the records into the
numbers the README quotes. ``mrsan diagnose collisions`` is the command.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from mrsan.env.config import EnvConfig
from mrsan.env.observations import E_VISIBLE


def _seen(rows, mask) -> np.ndarray:
    """Slots visible in the frame(s) of ``rows`` [..., D] / ``mask`` [...]: the mask, and under
    ``perception: belief`` (7-wide rows, whose mask also covers believed, unseen slots) the
    visible column too."""
    seen = np.asarray(mask) > 0.5
    rows = np.asarray(rows)
    return seen & (rows[..., E_VISIBLE] > 0.5) if rows.shape[-1] > E_VISIBLE else seen


def _bearing_deg(dx: float, dy: float, heading: float) -> float:
    """Angle of the offset (dx, dy) from the heading, in degrees within [-180, 180)."""
    return (math.degrees(math.atan2(dy, dx) - heading) + 180.0) % 360.0 - 180.0


def collision_records(method: str, checkpoint: str | None, env_cfg: EnvConfig, seeds: list[int]) -> list[dict]:
    """One record per colliding robot of every episode (``seeds``: the cases to play)."""
    from mrsan.env.parallel_env import make_env
    from mrsan.eval.policy import strip_global
    from mrsan.eval.registry import load_policy
    from mrsan.eval.runner import episode_env_config

    policy = load_policy(method, checkpoint, env_cfg)
    env = make_env(config=episode_env_config(method, env_cfg, policy)).unwrapped
    cfg = env.cfg
    w = env.world
    N, M = cfg.num_robots, cfg.num_humans
    records = []
    for seed in seeds:
        policy.check_env(cfg)
        policy.reset(cfg)
        obs, _ = env.reset(seed=int(seed))
        seen_ever = np.zeros((N, M), bool)
        agents = list(env.possible_agents)
        decision = 0
        while env.agents:
            local = strip_global(obs)
            for i, a in enumerate(agents):
                seen_ever[i] |= _seen(local[a]["humans"][-1], local[a]["humans_mask"][-1])
            before = {a: (_seen(local[a]["humans"][-1], local[a]["humans_mask"][-1]),
                          _seen(local[a]["humans"], local[a]["humans_mask"]).any(axis=0)) for a in agents}
            actions = policy.act(local)
            obs, _, _, _, infos = env.step(actions)
            decision += 1
            for i, a in enumerate(agents):
                info = infos[a]
                if not (info["collision_human"] or info["collision_robot"]):
                    continue
                rp, th, rv = w.robots.pos[0, i], float(w.robots.theta[0, i]), w.robots.vel[0, i]
                rec: dict[str, Any] = {"seed": int(seed), "robot": i,
                                       "time_s": float(w.episode.t[0]) * cfg.time_step,
                                       "decision": decision, "robot_speed": float(np.hypot(*rv)),
                                       "center_distance": float(np.hypot(*rp)),
                                       "goal_distance": float(np.hypot(*(w.robots.goal[0, i] - rp)))}
                if info["collision_human"]:
                    d = np.hypot(*(w.humans.pos[0] - rp).T) - w.humans.radius[0] - w.robots.radius[0, i]
                    j = int(np.argmin(d))
                    dx, dy = w.humans.pos[0, j] - rp
                    now, history = before[a]
                    hv = w.humans.vel[0, j]
                    closing = -float(np.dot(hv - rv, (dx, dy)) / max(math.hypot(dx, dy), 1e-9))
                    rec.update(kind="human", other=j, bearing_deg=_bearing_deg(dx, dy, th),
                               seen_now=bool(now[j]), seen_in_history=bool(history[j]),
                               seen_ever=bool(seen_ever[i, j]), human_speed=float(np.hypot(*hv)),
                               human_closing_speed=closing)
                else:
                    d = np.hypot(*(w.robots.pos[0] - rp).T) - w.robots.radius[0] - w.robots.radius[0, i]
                    d[i] = np.inf
                    j = int(np.argmin(d))
                    dx, dy = w.robots.pos[0, j] - rp
                    rec.update(kind="robot", other=j, bearing_deg=_bearing_deg(dx, dy, th),
                               other_parked=bool(w.robots.reached[0, j]))
                records.append(rec)
    return records


def summarize_collisions(records: list[dict], episodes: int, fov_deg: float) -> dict[str, Any]:
    """Counts and fractions over the collision records of ``episodes`` episodes."""
    humans = [r for r in records if r["kind"] == "human"]
    robots = [r for r in records if r["kind"] == "robot"]
    half = fov_deg / 2.0

    def frac(rows, pred):
        return round(sum(1 for r in rows if pred(r)) / len(rows), 4) if rows else None

    out: dict[str, Any] = {
        "episodes": episodes,
        "episodes_with_a_collision": len({r["seed"] for r in records}),
        "human_collisions": len(humans),
        "robot_collisions": len(robots),
    }
    if humans:
        out["human"] = {
            "seen_in_current_frame": frac(humans, lambda r: r["seen_now"]),
            "seen_in_history": frac(humans, lambda r: r["seen_in_history"]),
            "never_seen_in_episode": frac(humans, lambda r: not r["seen_ever"]),
            "inside_fov_at_contact": frac(humans, lambda r: abs(r["bearing_deg"]) <= half),
            "from_the_side": frac(humans, lambda r: half < abs(r["bearing_deg"]) <= 135.0),
            "from_behind": frac(humans, lambda r: abs(r["bearing_deg"]) > 135.0),
            "robot_slower_than_0.2": frac(humans, lambda r: r["robot_speed"] < 0.2),
            "median_robot_speed": float(np.median([r["robot_speed"] for r in humans])),
            "median_human_speed": float(np.median([r["human_speed"] for r in humans])),
            "within_2m_of_centre": frac(humans, lambda r: r["center_distance"] < 2.0),
            "median_time_s": float(np.median([r["time_s"] for r in humans])),
            "median_goal_distance": float(np.median([r["goal_distance"] for r in humans])),
        }
    if robots:
        contacts = {(r["seed"], r["time_s"], *sorted((r["robot"], r["other"]))) for r in robots}  # one per contact
        per_pair = {}
        for _seed, _t, a, b in sorted(contacts):
            per_pair[f"{a}-{b}"] = per_pair.get(f"{a}-{b}", 0) + 1
        out["robot"] = {"with_a_parked_robot": frac(robots, lambda r: r["other_parked"]),
                        "pairs": sorted({tuple(sorted((r["robot"], r["other"]))) for r in robots}),
                        "contacts": len(contacts),
                        "contacts_per_pair": dict(sorted(per_pair.items()))}
    return out
