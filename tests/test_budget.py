"""The budget and seed behind a checkpoint come from the one metadata layout both trainers write."""

from __future__ import annotations

import json
from types import SimpleNamespace

from mrsan.eval.budget import training_budget, training_seed


def test_the_budget_is_the_policys_else_the_checkpoints_metadata(tmp_path):
    ck = tmp_path / "samarl_fov90_h10_r3_s1.zip"
    ck.write_bytes(b"x")
    assert training_budget(str(ck)) is None  # nothing recorded: unknown, not guessed
    (tmp_path / "samarl_fov90_h10_r3_s1.json").write_text(json.dumps({"env_steps": 250_000, "seed": 4}))
    assert training_budget(str(ck))["env_steps"] == 250_000 and training_seed(str(ck)) == 4
    policy = SimpleNamespace(training_env_steps=100_000, selected_from_env_steps=500_000)
    assert training_budget(str(ck), policy) == {"env_steps": 100_000, "source": "policy", "best_of_env_steps": 500_000}
    run = tmp_path / "run"
    (run / "final").mkdir(parents=True)
    (run / "final" / "policy.json").write_text(json.dumps({"env_steps": 5000}))
    assert training_budget(str(run))["env_steps"] == 5000  # a run folder means its final/ policy
    # keys other trainers never wrote are not read
    (run / "final" / "policy.json").write_text(json.dumps({"total_env_steps": 5000, "train": {"env_steps": 1}}))
    assert training_budget(str(run)) is None
