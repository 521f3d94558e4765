"""Training runs for real: budget in env steps, checkpoints, resume after a hard kill."""

import json
import os
import signal
import subprocess
import sys
import time

import pandas as pd
import pytest
import yaml

from mrsan.experiment import load_experiment
from mrsan.marl.train import train
from mrsan.typed_config import ConfigError

SMOKE = {
    "name": "smoke", "method": "samarl",
    "env": {"num_humans": 4, "num_robots": 2, "fov_deg": 90},
    "model": {"extractor": "mlp"},
    "ppo": {"n_steps": 32},
    "train": {"env_steps": 1500, "num_copies": 2, "eval_every_env_steps": 500, "eval_episodes": 8,
              "checkpoint_minutes": 0.002, "progress_bar": False},
}


def write_config(tmp_path, **changes):
    data = json.loads(json.dumps(SMOKE))
    for section, values in changes.items():
        data.setdefault(section, {}).update(values)
    path = tmp_path / "exp.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_budget_logs_and_run_folder(tmp_path):
    cfg = write_config(tmp_path)
    out = train(load_experiment(cfg), tmp_path / "run")
    curve = pd.read_csv(out / "curve.csv")
    assert curve["env_steps"].is_monotonic_increasing and curve["env_steps"].is_unique
    assert curve["env_steps"].iloc[0] == 0 and curve["env_steps"].iloc[-1] >= 1500
    assert (curve["agent_steps"] == curve["env_steps"] * 2).all()
    info = json.loads((out / "run.json").read_text())
    assert info["finished"] and info["segments"][0]["git"] and "command" in info["segments"][0]
    resolved = yaml.safe_load((out / "config.yaml").read_text())
    assert resolved["ppo"]["learning_rate"] == 2.5e-4 and resolved["env"]["num_humans"] == 4
    assert resolved["ppo"]["minibatches"] == 8 and resolved["ppo"]["active_masks"] is True
    progress = pd.read_csv(out / "sb3" / "segment_1" / "progress.csv")
    assert {"time/env_steps", "time/agent_steps", "val/success_rate"} <= set(progress.columns)
    assert (out / "final" / "model.zip").exists() and (out / "final" / "vecnormalize.pkl").exists()


def test_resume_after_hard_kill_continues_the_curve(tmp_path):
    cfg = write_config(tmp_path, train={"env_steps": 3000})
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "mrsan.cli", "train", str(cfg), "--out", str(out), "--no-progress"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    state = out / "checkpoints" / "last_state.json"
    deadline = time.time() + 120
    while time.time() < deadline:
        if state.exists() and json.loads(state.read_text())["env_steps"] >= 1000:
            break
        if proc.poll() is not None:
            pytest.fail(f"training exited early: {proc.stderr.read().decode()[-2000:]}")
        time.sleep(0.2)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    killed_at = json.loads(state.read_text())["env_steps"]
    assert killed_at < 3000
    # what a writer killed between its temporary and its rename leaves behind
    stale = [out / "checkpoints" / ".last_state.json.k1ll3d.tmp", out / "checkpoints" / ".last.tmp.zip",
             out / "curve.csv.tmp"]
    for path in stale:
        path.write_text("half-written")
    subprocess.run(cmd, check=True, capture_output=True)
    assert not list(out.rglob("*.tmp*"))  # the resumed segment swept them
    curve = pd.read_csv(out / "curve.csv")
    assert curve["env_steps"].is_unique and curve["env_steps"].is_monotonic_increasing
    assert curve["env_steps"].iloc[-1] >= 3000
    final = json.loads(state.read_text())
    assert final["segments"] == 2 and final["env_steps"] >= 3000
    assert len(list((out / "sb3").iterdir())) == 2  # each segment keeps its own SB3 logs
    best = json.loads((out / "best" / "policy.json").read_text())["env_steps"]
    assert best == final["best_env_steps"] and best in set(curve["env_steps"])


def test_resume_refuses_a_different_env(tmp_path):
    cfg = write_config(tmp_path, train={"env_steps": 300})
    train(load_experiment(cfg), tmp_path / "run")
    other = write_config(tmp_path, env={"num_humans": 6})
    with pytest.raises(ConfigError, match=r"other settings \(env differ\)"):
        train(load_experiment(other), tmp_path / "run")


