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


def test_tiny_training_writes_the_common_run_folder_checkpoints_and_resumes(tmp_path):
    import json

    import yaml

    from baselines.cadrl_train import train

    cfg_path = tmp_path / "tiny.yaml"
    cfg_path.write_text(
        "name: cadrl_tiny\nmethod: cadrl\n"
        "env: {fov_deg: 360.0, num_humans: 4, num_robots: 2, action_mode: direct, time_limit: 10.0}\n"
        "cadrl: {il_episodes: 3, il_epochs: 2, rl_episodes: 3, train_batches: 3, batch_size: 16,\n"
        "        log_interval: 1, target_update_interval: 2, epsilon_decay: 2,\n"
        "        resume_refill_episodes: 1, capacity: 2000}\n")
    out = tmp_path / "run"
    assert train(str(cfg_path), out, log=None) == out
    path = out / "checkpoints" / "last.pt"
    assert path.stat().st_size < 1_000_000
    ck = torch.load(path, weights_only=False)
    assert ck["rl_episode"] == 3 and ck["il_done"] and ck["env_config"]["num_robots"] == 2
    assert ck["git"]
    # the run folder every trainer writes (mrsan.run_folder)
    assert (out / "final" / "policy.pt").read_bytes() == path.read_bytes()
    meta = json.loads((out / "final" / "policy.json").read_text())
    assert (meta["method"], meta["seed"], meta["env_steps"], meta["agent_steps"], meta["rl_episode"]) == (
        "cadrl", 0, ck["env_steps"], 2 * ck["env_steps"], 3)
    assert meta["git"] == ck["git"] and meta["wall_s"] == round(ck["wall_s"], 1)
    state = json.loads((out / "checkpoints" / "last_state.json").read_text())
    assert (state["env_steps"], state["rl_episode"], state["wall_s"]) == (ck["env_steps"], 3, ck["wall_s"])
    info = json.loads((out / "run.json").read_text())
    assert (info["method"], info["name"], info["finished"], info["env_steps"], info["budget_rl_episodes"]) == (
        "cadrl", "cadrl_tiny", True, ck["env_steps"], 3)
    assert len(info["segments"]) == 1 and info["segments"][0]["git"] and info["segments"][0]["command"]
    resolved = yaml.safe_load((out / "config.yaml").read_text())
    assert resolved["method"] == "cadrl" and resolved["cadrl"]["rl_episodes"] == 3
    assert resolved["env"]["action_mode"] == "direct"
    assert not (out / "best").exists() and (out / "curve.csv").read_text().count("\n") == 1  # no validation
    rows = _rows(out / "progress.csv")
    assert [r["episode"] for r in rows if r["phase"] == "rl"] == ["1", "2", "3"]
    assert sum(r["phase"] == "il" for r in rows) == 2
    # resume with a larger target: the counter continues, earlier rows are not duplicated
    train(str(cfg_path), out, episodes=5, log=None)
    ck2 = torch.load(path, weights_only=False)
    assert ck2["rl_episode"] == 5 and ck2["env_steps"] > ck["env_steps"]
    assert json.loads((out / "final" / "policy.json").read_text())["rl_episode"] == 5
    assert len(json.loads((out / "run.json").read_text())["segments"]) == 2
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
    pol = load_policy(out / "final" / "policy.pt", env.cfg)
    assert pol.trained_env.num_robots == 2
    obs, _ = env.reset(seed=0)
    acts = pol.act(strip_global(obs))
    assert set(acts) == set(env.agents)


