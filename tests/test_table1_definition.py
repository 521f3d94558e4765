"""Table I's one definition (mrsan/table1_definition.py): the method name picks the model, the
config files train what it says, the default budget is the table's, and the readers agree."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest
import yaml

from mrsan.experiment import load_experiment
from mrsan.marl.train_config import ModelConfig, TrainConfig, learned_method
from mrsan.table1_definition import (CURRICULUM_STAGE, ENV_STEPS, LEARNED, METHODS, PAPER_CONFIGS, PAPER_ORDER,
                                     TABLE_METHODS, TRAINED_CONFIGS, cell_model, checkpoint_stem, paper_value)

ROOT = Path(__file__).resolve().parents[1]


def _model(tmp_path, text: str) -> ModelConfig:
    path = tmp_path / "x.yaml"
    path.write_text(text)
    return learned_method(load_experiment(path)).model


def test_the_method_name_picks_the_model_and_explicit_keys_win(tmp_path):
    assert _model(tmp_path, "method: samarl-srnn\n").extractor == "srnn"
    ppo = _model(tmp_path, "method: samarl-ppo\n")
    assert (ppo.extractor, ppo.centralized_critic) == ("st_transformer", False)
    assert _model(tmp_path, "method: samarl\n") == ModelConfig()
    explicit = _model(tmp_path, "method: samarl-srnn\nmodel:\n  extractor: mlp\n  log_std_init: -1.0\n")
    assert (explicit.extractor, explicit.centralized_critic, explicit.log_std_init) == ("mlp", True, -1.0)
    assert _model(tmp_path, "method: mlp-probe\nmodel:\n  extractor: mlp\n").centralized_critic is True  # no architecture


def test_every_table1_config_file_trains_its_cell_of_the_definition():
    """configs/<method>_<config>.yaml of every learned method and configuration (the columns and
    the curriculum stage) resolves to the definition's model for that cell, key by key."""
    for method in LEARNED:
        for config in TRAINED_CONFIGS:
            path = ROOT / "configs" / f"{checkpoint_stem(method)}_{config}.yaml"
            exp = load_experiment(path)
            assert exp.method == method
            assert learned_method(exp).model == dataclasses.replace(ModelConfig(), **cell_model(method, config)), path
            env = {k: getattr(exp.env, k) for k in TRAINED_CONFIGS[config]}
            assert env == pytest.approx(TRAINED_CONFIGS[config]), path


def test_samarl_critic_is_the_columns_and_not_the_curriculum_stages():
    for config in PAPER_CONFIGS:
        assert cell_model("samarl", config)["critic_kwargs"] == {"local_extractor": "st_transformer"}
    assert "critic_kwargs" not in cell_model("samarl", next(iter(CURRICULUM_STAGE)))
    assert all("critic_kwargs" not in spec.model for spec in METHODS.values() if spec.model)  # no method default


def test_the_default_budget_is_the_tables():
    assert TrainConfig().env_steps == ENV_STEPS == 500_000


def test_rows_kinds_stems_and_paper_numbers():
    from mrsan.commands.table1 import method_kind
    from mrsan.eval import registry

    assert TABLE_METHODS == ("orca", "orca-full", "cadrl", "cadrl-full", "samarl-ppo", "samarl-srnn", "samarl",
                             "scripted")
    assert registry.get("scripted").hand_designed and not registry.get("scripted").learned
    assert PAPER_ORDER == ("orca", "cadrl", "samarl-ppo", "samarl-srnn", "samarl")
    for name, spec in METHODS.items():
        assert method_kind(name) == spec.kind
        assert registry.get(name).privileged == (spec.full_of is not None)
    assert [checkpoint_stem(m) for m in ("samarl-ppo", "cadrl-full", "orca", "mlp-x")] == \
        ["samarl_ppo", "cadrl", "orca", "mlp_x"]
    assert paper_value("samarl", "fov90_h10_r5", "success_rate") == 89
    assert paper_value("orca-full", "fov90_h10_r5", "success_rate") is None


def test_a_done_cell_whose_config_stopped_repeating_the_model_is_not_stale(tmp_path):
    """The committed sweep cells' experiment.yaml repeat the model keys; the config files no longer do."""
    from mrsan.sweep.cell import stale_keys
    from mrsan.sweep.grid import Cell

    configs = tmp_path / "configs"
    configs.mkdir()
    (configs / "samarl_srnn_tiny.yaml").write_text("name: t\nmethod: samarl-srnn\nenv: {num_humans: 2}\n")
    cell = Cell("samarl-srnn_tiny_s0", "samarl-srnn", "tiny", 0, {}, configs / "samarl_srnn_tiny.yaml", {}, 1000, 4)
    folder = tmp_path / "s" / cell.name
    folder.mkdir(parents=True)
    saved = {"name": cell.name, "method": "samarl-srnn", "env": {"num_humans": 2},
             "model": {"extractor": "srnn", "centralized_critic": True}}
    (folder / "experiment.yaml").write_text(yaml.safe_dump(saved))
    assert stale_keys(cell, folder) == []
    saved["model"]["extractor"] = "st_transformer"  # trained something else: stale
    (folder / "experiment.yaml").write_text(yaml.safe_dump(saved))
    assert stale_keys(cell, folder) == ["model.extractor: 'st_transformer' -> 'srnn'"]
