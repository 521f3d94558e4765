"""``perception: belief`` (SPEC §4, NaviSTAR's model): extrapolated last-seen states with age and
visible flag, the three ways of forgetting, and ``fov`` / ``full`` untouched."""

import math

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test, parallel_seed_test

import mrsan
from mrsan.env.config import TABLE1_SETTINGS, EnvConfig
from mrsan.env.observations import (B_VALID, BELIEF_ENTITY_DIM, E_AGE, E_VISIBLE, ENTITY_DIM, entity_dim, in_view,
                                    observation_space, write_belief, write_frame)
from mrsan.env.seeds import suite_seeds
from mrsan.env.world import (BELIEF_CLAMP_MARGIN, P_BCLAMP, P_DT, P_FORGET, P_FOV_HALF, P_FULL, P_RANGE,
                             BatchedWorld)
from mrsan.typed_config import ConfigError

DT = 0.25  # EnvConfig().time_step
T = 2  # EnvConfig().decision_interval: local steps per decision in macro mode
R = 0.3  # radii


# ---------------------------------------------------------------- hand-built frames
def hand_world(**kw):
    """Two robots, three humans, beliefs and buffers cleared (nothing seen yet)."""
    cfg = EnvConfig(num_robots=2, num_humans=3, perception="belief", **kw)
    w = BatchedWorld(cfg, 1)
    w.reset_env(0, 0)
    for buf in (*w.obs.values(), *w.belief):
        if buf is not w.obs["global"]:
            buf[0] = 0.0
    # robot 1 far below, looking further down: it sees nothing and nobody sees it
    w.robots.pos[0] = [(0.0, 0.0), (0.0, -8.0)]
    w.robots.theta[0] = [0.0, -math.pi / 2]
    w.robots.vel[0] = 0.0
    w.humans.pos[0] = [hidden(j) for j in range(3)]
    w.humans.vel[0] = 0.0
    return w


def hidden(j):
    """Out of every view in these tests: 6+ m to robot 0's side, behind robot 1."""
    return (0.0, 6.0 + j)


def frame(w, t):
    """Write the frame of local step ``t`` from the world's current state (as a decision does)."""
    w.episode.t[0] = t
    o, P, r, h, b = w.obs, w.params, w.robots, w.humans, w.belief
    write_frame(0, r.pos, r.vel, r.theta, r.goal, r.radius, r.v_pref, r.reached, h.pos, h.vel,
                h.radius, P[P_FOV_HALF], P[P_RANGE], P[P_FULL] > 0, o["self"], o["self_mask"],
                o["humans"], o["humans_mask"], o["robots"], o["robots_mask"], o["global"])
    write_belief(0, w.episode.t[0], P[P_DT], P[P_FORGET], P[P_BCLAMP], P[P_FOV_HALF], P[P_RANGE],
                 r.pos, r.vel, r.theta, r.radius, h.pos, h.vel, h.radius, o["humans"], o["humans_mask"],
                 o["robots"], o["robots_mask"], b.humans, b.robots)


def human_row(w, j, robot=0, t=-1):
    return w.obs["humans"][0, robot, t, j], w.obs["humans_mask"][0, robot, t, j]


def see_then_hide(w, seen):
    """Humans ``seen`` = {j: (pos, vel)} are seen by robot 0 (at step 0), then jump out of every view."""
    for j, (pos, vel) in seen.items():
        w.humans.pos[0, j] = pos
        w.humans.vel[0, j] = vel
    frame(w, 0)
    for j, (pos, vel) in seen.items():
        row, m = human_row(w, j)
        np.testing.assert_allclose(row, [*pos, *vel, R, 0.0, 1.0], rtol=1e-6)  # visible: true state, age 0
        assert m == 1.0
        w.humans.pos[0, j] = hidden(j)
        w.humans.vel[0, j] = (-1.0, 0.0)  # its real velocity now: never read while unseen


def test_layout_width_per_perception():
    assert entity_dim("fov") == entity_dim("full") == ENTITY_DIM == 5
    assert entity_dim("belief") == BELIEF_ENTITY_DIM == 7 and (E_AGE, E_VISIBLE) == (5, 6)
    with pytest.raises(ValueError):
        entity_dim("psychic")
    for p, d in (("fov", 5), ("full", 5), ("belief", 7)):
        sp = observation_space(3, 10, 5, with_global=True, perception=p)
        assert sp["humans"].shape == (5, 10, d) and sp["robots"].shape == (5, 2, d)
        assert sp["global"].shape == observation_space(3, 10, 5, with_global=True)["global"].shape
        env = mrsan.make_env(perception=p)
        obs, _ = env.reset(seed=0)
        assert obs["robot_0"]["humans"].shape == (5, 10, d) and obs["robot_0"]["robots"].shape == (5, 2, d)
        assert env.observation_space("robot_0")["humans"].shape == (5, 10, d)
        assert env.state().shape == env.state_space.shape  # the critic's joint state is unchanged


