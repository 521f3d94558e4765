"""``mrsan bench profile``: the time split of an iteration, the model's multiply-adds, the CPU's rate."""

import pytest
import torch
import yaml

from mrsan.bench.train_profile import _macs_of, profile, profile_table


@pytest.fixture
def tiny_config(tmp_path):
    path = tmp_path / "tiny.yaml"
    path.write_text(yaml.safe_dump({
        "name": "tiny", "method": "samarl", "env": {"fov_deg": 90, "num_humans": 3, "num_robots": 2},
        "model": {"extractor": "st_transformer", "extractor_kwargs": {"d_model": 16, "n_heads": 2},
                  "critic_kwargs": {"local_extractor": "st_transformer"}},
        "ppo": {"n_steps": 4, "n_epochs": 2},
        "train": {"num_copies": 2}}))
    return str(path)


def test_profile_splits_an_iteration_and_counts_the_models_work(tiny_config):
    r = profile(tiny_config, iterations=2, threads=1, backend="native", timing_s=0.02)
    parts = {row["part"]: row for row in r["split"]}
    assert abs(sum(row["share"] for row in r["split"]) - 1.0) < 1e-3
    for part in ("environment step (PettingZoo env)", "rollout: actor extractor", "update: critic extractor forward",
                 "update: optimizer steps"):
        assert parts[part]["s_per_iteration"] > 0, part
    # 2 iterations: 4 rollout decisions each (actor once per decision), 2 epochs of 8 mini-batches each
    calls = r["timer_calls"]
    assert calls["rollout: actor extractor"] == 2 * 4 and calls["update: optimizer steps"] == 2 * 2 * 8
    for side in ("actor", "critic"):
        m = r["multiply_adds_per_sample"][side]
        assert 0 < m["forward"] < m["forward_backward"] <= 4 * m["forward"]
    e = r["multiply_adds_per_env_step"]
    assert e["total"] == pytest.approx(e["rollout"] + e["update"]) and e["update"] > e["rollout"]
    assert 0 < r["share_of_model_shape_rate"] and 0 < r["share_of_peak"]
    assert r["matmuls"] and all(mm["macs_per_s"] > 0 for mm in r["matmuls"])
    assert "| part of an iteration |" in profile_table(r)


def test_multiply_adds_of_a_product_are_counted_as_torch_counts_them():
    from torch.utils.flop_counter import FlopCounterMode

    a, b, bias = torch.randn(5, 7), torch.randn(7, 3), torch.randn(3)
    with FlopCounterMode(display=False) as fc:
        torch.addmm(bias, a, b)
    assert _macs_of("addmm", (bias.shape, a.shape, b.shape)) * 2 == fc.get_total_flops()
    assert _macs_of("bmm", ((2, 5, 7), (2, 7, 3))) == 2 * 5 * 7 * 3


def test_a_critic_reading_the_actors_features_counts_only_its_own_work(tiny_config, tmp_path):
    """Issue 29: the critic without an ST-transformer of its own costs a fraction of the one with it."""
    data = yaml.safe_load(open(tiny_config))
    data["model"]["critic_kwargs"] = {"local_extractor": "actor"}
    shared = tmp_path / "shared.yaml"
    shared.write_text(yaml.safe_dump(data))
    own = profile(tiny_config, iterations=1, threads=1, backend="native", timing_s=0.01)
    reads = profile(str(shared), iterations=1, threads=1, backend="native", timing_s=0.01)
    assert reads["multiply_adds_per_sample"]["actor"] == own["multiply_adds_per_sample"]["actor"]
    for pass_ in ("forward", "forward_backward"):
        assert (reads["multiply_adds_per_sample"]["critic"][pass_]
                < 0.5 * own["multiply_adds_per_sample"]["critic"][pass_])
    assert reads["multiply_adds_per_env_step"]["total"] < own["multiply_adds_per_env_step"]["total"]