def test_training_refuses_a_folder_of_another_run_or_of_the_old_layout(tmp_path):
    from baselines.cadrl_train import train

    cfg = tmp_path / "tiny.yaml"
    cfg.write_text("name: t\nmethod: cadrl\nenv: {num_humans: 2, num_robots: 2, action_mode: direct}\n"
                   "cadrl: {il_episodes: 1, il_epochs: 1, rl_episodes: 1}\n")
    old = tmp_path / "old"
    old.mkdir()
    (old / "checkpoint.pt").write_bytes(b"")
    with pytest.raises(ConfigError, match=r"layout before .*scripts/migrate_cadrl_runs.py"):
        train(str(cfg), old, log=None)
    learned = tmp_path / "learned"
    (learned / "checkpoints").mkdir(parents=True)
    (learned / "checkpoints" / "last.zip").write_bytes(b"")
    with pytest.raises(ConfigError, match="another trainer's checkpoint"):
        train(str(cfg), learned, log=None)
    finished = tmp_path / "finished"  # a run folder without a checkpoint (say, copied without it)
    (finished / "final").mkdir(parents=True)
    (finished / "run.json").write_text('{"finished": true}')
    with pytest.raises(ConfigError, match="already holds a run"):
        train(str(cfg), finished, log=None)
    assert sorted(p.name for p in finished.iterdir()) == ["final", "run.json"]  # nothing was changed


def test_validation_keeps_the_best_point_and_never_changes_training(tmp_path):
    import json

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
    a = torch.load(tmp_path / "a" / "checkpoints" / "last.pt", weights_only=False)
    b = torch.load(tmp_path / "b" / "checkpoints" / "last.pt", weights_only=False)
    assert a["env_steps"] == b["env_steps"]
    assert all(torch.equal(a["model"][k], b["model"][k]) for k in a["model"])
    assert not (tmp_path / "a" / "best").exists() and not _rows(tmp_path / "a" / "curve.csv")
    rows = _rows(tmp_path / "b" / "curve.csv")  # the learned methods' curve columns
    assert [r["updates"] for r in rows] == ["0", "2", "4", "5"]  # imitation network, every 2, the end
    assert [int(r["agent_steps"]) for r in rows] == [2 * int(r["env_steps"]) for r in rows]
    assert all(r["mean_return"] and r["collision_human_rate"] for r in rows)
    keys = [(float(r["success_rate"]), float(r["robot_goal_rate"]), -float(r["closest_goal_distance"]))
            for r in rows]
    best_i = max(i for i, k in enumerate(keys) if k == max(keys))  # ties go to the later point
    best_path = tmp_path / "b" / "best" / "policy.pt"
    best = torch.load(best_path, weights_only=False)
    assert best["rl_episode"] == int(rows[best_i]["updates"]) == b["best_episode"]
    assert b["best_key"] == pytest.approx(list(keys[best_i]), rel=1e-5) and b["validated"] == 5
    meta = json.loads((tmp_path / "b" / "best" / "policy.json").read_text())
    assert (meta["selected"], meta["env_steps"], meta["selected_from_env_steps"]) == (
        "best validation point", best["env_steps"], b["env_steps"])
    assert meta["validation"]["success_rate"] == pytest.approx(keys[best_i][0])
    # best/policy.pt is a policy file like the last checkpoint
    assert load_policy(best_path, make_env(action_mode="direct").cfg).name == "cadrl"
    # a resume with a larger target validates on, without repeating a point
    train(str(validated), tmp_path / "b", episodes=6, log=None)
    assert [r["updates"] for r in _rows(tmp_path / "b" / "curve.csv")] == ["0", "2", "4", "5", "6"]
    # a curve row written after the checkpoint (a run killed between the two) is dropped on resume
    with open(tmp_path / "b" / "curve.csv", "a") as fh:
        fh.write("999999,0,7\n")
    # best/policy.pt lost: restored from the checkpoint when that is the best point (a run killed
    # between the two writes), refused when the checkpoint is past it (never silently replaced)
    best_path.unlink()
    last = tmp_path / "b" / "checkpoints" / "last.pt"
    if torch.load(last, weights_only=False)["best_episode"] == 6:
        train(str(validated), tmp_path / "b", episodes=6, log=None)
        assert torch.load(best_path, weights_only=False)["rl_episode"] == 6
        assert json.loads((tmp_path / "b" / "best" / "policy.json").read_text())["validation"]["updates"] == 6
        assert [r["updates"] for r in _rows(tmp_path / "b" / "curve.csv")] == ["0", "2", "4", "5", "6"]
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


