"""Benchmark CLI conventions: ``--json`` prints only JSON on stdout; a file is written only when
asked (``--out``), so a benchmark never overwrites a tracked result by accident."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _mrsan(cwd, *args):
    return subprocess.run([sys.executable, "-m", "mrsan.cli", *args], capture_output=True, text=True,
                          timeout=600, cwd=cwd)


@pytest.mark.parametrize("what,extra", [("env", ["--seconds", "0.02"]),
                                        ("train", ["--env-steps", "100", "--backends", "native", "--cases", "mlp,samarl"])])
def test_bench_json_is_only_json_and_writes_nothing_unless_asked(tmp_path, what, extra):
    tracked = ROOT / "results" / "bench" / f"{what}.json"
    before = tracked.read_bytes() if tracked.exists() else None
    done = _mrsan(tmp_path, "bench", what, "--json", *extra)
    assert done.returncode == 0, done.stderr[-2000:]
    results = json.loads(done.stdout)  # nothing but JSON on stdout
    assert results
    assert list(tmp_path.iterdir()) == []  # nothing written in the current directory ...
    assert (tracked.read_bytes() if tracked.exists() else None) == before  # ... nor in the repository
    if what != "env":
        return  # --out is the same code path for every benchmark: checked once, on the fast one
    out = tmp_path / "sub" / "b.json"
    done = _mrsan(tmp_path, "bench", what, "--json", "--out", str(out), *extra)
    assert done.returncode == 0 and json.loads(done.stdout).keys() == json.loads(out.read_text()).keys()
    assert f"wrote {out}" in done.stderr


def test_train_bench_rate_leaves_out_the_first_rollout_and_update(tmp_path):
    """A first update that compiles for 30 s must not count in the rate a long run trains at."""
    from mrsan.bench.train_bench import steady_env_steps_per_s

    csv = tmp_path / "progress.csv"
    csv.write_text("time/iterations,time/env_steps,time/time_elapsed\n1,1000,2\n2,2000,33\n3,3000,35\n4,4000,37\n")
    assert steady_env_steps_per_s(csv) == 2000 / 4
    csv.write_text("time/iterations,time/env_steps,time/time_elapsed\n1,1000,2\n2,2000,33\n")
    assert steady_env_steps_per_s(csv) is None
    # with SB3's fps (nanosecond timers) the elapsed time is total_timesteps / fps, not whole seconds
    csv.write_text("time/env_steps,time/total_timesteps,time/fps,time/time_elapsed\n"
                   "1000,3000,1500,2\n2000,6000,200,30\n3000,9000,290,31\n4000,12000,375,32\n")
    assert steady_env_steps_per_s(csv) == pytest.approx(2000 / (12000 / 375 - 6000 / 200))


def test_bench_out_refuses_a_folder_before_it_runs(tmp_path):
    """`--out runs/` (a folder, easily mistaken for --runs) fails in one line at once, not after training."""
    done = _mrsan(tmp_path, "bench", "learn", "--stages", "S1", "--env-steps", "10", "--out", str(tmp_path))
    assert done.returncode == 2, done.stdout[-500:] + done.stderr[-1500:]
    assert f"--out {tmp_path}: is a folder" in done.stderr and "Traceback" not in done.stderr
    assert list(tmp_path.iterdir()) == []  # nothing trained


def test_train_bench_set_reaches_every_case_but_the_mlp_yardstick(tmp_path):
    """`bench train --set ppo.n_epochs=3` measures the learned configurations with the override;
    the MLP, the yardstick of every ratio, keeps the defaults."""
    from mrsan.bench.learn_bench import parse_set
    from mrsan.bench.train_bench import _experiment

    overrides = parse_set(["ppo.n_epochs=3", "model.critic_kwargs={local_extractor: actor}"])
    samarl = _experiment("samarl", 100, "native", 1, tmp_path, overrides=overrides)
    mlp = _experiment("mlp", 100, "native", 1, tmp_path, overrides=overrides)
    assert samarl.sections["ppo"]["n_epochs"] == 3
    assert samarl.sections["model"]["critic_kwargs"] == {"local_extractor": "actor"}
    assert "n_epochs" not in (mlp.sections.get("ppo") or {})
    assert mlp.sections["model"] == {"extractor": "mlp", "centralized_critic": True}
    # the v2 cases: the v2 grid's set: and method_set: keys over the method's Table I config
    v2 = _experiment("samarl-v2", 100, "native", 1, tmp_path)
    assert v2.sections["ppo"]["n_epochs"] == 3 and v2.sections["model"]["critic_kwargs"] == {"local_extractor": "actor"}
    srnn = _experiment("samarl-srnn-v2", 100, "native", 1, tmp_path)
    assert srnn.sections["ppo"]["n_epochs"] == 3 and srnn.method == "samarl-srnn"
    assert "critic_kwargs" not in (srnn.sections.get("model") or {})  # method_set: samarl only
    assert "imitate" not in srnn.sections["train"]  # the 90° recipe (config_set) is no throughput setting
    done = _mrsan(tmp_path, "bench", "train", "--set", "n_epochs=3", "--env-steps", "10")
    assert done.returncode != 0 and "--set 'n_epochs=3'" in done.stderr and "Traceback" not in done.stderr
