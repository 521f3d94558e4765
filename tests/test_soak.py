"""The soak benchmark: clean episodes give zero violations, and its checks do catch a broken step."""

import numpy as np

from mrsan.bench.soak import INVARIANTS, check_step, run_soak, soak_table
from mrsan.env.config import make_env_config
from mrsan.env.world import BatchedWorld


def test_short_soak_of_every_configuration_finds_no_violation():
    results = run_soak(6)
    assert len(results["runs"]) == 6 and results["total_violations"] == 0
    assert all(r["env_steps"] > 0 and sum(r["outcomes"].values()) == 6 for r in results["runs"])
    assert soak_table(results).count("\n") == 7


def test_the_checks_catch_broken_physics():
    cfg = make_env_config(num_robots=2, num_humans=3, action_mode="direct")
    w = BatchedWorld(cfg, 1)
    w.reset_env(0, 3)
    live = np.ones(1, bool)
    before = dict(rpos=w.robots.pos.copy(), rvel=w.robots.vel.copy(), rtheta=w.robots.theta.copy(),
                  hpos=w.humans.pos.copy(),
                  start=w.robots.pos.copy(), live=live)
    w.step(np.zeros((1, 2, 3)), live)
    clean = dict.fromkeys(INVARIANTS, 0)
    check_step(cfg, before, w, np.ones((1, 2), bool), clean)
    assert sum(clean.values()) == 0
    w.robots.vel[0, 0] = (3.0, 0.0)  # faster than v_pref, an impossible acceleration
    w.robots.theta[0, 1] += 1.0  # a turn beyond Δθ_max
    w.robots.pos[0, 1] += 2.0  # a jump
    w.humans.pos[0, 0] = (40.0, 0.0)  # a human far outside the arena
    w.obs["humans"][0, 0, -1, 0, 0] = np.nan
    broken = dict.fromkeys(INVARIANTS, 0)
    check_step(cfg, before, w, np.ones((1, 2), bool), broken)
    assert broken["speed"] >= 1 and broken["accel"] >= 1 and broken["turn"] >= 1
    assert broken["displacement"] >= 2 and broken["bounds"] >= 1 and broken["finite"] == 1
