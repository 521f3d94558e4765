"""``train.init_actor_from``: a run's actor starts from another run's policy (a curriculum), the critic fresh."""

import json

import pytest
import torch
import yaml

from mrsan.experiment import load_experiment
from mrsan.marl.checkpoint import load_policy_checkpoint
from mrsan.marl.train import train
from mrsan.marl.warm_start import ACTOR_PREFIXES, init_actor_from
from mrsan.typed_config import ConfigError

BASE = {"method": "samarl", "ppo": {"n_steps": 16},
        "model": {"extractor": "st_transformer", "extractor_kwargs": {"d_model": 8, "features_dim": 16}},
        "train": {"env_steps": 300, "num_copies": 2, "eval_every_env_steps": 300, "eval_episodes": 2,
                  "progress_bar": False}}


def run(tmp_path, name, robots, **train_keys):
    data = json.loads(json.dumps(BASE)) | {"name": name, "env": {"num_robots": robots, "num_humans": 3}}
    data["train"].update(train_keys)
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data))
    return train(load_experiment(path), tmp_path / name)


@pytest.fixture(scope="module")
def three(tmp_path_factory):
    """One 3-robot run every test starts from."""
    return run(tmp_path_factory.mktemp("source"), "three", 3)


def actor(state):
    return {k: v for k, v in state.items() if k.startswith(ACTOR_PREFIXES)}


def test_a_five_robot_actor_starts_from_a_three_robot_policy_and_the_critic_stays_its_own(tmp_path, three):
    five = run(tmp_path, "five", 5, init_actor_from=str(three / "final"))
    info = json.loads((five / "run.json").read_text())["init_actor_from"]
    assert info["tensors"] > 10 and info["source_env"]["num_robots"] == 3
    source, _ = load_policy_checkpoint(three / "final")
    target, meta = load_policy_checkpoint(five / "final")  # trained on after the warm start
    assert meta["init_actor_from"]["source_env"]["num_robots"] == 3  # the policy says where it started
    from mrsan.eval.table import _warm_start

    assert _warm_start(str(five / "final" / "policy.zip")).endswith(
        f"3&3 policy of {info['source_env_steps']:.3g} env steps")
    critic_before = {k: v.clone() for k, v in target.state_dict().items() if not k.startswith(ACTOR_PREFIXES)}
    init_actor_from(target, str(three / "final"), meta["model"])
    after = target.state_dict()
    for name, tensor in actor(source.state_dict()).items():
        assert torch.equal(after[name], tensor), name
    for name, tensor in critic_before.items():
        assert torch.equal(after[name], tensor), name


def test_a_source_of_another_architecture_is_a_one_line_error(three):
    _, meta = load_policy_checkpoint(three / "final")
    target, _ = load_policy_checkpoint(three / "final")
    with pytest.raises(ConfigError, match=r"model.extractor='st_transformer' differs from this run's 'mlp'"):
        init_actor_from(target, str(three / "final"), dict(meta["model"], extractor="mlp"))
    with pytest.raises(ConfigError, match=r"init_actor_from='nowhere'.*no policy checkpoint"):
        init_actor_from(target, "nowhere", meta["model"])


def test_an_mlp_actor_of_another_team_size_does_not_fit(tmp_path):
    data = json.loads(json.dumps(BASE))
    data["model"] = {"extractor": "mlp"}
    for robots in (2, 3):
        path = tmp_path / f"mlp{robots}.yaml"
        path.write_text(yaml.safe_dump(data | {"name": f"mlp{robots}", "env": {"num_robots": robots, "num_humans": 3}}))
        if robots == 2:
            train(load_experiment(path), tmp_path / "mlp2")
    with pytest.raises(ConfigError, match=r"actor tensor .* has shape"):
        data["train"]["init_actor_from"] = str(tmp_path / "mlp2" / "final")
        path.write_text(yaml.safe_dump(data | {"name": "mlp3", "env": {"num_robots": 3, "num_humans": 3}}))
        train(load_experiment(path), tmp_path / "mlp3")


def warm_started(tmp_path, three, name, **model):
    """A 3-robot run whose actor starts from ``three`` and whose critic warm-up outlasts it (the actor
    never trains); ``model`` keys are added to the run's. Asserts the actor arrived unchanged."""
    data = json.loads(json.dumps(BASE)) | {"name": name, "env": {"num_robots": 3, "num_humans": 3}}
    data["model"].update(model)
    data["train"]["init_actor_from"] = str(three / "final")
    data["ppo"]["critic_warmup_env_steps"] = 10_000  # longer than the run: the actor never trains
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data))
    warm = train(load_experiment(path), tmp_path / name)
    source, _ = load_policy_checkpoint(three / "final")
    target, _ = load_policy_checkpoint(warm / "final")
    after = target.state_dict()
    for key, tensor in actor(source.state_dict()).items():
        assert torch.equal(after[key], tensor), key
    return warm, target


def test_a_critic_warmup_keeps_the_started_actor_unchanged_while_the_critic_learns(tmp_path, three):
    warm, _ = warm_started(tmp_path, three, "warm")
    progress = (warm / "sb3" / "segment_1" / "progress.csv").read_text()
    assert "train/actor_frozen" in progress and "train/value_loss" in progress


def test_a_joint_critic_actor_starts_a_run_whose_critic_also_reads_the_local_view(tmp_path, three):
    """Table I's curriculum: SAMARL's S1 cell (joint-state critic) starts the 90° cells, whose critic
    also reads the robot's own view through an ST-transformer of its own (critic_kwargs)."""
    local = {"local_extractor": "st_transformer", "local_extractor_kwargs": {"d_model": 8, "features_dim": 16}}
    _, target = warm_started(tmp_path, three, "critic_st", critic_kwargs=local)
    critic_local = [k for k in target.state_dict() if not k.startswith(ACTOR_PREFIXES) and ".local." in k]
    assert critic_local, "the critic has no extractor of its own over the local view"
