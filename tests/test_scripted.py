"""The hand-written FOV-limited policy (baselines/scripted.py): its memory, its start, its
macro waypoints and a short real evaluation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from baselines.scripted import ScriptedPolicy
from mrsan.env.config import make_env_config
from mrsan.env.observations import E_PX, E_PY, E_RADIUS, E_VX, E_VY, S_PX, S_PY, S_THETA
from mrsan.env.parallel_env import CircleCrossingEnv
from mrsan.eval import registry
from mrsan.eval.policy import strip_global
from mrsan.eval.runner import evaluate
from mrsan.eval.suites import make_suite


def _me(px=0.0, py=0.0, theta=0.0):
    me = np.zeros(9)
    me[S_PX], me[S_PY], me[S_THETA] = px, py, theta
    return me


def _rows(*entities):
    rows = np.zeros((len(entities), 5))
    for j, (dx, dy, vx, vy) in enumerate(entities):
        rows[j, [E_PX, E_PY, E_VX, E_VY, E_RADIUS]] = dx, dy, vx, vy, 0.3
    return rows


def _policy():
    return ScriptedPolicy(make_env_config(fov_deg=90, num_humans=2, num_robots=1, action_mode="direct"))


def test_memory_extrapolates_an_unseen_human_at_its_last_velocity():
    pol = _policy()
    mem = pol._robot("robot_0", {"humans": np.zeros((1, 2, 5)), "robots": np.zeros((1, 1, 5))}).humans
    # seen at (2, 0) moving +y at 0.5 m/s, then out of view for 1 s (the robot looks away: -x)
    pos, *_ = pol._remember(mem, _rows((2, 0, 0, 0.5), (0, 0, 0, 0)), np.array([1.0, 0.0]), _me(), 0.0, clamp=True)
    assert np.allclose(pos, [[2.0, 0.0]])
    pos, vel, rad, margin = pol._remember(mem, _rows((0, 0, 0, 0), (0, 0, 0, 0)), np.zeros(2),
                                          _me(theta=math.pi), 1.0, clamp=True)
    assert np.allclose(pos, [[2.0, 0.5]]) and np.allclose(vel, [[0.0, 0.5]])
    assert margin[0] == pytest.approx(pol.params.margin_rate * 1.0)


def test_memory_forgets_when_the_wedge_shows_nobody_there_and_after_memory_s():
    pol = _policy()
    st = pol._robot("robot_0", {"humans": np.zeros((1, 2, 5)), "robots": np.zeros((1, 1, 5))})
    seen = _rows((2, 0, 0, 0), (-2, 0, 0, 0))
    pol._remember(st.humans, seen, np.array([1.0, 0.0]), _me(), 0.0, clamp=True)
    # facing +x again at t=1: the remembered human at (2, 0) should be visible but is not
    pos, *_ = pol._remember(st.humans, _rows((0, 0, 0, 0), (0, 0, 0, 0)), np.zeros(2), _me(), 1.0, clamp=True)
    assert len(pos) == 0
    # a memory outside the wedge survives until memory_s, then goes
    pol._remember(st.humans, seen, np.array([0.0, 1.0]), _me(theta=math.pi), 2.0, clamp=True)
    kept, *_ = pol._remember(st.humans, _rows((0, 0, 0, 0), (0, 0, 0, 0)), np.zeros(2), _me(), 2.0 + 2.9, clamp=True)
    assert np.allclose(kept, [[-2.0, 0.0]])
    gone, *_ = pol._remember(st.humans, _rows((0, 0, 0, 0), (0, 0, 0, 0)), np.zeros(2), _me(), 2.0 + 3.1, clamp=True)
    assert len(gone) == 0


def test_memory_never_moves_a_human_beyond_the_band():
    pol = _policy()
    mem = pol._robot("robot_0", {"humans": np.zeros((1, 2, 5)), "robots": np.zeros((1, 1, 5))}).humans
    pol._remember(mem, _rows((5.0, 0, 1.0, 0), (0, 0, 0, 0)), np.array([1.0, 0.0]), _me(), 0.0, clamp=True)
    pos, *_ = pol._remember(mem, _rows((0, 0, 0, 0), (0, 0, 0, 0)), np.zeros(2), _me(theta=math.pi), 2.0, clamp=True)
    assert np.hypot(*pos[0]) == pytest.approx(pol._band)


@pytest.mark.parametrize("mode", ["direct", "macro"])
def test_the_start_is_a_turn_in_place(mode):
    """Robots start facing their goal (inward); the lane is outward: they turn before moving."""
    cfg = make_env_config(fov_deg=90, num_humans=0, num_robots=3, action_mode=mode)
    env = CircleCrossingEnv(cfg)
    pol = ScriptedPolicy(cfg, action_mode=mode)
    pol.reset(cfg)
    obs, _ = env.reset(seed=3)
    start = env.world.robots.pos[0].copy()
    theta0 = env.world.robots.theta[0].copy()
    for _ in range(4 // cfg.steps_per_decision):  # the first second
        obs, *_ = env.step(pol.act(strip_global(obs)))
    moved = np.hypot(*(env.world.robots.pos[0] - start).T)
    turned = np.abs((env.world.robots.theta[0] - theta0 + np.pi) % (2 * np.pi) - np.pi)
    assert moved.max() < 0.05
    assert turned.min() > math.radians(45)


def test_macro_mode_is_registered_and_no_checkpoint_is_taken():
    cfg = make_env_config(fov_deg=90)
    assert registry.load_policy("scripted-macro", None, cfg).action_mode == "macro"
    assert registry.load_policy("scripted", None, cfg).action_mode == "direct"
    with pytest.raises(ValueError, match="takes no checkpoint"):
        registry.load_policy("scripted", "some.zip", cfg)


def test_it_solves_most_validation_cases_without_humans_and_many_with():
    empty = make_env_config(fov_deg=90, num_humans=0, num_robots=3)
    rows = evaluate("scripted", None, empty, make_suite(empty, 4, "validation").seeds, progress=False)
    assert rows["success"].all()
    cfg = make_env_config(fov_deg=90, num_humans=10, num_robots=3)
    rows = evaluate("scripted", None, cfg, make_suite(cfg, 10, "validation").seeds, progress=False)
    assert rows["success"].sum() >= 6  # 90.6 % on the 64 validation cases
