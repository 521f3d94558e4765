"""CADRL baseline: joint state, action space, decentralized acting, training + resume, loading."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest
import torch

from baselines.cadrl import (JOINT_STATE_DIM, JOINT_STATE_NAMES, CADRLConfig, ValueNetwork,
                             build_action_space, load_policy, make_cadrl_config, make_policy,
                             rotate)
from mrsan.env.parallel_env import make_env
from mrsan.eval.policy import strip_global
from mrsan.experiment import load_experiment
from mrsan.typed_config import ConfigError

torch.set_num_threads(1)


def test_joint_state_goal_straight_ahead():
    # robot at (1, 2) heading +y, goal 4 m straight up: the goal axis is world +y
    robot = np.array([1.0, 2.0, 0.0, 0.5, 0.3, 1.0, 6.0, 1.0, math.pi / 2])
    # another agent 2 m ahead, 1 m to the robot's left (world -x), walking towards it
    other = np.array([0.0, 4.0, 0.0, -1.0, 0.25])
    s = rotate(robot, other)
    assert s.shape == (JOINT_STATE_DIM,) and len(JOINT_STATE_NAMES) == 13
    got = dict(zip(JOINT_STATE_NAMES, s))
    assert got["dg"] == pytest.approx(4.0)
    assert got["v_pref"] == pytest.approx(1.0)
    assert got["theta"] == pytest.approx(0.0, abs=1e-12)   # heading along the goal axis
    assert got["radius"] == pytest.approx(0.3)
    assert got["vx"] == pytest.approx(0.5) and got["vy"] == pytest.approx(0.0, abs=1e-12)
    assert got["px1"] == pytest.approx(2.0) and got["py1"] == pytest.approx(1.0)
    assert got["vx1"] == pytest.approx(-1.0) and got["vy1"] == pytest.approx(0.0, abs=1e-12)
    assert got["radius1"] == pytest.approx(0.25)
    assert got["da"] == pytest.approx(math.sqrt(5.0))
    assert got["radius_sum"] == pytest.approx(0.55)


def test_joint_state_is_rotation_invariant():
    rng = np.random.default_rng(0)
    robot = np.array([0.5, -1.0, 0.3, 0.2, 0.3, 3.0, 2.0, 1.0, 0.4])
    other = np.array([1.5, 0.5, -0.4, 0.1, 0.3])
    base = rotate(robot, other)
    for _ in range(5):
        a = rng.uniform(-np.pi, np.pi)
        c, s = math.cos(a), math.sin(a)
        R = np.array([[c, -s], [s, c]])
        r2, o2 = robot.copy(), other.copy()
        for arr, sl in ((r2, [0, 1]), (r2, [2, 3]), (r2, [5, 6]), (o2, [0, 1]), (o2, [2, 3])):
            arr[sl] = R @ arr[sl]
        r2[8] = robot[8] + a
        assert np.allclose(rotate(r2, o2), base, atol=1e-9)


def test_value_network_shape():
    net = ValueNetwork()
    dims = [m.out_features for m in net.modules() if isinstance(m, torch.nn.Linear)]
    assert dims == [150, 100, 100, 1]
    assert net.value_network[0].in_features == 13
    assert net(torch.zeros(4, 13)).shape == (4, 1)


def test_81_actions_with_crowdnav_speeds():
    acts = build_action_space(1.0)
    assert acts.shape == (81, 2)
    assert np.allclose(acts[0], 0.0)
    speeds = np.hypot(acts[1:, 0], acts[1:, 1])
    want = [(math.exp((i + 1) / 5) - 1) / (math.e - 1) for i in range(5)]
    assert np.allclose(np.unique(np.round(speeds, 9)), want)
    assert np.allclose(speeds[:5], want) and want[-1] == pytest.approx(1.0)
    headings = np.unique(np.round(np.arctan2(acts[1:, 1], acts[1:, 0]) % (2 * np.pi), 9))
    assert np.allclose(headings, np.arange(16) * 2 * np.pi / 16)
    assert np.allclose(np.hypot(*build_action_space(0.5)[1:].T).max(), 0.5)
    assert CADRLConfig().num_actions == 81


@pytest.mark.parametrize("reward, goal, coll", [("env", 10.0, -20.0), ("crowdnav", 1.0, -0.25)])
def test_lookahead_terminal_rewards(reward, goal, coll):
    env_cfg = make_env(action_mode="direct").cfg
    torch.manual_seed(0)
    pol = make_policy(CADRLConfig(reward=reward, value_scale=20.0 if reward == "env" else 1.0), env_cfg)
    acts = build_action_space(1.0)[None]          # [1, 81, 2]; index 5 = 1 m/s along +x
    assert np.allclose(acts[0, 5], [1.0, 0.0])
    # goal 0.4 m ahead: full speed ahead reaches it (0.15 m < radius) -> terminal, no bootstrap
    robot = np.array([[0.0, 0.0, 0.0, 0.0, 0.3, 0.4, 0.0, 1.0, 0.0]])
    far = np.array([[[-10.0, 0.0, 0.0, 0.0, 0.3]]])
    v = pol.action_values(robot, far, np.ones((1, 1), bool), np.ones((1, 1), bool), acts)
    assert v[0, 5] == pytest.approx(goal)
    # a human 0.8 m ahead: full speed ahead ends 0.55 m from it (< 0.6) -> collision
    robot = np.array([[0.0, 0.0, 0.0, 0.0, 0.3, 5.0, 0.0, 1.0, 0.0]])
    human = np.array([[[0.8, 0.0, 0.0, 0.0, 0.3]]])
    v = pol.action_values(robot, human, np.ones((1, 1), bool), np.ones((1, 1), bool), acts)
    assert v[0, 5] == pytest.approx(coll)
    assert np.argmax(v[0]) != 5


def test_config_section_is_validated():
    exp = load_experiment("configs/cadrl_fov90_h10_r3.yaml")
    cfg = make_cadrl_config(exp.section("cadrl"))
    assert cfg.gamma == 0.9 and cfg.mlp_dims == (150, 100, 100, 1) and cfg.capacity == 100000
    assert exp.env.action_mode == "direct" and exp.env.fov_deg == 90.0 and exp.env.num_robots == 3
    with pytest.raises(ConfigError, match="gama"):
        make_cadrl_config({"gama": 0.9})
    with pytest.raises(ConfigError, match="epsilon_end"):
        make_cadrl_config({"epsilon_end": 2.0})
    assert cfg.epsilon(0) == 0.5 and cfg.epsilon(cfg.epsilon_decay) == pytest.approx(0.1)


def test_policy_reads_only_its_own_observation():
    env = make_env(action_mode="direct", num_robots=3, num_humans=10, fov_deg=360)
    pol = make_policy(CADRLConfig(), env.cfg)
    obs, _ = env.reset(seed=3)
    local = strip_global(obs)
    assert all("global" not in o for o in local.values())
    base = pol.act(local)
    # scramble robot_1's and robot_2's observations: robot_0's action must not change
    rng = np.random.default_rng(1)
    other = {a: ({k: rng.normal(size=v.shape).astype(v.dtype) for k, v in o.items()}
                 if a != "robot_0" else o) for a, o in local.items()}
    assert np.array_equal(pol.act(other)["robot_0"], base["robot_0"])
    assert np.array_equal(pol.act({"robot_0": local["robot_0"]})["robot_0"], base["robot_0"])


def test_one_episode_with_legal_actions():
    env = make_env(action_mode="direct", num_robots=3, num_humans=10, fov_deg=90)
    pol = make_policy(CADRLConfig(), env.cfg)
    pol.check_env(env.cfg)
    obs, _ = env.reset(seed=11)
    pol.reset(env.cfg)
    steps = 0
    while env.agents:
        actions = pol.act(strip_global(obs))
        for a, act in actions.items():
            assert env.action_space(a).contains(act), (a, act)
        obs, _, _, _, infos = env.step(actions)
        steps += 1
    assert 0 < steps <= env.cfg.max_steps
    assert infos["robot_0"]["outcome"] in ("success", "collision_human", "collision_robot", "timeout")


def _rows(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_tiny_training_checkpoints_and_resumes(tmp_path):
    from baselines.cadrl_train import train

    cfg_path = tmp_path / "tiny.yaml"
    cfg_path.write_text(
        "name: cadrl_tiny\nmethod: cadrl\n"
        "env: {fov_deg: 360.0, num_humans: 4, num_robots: 2, action_mode: direct, time_limit: 10.0}\n"
        "cadrl: {il_episodes: 3, il_epochs: 2, rl_episodes: 3, train_batches: 3, batch_size: 16,\n"
        "        log_interval: 1, target_update_interval: 2, epsilon_decay: 2,\n"
        "        resume_refill_episodes: 1, capacity: 2000}\n")
    out = tmp_path / "run"
    path = train(str(cfg_path), out, log=None)
    assert path == out / "checkpoint.pt" and path.stat().st_size < 1_000_000
    ck = torch.load(path, weights_only=False)
    assert ck["rl_episode"] == 3 and ck["il_done"] and ck["env_config"]["num_robots"] == 2
    assert ck["git"]
    rows = _rows(out / "progress.csv")
    assert [r["episode"] for r in rows if r["phase"] == "rl"] == ["1", "2", "3"]
    assert sum(r["phase"] == "il" for r in rows) == 2
    # resume with a larger target: the counter continues, earlier rows are not duplicated
    train(str(cfg_path), out, episodes=5, log=None)
    ck2 = torch.load(path, weights_only=False)
    assert ck2["rl_episode"] == 5 and ck2["env_steps"] > ck["env_steps"]
    rows = _rows(out / "progress.csv")
    assert [r["episode"] for r in rows if r["phase"] == "rl"] == ["1", "2", "3", "4", "5"]
    assert sum(r["phase"] == "il" for r in rows) == 2
    # rows written after the last checkpoint (a killed run) are dropped on resume
    with open(out / "progress.csv", "a") as fh:
        fh.write("rl,6,0,0,0.1,1,0,0,0,0,0,0\n")
    train(str(cfg_path), out, episodes=5, log=None)
    assert [r["episode"] for r in _rows(out / "progress.csv") if r["phase"] == "rl"] == ["1", "2", "3", "4", "5"]
    # a different env on the same out dir is refused
    cfg_path.write_text(cfg_path.read_text().replace("num_robots: 2", "num_robots: 3"))
    with pytest.raises(ValueError, match="num_robots"):
        train(str(cfg_path), out, log=None)
    # the checkpoint drives any env size (pairwise network), through the registry loader
    env = make_env(action_mode="direct", num_robots=3, num_humans=5, fov_deg=90)
    pol = load_policy(path, env.cfg)
    assert pol.trained_env.num_robots == 2
    obs, _ = env.reset(seed=0)
    acts = pol.act(strip_global(obs))
    assert set(acts) == set(env.agents)


def test_validation_keeps_the_best_point_and_never_changes_training(tmp_path):
    from baselines.cadrl_train import train

    tiny = ("name: cadrl_tiny\nmethod: cadrl\n"
            "env: {fov_deg: 360.0, num_humans: 4, num_robots: 2, action_mode: direct, time_limit: 10.0}\n"
            "cadrl: {il_episodes: 3, il_epochs: 2, rl_episodes: 5, train_batches: 3, batch_size: 16,\n"
            "        log_interval: 1, target_update_interval: 2, epsilon_decay: 2, capacity: 2000%s}\n")
    plain, validated = tmp_path / "plain.yaml", tmp_path / "validated.yaml"
    plain.write_text(tiny % "")
    validated.write_text(tiny % ", validation_interval: 2, validation_episodes: 6")
    train(str(plain), tmp_path / "a", log=None)
    train(str(validated), tmp_path / "b", log=None)
    a = torch.load(tmp_path / "a" / "checkpoint.pt", weights_only=False)
    b = torch.load(tmp_path / "b" / "checkpoint.pt", weights_only=False)
    assert a["env_steps"] == b["env_steps"]
    assert all(torch.equal(a["model"][k], b["model"][k]) for k in a["model"])
    assert not (tmp_path / "a" / "best.pt").exists() and not (tmp_path / "a" / "validation.csv").exists()
    rows = _rows(tmp_path / "b" / "validation.csv")
    assert [r["episode"] for r in rows] == ["0", "2", "4", "5"]  # imitation network, every 2, the end
    keys = [(float(r["success_rate"]), float(r["robot_goal_rate"]), -float(r["closest_goal_distance"]))
            for r in rows]
    best_i = max(i for i, k in enumerate(keys) if k == max(keys))  # ties go to the later point
    assert [r["best"] for r in rows][best_i] == "1"
    best = torch.load(tmp_path / "b" / "best.pt", weights_only=False)
    assert best["rl_episode"] == int(rows[best_i]["episode"]) == b["best_episode"]
    assert b["best_key"] == pytest.approx(list(keys[best_i]), rel=1e-5) and b["validated"] == 5
    # best.pt is a policy file like the last checkpoint
    assert load_policy(tmp_path / "b" / "best.pt", make_env(action_mode="direct").cfg).name == "cadrl"
    # a resume with a larger target validates on, without repeating a point
    train(str(validated), tmp_path / "b", episodes=6, log=None)
    assert [r["episode"] for r in _rows(tmp_path / "b" / "validation.csv")] == ["0", "2", "4", "5", "6"]
    # best.pt lost: restored from the checkpoint when that is the best point (a run killed between
    # the two writes), refused when the checkpoint is past it (never silently replaced)
    (tmp_path / "b" / "best.pt").unlink()
    if torch.load(tmp_path / "b" / "checkpoint.pt", weights_only=False)["best_episode"] == 6:
        train(str(validated), tmp_path / "b", episodes=6, log=None)
        assert torch.load(tmp_path / "b" / "best.pt", weights_only=False)["rl_episode"] == 6
    else:
        with pytest.raises(ValueError, match="best validation point"):
            train(str(validated), tmp_path / "b", episodes=7, log=None)


def test_load_policy_errors(tmp_path):
    cfg = make_env(action_mode="direct").cfg
    with pytest.raises(ValueError, match="does not exist"):
        load_policy(tmp_path / "missing.pt", cfg)
    bad = tmp_path / "bad.pt"
    bad.write_text("not a checkpoint")
    with pytest.raises(ValueError, match="cannot be read") as err:
        load_policy(bad, cfg)
    assert "\n" not in str(err.value)
    other = tmp_path / "other.pt"
    torch.save({"model": {}}, other)
    with pytest.raises(ValueError, match="not a CADRL checkpoint"):
        load_policy(other, cfg)
    with pytest.raises(ValueError, match="needs a checkpoint"):
        load_policy(None, cfg)


def test_shipped_checkpoints_load():
    from pathlib import Path

    cfg = make_env(action_mode="direct").cfg
    shipped = sorted(Path("results/checkpoints").glob("cadrl_*.pt"))
    if not shipped:
        pytest.skip("no shipped CADRL checkpoints yet")
    for p in shipped:
        assert p.stat().st_size < 1_000_000
        pol = load_policy(p, cfg)
        assert pol.name == "cadrl" and pol.action_mode == "direct"


class _Payload:  # an object whose unpickling would run code
    def __reduce__(self):
        return (print, ("code ran",))


def test_cadrl_checkpoint_loading_never_runs_code_from_the_file(tmp_path, capsys):
    import torch

    from baselines.cadrl import read_checkpoint

    bad = tmp_path / "evil.pt"
    torch.save({"kind": "x", "payload": _Payload()}, bad)
    with pytest.raises(ValueError, match="cannot be read"):
        read_checkpoint(bad)
    assert "code ran" not in capsys.readouterr().out


def test_cadrl_batched_episodes_match_one_at_a_time():
    """The batched runner (all episodes' robots in one value pass) plays the same episodes."""
    from baselines.cadrl import load_policy
    from mrsan.env.config import make_env_config
    from mrsan.eval.runner import _play

    cfg = make_env_config(num_robots=2, num_humans=4, fov_deg=360, action_mode="direct", time_limit=12.0)
    policy = load_policy(str(Path(__file__).resolve().parents[1] / "results/checkpoints/cadrl_fov360_h10_r5.pt"), cfg)
    seeds = [11, 12, 13]
    batched = _play(policy, cfg, seeds, "cadrl", "x")
    policy.supports_batch = False  # instance override: the one-episode path
    single = _play(policy, cfg, seeds, "cadrl", "x")
    keys = ("outcome", "nav_time", "path_length")
    assert [{k: r.get(k) for k in keys} for r in batched] == [{k: r.get(k) for k in keys} for r in single]


def test_privileged_demonstrator_sees_everyone_but_records_the_robots_own_view():
    from baselines.cadrl import neighbour_states
    from baselines.cadrl_train import OrcaDemonstrator, run_episode
    from mrsan.env.config import TABLE1_SETTINGS, make_env_config
    from mrsan.env.parallel_env import CircleCrossingEnv

    cfg = make_env_config(TABLE1_SETTINGS["fov90_h10_r3"], action_mode="direct")
    env = CircleCrossingEnv(cfg)
    outcomes = {}
    for privileged in (True, False):
        demo = OrcaDemonstrator(cfg, 0.15, privileged=privileged)
        eps = [run_episode(env, 1000 + k, demo=demo) for k in range(16)]
        outcomes[privileged] = sum(e["outcome"] == "success" for e in eps)
    # at 90 deg FOV-limited ORCA reaches nothing (Table I: 0 %), full-view ORCA ~30 %
    assert outcomes[True] > outcomes[False]
    obs, _ = env.reset(seed=5)
    from mrsan.eval.policy import strip_global
    demo = OrcaDemonstrator(cfg, 0.15, privileged=True)
    selfs, others, mask, _ = demo.desired_velocities(strip_global(obs), env.possible_agents, env)
    own = neighbour_states(strip_global(obs), env.possible_agents, cfg)
    np.testing.assert_array_equal(mask, own[2])  # what is recorded is the FOV view
    with pytest.raises(ValueError, match="needs the env"):
        demo.desired_velocities(strip_global(obs), env.possible_agents)