def test_scripted_demonstrator_drives_with_the_hand_written_policy_on_its_own_view():
    from baselines.cadrl import make_cadrl_config, neighbour_states
    from baselines.cadrl_train import ScriptedDemonstrator, make_demonstrator, run_episode
    from mrsan.env.config import TABLE1_SETTINGS, make_env_config
    from mrsan.env.parallel_env import CircleCrossingEnv
    from mrsan.eval.policy import strip_global

    cfg = make_env_config(TABLE1_SETTINGS["fov90_h10_r3"], action_mode="direct")
    env = CircleCrossingEnv(cfg)
    demo = make_demonstrator(cfg, make_cadrl_config(il_demonstrator="scripted"))
    assert isinstance(demo, ScriptedDemonstrator)
    fov_orca = make_demonstrator(cfg, make_cadrl_config(il_demonstrator="fov"))
    cases = [1000 + k for k in range(12)]
    scripted = [run_episode(env, c, demo=demo) for c in cases]
    orca = [run_episode(env, c, demo=fov_orca) for c in cases]
    # on its own wedge the hand-written policy reaches goals that FOV-limited ORCA does not (Table I: ~88 % / 0 %)
    assert sum(e["outcome"] == "success" for e in scripted) > max(3, sum(e["outcome"] == "success" for e in orca))
    # its memory starts empty every episode: a case played again after others is played the same way
    again = run_episode(env, cases[0], demo=demo)
    assert (again["outcome"], again["steps"]) == (scripted[0]["outcome"], scripted[0]["steps"])
    obs, _ = env.reset(seed=5)
    demo.reset()
    selfs, others, mask, actions = demo.decide(strip_global(obs), env.possible_agents, env)
    np.testing.assert_array_equal(mask, neighbour_states(strip_global(obs), env.possible_agents, cfg)[2])
    assert set(actions) == set(env.possible_agents) and all(a.shape == (3,) for a in actions.values())