def test_resume_refuses_changed_ppo_or_seed_but_grows_the_budget(tmp_path):
    cfg = write_config(tmp_path, train={"env_steps": 300})
    out = train(load_experiment(cfg), tmp_path / "run")
    (tmp_path / "other").mkdir()
    other = write_config(tmp_path / "other", train={"env_steps": 300}, ppo={"n_epochs": 3})
    with pytest.raises(ConfigError, match=r"ppo differ"):
        train(load_experiment(other), out)
    with pytest.raises(ConfigError, match=r"train.seed differ"):
        train(load_experiment(cfg), out, seed=5)
    train(load_experiment(cfg), out, env_steps=700)  # a larger budget continues the same run
    assert json.loads((out / "checkpoints" / "last_state.json").read_text())["env_steps"] >= 700


def test_a_finished_run_without_checkpoint_is_never_overwritten(tmp_path):
    import shutil

    cfg = write_config(tmp_path, train={"env_steps": 1000})
    out = train(load_experiment(cfg), tmp_path / "run")
    shutil.rmtree(out / "checkpoints")  # as shipped: config, curve, final policy, no optimizer state
    before = (out / "curve.csv").read_text()
    with pytest.raises(ConfigError, match="already holds a run"):
        train(load_experiment(cfg), out)
    assert (out / "curve.csv").read_text() == before


def test_train_refuses_a_method_that_is_not_trained(tmp_path):
    done = subprocess.run([sys.executable, "-m", "mrsan.cli", "train", "configs/orca_fov90_h10_r3.yaml",
                           "--out", str(tmp_path / "x")], capture_output=True, text=True)
    assert done.returncode == 2 and "method 'orca' is not trained" in done.stderr
    assert "Traceback" not in done.stderr and not (tmp_path / "x").exists()


def test_bad_train_key_is_a_clear_error(tmp_path):
    cfg = write_config(tmp_path, train={"env_stepz": 10})
    with pytest.raises(ConfigError, match="train.env_stepz"):
        train(load_experiment(cfg), tmp_path / "run")


def test_a_critic_reading_the_actors_features_trains_from_its_config_key(tmp_path):
    """``model.critic_kwargs: {local_extractor: actor}``: a short real run, the policy as asked."""
    from mrsan.marl.checkpoint import load_policy_checkpoint

    cfg = write_config(tmp_path, model={"extractor": "mlp", "critic_kwargs": {"local_extractor": "actor"}},
                       train={"env_steps": 600, "eval_every_env_steps": 300, "eval_episodes": 2})
    out = train(load_experiment(cfg), tmp_path / "run")
    policy, _meta = load_policy_checkpoint(out / "final")
    assert policy.critic_reads_actor_features and policy.vf_features_extractor.local is None


def test_value_norm_trains_from_its_config_key_and_is_saved_with_the_model(tmp_path):
    from mrsan.marl.mappo import MAPPO

    cfg = write_config(tmp_path, ppo={"n_steps": 32, "value_norm": True},
                       train={"env_steps": 600, "eval_every_env_steps": 300, "eval_episodes": 2})
    out = train(load_experiment(cfg), tmp_path / "run")
    mean, std = MAPPO.load(out / "final" / "model.zip").value_normalizer.mean_std()
    assert std > 0 and (mean, std) != (0.0, 1.0)
    log = pd.read_csv(out / "sb3" / "segment_1" / "progress.csv")
    logged = log["train/value_norm_std"].dropna()  # SB3 writes an update's statistics after the next rollout
    assert len(logged) >= 1 and logged.gt(0).all()

    # a resumed segment carries the statistics on (they are in the checkpoint) ...
    from mrsan.marl import train as train_module
    from mrsan.marl.vec_factory import make_vec_env
    run = train_module._Run(out)
    exp = load_experiment(cfg)
    _, resumed = train_module._load_model(run, make_vec_env(exp.env, 1, 1, "native"), True)
    assert resumed.value_normalizer.mean_std() == pytest.approx(
        MAPPO.load(run.model).value_normalizer.mean_std())
    # ... and a checkpoint whose normaliser does not match the run's ppo.value_norm is refused
    with pytest.raises(ConfigError, match="value normaliser but the run's ppo.value_norm is False"):
        train_module._load_model(run, make_vec_env(exp.env, 1, 1, "native"), False)


