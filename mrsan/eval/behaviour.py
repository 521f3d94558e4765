"""Why a method wins or loses: where its robots drive, what hits them, and where they aim.

:func:`behaviour_records` plays a policy on a list of case seeds in one pass (a recording
``BatchedWorld``: batched for policies with ``act_batch``, one episode at a time otherwise,
the same physics as the runner and the PettingZoo env) and keeps, per episode and per
robot, the raw numbers; :func:`summarize_behaviour` turns them into:

* ``radius``: each *travelling* robot's distance from the circle's centre (the origin) at
  every local step (a robot travels from its start until the step it reaches its goal;
  parked robots do not count): median, p25, p75 and a histogram of 0.25 m bins over
  [0, 10) m (``beyond``: the share at 10 m or more);
* ``band``: the share of that travelling robot-time inside the humans' band, radius <
  ``circle_radius + spawn_noise + 0.25`` (5.75 m with the defaults);
* ``first_second``: the share of episodes ending in a collision at t ≤ 1 s, against the
  *start floor* (:func:`start_floor`): the share of the same cases in which a robot standing
  still at its start is hit within 1 s (robots start at rest; humans do not see robots, so
  that is the scenario's doing, not the method's);
* ``outcomes``: success, human collisions split by whether the colliding human had ever
  been in the robot's view before the colliding step (``humans_mask`` of the frames the
  robot acted on, slot j being human j; under ``perception: belief`` only the slots marked
  visible), robot–robot collisions, timeouts (shares of
  episodes, summing to 1);
* ``heading``: where each decision aims relative to the robot's heading — macro actions:
  the waypoint (the action, a 2-vector in the heading frame, x forward); direct actions
  (ORCA, CADRL): the commanded velocity reconstructed from the action (the current speed
  rotated onto the commanded heading plus a·Δt, which equals the method's desired velocity
  unless the acceleration cap bound): median |angle|, shares over 45° and 90°, median
  length (waypoint: fraction of the waypoint radius; velocity: fraction of v_pref).

``diagnose_behaviour`` does all of it for a registry method (``mrsan diagnose behaviour``);
``mrsan bench learn`` runs it on each run's best policy over the stage's validation cases.
numpy/pandas only at import time; torch comes in only with a learned policy.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np
import pandas as pd

from mrsan.env.config import EnvConfig

BIN_M = 0.25
MAX_RADIUS_M = 10.0
BAND_MARGIN_M = 0.25
FIRST_SECOND_S = 1.0
BATCH_EPISODES = 50  # as the runner: batched rollouts of at most this many episodes


def band_radius(cfg: EnvConfig) -> float:
    """Outer edge of the humans' band: circle radius + spawn noise + 0.25 m."""
    return float(cfg.circle_radius + cfg.spawn_noise + BAND_MARGIN_M)


@dataclass
class BehaviourRecords:
    """The raw numbers of one policy on ``seeds``.

    ``episodes``: one row per seed (seed, outcome, time_s, steps, collision flags, first
    second, human collisions seen / never seen; ``floor_case`` from :func:`diagnose_behaviour`:
    a robot standing still there is hit within 1 s). ``robots``: one row per (seed, robot)
    (reached, collision kind, the colliding human and whether it had been seen, travelling
    steps, median radius, band share). ``radii``: every travelling robot's centre distance,
    one value per (robot, local step). ``decisions``: one row per (decision, travelling robot):
    seed, robot, angle_deg (of the waypoint / commanded velocity from the heading, NaN
    for a zero vector), norm.
    """
    episodes: pd.DataFrame
    robots: pd.DataFrame
    radii: np.ndarray
    decisions: pd.DataFrame
    heading_kind: str  # "waypoint" (macro) or "commanded_velocity" (direct)
    cfg: EnvConfig


class StandStill:
    """Zero actions for every robot: in macro mode a zero waypoint is the robot's own position
    (``waypoint_velocity`` returns 0, ``track_velocity`` holds the heading and brakes), in
    direct mode zero acceleration and zero turn; robots start at rest, so they never move."""

    name = "stand-still"
    supports_batch = True

    def __init__(self, action_mode: str = "macro"):
        self.action_mode = action_mode
        self.dim = 2 if action_mode == "macro" else 3

    def check_env(self, cfg: EnvConfig) -> None:
        if cfg.action_mode != self.action_mode:
            raise ValueError(f"{self.name} acts in {self.action_mode!r}, the env in {cfg.action_mode!r}")

    def reset(self, cfg: EnvConfig) -> None:
        pass

    def act(self, observations):
        return {a: np.zeros(self.dim, np.float32) for a in observations}

    def act_batch(self, observations) -> np.ndarray:
        return np.zeros((len(next(iter(observations.values()))), self.dim), np.float32)


