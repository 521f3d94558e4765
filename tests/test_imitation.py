"""Behaviour cloning of the actor on a demonstrator (train.imitate, mrsan/marl/imitation.py)."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
import yaml

from mrsan.env.config import make_env_config
from mrsan.env.seeds import TRAIN_SEED_LIMIT
from mrsan.experiment import load_experiment
from mrsan.marl.imitation import behaviour_clone, collect_demonstrations, demonstration_seeds
from mrsan.typed_config import ConfigError

torch.set_num_threads(1)
CFG = make_env_config(fov_deg=90, num_humans=3, num_robots=2)


def test_demonstration_seeds_are_training_cases_and_a_function_of_the_seed():
    a = demonstration_seeds(0, 50)
    assert a == demonstration_seeds(0, 50) and a != demonstration_seeds(1, 50)
    assert all(0 <= s < TRAIN_SEED_LIMIT for s in a)


def test_demonstrations_hold_every_travelling_robots_decision():
    data = collect_demonstrations(CFG, "scripted-macro", demonstration_seeds(0, 2))
    n = data["actions"].shape[0]
    assert data["actions"].shape == (n, 2) and n > 20
    assert data["obs"]["humans"].shape == (n, CFG.history, 3, 5)
    assert np.all(np.linalg.norm(data["actions"], axis=1) <= 1.0 + 1e-6)
    assert 0.0 <= data["success_rate"] <= 1.0


@pytest.mark.parametrize("name,match", [("no-such-method", "unknown method"),
                                        ("orca", "acts in action_mode='direct'")])
def test_a_demonstrator_that_cannot_demonstrate_is_a_one_line_error(name, match):
    with pytest.raises(ConfigError, match=match) as err:
        collect_demonstrations(CFG, name, [1])
    assert "\n" not in str(err.value) and "train.imitate" in str(err.value)


def _experiment(tmp_path, **train):
    data = {"name": "bc", "method": "samarl",
            "env": {"fov_deg": 90, "num_humans": 3, "num_robots": 2},
            "model": {"extractor": "mlp", "extractor_kwargs": {"arena_features": True, "net_arch": [32]}},
            "ppo": {"n_steps": 4, "critic_warmup_env_steps": 10_000},
            "train": {"env_steps": 16, "num_copies": 2, "eval_every_env_steps": 1000, "eval_episodes": 2,
                      "progress_bar": False, "vec_backend": "native", **train}}
    path = tmp_path / "bc.yaml"
    path.write_text(yaml.safe_dump(data))
    return load_experiment(path)


def test_cloning_fits_the_actor_and_sets_the_exploration(tmp_path):
    from mrsan.marl.train import _build_model, _imitate
    from mrsan.marl.train_config import learned_method
    from mrsan.marl.vec_factory import make_vec_env

    exp = _experiment(tmp_path, imitate="scripted-macro", imitate_episodes=3, imitate_epochs=4,
                      imitate_log_std=-1.5)
    method = learned_method(exp)
    venv, model = _build_model(exp, method, make_vec_env(exp.env, 2, 1, "native"))
    critic_before = [p.detach().clone() for p in model.policy.critic_parameters()]
    record, data = _imitate(model, exp, method.train)
    assert data["actions"].shape[0] == record["samples"]
    assert record["mse_after"] < 0.5 * record["mse_before"]
    assert record["samples"] > 0 and record["demonstrator"] == "scripted-macro"
    assert torch.allclose(model.policy.log_std, torch.full_like(model.policy.log_std, -1.5))
    # the critic is left alone (critic_warmup_env_steps trains it before the actor moves)
    assert all(torch.equal(a, b) for a, b in zip(critic_before, model.policy.critic_parameters()))
    venv.close()


def test_a_run_with_imitate_records_it_and_a_resume_does_not_clone_again(tmp_path, capsys):
    from mrsan.marl.train import train

    exp = _experiment(tmp_path, imitate="scripted-macro", imitate_episodes=2, imitate_epochs=1, imitate_dagger=1)
    out = train(exp, tmp_path / "run")
    info = json.loads((out / "run.json").read_text())
    assert info["imitation"]["episodes"] == 2 and info["imitation"]["samples"] > 0
    (dagger,) = info["imitation"]["dagger"]  # one round: the actor drove 2 more cases, all labelled again
    assert dagger["round"] == 1 and dagger["samples"] > info["imitation"]["samples"]
    assert "train.imitate: actor cloned" in capsys.readouterr().out
    # the policy says it started from a clone, and what the clone phase cost (beside PPO's wall_s)
    meta = json.loads((out / "final" / "policy.json").read_text())
    phase = info["imitation"]["phase_wall_s"]
    assert meta["imitation"] == {"demonstrator": "scripted-macro", "episodes": 2, "dagger_rounds": 1,
                                 "kept_clone": info["imitation"].get("kept_clone"), "wall_s": phase}
    # each duration is rounded to 0.1 s: the rounded parts may exceed the rounded whole by up to 0.15 s
    parts = info["imitation"]["collect_wall_s"] + info["imitation"]["dagger"][0]["wall_s"]
    assert phase >= parts - 0.15 - 1e-9
    train(exp, tmp_path / "run", env_steps=32)
    assert "train.imitate" not in capsys.readouterr().out
    assert json.loads((out / "final" / "policy.json").read_text())["imitation"] == meta["imitation"]  # resumed


def test_dagger_labels_the_states_the_actor_visits(tmp_path):
    from mrsan.marl.train import _build_model
    from mrsan.marl.train_config import learned_method
    from mrsan.marl.vec_factory import make_vec_env

    exp = _experiment(tmp_path)
    venv, model = _build_model(exp, learned_method(exp), make_vec_env(exp.env, 2, 1, "native"))
    seeds = demonstration_seeds(5, 1)
    own = collect_demonstrations(exp.env, "scripted-macro", seeds)
    driven = collect_demonstrations(exp.env, "scripted-macro", seeds, actor=model.policy)
    # an untrained actor drives elsewhere than the demonstrator: other states, other labels
    assert driven["obs"]["self"].shape[1:] == own["obs"]["self"].shape[1:]
    n = min(len(own["actions"]), len(driven["actions"]))
    assert not np.allclose(own["obs"]["self"][:n], driven["obs"]["self"][:n])
    venv.close()


@pytest.mark.parametrize("schedule", ["constant", "cosine"])
def test_behaviour_clone_on_a_fixed_target_learns_it(tmp_path, schedule):
    from mrsan.marl.train import _build_model
    from mrsan.marl.train_config import learned_method
    from mrsan.marl.vec_factory import make_vec_env

    exp = _experiment(tmp_path)
    venv, model = _build_model(exp, learned_method(exp), make_vec_env(exp.env, 2, 1, "native"))
    demo = collect_demonstrations(exp.env, "scripted-macro", demonstration_seeds(3, 1))
    demo["actions"] = np.tile(np.array([[0.3, -0.2]], np.float32), (len(demo["actions"]), 1))
    fit = behaviour_clone(model.policy, demo, epochs=30, learning_rate=3e-3, log_std=None, lr_schedule=schedule)
    assert fit["mse_after"] < 0.01 < fit["mse_before"] and fit["lr_schedule"] == schedule
    if schedule == "cosine":  # the step size ends near 0: the last epochs barely move the loss
        assert abs(fit["epoch_losses"][-1] - fit["epoch_losses"][-2]) < 1e-3
    venv.close()


def test_bc_coef_without_demonstrations_is_a_one_line_error(tmp_path):
    from mrsan.marl.train_config import learned_method

    exp = _experiment(tmp_path)
    exp = load_experiment(_write(tmp_path, exp, ppo={"n_steps": 4, "bc_coef": 0.5}))
    with pytest.raises(ConfigError, match=r"ppo.bc_coef=0.5 needs demonstrations; set train.imitate") as err:
        learned_method(exp)
    assert "\n" not in str(err.value)


def _write(tmp_path, exp, **sections):
    data = yaml.safe_load(open(exp.path)) | sections
    path = tmp_path / "edited.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_the_bc_term_pulls_the_actor_to_its_demonstrations_and_is_not_saved(tmp_path):
    from mrsan.marl.mappo import MAPPO
    from mrsan.marl.train import _build_model
    from mrsan.marl.train_config import learned_method
    from mrsan.marl.vec_factory import make_vec_env

    exp = load_experiment(_write(tmp_path, _experiment(tmp_path), ppo={"n_steps": 8, "bc_coef": 50.0},
                                 train={"imitate": "scripted-macro", "num_copies": 2, "env_steps": 64,
                                        "eval_episodes": 0, "progress_bar": False, "vec_backend": "native"}))
    venv, model = _build_model(exp, learned_method(exp), make_vec_env(exp.env, 2, 1, "native"))
    demo = collect_demonstrations(exp.env, "scripted-macro", demonstration_seeds(3, 1))
    demo["actions"] = np.tile(np.array([[0.3, -0.2]], np.float32), (len(demo["actions"]), 1))
    model.set_demonstrations(demo, seed=1)
    with torch.no_grad():
        before = float(model._bc_loss(256))
    model.learn(4 * 8 * venv.num_envs)
    assert model.last_update["bc_loss"] > 0
    with torch.no_grad():
        assert float(model._bc_loss(256)) < 0.5 * before  # the PPO updates moved the mean to the target
    model.save(tmp_path / "m.zip")
    loaded = MAPPO.load(tmp_path / "m.zip", device="cpu")
    assert loaded.demonstrations is None and loaded.bc_coef == 50.0
    with pytest.raises(ValueError, match="no demonstrations"):
        loaded.train()
    venv.close()


def test_a_bc_run_keeps_its_demonstrations_to_resume_or_makes_them_again(tmp_path):
    from mrsan.marl.train import train

    exp = load_experiment(_write(tmp_path, _experiment(tmp_path, imitate="scripted-macro", imitate_episodes=2,
                                                       imitate_epochs=1),
                                 ppo={"n_steps": 4, "critic_warmup_env_steps": 0, "bc_coef": 1.0}))
    out = train(exp, tmp_path / "run")
    with np.load(out / "checkpoints" / "demonstrations.npz") as f:
        n = f["actions"].shape[0]
        assert n == json.loads((out / "run.json").read_text())["imitation"]["samples"]
        assert f["obs_humans"].shape[0] == n
    train(exp, tmp_path / "run", env_steps=32)  # resumes with the run's own demonstrations
    demos = out / "checkpoints" / "demonstrations.npz"
    with np.load(demos) as f:
        original = {k: f[k] for k in f.files}
    demos.unlink()  # a run carried to another machine: the demonstrations are not committed
    train(exp, tmp_path / "run", env_steps=48)
    with np.load(demos) as f:  # made again from the run's seed, identical
        assert sorted(f.files) == sorted(original) and all(np.array_equal(f[k], original[k]) for k in original)
    demos.unlink()
    info = json.loads((out / "run.json").read_text())
    info["imitation"]["samples"] += 1  # a record the data made again does not match
    (out / "run.json").write_text(json.dumps(info))
    with pytest.raises(ConfigError, match="demonstrations made again differ from the run's"):
        train(exp, tmp_path / "run", env_steps=64)


def test_keep_best_keeps_the_clone_that_solved_most_of_its_cases(tmp_path, monkeypatch):
    import mrsan.marl.imitation as imitation
    from mrsan.marl.train import _build_model, _imitate
    from mrsan.marl.train_config import learned_method
    from mrsan.marl.vec_factory import make_vec_env

    exp = _experiment(tmp_path, imitate="scripted-macro", imitate_episodes=2, imitate_epochs=2, imitate_dagger=2,
                      imitate_keep_best=True)
    method = learned_method(exp)
    venv, model = _build_model(exp, method, make_vec_env(exp.env, 2, 1, "native"))
    real_collect, real_clone = imitation.collect_demonstrations, imitation.behaviour_clone
    clones, measured = [], iter([0.5, 1.0, 0.0])  # clone 1 (after DAgger round 1) is the best

    def collect(*args, actor=None, **kw):
        data = real_collect(*args, actor=actor, **kw)
        if actor is not None:
            data["success_rate"] = next(measured)
        return data

    def clone(policy, *args, **kw):
        fit = real_clone(policy, *args, **kw)
        clones.append([p.detach().clone() for p in policy.actor_parameters()])
        return fit

    monkeypatch.setattr(imitation, "collect_demonstrations", collect)
    monkeypatch.setattr(imitation, "behaviour_clone", clone)
    record, data = _imitate(model, exp, method.train)
    assert len(clones) == 3 and len(record["dagger"]) == 2  # the first fit and two refits
    assert record["kept_clone"] == {"index": 1, "success_rate": 1.0}
    assert record["last_clone_success_rate"] == 0.0  # the extra rollout measured the last refit
    assert all(torch.equal(a, b) for a, b in zip(model.policy.actor_parameters(), clones[1]))
    assert not all(torch.equal(a, b) for a, b in zip(clones[1], clones[2]))
    assert data["episodes"] == 2 * 4  # the measuring rollout's labels join the demonstrations
    venv.close()


def test_an_unknown_imitate_lr_schedule_is_a_one_line_error(tmp_path):
    with pytest.raises(ConfigError, match="imitate_lr_schedule='linear' is not one of constant, cosine") as err:
        from mrsan.marl.train_config import learned_method

        learned_method(_experiment(tmp_path, imitate="scripted-macro", imitate_lr_schedule="linear"))
    assert "\n" not in str(err.value)


def test_a_clone_record_written_before_its_phase_time_gives_a_partial_time():
    from mrsan.marl.train import imitation_summary

    old = {"demonstrator": "scripted-macro", "episodes": 200, "collect_wall_s": 29.0, "wall_s": 51.5,
           "dagger": [{"round": 1, "wall_s": 367.2}, {"round": 2, "wall_s": 704.2}],
           "kept_clone": {"index": 2, "success_rate": 0.8}}
    assert imitation_summary(old) == {"demonstrator": "scripted-macro", "episodes": 200, "dagger_rounds": 2,
                                      "kept_clone": {"index": 2, "success_rate": 0.8}, "wall_s": 1151.9,
                                      "wall_s_partial": True}
    assert imitation_summary(old | {"phase_wall_s": 1300.0})["wall_s"] == 1300.0
    assert imitation_summary(None) is None