@pytest.mark.parametrize("model,match", [
    ({"centralized_critic": False, "critic_kwargs": {"local_extractor": "actor"}},
     "local_extractor='actor' needs model.centralized_critic: true"),
    ({"critic_kwargs": {"local_extractor": "actor", "local_extractor_kwargs": {"d_model": 8}}},
     "local_extractor_kwargs=.*cannot go with local_extractor='actor'"),
])
def test_a_critic_reading_the_actors_features_refuses_what_cannot_go_with_it(tmp_path, model, match):
    from mrsan.marl.train_config import learned_method

    exp = load_experiment(write_config(tmp_path, model=model))
    with pytest.raises(ConfigError, match=match) as err:
        learned_method(exp)
    assert "\n" not in str(err.value)


@pytest.mark.parametrize("robots,humans,backend", [(3, 0, "supersuit"), (1, 0, "native"), (1, 3, "supersuit")])
def test_robots_only_and_single_robot_worlds_train_and_validate(tmp_path, robots, humans, backend):
    """Episodes end (time limit 5 s) several times inside the budget: no reshape of empty humans."""
    cfg = write_config(tmp_path, env={"num_humans": humans, "num_robots": robots, "time_limit": 5.0},
                       train={"vec_backend": backend, "env_steps": 800, "eval_every_env_steps": 400,
                              "eval_episodes": 4})
    out = train(load_experiment(cfg), tmp_path / "run")
    curve = pd.read_csv(out / "curve.csv")
    assert curve["env_steps"].iloc[-1] >= 800 and len(curve) >= 3
    assert curve["collision_human_rate"].eq(0).all() if humans == 0 else True
    assert curve[["success_rate", "timeout_rate"]].notna().all().all()


def test_nan_parameters_stop_training_and_keep_the_last_good_checkpoint(tmp_path, monkeypatch):
    from mrsan.marl.mappo import MAPPO, TrainingDiverged

    original, calls = MAPPO._masked_train, []

    def poisoned(self):
        original(self)
        calls.append(1)
        if len(calls) == 3:  # the third update goes bad
            next(self.policy.parameters()).data.fill_(float("nan"))

    monkeypatch.setattr(MAPPO, "_masked_train", poisoned)
    cfg = write_config(tmp_path, train={"env_steps": 2000, "checkpoint_minutes": 1e-6})
    with pytest.raises(TrainingDiverged, match=r"became NaN/inf in update 3; .*the last good checkpoint .*last.zip "
                                                r"\([\d,]+ env steps\) is kept"):
        train(load_experiment(cfg), tmp_path / "run")
    model = MAPPO.load(tmp_path / "run" / "checkpoints" / "last.zip", device="cpu")
    assert all(th_isfinite(p) for p in model.policy.parameters())
    assert not json.loads((tmp_path / "run" / "run.json").read_text()).get("finished")
    monkeypatch.setattr(MAPPO, "_masked_train", original)  # the same command resumes from it
    out = train(load_experiment(cfg), tmp_path / "run")
    assert json.loads((out / "run.json").read_text())["finished"]


def th_isfinite(param) -> bool:
    import torch

    return bool(torch.isfinite(param).all())


def _count(text: str) -> float:
    return float(text[:-1]) * 1000 if text.endswith("k") else float(text)


def test_one_progress_bar_in_env_steps_with_success_and_return(tmp_path, capsys):
    cfg = write_config(tmp_path, train={"progress_bar": True, "env_steps": 1500})
    train(load_experiment(cfg), tmp_path / "run")
    renders = [r for r in capsys.readouterr().err.replace("\r", "\n").splitlines() if "env steps" in r]
    counts = [tuple(_count(x) for x in r.split("|")[2].split()[0].split("/")) for r in renders]
    assert counts[0] == (0, 1500)  # env steps (agent decisions would be 2x), from the start
    assert all(a[0] <= b[0] for a, b in zip(counts, counts[1:]))  # one bar: it never restarts
    assert counts[-1][0] == counts[-1][1] >= 1500
    assert "100%" in renders[-1] and "success " in renders[-1] and "return " in renders[-1]


