"""Hash every array a BatchedWorld writes over seeded random rollouts (bit-identity check)."""
import hashlib, sys
import numpy as np
from mrsan.env.config import EnvConfig
from mrsan.env.world import BatchedWorld

NAMES = {"rpos": "robots.pos", "rvel": "robots.vel", "rtheta": "robots.theta", "rgoal": "robots.goal",
         "reached": "robots.reached", "racc": "robots.acc", "hpos": "humans.pos", "hvel": "humans.vel",
         "hgoal": "humans.goal", "rng_state": "humans.rng_state", "rewards": "decision.rewards",
         "reached_now": "decision.reached_now", "min_human_distance": "decision.min_human_distance",
         "steps_done": "decision.steps_done", "terminated": "decision.terminated",
         "truncated": "decision.truncated", "collision": "episode.collision",
         "episode_min_human_distance": "episode.min_human_distance",
         "discomfort_steps": "episode.discomfort_steps",
         "discomfort_distance_sum": "episode.discomfort_distance_sum",
         "path_length": "episode.path_length", "jerk_sum": "episode.jerk_sum",
         "reach_step": "episode.reach_step", "t": "episode.t", "trace_robots": "trace.robots",
         "trace_humans": "trace.humans"}

def get(w, flat):
    if hasattr(w, flat):
        return getattr(w, flat)
    obj = w
    for part in NAMES[flat].split("."):
        obj = getattr(obj, part)
    return obj

def run(cfg, E, steps, seed):
    h = hashlib.sha256()
    w = BatchedWorld(cfg, E, record=True)
    for e in range(E):
        w.reset_env(e, seed + e)
    rng = np.random.default_rng(seed)
    nxt = seed + E
    for _ in range(steps):
        a = rng.uniform(-1.5, 1.5, size=(E, cfg.num_robots, w.action_dim))
        w.step(a)
        for k in sorted(w.obs):
            h.update(np.ascontiguousarray(w.obs[k]).tobytes())
        for flat in NAMES:
            h.update(np.ascontiguousarray(get(w, flat)).tobytes())
        done = np.flatnonzero(get(w, "terminated") | get(w, "truncated"))
        for e in done:
            w.reset_env(int(e), nxt); nxt += 1
    return h.hexdigest()[:16]

cases = [dict(num_robots=3, num_humans=10, fov_deg=90.0), dict(num_robots=5, num_humans=10, fov_deg=360.0),
         dict(num_robots=1, num_humans=5, fov_deg=360.0), dict(num_robots=3, num_humans=10, perception="full"), dict(num_robots=3, num_humans=10, fov_deg=90.0, action_mode="direct")]
for c in cases:
    try:
        cfg = EnvConfig(**c)
    except TypeError as err:
        print("skip", c, err); continue
    print(c, run(cfg, 3, 120, 7))