def test_config_key_is_validated_and_is_not_part_of_the_scenario():
    assert EnvConfig().belief_forget_s == 3.0
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(ConfigError):
            EnvConfig().replace(perception="belief", belief_forget_s=bad)
    with pytest.raises(ConfigError):
        EnvConfig().replace(perception="memory")
    cfg = EnvConfig()
    other = cfg.replace(perception="belief", belief_forget_s=1.5)
    assert suite_seeds(other, 5) == suite_seeds(cfg, 5)  # same test cases as fov


def test_unseen_human_moves_at_its_last_velocity_and_ages():
    w = hand_world()
    see_then_hide(w, {0: ((3.0, 2.8), (0.0, 1.0))})  # 43° left of the heading, walking out of the wedge
    frame(w, T)  # one decision later
    row, m = human_row(w, 0)
    age = T * DT
    np.testing.assert_allclose(row, [3.0, 2.8 + age, 0.0, 1.0, R, age, 0.0], rtol=1e-6)
    assert m == 1.0  # believed: masked in
    w.robots.pos[0, 0] = (0.5, 0.0)  # the robot moves: the row is relative to where it is now
    frame(w, 2 * T)
    row, m = human_row(w, 0)
    age = 2 * T * DT
    np.testing.assert_allclose(row, [2.5, 2.8 + age, 0.0, 1.0, R, age, 0.0], rtol=1e-6)
    assert m == 1.0
    # the history keeps what was believed then
    np.testing.assert_allclose(human_row(w, 0, t=-2)[0], [3.0, 3.3, 0.0, 1.0, R, 0.5, 0.0], rtol=1e-6)
    np.testing.assert_allclose(human_row(w, 0, t=-3)[0], [3.0, 2.8, 0.0, 1.0, R, 0.0, 1.0], rtol=1e-6)
    # seen again: the true state, age 0
    w.humans.pos[0, 0] = (2.0, 0.5)
    w.humans.vel[0, 0] = (0.2, -0.1)
    frame(w, 3 * T)
    row, m = human_row(w, 0)
    np.testing.assert_allclose(row, [1.5, 0.5, 0.2, -0.1, R, 0.0, 1.0], rtol=1e-6)
    # robot 1 never saw anyone
    assert not w.obs["humans_mask"][0, 1].any() and not w.obs["humans"][0, 1].any()


def test_never_seen_entities_are_zero_and_masked():
    w = hand_world()
    frame(w, 0)
    frame(w, T)
    for i in range(2):
        assert not w.obs["humans_mask"][0, i].any() and not w.obs["humans"][0, i].any()
        assert not w.obs["robots_mask"][0, i].any() and not w.obs["robots"][0, i].any()


def test_forgotten_after_belief_forget_s():
    w = hand_world(belief_forget_s=1.0)
    see_then_hide(w, {0: ((3.0, 2.8), (0.0, 0.5))})
    frame(w, 2 * T)  # age 1.0 = belief_forget_s: still believed
    row, m = human_row(w, 0)
    assert m == 1.0 and row[E_AGE] == pytest.approx(1.0)
    np.testing.assert_allclose(row[:2], [3.0, 3.3], rtol=1e-6)
    frame(w, 3 * T)  # age 1.5 > 1.0: forgotten
    row, m = human_row(w, 0)
    assert m == 0.0 and not row.any()
    assert w.belief.humans[0, 0, 0, B_VALID] == 0.0
    frame(w, 4 * T)  # and stays forgotten
    assert human_row(w, 0)[1] == 0.0


