"""``mrsan bench learn`` on a tiny budget writes valid JSON and a figure, and reruns read back."""

import json
import subprocess
import sys

import pytest

from mrsan.bench.learn_bench import first_reach, merge_results, parse_set
from mrsan.typed_config import ConfigError


def _bench(tmp_path, *extra):
    cmd = [sys.executable, "-m", "mrsan.cli", "bench", "learn", "--stages", "S1", "--env-steps", "1000",
           "--eval-every", "500", "--eval-episodes", "4", "--runs", str(tmp_path / "runs"),
           "--out", str(tmp_path / "learn.json"), "--figure", str(tmp_path / "ladder.png"), *extra]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=600)


@pytest.mark.slow
def test_tiny_learning_benchmark_writes_json_and_figure(tmp_path):
    done = _bench(tmp_path, "--set", "ppo.n_steps=8", "--set", "train.num_copies=4")
    assert done.returncode == 0, done.stderr[-2000:]
    data = json.loads((tmp_path / "learn.json").read_text())
    (run,) = data["runs"]
    assert run["stage"] == "S1" and run["label"] == "default" and run["method"] == "samarl"
    assert run["curve"]["env_steps"][0] == 0 and run["curve"]["env_steps"][-1] >= 1000
    assert set(run["reach"]) == {"50", "80"} and run["env_steps_per_s"] > 0
    assert run["settings"]["ppo"]["minibatches"] == 8 and run["settings"]["ppo"]["n_steps"] == 8
    assert set(data["stages"]) == {"S1", "S2", "S3", "S4"}
    png = (tmp_path / "ladder.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 5000
    # a rerun reads the finished run back instead of training again
    mtime = (tmp_path / "runs" / "default" / "samarl_S1_s0" / "final" / "policy.zip").stat().st_mtime
    again = _bench(tmp_path, "--set", "ppo.n_steps=8", "--set", "train.num_copies=4", "--json")
    assert again.returncode == 0, again.stderr[-2000:]
    assert json.loads(again.stdout)["runs"][0]["stage"] == "S1"  # --json: nothing but JSON on stdout
    assert (tmp_path / "runs" / "default" / "samarl_S1_s0" / "final" / "policy.zip").stat().st_mtime == mtime


def test_results_of_several_labels_are_merged(tmp_path):
    path = tmp_path / "learn.json"
    rec = lambda label, seed, best: {"label": label, "method": "samarl", "stage": "S1", "seed": seed,  # noqa: E731
                                     "best": best}
    path.write_text(json.dumps(merge_results(path, [rec("default", 0, 0.1), rec("paper", 0, 0.2)])))
    merged = merge_results(path, [rec("default", 0, 0.9)])
    assert sorted((r["label"], r["best"]) for r in merged["runs"]) == [("default", 0.9), ("paper", 0.2)]


def test_bad_set_and_stage_are_one_line_errors(tmp_path):
    with pytest.raises(ConfigError, match="SECTION.KEY=VALUE"):
        parse_set(["minibatches=4"])
    assert parse_set(["ppo.learning_rate=5e-4", "ppo.minibatches=4", "model.extractor=srnn"]) == {
        "ppo": {"learning_rate": 5e-4, "minibatches": 4}, "model": {"extractor": "srnn"}}
    done = _bench(tmp_path, "--stages", "S9")
    assert done.returncode != 0 and "unknown stage 'S9'" in done.stderr and "Traceback" not in done.stderr


def test_first_reach_reports_the_first_crossing():
    import pandas as pd

    curve = pd.DataFrame({"env_steps": [0, 10, 20, 30], "wall_s": [0, 1, 2, 3], "success_rate": [0, .6, .4, .9]})
    assert first_reach(curve, 0.5) == {"env_steps": 10, "wall_s": 1.0}
    assert first_reach(curve, 0.8) == {"env_steps": 30, "wall_s": 3.0}
    assert first_reach(curve, 0.95) is None


def test_a_label_never_reads_back_a_run_of_other_settings(tmp_path):
    import yaml

    from mrsan.bench.learn_bench import STAGES, run_one

    run_dir = tmp_path / "runs" / "default" / "samarl_S1_s0"
    run_dir.mkdir(parents=True)
    (run_dir / "config.yaml").write_text(yaml.safe_dump({"env": {}, "model": {}, "ppo": {"minibatches": 1}, "train": {}}))
    with pytest.raises(ConfigError, match="other env/model/ppo/train settings"):
        run_one(STAGES["S1"], "samarl", 0, "default", {}, tmp_path / "runs", env_steps=1000, eval_every=None,
                eval_episodes=4)
