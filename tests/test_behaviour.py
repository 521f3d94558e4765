"""Behaviour diagnostics (``mrsan diagnose behaviour``, ``mrsan.eval.behaviour``)."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from mrsan.env.config import EnvConfig, make_env_config
from mrsan.eval.behaviour import (BehaviourRecords, StandStill, _floor_flags, band_radius, behaviour_records,
                                  diagnose_behaviour, start_floor, summarize_behaviour)
from mrsan.eval.suites import make_suite
from mrsan.experiment import load_experiment

ROOT = Path(__file__).resolve().parents[1]
CFG = load_experiment(ROOT / "configs/env/fov90_h10_r3.yaml").env
#: one robot, no humans, starts exactly on the circle (radius 5) facing its antipodal goal
LONE = make_env_config({"num_robots": 1, "num_humans": 0, "spawn_noise": 0.0, "fov_deg": 90.0})


class Constant(StandStill):
    """The same macro waypoint (heading frame, x forward) at every decision."""

    def __init__(self, waypoint):
        super().__init__("macro")
        self.waypoint = np.asarray(waypoint, np.float32)

    def act_batch(self, observations):
        return np.tile(self.waypoint, (len(observations["self"]), 1))


def test_straight_through_the_centre_has_the_radius_distribution_worked_out_by_hand():
    # full speed straight ahead: 1 m/s after the first Δt (a = 4 m/s² < a_max), so after local
    # step k the robot has driven 0.125 + 0.25 (k − 1) m of the 10 m diameter and is at
    # |4.875 − 0.25 (k − 1)| m from the centre; it is within 0.3 m of its goal at step 40
    rec = behaviour_records(Constant([1.0, 0.0]), LONE, [11, 12, 13])
    k = np.arange(1, 40)
    expected = np.abs(4.875 - 0.25 * (k - 1))
    assert (rec.episodes["outcome"] == "success").all() and (rec.robots["travelling_steps"] == 39).all()
    assert np.allclose(np.sort(rec.radii), np.sort(np.tile(expected, 3)))
    s = summarize_behaviour(rec, start_floor(LONE, [11, 12, 13]))
    assert s["radius"]["median"] == pytest.approx(2.375) and s["radius"]["robot_steps"] == 117
    assert s["radius"]["p25"] == pytest.approx(np.percentile(np.tile(expected, 3), 25))
    # every 0.25 m bin below 5 m holds two steps of 39 (4.75-5 m one), none above
    shares = np.array(s["radius"]["hist"]["shares"])
    assert len(shares) == 40 and shares[:19] == pytest.approx(2 / 39, abs=1e-4) and shares[20:].sum() == 0
    assert shares[19] == pytest.approx(1 / 39, abs=1e-4) and shares.sum() == pytest.approx(1.0, abs=1e-3)
    assert band_radius(LONE) == 5.25 and s["band"]["share_inside"] == 1.0
    assert s["outcomes"]["success"] == 1.0 and s["first_second"]["collision_rate"] == 0.0
    assert s["first_second"]["floor_rate"] == 0.0  # no humans: nothing can hit a standing robot
    h = s["heading"]
    assert h["of"] == "waypoint" and h["median_abs_deg"] == 0.0 and h["share_over_45"] == 0.0
    assert h["median_norm"] == 1.0 and h["decisions"] == 3 * 20  # 40 local steps, 2 per decision


@pytest.mark.parametrize("waypoint, angle", [([0.0, 1.0], 90.0), ([-0.5, -0.5], 135.0), ([0.3, 0.3], 45.0)])
def test_waypoint_angles_are_measured_from_the_heading(waypoint, angle):
    rec = behaviour_records(Constant(waypoint), LONE.replace(time_limit=5.0), [3])
    h = summarize_behaviour(rec)["heading"]
    assert h["decisions"] == 10 and h["median_abs_deg"] == pytest.approx(angle)
    assert h["share_over_45"] == (1.0 if angle > 45.0 else 0.0)
    assert h["share_over_90"] == (1.0 if angle > 90.0 else 0.0)
    assert h["median_norm"] == pytest.approx(min(np.hypot(*waypoint), 1.0), abs=1e-4)


def test_direct_mode_reports_the_commanded_velocity_direction():
    # ORCA with nobody around drives straight at the goal it starts facing
    rec, s = diagnose_behaviour("orca", None, LONE, [5, 6])
    assert s["heading"]["of"] == "commanded_velocity" and s["heading"]["median_abs_deg"] < 1.0
    assert s["outcomes"]["success"] == 1.0 and s["radius"]["median"] == pytest.approx(2.5, abs=0.3)


def test_summary_of_hand_made_records():
    cfg = EnvConfig()  # band: 5 + 0.5 + 0.25 = 5.75 m
    episodes = pd.DataFrame([
        {"seed": 1, "outcome": "collision_human", "success": False, "time_s": 0.5, "first_second_collision": True,
         "human_collision_never_seen": True},
        {"seed": 2, "outcome": "collision_human", "success": False, "time_s": 9.0, "first_second_collision": False,
         "human_collision_never_seen": False},
        {"seed": 3, "outcome": "timeout", "success": False, "time_s": 50.0, "first_second_collision": False,
         "human_collision_never_seen": False},
        {"seed": 4, "outcome": "success", "success": True, "time_s": 12.0, "first_second_collision": False,
         "human_collision_never_seen": False}])
    robots = pd.DataFrame([{"seed": 1, "robot": 0, "collision": "human", "human_seen_before": False},
                           {"seed": 2, "robot": 0, "collision": "human", "human_seen_before": True},
                           {"seed": 3, "robot": 0, "collision": "", "human_seen_before": None}])
    decisions = pd.DataFrame({"angle_deg": [0.0, -50.0, 100.0, np.nan], "norm": [1.0, 0.5, 0.5, 0.0]})
    rec = BehaviourRecords(episodes, robots, np.array([1.0, 5.7, 5.8, 11.0]), decisions, "waypoint", cfg)
    s = summarize_behaviour(rec, {"rate": 0.25, "robot_rate": 0.1, "cases": [True, False, False, False]})
    assert s["band"] == {"radius_m": 5.75, "share_inside": 0.5}
    assert s["radius"]["median"] == pytest.approx(5.75) and s["radius"]["hist"]["beyond"] == 0.25
    assert s["outcomes"] == {"success": 0.25, "collision_human": 0.5, "collision_human_seen_before": 0.25,
                             "collision_human_never_seen": 0.25, "collision_robot": 0.0, "timeout": 0.25}
    assert s["human_collisions"] == {"robots_hit": 2, "never_seen_share": 0.5}
    fs = s["first_second"]
    assert fs["collision_rate"] == 0.25 and fs["floor_rate"] == 0.25 and fs["on_floor_cases"] == 1.0
    h = s["heading"]
    assert h["zero_vectors"] == 0.25 and h["median_abs_deg"] == 50.0
    assert h["share_over_45"] == pytest.approx(2 / 3, abs=1e-4) and h["share_over_90"] == pytest.approx(1 / 3, abs=1e-4)


def test_the_start_floor_is_what_standing_still_gets_in_the_first_second():
    seeds = list(make_suite(CFG, 40, "test").seeds)
    floor = start_floor(CFG, seeds)
    assert 0.0 <= floor["rate"] <= 1.0 and len(floor["cases"]) == 40 and 0.0 <= floor["robot_rate"] <= floor["rate"]
    hits = _floor_flags.cache_info().hits
    assert start_floor(CFG.replace(action_mode="direct"), seeds) == floor  # cached per scenario and seeds
    assert _floor_flags.cache_info().hits == hits + 1
    # standing still for the whole episode: never a success, never a robot-robot contact; every
    # episode that is not a human collision is a timeout, and the first second is the floor
    rec = behaviour_records(StandStill("macro"), CFG, seeds)
    s = summarize_behaviour(rec, floor)
    o = s["outcomes"]
    assert o["success"] == 0.0 and o["collision_robot"] == 0.0
    assert o["collision_human"] + o["timeout"] == pytest.approx(1.0)
    assert list(rec.episodes["first_second_collision"]) == floor["cases"]
    assert s["first_second"]["collision_rate"] == floor["rate"] and s["first_second"]["above_floor"] == 0.0
    timeouts = rec.episodes[rec.episodes["outcome"] == "timeout"]
    assert (timeouts["time_s"] == CFG.time_limit).all() and not timeouts["collision"].any()
    r = rec.robots  # never moved: every travelling step is at the start, on the circle ± noise
    assert rec.radii.min() > CFG.circle_radius - CFG.spawn_noise * 2 ** 0.5 - 1e-9
    assert (r["travelling_steps"] > 0).all()


def test_unseen_human_hits_agree_with_the_collision_diagnostics():
    from mrsan.eval.collisions import collision_records

    seeds = list(make_suite(CFG, 12).seeds)
    rec, s = diagnose_behaviour("orca", None, CFG, seeds)
    coll = {(r["seed"], r["robot"]): (r["other"], r["seen_ever"])
            for r in collision_records("orca", None, CFG, seeds) if r["kind"] == "human"}
    hit = rec.robots[rec.robots["collision"] == "human"]
    assert len(hit) == len(coll) > 0
    for row in hit.itertuples():
        assert coll[(row.seed, row.robot)] == (row.human, row.human_seen_before)
    o = s["outcomes"]
    assert sum(o[k] for k in ("success", "collision_human", "collision_robot", "timeout")) == pytest.approx(1.0)
    assert o["collision_human_seen_before"] + o["collision_human_never_seen"] == pytest.approx(o["collision_human"])


def test_cli_on_orca_writes_json(tmp_path):
    out = tmp_path / "b.json"
    done = subprocess.run([sys.executable, "-m", "mrsan.cli", "diagnose", "behaviour", "--method", "orca",
                           "--config", str(ROOT / "configs/env/fov90_h10_r3.yaml"), "--episodes", "5",
                           "--out", str(out)], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert "inside the humans' band" in done.stdout and "start floor" in done.stdout
    data = json.loads(out.read_text())
    assert data["config"] == "fov90_h10_r3" and data["summary"]["episodes"] == 5 and len(data["episodes"]) == 5
    assert len(data["robots"]) == 15 and data["summary"]["heading"]["of"] == "commanded_velocity"
    assert data["summary"]["first_second"]["floor_rate"] is not None


def test_bench_report_shows_the_diagnostics_columns():
    from mrsan.bench.learn_bench import summary_markdown

    run = {"stage": "S3", "label": "default", "method": "samarl", "seed": 0, "env_steps_per_s": 100.0,
           "best": {"success_rate": 0.5}, "final": {"success_rate": 0.4}, "reach": {"50": None, "80": None}}
    diag = {"radius": {"median": 5.6}, "band": {"share_inside": 0.59},
            "first_second": {"collision_rate": 0.128, "floor_rate": 0.055},
            "human_collisions": {"never_seen_share": 0.4}}
    table = summary_markdown({"runs": [dict(run, diagnostics=diag), dict(run, seed=1)]})
    header, _, row = table.splitlines()
    assert "median r (m)" in header and "1st-s coll. % (floor %)" in header
    assert row.endswith("| 5.60 | 59.0 | 12.8 (5.5) | 40.0 |")
    assert summary_markdown({"runs": [run]}).splitlines()[-1].endswith("| - | - | - | - |")


def test_bench_diagnostics_of_a_run_folder_are_played_once_and_kept(tmp_path):
    import shutil

    from mrsan.bench.learn_bench import STAGES, run_diagnostics

    best = tmp_path / "best"
    best.mkdir()
    for ext in ("zip", "json"):  # a shipped S1 policy stands in for a run's best/
        shutil.copy(ROOT / f"results/checkpoints/samarl_fov360_h5_r1.{ext}", best / f"policy.{ext}")
    d = run_diagnostics(tmp_path, STAGES["S1"].env, 6)
    assert d["policy"] == "best" and d["cases"] == "validation" and d["episodes"] == 6
    assert 0.0 <= d["band"]["share_inside"] <= 1.0 and d["heading"]["of"] == "waypoint"
    assert d["first_second"]["floor_rate"] is not None and (tmp_path / "diagnostics.json").is_file()
    assert run_diagnostics(tmp_path, STAGES["S1"].env, 6) == json.loads((tmp_path / "diagnostics.json").read_text())
    assert run_diagnostics(tmp_path / "nothing", STAGES["S1"].env, 6) is None