def test_forgotten_when_predicted_inside_the_view_but_not_seen():
    w = hand_world()
    see_then_hide(w, {0: ((3.0, 0.5), (0.2, 0.0)),  # predicted to stay right ahead
                      1: ((3.0, 2.8), (0.0, 1.0))})  # predicted to leave the wedge (control)
    frame(w, T)
    assert human_row(w, 0)[1] == 0.0 and not human_row(w, 0)[0].any()  # looked there: nobody
    assert human_row(w, 1)[1] == 1.0
    # the same unseen human is kept if the robot looks away from where it should be
    w = hand_world()
    see_then_hide(w, {0: ((3.0, 0.5), (0.2, 0.0))})
    w.robots.theta[0, 0] = math.pi
    frame(w, T)
    row, m = human_row(w, 0)
    assert m == 1.0
    np.testing.assert_allclose(row, [3.1, 0.5, 0.2, 0.0, R, 0.5, 0.0], rtol=1e-6)


def test_forgotten_when_predicted_out_of_range():
    w = hand_world(sensor_range=4.5)
    see_then_hide(w, {0: ((4.0, 0.0), (0.0, 0.0)),  # 4 m ahead
                      1: ((2.0, 0.2), (0.0, 0.0))})  # 2 m ahead (control)
    w.robots.theta[0, 0] = math.pi  # turns round and backs off 1 m
    w.robots.pos[0, 0] = (-1.0, 0.0)
    frame(w, T)
    assert human_row(w, 0)[1] == 0.0 and not human_row(w, 0)[0].any()  # 5 m > 4.5 m
    row, m = human_row(w, 1)
    assert m == 1.0
    np.testing.assert_allclose(row[:2], [3.0, 0.2], rtol=1e-6)
    # moving at its last velocity out of range (robot still): forgotten too
    w = hand_world(sensor_range=4.5)
    see_then_hide(w, {0: ((4.0, 0.3), (1.0, 0.0))})
    w.robots.theta[0, 0] = math.pi
    frame(w, T)  # predicted (4.5, 0.3): 4.51 m
    assert human_row(w, 0)[1] == 0.0


def test_believed_humans_stay_within_the_crowds_circle_robots_do_not():
    w = hand_world()
    cfg = w.cfg
    clamp = cfg.circle_radius + cfg.spawn_noise + BELIEF_CLAMP_MARGIN
    # human 0 and robot 1 are seen by robot 0 at (5.5, ±0.1), both walking outwards at 1 m/s
    w.robots.pos[0, 1] = (5.5, -0.1)
    w.robots.vel[0, 1] = (1.0, 0.0)
    see_then_hide(w, {0: ((5.5, 0.1), (1.0, 0.0))})
    assert w.obs["robots_mask"][0, 0, -1, 0] == 1.0
    np.testing.assert_allclose(w.obs["robots"][0, 0, -1, 0], [5.5, -0.1, 1.0, 0.0, R, 0.0, 1.0], rtol=1e-6)
    w.robots.pos[0, 1] = (0.0, -8.0)
    w.robots.theta[0, 0] = math.pi  # robot 0 looks away from both
    frame(w, 2 * T)  # age 1 s: unclamped predictions (6.5, ±0.1)
    row, m = human_row(w, 0)
    assert m == 1.0
    np.testing.assert_allclose(row[:2], np.array([6.5, 0.1]) * clamp / math.hypot(6.5, 0.1), rtol=1e-6)
    np.testing.assert_allclose(row[2:], [1.0, 0.0, R, 1.0, 0.0], rtol=1e-6)
    assert w.obs["robots_mask"][0, 0, -1, 0] == 1.0
    np.testing.assert_allclose(w.obs["robots"][0, 0, -1, 0], [6.5, -0.1, 1.0, 0.0, R, 1.0, 0.0], rtol=1e-6)


def test_other_robots_are_believed_too():
    w = hand_world()
    w.robots.pos[0, 1] = (3.0, 2.8)
    w.robots.vel[0, 1] = (0.0, 1.0)
    frame(w, 0)
    w.robots.pos[0, 1] = (-3.0, -3.0)  # behind robot 0, out of its view
    frame(w, T)
    assert w.obs["robots_mask"][0, 0, -1, 0] == 1.0
    np.testing.assert_allclose(w.obs["robots"][0, 0, -1, 0], [3.0, 3.3, 0.0, 1.0, R, 0.5, 0.0], rtol=1e-6)


def test_reset_forgets_everything():
    w = hand_world()
    see_then_hide(w, {0: ((3.0, 2.8), (0.0, 1.0))})
    frame(w, T)
    assert w.obs["humans_mask"][0, 0, -1, 0] == 1.0
    w.reset_env(0, 0)
    fresh = BatchedWorld(w.cfg, 1)
    fresh.reset_env(0, 0)
    for key in w.obs:
        np.testing.assert_array_equal(w.obs[key], fresh.obs[key], err_msg=key)
    for a, b in zip(w.belief, fresh.belief):
        np.testing.assert_array_equal(a, b)