@pytest.mark.slow
def test_repeated_sigkill_at_random_moments_loses_and_duplicates_nothing(tmp_path):
    from mrsan.marl.mappo import MAPPO

    cfg = write_config(tmp_path, train={"env_steps": 2500, "eval_every_env_steps": 500})
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "mrsan.cli", "train", str(cfg), "--out", str(out), "--no-progress"]
    rng = __import__("random").Random(7)
    for kill in range(3):
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(rng.uniform(3.5, 7.0))  # imports take ~3 s: kills land in start-up, rollouts, saves
        if proc.poll() is not None:
            break
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        ckpt = out / "checkpoints" / "last.zip"
        if ckpt.exists():  # whatever is on disk is a complete, loadable checkpoint
            MAPPO.load(ckpt, device="cpu")
            assert json.loads((out / "checkpoints" / "last_state.json").read_text())["env_steps"] >= 0
    subprocess.run(cmd, check=True, capture_output=True)
    curve = pd.read_csv(out / "curve.csv")
    steps = curve["env_steps"]
    assert steps.is_unique and steps.is_monotonic_increasing and steps.iloc[0] == 0 and steps.iloc[-1] >= 2500
    rollout = 32 * 2 * 2  # decisions x copies x T: one rollout's env steps
    assert steps.diff().dropna().max() <= 500 + rollout  # no validation point lost
    assert not list(out.rglob("*.tmp*"))  # no half-written file left behind
    best = json.loads((out / "best" / "policy.json").read_text())["env_steps"]  # best/ matches the state
    assert best == json.loads((out / "checkpoints" / "last_state.json").read_text())["best_env_steps"]
    assert best in set(steps)


def test_interrupted_evaluation_rerun_gives_the_same_episodes(tmp_path):
    cfg = tmp_path / "orca.yaml"
    cfg.write_text(yaml.safe_dump({"name": "k", "method": "orca", "env": {"num_humans": 4, "num_robots": 2}}))
    base = [sys.executable, "-m", "mrsan.cli", "eval", "--config", str(cfg), "--episodes", "60", "--no-progress"]
    subprocess.run(base + ["--out", str(tmp_path / "a")], check=True, capture_output=True)
    proc = subprocess.Popen(base + ["--out", str(tmp_path / "b")], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    time.sleep(4.0)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    subprocess.run(base + ["--out", str(tmp_path / "b")], check=True, capture_output=True)
    assert (tmp_path / "a" / "episodes.csv").read_bytes() == (tmp_path / "b" / "episodes.csv").read_bytes()


def test_best_policy_is_the_best_validation_point_and_replays_its_numbers(tmp_path):
    import numpy as np

    from mrsan.marl.callbacks import selection_key
    from mrsan.marl.checkpoint import load_policy_checkpoint
    from mrsan.env.validation import run_validation, validation_seeds

    exp = load_experiment(write_config(tmp_path))
    out = train(exp, tmp_path / "run")
    curve = pd.read_csv(out / "curve.csv")
    keys = [selection_key(r) for r in curve.to_dict("records")]
    best_row = max(range(len(keys)), key=lambda i: (keys[i], i))  # ties: the later point
    meta = json.loads((out / "best" / "policy.json").read_text())
    assert meta["env_steps"] == int(curve["env_steps"].iloc[best_row])
    assert meta["validation"]["success_rate"] == pytest.approx(curve["success_rate"].iloc[best_row])
    state = json.loads((out / "checkpoints" / "last_state.json").read_text())
    assert state["best_env_steps"] == meta["env_steps"]
    policy, _ = load_policy_checkpoint(out / "best")
    stats = run_validation(lambda o: policy.predict_local(o, deterministic=True), exp.env,
                           validation_seeds(exp.env, 8))
    assert stats["robot_goal_rate"] == pytest.approx(curve["robot_goal_rate"].iloc[best_row])
    assert stats["mean_return"] == pytest.approx(curve["mean_return"].iloc[best_row])
    assert np.isfinite(stats["mean_return"])


def test_best_keeper_saves_the_checkpoint_before_the_export_and_reconciles():
    from mrsan.marl.callbacks import BestPolicyKeeper, TrainingState

    calls = []
    state = TrainingState(env_steps=100)
    keeper = BestPolicyKeeper(state, lambda: calls.append("checkpoint"), lambda row: calls.append(row["env_steps"]))
    keeper({"env_steps": 100, "success_rate": 0.5, "robot_goal_rate": 0.6})
    keeper({"env_steps": 200, "success_rate": 0.5, "robot_goal_rate": 0.5})  # worse goal rate: kept out
    keeper({"env_steps": 300, "success_rate": 0.5, "robot_goal_rate": 0.6})  # a tie: the later wins
    assert calls == ["checkpoint", 100, "checkpoint", 300] and state.best_env_steps == 300
    calls.clear()
    state.env_steps = 300
    keeper.reconcile(300, None)  # best/ matches: nothing to do
    keeper.reconcile(100, {"env_steps": 300})  # stopped between checkpoint and export: exported again
    assert calls == [300]
    state.env_steps = 400
    with pytest.raises(RuntimeError, match="best validation point is 300"):
        keeper.reconcile(100, {"env_steps": 300})