def _migrate(argv):
    import importlib.util

    path = Path(__file__).resolve().parents[1] / "scripts" / "migrate_cadrl_runs.py"
    spec = importlib.util.spec_from_file_location("migrate_cadrl_runs", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.main(argv)


def test_a_run_folder_of_the_old_layout_is_migrated_once_and_resumes(tmp_path, capsys):
    """scripts/migrate_cadrl_runs.py: checkpoint.pt, best.pt and validation.csv become the common run
    folder (bytes of the networks kept), done.json and evaluation records follow, a second run changes
    nothing, and the trainer resumes the migrated run."""
    import json
    import shutil

    from baselines.cadrl_train import train
    from mrsan.run_info import file_sha256

    cfg = tmp_path / "tiny.yaml"
    cfg.write_text("name: cadrl_tiny\nmethod: cadrl\n"
                   "env: {fov_deg: 360.0, num_humans: 4, num_robots: 2, action_mode: direct, time_limit: 10.0}\n"
                   "cadrl: {il_episodes: 2, il_epochs: 1, rl_episodes: 2, train_batches: 2, batch_size: 16,\n"
                   "        log_interval: 1, epsilon_decay: 2, capacity: 2000, validation_interval: 1,\n"
                   "        validation_episodes: 2}\n")
    new = tmp_path / "new"
    train(str(cfg), new, log=None)
    cell = tmp_path / "sweep" / "cadrl_tiny_s0"  # the same run as a sweep cell of the old layout
    old = cell / "train"
    old.mkdir(parents=True)
    shutil.copy(new / "checkpoints" / "last.pt", old / "checkpoint.pt")
    shutil.copy(new / "best" / "policy.pt", old / "best.pt")
    shutil.copy(new / "progress.csv", old / "progress.csv")
    with open(old / "validation.csv", "w") as fh:
        fh.write("episode,env_steps,wall_s,success_rate,robot_goal_rate,closest_goal_distance,collision_rate,"
                 "timeout_rate,best\n")
        for r in _rows(new / "curve.csv"):
            collision = float(r["collision_human_rate"]) + float(r["collision_robot_rate"])
            fh.write(f"{r['updates']},{r['env_steps']},{r['wall_s']},{r['success_rate']},{r['robot_goal_rate']},"
                     f"{r['closest_goal_distance']},{collision},{r['timeout_rate']},0\n")
    best = torch.load(old / "best.pt", weights_only=False)
    (cell / "experiment.yaml").write_text(cfg.read_text())
    (cell / "done.json").write_text(json.dumps({"name": "cadrl_tiny_s0", "policy": "best",
                                                "policy_rl_episode": best["rl_episode"]}))
    (cell / "eval").mkdir()
    (cell / "eval" / "run.json").write_text(json.dumps({"checkpoint": str(old / "best.pt"),
                                                        "training_budget": {"env_steps": best["env_steps"]}}))
    sha = {name: file_sha256(old / name) for name in ("checkpoint.pt", "best.pt")}
    with pytest.raises(ConfigError, match="migrate_cadrl_runs"):  # the trainer does not write into the old layout
        train(str(cfg), old, log=None)

    assert _migrate([str(tmp_path / "sweep"), "--check"]) == 1
    assert _migrate([str(tmp_path / "sweep")]) == 0
    assert not (old / "checkpoint.pt").exists() and not (old / "best.pt").exists()
    assert file_sha256(old / "checkpoints" / "last.pt") == file_sha256(old / "final" / "policy.pt") == sha["checkpoint.pt"]
    assert file_sha256(old / "best" / "policy.pt") == sha["best.pt"]
    for name in ("run.json", "config.yaml", "checkpoints/last_state.json"):
        assert (old / name).is_file(), name
    for which in ("best", "final"):  # the metadata the trainer writes, from the same checkpoints
        have = json.loads((old / which / "policy.json").read_text())
        want = json.loads((new / which / "policy.json").read_text())
        assert {k: have[k] for k in ("method", "name", "seed", "env_steps", "agent_steps", "rl_episode", "git")} == {
            k: want[k] for k in ("method", "name", "seed", "env_steps", "agent_steps", "rl_episode", "git")}
    assert [(r["updates"], r["env_steps"], r["agent_steps"]) for r in _rows(old / "curve.csv")] == [
        (r["updates"], r["env_steps"], r["agent_steps"]) for r in _rows(new / "curve.csv")]
    info = json.loads((old / "run.json").read_text())
    assert info["finished"] and info["segments"] == [] and info["migrated"]["from"][:2] == ["checkpoint.pt", "best.pt"]
    assert json.loads((cell / "done.json").read_text())["policy_env_steps"] == best["env_steps"]
    assert json.loads((cell / "eval" / "run.json").read_text())["checkpoint"] == str(old / "best" / "policy.pt")
    capsys.readouterr()
    before = {p: p.read_bytes() for p in tmp_path.joinpath("sweep").rglob("*") if p.is_file()}
    assert _migrate([str(tmp_path / "sweep")]) == 0 and "nothing to migrate" in capsys.readouterr().out
    assert before == {p: p.read_bytes() for p in tmp_path.joinpath("sweep").rglob("*") if p.is_file()}
    assert _migrate([str(tmp_path / "sweep"), "--check"]) == 0
    train(str(cfg), old, episodes=3, log=None)  # the migrated run resumes
    assert torch.load(old / "final" / "policy.pt", weights_only=False)["rl_episode"] == 3
    assert [r["updates"] for r in _rows(old / "curve.csv")] == ["0", "1", "2", "3"]


def test_the_committed_cadrl_runs_are_in_the_common_run_folder():
    import json

    from mrsan.run_folder import RunFolder

    root = Path(__file__).resolve().parents[1]
    runs = sorted(p.parent for p in root.glob("results/runs/cadrl*/**/run.json")
                  if json.loads(p.read_text()).get("method") == "cadrl" and (p.parent / "final").is_dir())
    assert len(runs) >= 7
    cfg = make_env(action_mode="direct").cfg
    for train in runs:
        assert not (train / "checkpoint.pt").exists() and not (train / "best.pt").exists()
        run = RunFolder(train)  # finished: its checkpoints/ left the tree (tests/test_lean_results.py)
        assert json.loads((train / "run.json").read_text()).get("finished") and run.policy("final").name == "policy.pt"
        meta = json.loads((train / "final" / "policy.json").read_text())
        assert load_policy(run.policy("final"), cfg).training_env_steps == meta["env_steps"]
        if run.policy("best") is not None:
            assert json.loads((train / "best" / "policy.json").read_text())["selected"] == "best validation point"
    assert _migrate(["--check"]) == 0  # nothing left to migrate