# ---------------------------------------------------------------- rollouts
def rollout(cfg, seed=7, decisions=40, envs=2):
    """Random macro actions; yields the world after each decision (episodes restart when done)."""
    w = BatchedWorld(cfg, envs)
    for e in range(envs):
        w.reset_env(e, seed + e)
    rng = np.random.default_rng(seed)
    yield w, np.ones(envs, bool)
    for k in range(decisions):
        w.step(rng.uniform(-1, 1, (envs, cfg.num_robots, w.action_dim)))
        done = w.decision.terminated | w.decision.truncated
        yield w, ~done
        for e in np.flatnonzero(done):
            w.reset_env(int(e), 1000 + 10 * k + int(e))


@pytest.mark.parametrize("action_mode", ["macro", "direct"])
def test_rollout_ages_grow_by_one_decision_and_positions_follow_the_last_velocity(action_mode):
    cfg = EnvConfig(perception="belief", action_mode=action_mode)
    clamp = cfg.circle_radius + cfg.spawn_noise + BELIEF_CLAMP_MARGIN
    checked = 0
    for w, cont in rollout(cfg, decisions=60):
        o = w.obs
        for e in np.flatnonzero(w.episode.t > 0):
            step_s = w.decision.steps_done[e] * cfg.time_step  # T·Δt, fewer if the episode ended
            assert step_s == cfg.steps_per_decision * cfg.time_step or not cont[e]
            for key, mkey in (("humans", "humans_mask"), ("robots", "robots_mask")):
                rows, m = o[key][e], o[mkey][e]  # [N, L, S, 7], [N, L, S]
                p = o["self"][e, :, :, :2]  # [N, L, 2]
                now = (m[:, -1] > 0) & (rows[:, -1, :, E_VISIBLE] == 0)  # believed, unseen now
                prev = m[:, -2] > 0
                for i, s in zip(*np.nonzero(now & prev)):
                    a, b = rows[i, -2, s], rows[i, -1, s]
                    assert b[E_AGE] == pytest.approx(a[E_AGE] + step_s, abs=1e-5)
                    np.testing.assert_array_equal(b[2:5], a[2:5])  # last seen velocity, radius
                    pa, pb = a[:2] + p[i, -2], b[:2] + p[i, -1]  # absolute positions
                    if key == "humans" and max(np.hypot(*pa), np.hypot(*pb)) > clamp - 1e-3:
                        continue  # clamped to the crowd's circle
                    np.testing.assert_allclose(pb - pa, a[2:4] * step_s, atol=1e-4)
                    checked += 1
                # never a believed row older than belief_forget_s, and every row's flags are sane
                assert (rows[..., E_AGE] <= cfg.belief_forget_s + 1e-6).all()
                vis = rows[..., E_VISIBLE]
                assert ((vis == 0) | (vis == 1)).all() and (vis <= m).all()
                assert (rows[..., E_AGE][vis == 1] == 0).all()
                assert not rows[m == 0].any()
    assert checked > 20


@pytest.mark.parametrize("fov_deg", [90.0, 360.0])
def test_visible_rows_are_the_fov_rows(fov_deg):
    """Same seeds and actions under fov and belief: the same world; every row fov shows is a
    visible belief row with the same first 5 columns, and at 360° there is nothing else."""
    base = EnvConfig(fov_deg=fov_deg, num_robots=5)
    runs = zip(rollout(base), rollout(base.replace(perception="belief")))
    extra = 0
    for (wf, _), (wb, _) in runs:
        np.testing.assert_array_equal(wf.robots.pos, wb.robots.pos)
        for key in ("self", "self_mask", "global"):
            np.testing.assert_array_equal(wf.obs[key], wb.obs[key])
        for key, mkey in (("humans", "humans_mask"), ("robots", "robots_mask")):
            fv, fm = wf.obs[key], wf.obs[mkey]
            bv, bm = wb.obs[key], wb.obs[mkey]
            assert fv.shape[-1] == 5 and bv.shape[-1] == 7
            np.testing.assert_array_equal(bv[..., E_VISIBLE], fm)
            np.testing.assert_array_equal(bv[..., :5][fm > 0], fv[fm > 0])
            assert (bm >= fm).all()
            extra += int((bm > fm).sum())
            if fov_deg == 360.0:
                np.testing.assert_array_equal(bm, fm)
                np.testing.assert_array_equal(bv[..., :5], fv)
                assert not bv[..., E_AGE].any()
    if fov_deg == 90.0:
        assert extra > 0  # beliefs do fill in unseen slots