# ----------------------------------------------------------------------------- playing
def _local_obs(world, e: int | None = None) -> dict[str, np.ndarray]:
    keys = [k for k in world.obs if k != "global"]
    if e is None:
        return {k: world.obs[k] for k in keys}
    return {k: world.obs[k][e] for k in keys}


def _visible(rows: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Slots in view in a frame: the mask; under ``perception: belief`` (entity rows wider than
    5, whose mask also covers believed, unseen slots) the rows' visible column as well."""
    seen = np.asarray(mask) > 0.5
    if rows.shape[-1] > 5:
        from mrsan.env import observations

        col = getattr(observations, "E_VISIBLE", None)
        if col is not None and rows.shape[-1] > col:
            seen &= np.asarray(rows[..., col]) > 0.5
    return seen


def _play_chunk(policy, cfg: EnvConfig, seeds: Sequence[int]):
    """Play ``seeds`` in one recording world; -> (world, seen_ever [E, N, M], decision rows)."""
    from mrsan.env.world import BatchedWorld

    E, N, M = len(seeds), cfg.num_robots, cfg.num_humans
    world = BatchedWorld(cfg, E, record=True)
    for e, s in enumerate(seeds):
        world.reset_env(e, int(s))
    seen = np.zeros((E, N, M), bool)
    rows: list[np.ndarray] = []  # per decision, travelling robots: e, i, action…, theta, vx, vy
    A = world.action_dim
    batched = bool(getattr(policy, "supports_batch", False))
    while True:
        live = ~(world.decision.terminated | world.decision.truncated)
        if not live.any():
            break
        if M:
            seen |= _visible(world.obs["humans"][:, :, -1], world.obs["humans_mask"][:, :, -1])
        actions = np.zeros((E, N, A))
        if batched:
            flat = np.repeat(live, N)
            obs = {k: v.reshape((E * N,) + v.shape[2:])[flat] for k, v in _local_obs(world).items()}
            out = np.asarray(policy.act_batch(obs), dtype=np.float64).reshape(-1, A)
            actions.reshape(E * N, A)[flat] = out
        else:
            for e in np.flatnonzero(live):
                local = _local_obs(world, int(e))
                agents = [f"robot_{i}" for i in range(N)]
                acts = policy.act({a: {k: v[i].copy() for k, v in local.items()} for i, a in enumerate(agents)})
                for i, a in enumerate(agents):
                    actions[e, i] = np.asarray(acts[a], dtype=np.float64)
        ee, ii = np.nonzero(live[:, None] & ~world.robots.reached)  # travelling robots decide
        r = world.robots
        rows.append(np.column_stack([ee, ii, actions[ee, ii], r.theta[ee, ii], r.vel[ee, ii]]))
        world.step(actions, live)
    return world, seen, (np.concatenate(rows) if rows else np.zeros((0, 5 + A)))


def _aim(dec: np.ndarray, cfg: EnvConfig, A: int) -> tuple[np.ndarray, np.ndarray]:
    """Angle (deg, from the heading) and length of each decision's waypoint / commanded velocity."""
    act = dec[:, 2:2 + A]
    theta, vx, vy = dec[:, 2 + A], dec[:, 3 + A], dec[:, 4 + A]
    if A == 2:  # macro: the waypoint, heading frame, x forward; scaled onto the unit disc by its norm
        x, y = act[:, 0], act[:, 1]
        norm = np.minimum(np.hypot(x, y), 1.0)
    else:  # direct: rotate the speed onto the reached heading, add a·Δt (SPEC §2, robot_step)
        a = act[:, :2] * cfg.max_accel
        an = np.hypot(a[:, 0], a[:, 1])
        a *= np.where(an > cfg.max_accel, cfg.max_accel / np.maximum(an, 1e-12), 1.0)[:, None]
        speed = np.hypot(vx, vy)
        lim = np.where((speed < cfg.rotate_in_place_speed) | (cfg.min_turn_radius <= 0), cfg.max_turn,
                       np.minimum(cfg.max_turn, speed * cfg.time_step / max(cfg.min_turn_radius, 1e-12)))
        turn = np.clip(np.clip(act[:, 2], -1.0, 1.0) * cfg.max_turn, -lim, lim)
        th = theta + turn
        wx = speed * np.cos(th) + a[:, 0] * cfg.time_step
        wy = speed * np.sin(th) + a[:, 1] * cfg.time_step
        c, s = np.cos(theta), np.sin(theta)
        x, y = c * wx + s * wy, -s * wx + c * wy  # into the (pre-step) heading frame
        norm = np.hypot(x, y) / cfg.robot_v_pref
    angle = np.degrees(np.arctan2(y, x))
    angle[np.hypot(x, y) < 1e-9] = np.nan
    return angle, norm


def behaviour_records(policy, cfg: EnvConfig, seeds: Sequence[int]) -> BehaviourRecords:
    """Play ``policy`` on ``seeds`` in env config ``cfg`` (the config its episodes run in:
    the method's overrides and action mode applied) and keep the raw numbers (see the class)."""
    from mrsan.env.parallel_env import episode_outcome
    from mrsan.env.world import COLL_HUMAN, COLL_ROBOT

    seeds = [int(s) for s in seeds]
    N, M, dt = cfg.num_robots, cfg.num_humans, cfg.time_step
    A = 2 if cfg.action_mode == "macro" else 3
    R = band_radius(cfg)
    batched = bool(getattr(policy, "supports_batch", False))
    size = BATCH_EPISODES if batched else 1
    ep_rows, robot_rows, radii, dec_parts = [], [], [], []
    policy.check_env(cfg)
    for start in range(0, len(seeds), size):
        chunk = seeds[start:start + size]
        policy.reset(cfg)
        w, seen, dec = _play_chunk(policy, cfg, chunk)
        angle, norm = _aim(dec, cfg, A)
        e_idx = dec[:, 0].astype(int)
        dec_parts.append(pd.DataFrame({"seed": np.asarray(chunk, np.int64)[e_idx] if len(e_idx) else
                                       np.zeros(0, np.int64), "robot": dec[:, 1].astype(int),
                                       "angle_deg": angle, "norm": norm}))
        for e, seed in enumerate(chunk):
            t_end = int(w.episode.t[e])
            flags = w.episode.collision[e]
            outcome = episode_outcome(flags, bool(w.robots.reached[e].all()))
            seen_hits, unseen_hits = 0, 0
            for i in range(N):
                reach = int(w.episode.reach_step[e, i])
                last = t_end if reach < 0 else reach - 1  # travelling: post-step indices 1 … last
                xy = w.trace.robots[e, 1:last + 1, i, :2]
                r = np.hypot(xy[:, 0], xy[:, 1])
                radii.append(r)
                f = int(flags[i])
                row: dict[str, Any] = {
                    "seed": seed, "robot": i, "reached": bool(w.robots.reached[e, i]),
                    "collision": "human" if f & COLL_HUMAN else "robot" if f & COLL_ROBOT else "",
                    "human": -1, "human_seen_before": None, "travelling_steps": int(r.size),
                    "median_radius": float(np.median(r)) if r.size else math.nan,
                    "band_share": float((r < R).mean()) if r.size else math.nan,
                    "decisions": int(((dec[:, 0] == e) & (dec[:, 1] == i)).sum())}
                if f & COLL_HUMAN and M:
                    gap = w.humans.pos[e] - w.robots.pos[e, i]
                    d = np.hypot(gap[:, 0], gap[:, 1]) - w.humans.radius[e] - w.robots.radius[e, i]
                    j = int(np.argmin(d))
                    row.update(human=j, human_seen_before=bool(seen[e, i, j]))
                    seen_hits += int(seen[e, i, j])
                    unseen_hits += int(not seen[e, i, j])
                robot_rows.append(row)
            collided = bool((flags != 0).any())
            ep_rows.append({
                "seed": seed, "outcome": outcome, "success": outcome == "success", "steps": t_end,
                "time_s": t_end * dt, "collision": collided,
                "first_second_collision": collided and t_end * dt <= FIRST_SECOND_S + 1e-9,
                "human_hits_seen": seen_hits, "human_hits_never_seen": unseen_hits,
                # a human-collision episode counts as "never seen" if any colliding human was never seen
                "human_collision_never_seen": outcome == "collision_human" and unseen_hits > 0,
            })
    return BehaviourRecords(episodes=pd.DataFrame(ep_rows), robots=pd.DataFrame(robot_rows),
                            radii=np.concatenate(radii) if radii else np.zeros(0),
                            decisions=pd.concat(dec_parts, ignore_index=True) if dec_parts else pd.DataFrame(),
                            heading_kind="waypoint" if A == 2 else "commanded_velocity", cfg=cfg)


# ----------------------------------------------------------------------------- the floor
def _scenario_cfg(cfg: EnvConfig) -> EnvConfig:
    """The floor depends on the scenario only: macro actions, the default FOV perception."""
    changes = {}
    if cfg.action_mode != "macro":
        changes["action_mode"] = "macro"
    if cfg.perception != "fov":
        changes["perception"] = "fov"
    return cfg.replace(**changes) if changes else cfg


@functools.lru_cache(maxsize=64)
def _floor_flags(cfg: EnvConfig, seeds: tuple[int, ...], horizon_s: float) -> tuple[tuple[bool, ...], int, int]:
    from mrsan.env.world import BatchedWorld

    E = len(seeds)
    w = BatchedWorld(cfg, E)
    for e, s in enumerate(seeds):
        w.reset_env(e, s)
    zero = np.zeros((E, cfg.num_robots, w.action_dim))
    horizon = int(math.floor(horizon_s / cfg.time_step + 1e-9))
    while True:
        live = ~(w.decision.terminated | w.decision.truncated) & (w.episode.t < horizon)
        if not live.any():
            break
        w.step(zero, live)
    hit = (w.episode.collision != 0) & (w.episode.t[:, None] <= horizon)
    return tuple(bool(x) for x in hit.any(axis=1)), int(hit.sum()), E * cfg.num_robots


def start_floor(env_cfg: EnvConfig, seeds: Sequence[int], horizon_s: float = FIRST_SECOND_S) -> dict[str, Any]:
    """How often robots that stand still at their starts are hit within ``horizon_s``.

    Plays the cases with zero macro actions (robots never move; see :class:`StandStill`) for
    the first ``horizon_s`` only; cached per (scenario, seeds, horizon) in this process.
    -> ``rate`` (share of episodes in which some robot is hit), ``robot_rate`` (share of
    robots), ``cases`` (per seed, in order: hit or not), ``episodes``, ``horizon_s``."""
    flags, hits, robots = _floor_flags(_scenario_cfg(env_cfg), tuple(int(s) for s in seeds), float(horizon_s))
    return {"horizon_s": float(horizon_s), "episodes": len(flags),
            "rate": round(sum(flags) / len(flags), 4) if flags else None,
            "robot_rate": round(hits / robots, 4) if robots else None, "cases": list(flags)}


# ----------------------------------------------------------------------------- summary
def _share(x) -> float | None:
    x = np.asarray(x, dtype=float)
    return round(float(x.mean()), 4) if x.size else None


def _num(x: float) -> float | None:
    return round(float(x), 4) if x is not None and np.isfinite(x) else None


def summarize_behaviour(rec: BehaviourRecords, floor: dict | None = None) -> dict[str, Any]:
    """The numbers of :mod:`mrsan.eval.behaviour` (module docstring) from ``rec``; ``floor``:
    :func:`start_floor` of the same seeds (left out of the comparison when None)."""
    cfg, ep = rec.cfg, rec.episodes
    n = len(ep)
    out: dict[str, Any] = {"episodes": n, "success_rate": _share(ep["success"]) if n else None}
    outcome = ep["outcome"] if n else pd.Series(dtype=str)
    human = outcome == "collision_human"
    out["outcomes"] = {
        "success": _share(outcome == "success"), "collision_human": _share(human),
        "collision_human_seen_before": _share(human & ~ep["human_collision_never_seen"]) if n else None,
        "collision_human_never_seen": _share(ep["human_collision_never_seen"]) if n else None,
        "collision_robot": _share(outcome == "collision_robot"), "timeout": _share(outcome == "timeout")}
    hits = rec.robots[rec.robots["collision"] == "human"] if len(rec.robots) else rec.robots
    out["human_collisions"] = {
        "robots_hit": int(len(hits)),
        "never_seen_share": _share(~hits["human_seen_before"].astype(bool)) if len(hits) else None}
    r = rec.radii
    edges = np.arange(0.0, MAX_RADIUS_M + BIN_M / 2, BIN_M)
    counts, _ = np.histogram(r[r < MAX_RADIUS_M], bins=edges)
    out["radius"] = {
        "robot_steps": int(r.size),
        "median": _num(np.median(r)) if r.size else None,
        "p25": _num(np.percentile(r, 25)) if r.size else None,
        "p75": _num(np.percentile(r, 75)) if r.size else None,
        "mean": _num(r.mean()) if r.size else None,
        "hist": {"bin_m": BIN_M, "edges_from_m": 0.0, "edges_to_m": MAX_RADIUS_M,
                 "shares": [round(c / r.size, 4) for c in counts] if r.size else [],
                 "beyond": _share(r >= MAX_RADIUS_M)}}
    out["band"] = {"radius_m": band_radius(cfg), "share_inside": _share(r < band_radius(cfg))}
    first = ep["first_second_collision"] if n else pd.Series(dtype=bool)
    fs: dict[str, Any] = {"horizon_s": FIRST_SECOND_S, "collision_rate": _share(first),
                          "human": _share(first & human), "robot": _share(first & (outcome == "collision_robot"))}
    if floor is not None:
        cases = np.asarray(floor["cases"], bool)
        fs.update(floor_rate=floor["rate"], floor_robot_rate=floor["robot_rate"],
                  above_floor=_num(fs["collision_rate"] - floor["rate"]) if n and floor["rate"] is not None else None,
                  # of the method's first-second collisions, those on cases where standing still is hit too
                  on_floor_cases=(_share(cases[first.to_numpy()]) if len(cases) == n and first.any() else None))
    out["first_second"] = fs
    d = rec.decisions
    a = np.abs(d["angle_deg"].to_numpy(float)) if len(d) else np.zeros(0)
    valid = a[np.isfinite(a)]
    out["heading"] = {"of": rec.heading_kind, "decisions": int(len(a)),
                      "zero_vectors": _share(~np.isfinite(a)) if a.size else None,
                      "median_abs_deg": _num(np.median(valid)) if valid.size else None,
                      "share_over_45": _share(valid > 45.0) if valid.size else None,
                      "share_over_90": _share(valid > 90.0) if valid.size else None,
                      "median_norm": _num(np.median(d["norm"])) if len(d) else None}
    return out


def diagnose_behaviour(method: str, checkpoint: str | None, env_cfg: EnvConfig, seeds: Sequence[int],
                       policy=None) -> tuple[BehaviourRecords, dict[str, Any]]:
    """Registry method on ``seeds`` of ``env_cfg`` (the evaluated configuration): records and
    summary, the start floor included. ``policy`` skips the registry and uses that object."""
    from mrsan.eval.registry import load_policy
    from mrsan.eval.runner import episode_env_config

    if policy is None:
        policy = load_policy(method, checkpoint, env_cfg)
    rec = behaviour_records(policy, episode_env_config(method, env_cfg, policy), seeds)
    floor = start_floor(env_cfg, seeds)
    rec.episodes["floor_case"] = floor["cases"]  # a robot standing still here is hit within 1 s
    return rec, summarize_behaviour(rec, floor)


def _pct(x) -> str:
    return "-" if x is None else f"{100 * x:.1f} %"


def format_behaviour(s: dict[str, Any], title: str = "") -> str:
    """A few readable lines of a :func:`summarize_behaviour` dict."""
    o, rad, fs, h, hc = s["outcomes"], s["radius"], s["first_second"], s["heading"], s["human_collisions"]
    f = lambda x: "-" if x is None else f"{x:.2f}"  # noqa: E731
    lines = [title] if title else []
    lines += [
        f"episodes {s['episodes']}: success {_pct(o['success'])}, human collisions {_pct(o['collision_human'])} "
        f"(colliding human seen before {_pct(o['collision_human_seen_before'])}, never seen "
        f"{_pct(o['collision_human_never_seen'])}), robot collisions {_pct(o['collision_robot'])}, "
        f"timeouts {_pct(o['timeout'])}",
        f"distance from the centre while travelling: median {f(rad['median'])} m (p25 {f(rad['p25'])}, "
        f"p75 {f(rad['p75'])}); inside the humans' band (< {s['band']['radius_m']:.2f} m) "
        f"{_pct(s['band']['share_inside'])} of robot-time",
        f"collisions in the first {fs['horizon_s']:.0f} s: {_pct(fs['collision_rate'])} of episodes; start floor "
        f"(standing still) {_pct(fs.get('floor_rate'))}; of those collisions on floor cases "
        f"{_pct(fs.get('on_floor_cases'))}",
        f"robots hit by a human: {hc['robots_hit']}, never seen before {_pct(hc['never_seen_share'])}",
        f"{h['of'].replace('_', ' ')} vs heading: median |angle| {f(h['median_abs_deg'])}°, > 45° "
        f"{_pct(h['share_over_45'])}, > 90° {_pct(h['share_over_90'])}, median length {f(h['median_norm'])} "
        f"({h['decisions']} decisions)",
    ]
    return "\n".join(lines)
