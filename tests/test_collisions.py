"""``mrsan diagnose collisions``: each collision with what the robot had seen."""

import json
import subprocess
import sys
from pathlib import Path

from mrsan.eval.collisions import collision_records, summarize_collisions
from mrsan.eval.suites import make_suite
from mrsan.experiment import load_experiment

ROOT = Path(__file__).resolve().parents[1]
CFG = load_experiment(ROOT / "configs/env/fov90_h10_r3.yaml").env


def test_full_view_robots_have_seen_every_human_that_hits_them_fov_robots_not():
    seeds = list(make_suite(CFG, 12).seeds)
    fov = [r for r in collision_records("orca", None, CFG, seeds) if r["kind"] == "human"]
    full = [r for r in collision_records("orca-full", None, CFG, seeds) if r["kind"] == "human"]
    assert fov and full
    assert all(r["seen_now"] and r["seen_ever"] for r in full)  # full view: everyone in range is seen
    assert any(not r["seen_now"] for r in fov)                   # 90° view: some hit from outside it
    for r in fov:
        assert -180.0 <= r["bearing_deg"] < 180.0 and r["time_s"] > 0 and 0 <= r["other"] < CFG.num_humans
        assert r["seen_now"] <= r["seen_in_history"] <= r["seen_ever"]  # bools: now ⊆ history ⊆ ever
        if r["seen_now"]:  # seen in the frame before the step: it was inside the FOV wedge then
            assert r["seen_in_history"]
    s = summarize_collisions(fov, 12, CFG.fov_deg)
    assert s["human_collisions"] == len(fov) and 0.0 <= s["human"]["never_seen_in_episode"] <= 1.0
    parts = s["human"]["inside_fov_at_contact"] + s["human"]["from_the_side"] + s["human"]["from_behind"]
    assert abs(parts - 1.0) < 1e-3


def test_diagnose_command_writes_json(tmp_path):
    out = tmp_path / "c.json"
    done = subprocess.run([sys.executable, "-m", "mrsan.cli", "diagnose", "collisions", "--method", "orca",
                           "--config", str(ROOT / "configs/env/fov90_h10_r3.yaml"), "--episodes", "3",
                           "--out", str(out)], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    data = json.loads(out.read_text())
    assert data["summary"]["episodes"] == 3 and data["records"] and data["config"] == "fov90_h10_r3"


def test_robot_contacts_are_counted_once_per_pair_and_moment():
    from mrsan.eval.collisions import summarize_collisions

    def rec(seed, t, robot, other):
        return {"seed": seed, "time_s": t, "robot": robot, "other": other, "kind": "robot", "other_parked": False}

    # one contact between robots 0 and 4 seen from both sides, one 1-2 contact, and 0-4 again later
    records = [rec(1, 5.0, 0, 4), rec(1, 5.0, 4, 0), rec(2, 3.0, 2, 1), rec(3, 9.5, 4, 0)]
    robot = summarize_collisions(records, episodes=3, fov_deg=90.0)["robot"]
    assert robot["contacts"] == 3 and robot["contacts_per_pair"] == {"0-4": 2, "1-2": 1}
