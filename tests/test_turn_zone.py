"""``macro_turn_zone``: short macro waypoints turn the robot in place (issue 27)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from mrsan.env.config import make_env_config
from mrsan.env.world import BatchedWorld
from mrsan.eval.learned import LearnedPolicy
from mrsan.eval.runner import episode_env_config
from mrsan.typed_config import ConfigError


def _world(zone, seed=5):
    cfg = make_env_config(fov_deg=90, num_humans=0, num_robots=2, macro_turn_zone=zone)
    w = BatchedWorld(cfg, 1)
    w.reset_env(0, seed)
    return cfg, w


def _step(w, u):
    w.step(np.asarray(u, float).reshape(1, 2, 2))


def test_a_waypoint_inside_the_zone_turns_a_robot_at_rest_in_place():
    cfg, w = _world(0.2)
    p0, th0 = w.robots.pos[0].copy(), w.robots.theta[0].copy()
    _step(w, [[0.0, 0.1], [0.0, -0.1]])  # |u| = 0.1 < 0.2: left (+90°) and right (-90°)
    assert np.allclose(w.robots.pos[0], p0, atol=1e-12)
    turned = (w.robots.theta[0] - th0 + np.pi) % (2 * np.pi) - np.pi
    step_max = cfg.decision_interval * cfg.max_turn  # two local steps of 15°
    assert turned == pytest.approx([step_max, -step_max])


def test_a_moving_robot_told_to_turn_brakes_first():
    cfg, w = _world(0.2)
    for _ in range(3):
        _step(w, [[1.0, 0.0], [1.0, 0.0]])
    assert np.hypot(*w.robots.vel[0].T).min() > 0.9
    _step(w, [[0.05, 0.05], [0.0, 0.0]])
    assert np.hypot(*w.robots.vel[0].T).max() < 1e-9  # a_max 5 m/s² stops 1 m/s within one Δt


def test_outside_the_zone_the_rest_of_the_disc_covers_every_speed():
    """u with the zone z drives like u·(|u| − z)/((1 − z)|u|) without it: |u| = 1 is unchanged,
    and the zone's edge is a standstill."""
    _, off = _world(0.0)
    _, on = _world(0.2)
    d = np.array([0.6, 0.8])
    _step(off, [[1.0, 0.0], list(0.5 * d)])
    _step(on, [[1.0, 0.0], list((0.2 + 0.8 * 0.5) * d)])
    assert np.allclose(on.robots.pos[0], off.robots.pos[0], atol=1e-12)


def test_without_the_zone_a_short_waypoint_is_still_driven_to():
    _, w = _world(0.0)
    p0 = w.robots.pos[0].copy()
    _step(w, [[0.15, 0.0], [0.15, 0.0]])
    assert np.hypot(*(w.robots.pos[0] - p0).T).min() > 0.05


def test_the_zone_is_validated_and_is_not_part_of_the_scenario():
    with pytest.raises(ConfigError, match="macro_turn_zone=1.0") as err:
        make_env_config(macro_turn_zone=1.0)
    assert "\n" not in str(err.value)
    from mrsan.eval.suites import make_suite

    a = make_suite(make_env_config(fov_deg=90), 5, "test").seeds
    assert make_suite(make_env_config(fov_deg=90, macro_turn_zone=0.2), 5, "test").seeds == a


def test_a_learned_policy_acts_under_the_zone_it_was_trained_with():
    env = {"num_robots": 3, "num_humans": 10, "history": 5, "action_mode": "macro", "decision_interval": 2,
           "perception": "fov", "macro_turn_zone": 0.2}
    pol = LearnedPolicy(None, {"env": env, "method": "samarl"}, "ckpt.zip")
    cfg = make_env_config(fov_deg=90)
    assert episode_env_config("samarl", cfg, pol).macro_turn_zone == 0.2
    with pytest.raises(ValueError, match="macro_turn_zone=0.2"):
        pol.check_env(cfg)
    old = LearnedPolicy(None, {"env": {k: v for k, v in env.items() if k != "macro_turn_zone"}}, "old.zip")
    assert episode_env_config("samarl", cfg, old).macro_turn_zone == 0.0  # written before the key: off
    old.check_env(cfg)


def test_a_policy_trained_with_the_zone_evaluates_on_the_columns_own_config(tmp_path):
    """Table I v2's 90° policies (zone 0.2) on configs/env/fov90_h10_r3.yaml (no zone key): the
    zone is the method's, not the test case's, so they load and act under their own zone."""
    from mrsan.cli import main
    from mrsan.eval.learned import load_policy
    from mrsan.run_info import repository_root

    ckpt = repository_root() / "results" / "checkpoints" / "v2" / "samarl_fov90_h10_r3.zip"
    cfg = make_env_config(fov_deg=90, num_humans=10, num_robots=3)
    pol = load_policy(str(ckpt), cfg)
    assert pol.required_env()["macro_turn_zone"] == 0.2
    assert main(["eval", "--method", "samarl", "--checkpoint", str(ckpt), "--config",
                 str(repository_root() / "configs" / "env" / "fov90_h10_r3.yaml"), "--episodes", "1",
                 "--out", str(tmp_path / "e"), "--no-progress"]) == 0
    run = json.loads((tmp_path / "e" / "run.json").read_text())
    assert run["env"]["macro_turn_zone"] == 0.0 and run["resolved_env"]["macro_turn_zone"] == 0.2


def test_physics_limits_hold_with_the_zone():
    cfg, w = _world(0.3, seed=11)
    rng = np.random.default_rng(0)
    for _ in range(40):
        th = w.robots.theta[0].copy()
        v = w.robots.vel[0].copy()
        _step(w, rng.uniform(-0.4, 0.4, (2, 2)))
        dth = np.abs((w.robots.theta[0] - th + np.pi) % (2 * np.pi) - np.pi)
        assert np.all(dth <= cfg.decision_interval * cfg.max_turn + 1e-9)
        assert np.all(np.hypot(*w.robots.vel[0].T) <= cfg.robot_v_pref + 1e-9)
        assert np.isfinite(v).all()
        if w.decision.terminated[0] or w.decision.truncated[0]:
            break
    assert math.isfinite(float(w.robots.pos.sum()))