@pytest.mark.parametrize("perception", ["fov", "full"])
def test_fov_and_full_rows_are_unchanged(perception):
    """5-wide rows whose current frame is exactly the visible true state (recomputed here)."""
    cfg = EnvConfig(perception=perception, num_robots=3)
    half, rng_, full = math.radians(cfg.fov_deg) / 2, cfg.sensor_range, perception == "full"
    for w, cont in rollout(cfg, decisions=10):
        o = w.obs
        assert o["humans"].shape[-1] == 5 and o["robots"].shape[-1] == 5
        for e in range(w.num_envs):
            for i in range(cfg.num_robots):
                p, th = w.robots.pos[e, i], w.robots.theta[e, i]
                for j in range(cfg.num_humans):
                    d = w.humans.pos[e, j] - p
                    seen = in_view(d[0], d[1], th, half, rng_, full)
                    want = [*d, *w.humans.vel[e, j], w.humans.radius[e, j]] if seen else [0.0] * 5
                    np.testing.assert_array_equal(o["humans"][e, i, -1, j], np.float32(want))
                    assert o["humans_mask"][e, i, -1, j] == float(seen)


# ---------------------------------------------------------------- API, methods, models
BELIEF = dict(TABLE1_SETTINGS["fov90_h10_r3"], perception="belief")


def test_parallel_api_under_belief():
    parallel_api_test(mrsan.make_env(**BELIEF), num_cycles=200)


def test_parallel_seed_under_belief():
    parallel_seed_test(lambda: mrsan.make_env(**BELIEF), num_cycles=100)


def test_orca_rollout_under_belief_and_it_avoids_believed_humans():
    from baselines.orca import ORCAPolicy, load_policy
    from mrsan.eval.policy import strip_global
    from mrsan.eval.runner import run_episode

    cfg = EnvConfig(**BELIEF).replace(action_mode="direct")
    env = mrsan.make_env(config=cfg)
    for seed in range(2):
        row = run_episode(load_policy(None, cfg), env, seed)
        assert row["outcome"] in ("success", "collision_human", "collision_robot", "timeout")
    # a believed (unseen) human right ahead on a collision course changes ORCA's velocity
    pol = ORCAPolicy(cfg)
    L, M = cfg.history, cfg.num_humans
    obs = {"self": np.zeros((L, 9), np.float32), "humans": np.zeros((L, M, 7), np.float32),
           "humans_mask": np.zeros((L, M), np.float32), "robots": np.zeros((L, 2, 7), np.float32),
           "robots_mask": np.zeros((L, 2), np.float32), "self_mask": np.ones(L, np.float32)}
    obs["self"][-1] = [0.0, 0.0, 1.0, 0.0, 0.3, 8.0, 0.0, 1.0, 0.0]
    free = pol.desired_velocity(obs)
    obs["humans"][-1, 0] = [1.5, 0.0, -1.0, 0.0, 0.3, 1.0, 0.0]  # believed, seen 1 s ago
    obs["humans_mask"][-1, 0] = 1.0
    vx, vy = pol.desired_velocity(obs)
    assert abs(free[1]) < 1e-9 and abs(vy) > 0.05
    assert strip_global(env.reset(seed=0)[0])["robot_0"]["humans"].shape[-1] == 7


def test_cadrl_reads_belief_rows():
    from baselines.cadrl import neighbour_states

    env = mrsan.make_env(**BELIEF)
    obs, _ = env.reset(seed=3)
    for _ in range(6):
        if not env.agents:
            break
        obs, *_ = env.step({a: np.array([1.0, 0.0], np.float32) for a in env.agents})
    selfs, others, mask, human = neighbour_states(obs, list(obs), env.cfg)
    assert others.shape == (3, 12, 5) and mask.shape == (3, 12)
    r0 = obs["robot_0"]
    assert r0["humans_mask"][-1].any()
    np.testing.assert_array_equal(mask[0, :10], r0["humans_mask"][-1] > 0.5)
    np.testing.assert_allclose(others[0, :10, :2][mask[0, :10]],
                               (r0["humans"][-1, :, :2] + r0["self"][-1, :2])[mask[0, :10]], rtol=1e-6)


