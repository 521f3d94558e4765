"""Suites and the episode runner: fixed seeds, deterministic rows, workers give the same table."""

import numpy as np
import pandas as pd
import pytest

from mrsan.env.config import TABLE1_SETTINGS, EnvConfig
from mrsan.env.seeds import SUITE_SPAN, TEST_SEED_BASE, TRAIN_SEED_LIMIT, VALIDATION_SEED_BASE
from mrsan.eval.runner import columns, evaluate
from mrsan.eval.suites import config_name, make_suite, test_suite, validation_suite

SMALL = EnvConfig(num_robots=2, num_humans=4, fov_deg=360.0, time_limit=10.0)


def test_table1_suites():
    for index, (name, setting) in enumerate(TABLE1_SETTINGS.items()):
        cfg = EnvConfig().replace(**setting)
        s = test_suite(cfg)
        assert s.name == name and len(s) == 500
        assert s.seeds[0] == TEST_SEED_BASE + index * SUITE_SPAN
        assert s.seeds == tuple(range(s.seeds[0], s.seeds[0] + 500))
        v = validation_suite(cfg, 10)
        assert v.seeds[0] == VALIDATION_SEED_BASE + index * SUITE_SPAN
        assert min(v.seeds + s.seeds) >= TRAIN_SEED_LIMIT
        # methods' own keys do not change the test case
        for other in (cfg.replace(action_mode="direct"), cfg.replace(perception="full"),
                      cfg.replace(decision_interval=4, history=3)):
            assert test_suite(other) == s


def test_custom_suite_is_stable_and_apart():
    a = make_suite(SMALL, 6)
    b = make_suite(EnvConfig(num_robots=2, num_humans=4, fov_deg=360.0, time_limit=10.0), 6)
    assert a == b and a.name.startswith("custom-") and a.index >= len(TABLE1_SETTINGS)
    table_seeds = {s for cfg in TABLE1_SETTINGS.values() for s in test_suite(EnvConfig().replace(**cfg)).seeds}
    assert not table_seeds & set(a.seeds)
    assert make_suite(SMALL.replace(num_humans=5), 6).name != a.name
    with pytest.raises(ValueError):
        make_suite(SMALL, 0)


def test_evaluate_is_deterministic_and_workers_agree(tmp_path):
    seeds = make_suite(SMALL, 6).seeds
    one = evaluate("orca", None, SMALL, seeds, workers=1, progress=False)
    again = evaluate("orca", None, SMALL, seeds, workers=1, progress=False)
    two = evaluate("orca", None, SMALL, seeds, workers=2, progress=False)
    assert list(one.columns) == columns(2)
    assert list(one["seed"]) == list(seeds)
    assert set(one["config"]) == {config_name(SMALL)}
    p1, p2, p3 = tmp_path / "a.csv", tmp_path / "b.csv", tmp_path / "c.csv"
    one.to_csv(p1, index=False)
    again.to_csv(p2, index=False)
    two.to_csv(p3, index=False)
    assert p1.read_bytes() == p2.read_bytes() == p3.read_bytes()
    # row contents are consistent
    df = pd.read_csv(p1)
    ok = df["outcome"] == "success"
    assert (df.loc[ok, "nav_time"] == df.loc[ok, "time"]).all()
    assert df.loc[~ok, "nav_time"].isna().all()
    assert ((df["time"] - df["steps"] * SMALL.time_step).abs() < 1e-9).all()
    for i in range(2):
        assert (df[f"t_min_{i}"] > 8.0).all() and (df[f"path_length_{i}"] >= 0).all()
        reached = df[f"reached_{i}"].astype(bool)
        assert df.loc[reached, f"reach_time_{i}"].notna().all()
        assert df.loc[~reached, f"reach_time_{i}"].isna().all()
        assert (df.loc[ok, f"reach_time_{i}"] <= df.loc[ok, "time"] + 1e-9).all()
        assert (df[f"discomfort_steps_{i}"] <= df["steps"]).all()


def test_full_view_variant_uses_same_cases():
    seeds = make_suite(SMALL, 2).seeds
    a = evaluate("orca-full", None, SMALL.replace(fov_deg=90.0), seeds, progress=False)
    assert list(a["seed"]) == list(seeds) and set(a["method"]) == {"orca-full"}
    assert np.isfinite(a["t_min_0"]).all()


def test_a_shared_pool_gives_the_rows_of_a_fresh_one_and_starts_once():
    from mrsan.eval import runner

    seeds = make_suite(SMALL, 6).seeds
    fresh = evaluate("orca", None, SMALL, seeds, workers=2, progress=False)
    full = evaluate("orca-full", None, SMALL, seeds, workers=1, progress=False)
    with runner.shared_workers(2):
        assert runner._SHARED_POOL is not None and runner._SHARED_POOL.pool is None  # started when needed
        a = evaluate("orca", None, SMALL, seeds, workers=2, progress=False)
        pool = runner._SHARED_POOL.pool
        b = evaluate("orca-full", None, SMALL, seeds, workers=2, progress=False)  # another policy, same workers
        assert runner._SHARED_POOL.pool is pool
        again = evaluate("orca", None, SMALL, seeds, workers=2, progress=False)
        with runner.shared_workers(2):  # a nested block lends the outer pool
            assert runner._SHARED_POOL.pool is pool
    assert runner._SHARED_POOL is None
    pd.testing.assert_frame_equal(a, fresh)
    pd.testing.assert_frame_equal(again, fresh)
    pd.testing.assert_frame_equal(b, full)


def test_a_worker_keeps_its_policy_only_for_the_same_method_config_and_checkpoint_file(tmp_path):
    import dataclasses

    from mrsan.eval import runner

    seeds = list(make_suite(SMALL, 2).seeds)
    job = ("orca", None, dataclasses.asdict(SMALL), seeds, "small")
    first = runner._run_chunk(job)
    kept = runner._WORKER_POLICY[1]
    assert runner._run_chunk(job) == first and runner._WORKER_POLICY[1] is kept
    other = dataclasses.asdict(SMALL.replace(num_humans=3))
    runner._run_chunk(("orca", None, other, seeds, "small"))
    assert runner._WORKER_POLICY[1] is not kept
    # a checkpoint rewritten under the same name is another policy
    ckpt = tmp_path / "policy.zip"
    ckpt.write_bytes(b"a")
    before = runner._policy_key("samarl", str(ckpt), other)
    ckpt.write_bytes(b"bb")
    assert runner._policy_key("samarl", str(ckpt), other) != before