@pytest.mark.parametrize("name", ["st_transformer", "srnn", "mlp"])
def test_extractors_read_belief_rows(name):
    import torch

    from mrsan.models import get_extractor_class
    from mrsan.models.mlp import GlobalMLPExtractor
    from mrsan.models.obs_layout import obs_dims, sample_observation

    space = observation_space(3, 4, 5, with_global=True, perception="belief")
    assert obs_dims(space).entity_dim == 7
    torch.manual_seed(0)
    ext = get_extractor_class(name)(space)
    rng = np.random.default_rng(0)
    obs = sample_observation(space, rng, (6,))
    assert obs["humans"].shape == (6, 5, 4, 7)

    def run(o):
        with torch.no_grad():
            return ext({k: torch.as_tensor(v) for k, v in o.items()})

    out = run(obs)
    assert out.shape == (6, ext.features_dim) and torch.isfinite(out).all()
    # the age column is an input: a believed slot's age changes the features
    aged = {k: v.copy() for k, v in obs.items()}
    valid = aged["humans_mask"] > 0
    aged["humans"][..., E_AGE][valid] += 1.0
    assert not torch.allclose(run(aged), out)
    # masked slots' content never matters
    noisy = {k: v.copy() for k, v in obs.items()}
    noisy["humans"][~valid] = rng.normal(size=noisy["humans"][~valid].shape)
    assert torch.equal(run(noisy), out)
    # a critic with a local branch reads it too
    critic = GlobalMLPExtractor(space, local_extractor=name)
    with torch.no_grad():
        assert torch.isfinite(critic({k: torch.as_tensor(v) for k, v in obs.items()})).all()


def test_obs_dims_rejects_other_widths():
    from gymnasium import spaces

    from mrsan.models.obs_layout import obs_dims

    sp = observation_space(3, 4, 5, perception="belief")
    bad = spaces.Dict({**sp.spaces, "humans": spaces.Box(-np.inf, np.inf, (5, 4, 6), np.float32)})
    with pytest.raises(ValueError):
        obs_dims(bad)
    mixed = spaces.Dict({**sp.spaces, "robots": spaces.Box(-np.inf, np.inf, (5, 2, 5), np.float32)})
    with pytest.raises(ValueError):
        obs_dims(mixed)


def test_learned_checkpoints_refuse_a_different_entity_layout():
    from mrsan.eval.learned import LearnedPolicy

    env = {k: getattr(EnvConfig(), k) for k in ("num_robots", "num_humans", "history", "action_mode",
                                                "decision_interval")}
    pol = LearnedPolicy(None, {"env": dict(env, perception="fov")}, "ckpt")
    pol.check_env(EnvConfig(perception="full"))  # same layout
    with pytest.raises(ValueError, match="perception"):
        pol.check_env(EnvConfig(perception="belief"))
    LearnedPolicy(None, {"env": dict(env, perception="belief")}, "ckpt").check_env(EnvConfig(perception="belief"))


def test_collision_diagnostics_count_only_visible_slots_as_seen():
    from mrsan.eval.collisions import _seen

    rows = np.zeros((2, 7), np.float32)
    rows[0, E_VISIBLE] = 1.0
    np.testing.assert_array_equal(_seen(rows, [1.0, 1.0]), [True, False])  # slot 1 only believed
    np.testing.assert_array_equal(_seen(np.zeros((2, 5)), [1.0, 0.0]), [True, False])


@pytest.mark.parametrize("backend", ["supersuit", "native"])
def test_training_adapter_under_belief(backend):
    from mrsan.marl.vec import derive_seed
    from mrsan.marl.vec_factory import make_vec_env

    cfg = EnvConfig(num_robots=3, num_humans=4, perception="belief")
    venv = make_vec_env(cfg, num_copies=2, backend=backend)
    assert venv.observation_space["humans"].shape == (5, 4, 7)
    assert venv.observation_space["robots"].shape == (5, 2, 7)
    venv.seed(3)
    obs = venv.reset()
    env = mrsan.make_env(config=cfg)
    first, _ = env.reset(seed=derive_seed(3, 1))  # copy 1's first case
    for i, a in enumerate(env.possible_agents):
        for key in ("humans", "humans_mask", "robots", "robots_mask"):
            np.testing.assert_array_equal(obs[key][3 + i], first[a][key])
    venv.step_async(np.zeros((6, 2), np.float32))
    obs, *_ = venv.step_wait()
    assert obs["humans"].shape == (6, 5, 4, 7)
    venv.close()
