"""Table I builder: our numbers beside the paper's, 'not trained yet' for missing methods."""

import csv
import io
import json

import pytest

from mrsan.eval.table import build_table, table_csv, table_latex, table_markdown, write_table


def fake_eval(folder, method, config, sr, sc, learned=False, budget=None, seed=None, checkpoint="ck.zip"):
    folder.mkdir(parents=True)
    metric = {"value": sr, "ci_low": sr - 0.02, "ci_high": sr + 0.02, "unit": "fraction", "over": "episodes"}
    summary = {"episodes": 500, "num_robots": 3, "outcomes": {"success": int(500 * sr)},
               "metrics": {"success_rate": metric, "collision_human_rate": metric, "nav_time":
                           {"value": 12.0, "ci_low": 11.0, "ci_high": 13.0, "unit": "s", "over": "x"}},
               "social_score": {"label": "F_SC (reconstruction)", "value": sc, "ci_low": sc - 1, "ci_high": sc + 1}}
    run = {"method": method, "config": config, "checkpoint": checkpoint if learned else None,
           "training_budget": budget}
    if seed is not None:
        run["training_seed"] = seed
    (folder / "summary.json").write_text(json.dumps(summary))
    (folder / "run.json").write_text(json.dumps(run))
    return folder


def test_missing_methods_say_not_trained_yet(tmp_path):
    dirs = [fake_eval(tmp_path / "a", "orca", "fov90_h10_r3", 0.032, -40.5),
            fake_eval(tmp_path / "b", "orca-full", "fov90_h10_r3", 0.30, 12.25),
            fake_eval(tmp_path / "c", "samarl", "fov360_h10_r5", 0.90, 80.0, learned=True,
                      budget={"env_steps": 10_000_000}, checkpoint=str(tmp_path / "ck.zip"))]
    (tmp_path / "ck.zip").write_bytes(b"")  # the policy; its metadata records the training wall time
    (tmp_path / "ck.json").write_text(json.dumps({"wall_s": 5400.0}))
    t = build_table(dirs, paper_grid=True)  # the paper's full grid (`mrsan table1`, `mrsan table --paper-grid`)
    md = table_markdown(t)
    # ours beside the paper's
    assert "| ORCA | 3.2 / 25 | not evaluated yet / 21 | not evaluated yet / 23 | -40.5 / 13 |" in md
    assert "ORCA (full view)†" in md and "30.0 / —" in md
    for label in ("CADRL", "SAMARL-PPO", "SAMARL-SRNN"):
        row = next(line for line in md.splitlines() if line.startswith(f"| {label} |"))
        assert row.count("not trained yet") == 6
    samarl = next(line for line in md.splitlines() if line.startswith("| SAMARL |"))
    assert "90.0 / 95" in samarl and "80.0 / 91" in samarl and "not trained yet / 93" in samarl
    assert "they took): fov360_h10_r5: 1e+07 env steps in 90 min." in md
    assert "Training budget, CADRL (env steps" in md and "they took): not trained yet" in md
    rows = list(csv.DictReader(io.StringIO(table_csv(t))))
    by = {(r["method"], r["config"]): r for r in rows}
    assert by[("cadrl", "fov90_h10_r5")]["status"] == "not trained yet"
    assert by[("cadrl", "fov90_h10_r5")]["success_rate"] == ""
    assert float(by[("orca", "fov90_h10_r3")]["success_rate"]) == pytest.approx(3.2)
    assert int(by[("orca", "fov90_h10_r3")]["paper_success_rate"]) == 25
    tex = table_latex(t)
    assert "\\textit{not trained yet} (55)" in tex and "3.2 (25)" in tex
    paths = write_table(t, tmp_path / "out" / "table1")
    assert [p.name for p in paths] == ["table1.md", "table1.csv", "table1.tex"]


def test_default_columns_are_the_evaluated_ones_with_the_papers_rows(tmp_path):
    dirs = [fake_eval(tmp_path / "a", "orca", "fov90_h10_r3", 0.032, -40.5),
            fake_eval(tmp_path / "c", "samarl", "fov360_h10_r5", 0.90, 80.0, learned=True, seed=0)]
    t = build_table(dirs)
    assert t.main_configs() == ["fov90_h10_r3", "fov360_h10_r5"]  # 90° 10&5 was not evaluated: no column
    md = table_markdown(t)
    assert md.splitlines()[2] == ("| Method | SR 90° 10&3 | SR 360° 10&5 | F_SC 90° 10&3 | F_SC 360° 10&5 |")
    assert "| ORCA | 3.2 / 25 | not evaluated yet / 23 | -40.5 / 13 | not evaluated yet / 10 |" in md
    assert "| SAMARL-PPO | not trained yet / 72 | not trained yet / 72 |" in md  # the paper's rows stay
    rows = list(csv.DictReader(io.StringIO(table_csv(t))))
    assert {r["config"] for r in rows} == {"fov90_h10_r3", "fov360_h10_r5"} and len(rows) == 14
    assert "\\begin{tabular}{cccccc}" in table_latex(t)  # two columns per metric, not three


def _custom_eval(folder, method, name, num_humans, sr, suite="custom-aaaa0001", experiment=True):
    folder = fake_eval(folder, method, suite, sr, 10.0)
    run = json.loads((folder / "run.json").read_text())
    run["env"] = {"fov_deg": 90.0, "num_humans": num_humans, "num_robots": 2}
    if experiment:
        run["experiment"] = name
    (folder / "run.json").write_text(json.dumps(run))
    return folder


def test_custom_configurations_are_columns_named_by_their_name(tmp_path):
    a = _custom_eval(tmp_path / "a", "orca", "my_crowd", 4, 0.5)
    b = _custom_eval(tmp_path / "b", "orca-full", "my_crowd", 4, 0.7)
    t = build_table([a, b])
    assert t.main_configs() == ["my_crowd"] and t.main_methods() == ["orca", "orca-full"] and not t.warnings
    md = table_markdown(t)
    assert md.splitlines()[2] == "| Method | SR my_crowd | F_SC my_crowd |"
    assert "| ORCA | 50.0 / — | 10.0 / — |" in md and "not trained yet" not in md and "not evaluated" not in md
    assert "my_crowd: custom-aaaa0001 (90° FOV, 4 humans, 2 robots)" in md
    assert "| ORCA | my_crowd | — | 500 |" in md  # raw metrics under the same name
    rows = list(csv.DictReader(io.StringIO(table_csv(t))))
    assert [(r["method"], r["config"], r["status"]) for r in rows] == [("orca", "my_crowd", "evaluated"),
                                                                      ("orca-full", "my_crowd", "evaluated")]
    tex = table_latex(t)
    assert "\\begin{tabular}{cccc}" in tex and "& my\\_crowd & & my\\_crowd \\\\" in tex
    # no name recorded: the hash label
    c = _custom_eval(tmp_path / "c", "orca", "", 4, 0.5, suite="custom-cccc0003", experiment=False)
    assert build_table([c]).main_configs() == ["custom-cccc0003"]


def test_two_configurations_of_one_name_never_merge(tmp_path):
    a = _custom_eval(tmp_path / "a", "orca", "my_crowd", 4, 0.5, suite="custom-aaaa0001")
    b = _custom_eval(tmp_path / "b", "orca", "my_crowd", 3, 0.9, suite="custom-bbbb0002")
    c = _custom_eval(tmp_path / "c", "orca", "fov90_h10_r3", 6, 0.1, suite="custom-cccc0003")  # a Table I name
    t = build_table([a, b, c])
    assert t.main_configs() == ["fov90_h10_r3 (custom-cccc0003)", "my_crowd (custom-aaaa0001)",
                                "my_crowd (custom-bbbb0002)"]
    assert [e.folder for e in t.seeds("orca", "my_crowd (custom-bbbb0002)")] == [str(b)]
    assert t.warnings == ["configuration custom-cccc0003 is named 'fov90_h10_r3', the name of another "
                          "configuration: column 'fov90_h10_r3 (custom-cccc0003)'",
                          "2 different configurations are named 'my_crowd': columns 'my_crowd (custom-aaaa0001)', "
                          "'my_crowd (custom-bbbb0002)'"]
    # one scenario evaluated from files of two names: one column (the same test cases), both names
    d = _custom_eval(tmp_path / "d", "orca-full", "crowd_b", 4, 0.6, suite="custom-aaaa0001")
    t = build_table([a, d])
    assert t.main_configs() == ["crowd_b = my_crowd"] and len(t.entries) == 2 and not t.warnings


# The paper's Table I (samarl.tex), written out independently of mrsan/eval/table.py:
# success rate and social score per column (90° 10&3, 90° 10&5, 360° 10&5).
PAPER = {"ORCA": ((25, 21, 23), (13, 8, 10)), "CADRL": ((55, 54, 63), (37, 31, 33)),
         "SAMARL-PPO": ((72, 71, 72), (68, 65, 67)), "SAMARL-SRNN": ((81, 82, 87), (82, 75, 79)),
         "SAMARL": ((93, 89, 95), (94, 85, 91))}


def test_every_paper_number_sits_in_its_row_and_column():
    md = table_markdown(build_table([]))
    for label, (sr, sc) in PAPER.items():
        row = next(line for line in md.splitlines() if line.startswith(f"| {label} |"))
        cells = [c.strip() for c in row.strip("|").split("|")][1:]
        assert [c.rsplit("/ ", 1)[1] for c in cells] == [str(v) for v in (*sr, *sc)], label


def test_bad_folder_is_a_clear_error(tmp_path):
    with pytest.raises(FileNotFoundError, match="mrsan eval --out"):
        build_table([tmp_path])


def test_seeds_of_a_cell_give_mean_and_student_t_ci(tmp_path):
    # three seeds: 60, 70, 80 % -> mean 70, sd 10, half-width t(2)=4.303 * 10 / sqrt(3) = 24.84
    dirs = [fake_eval(tmp_path / f"s{k}", "samarl", "fov90_h10_r3", sr, 50.0 + k, learned=True, seed=k)
            for k, sr in ((2, 0.8), (0, 0.6), (1, 0.7))]
    dirs.append(fake_eval(tmp_path / "one", "samarl-ppo", "fov90_h10_r3", 0.5, 40.0, learned=True, seed=0))
    t = build_table(dirs)
    assert [e.seed for e in t.seeds("samarl", "fov90_h10_r3")] == [0, 1, 2] and not t.warnings
    md = table_markdown(t)
    samarl = next(line for line in md.splitlines() if line.startswith("| SAMARL |"))
    assert "| 70.0 ± 24.8 (3) / 93 |" in samarl and "| 51.0 ± 2.5 (3) / 94 |" in samarl
    ppo = next(line for line in md.splitlines() if line.startswith("| SAMARL-PPO |"))
    assert "| 50.0 / 72 |" in ppo  # one seed: its value, no CI over seeds
    raw = [line for line in md.splitlines() if line.startswith("| SAMARL | fov90_h10_r3 |")]
    assert [line.split(" | ")[2] for line in raw] == ["0", "1", "2"]  # one raw row per seed, in seed order
    rows = [r for r in csv.DictReader(io.StringIO(table_csv(t))) if r["method"] == "samarl" and r["status"] == "evaluated"]
    assert [r["training_seed"] for r in rows] == ["0", "1", "2"] and {r["seeds"] for r in rows} == {"3"}
    assert float(rows[0]["success_rate_seed_mean"]) == pytest.approx(70.0)
    assert float(rows[0]["success_rate_seed_ci_low"]) == pytest.approx(70.0 - 4.303 * 10 / 3 ** 0.5, abs=1e-3)
    assert "70.0 $\\pm$ 24.8 (3) (93)" in table_latex(t)


def test_the_same_seed_twice_keeps_the_later_folder_and_warns(tmp_path):
    a = fake_eval(tmp_path / "a", "samarl", "fov90_h10_r3", 0.6, 50.0, learned=True, seed=0)
    b = fake_eval(tmp_path / "b", "samarl", "fov90_h10_r3", 0.7, 55.0, learned=True, seed=0)
    t = build_table([a, b])
    assert [e.folder for e in t.seeds("samarl", "fov90_h10_r3")] == [str(b)]
    assert t.warnings == [f"samarl on fov90_h10_r3: {b} replaces {a}"]
    assert "| 70.0 / 93 |" in table_markdown(t)


def test_difference_of_means_by_hand():
    from mrsan.eval.stats import mean_diff_ci

    # a: 60, 70, 80 (variance of the mean 100/3), b: 50, 50, 50 (none); dof = 2, t = 4.303
    d = mean_diff_ci([60, 70, 80], [50, 50, 50])
    assert d["diff"] == pytest.approx(-20.0) and d["dof"] == 2 and d["test"] == "welch"
    assert d["ci_high"] == pytest.approx(-20.0 + 4.303 * (100 / 3) ** 0.5, abs=1e-3)
    # unequal n and spreads: va = 1/3, vb = 12.5/2 -> dof = (6.5833)^2 / ((1/3)^2/2 + 6.25^2/1) = 1.11 -> 1
    d = mean_diff_ci([0, 1, 2], [0, 5])
    assert d["dof"] == 1 and d["ci_low"] == pytest.approx(1.5 - 12.706 * (1 / 3 + 6.25) ** 0.5, abs=1e-3)
    # n 4 and 8, per-seed variances 100/3 and 200/7: dof = (8.33 + 3.57)^2 / (8.33^2/3 + 3.57^2/7) = 5.67 -> 5
    assert mean_diff_ci([0, 10] * 2, [0, 10] * 4)["dof"] == 5
    # the same spread on both sides: dof is exactly 4, even where the float sum falls a hair below
    assert mean_diff_ci([91.3, 96.7, 47.7], [127.8, 133.2, 84.2])["dof"] == 4
    # a fixed value (a deterministic baseline) against seeds: the CI of the seeds' mean, t(2) * 2 / sqrt(3)
    d = mean_diff_ci([5.0], [60, 62, 64], fixed_a=True)
    assert d["test"] == "fixed" and d["diff"] == pytest.approx(57.0)
    assert d["ci_high"] == pytest.approx(57.0 + 4.303 * 2 / 3 ** 0.5, abs=1e-3)
    # one training seed is one draw: it gets the other side's spread, t(2) * 2 * sqrt(1/3 + 1)
    d = mean_diff_ci([64, 62, 60], [5.0])
    assert d["test"] == "one seed" and d["diff"] == pytest.approx(-57.0)
    assert d["ci_low"] == pytest.approx(-57.0 - 4.303 * 2 * (4 / 3) ** 0.5, abs=1e-3)
    # no side varies: a point, flagged
    assert mean_diff_ci([50, 50], [60, 60])["spread"] is False
    assert mean_diff_ci([1.0], [2.0]) is None and mean_diff_ci([], [1.0, 2.0]) is None  # nothing to compare


def _ordering(md: str, metric: str = "SR") -> list[str]:
    section = md.split("## The paper's ordering", 1)[1].split("## Raw metrics", 1)[0]
    return [line for line in section.splitlines() if line.startswith(f"| {metric} |")]


def test_ordering_section_says_holds_reversed_or_not_separated(tmp_path):
    dirs = []
    for k, (ppo, srnn, sam) in enumerate(((0.50, 0.60, 0.80), (0.52, 0.70, 0.82), (0.54, 0.50, 0.84))):
        dirs += [fake_eval(tmp_path / f"p{k}", "samarl-ppo", "fov90_h10_r3", ppo, 40.0, learned=True, seed=k),
                 fake_eval(tmp_path / f"r{k}", "samarl-srnn", "fov90_h10_r3", srnn, 40.0, learned=True, seed=k),
                 fake_eval(tmp_path / f"s{k}", "samarl", "fov90_h10_r3", sam, 40.0 + 2 * k, learned=True, seed=k)]
    dirs += [fake_eval(tmp_path / "c", "cadrl", "fov90_h10_r3", 0.3, 30.0, learned=True, seed=0),
             fake_eval(tmp_path / "o", "orca", "fov90_h10_r3", 0.1, 20.0)]
    for k, (ppo, sam) in enumerate(((0.90, 0.50), (0.91, 0.51), (0.92, 0.52))):  # the paper's order upside down
        dirs += [fake_eval(tmp_path / f"p360_{k}", "samarl-ppo", "fov360_h10_r5", ppo, 40.0, learned=True, seed=k),
                 fake_eval(tmp_path / f"s360_{k}", "samarl", "fov360_h10_r5", sam, 40.0, learned=True, seed=k)]
    dirs.append(fake_eval(tmp_path / "r360", "samarl-srnn", "fov360_h10_r5", 0.7, 40.0, learned=True, seed=0))
    md = table_markdown(build_table(dirs))
    rows = _ordering(md)
    # SAMARL 80/82/84 against SAMARL-PPO 50/52/54: +30.0, spread 2 each -> t(4) = 2.776 * sqrt(8/3)
    assert "| SR | 90° 10&3 | SAMARL-PPO < SAMARL | +30.0 | [+25.5, +34.5] | 3 / 3 | holds |" in rows
    ppo_srnn = next(line for line in rows if "| 90° 10&3 | SAMARL-PPO < SAMARL-SRNN |" in line)
    assert "| +8.0 | " in ppo_srnn and ppo_srnn.endswith("| 3 / 3 | not separated |")  # SRNN 60/70/50
    # ORCA is not trained: its 10 % is fixed against SAMARL-PPO's three seeds, t(2) * 2 / sqrt(3)
    assert "| SR | 90° 10&3 | ORCA < SAMARL-PPO | +42.0 | [+37.0, +47.0] | 1 / 3 | holds |" in rows
    # CADRL's one training seed is one draw: SAMARL-PPO's spread, t(2) * 2 * sqrt(4/3)
    assert "| SR | 90° 10&3 | CADRL < SAMARL-PPO | +22.0 | [+12.1, +31.9] | 1 / 3 | holds |" in rows
    assert not any("ORCA < CADRL" in line for line in rows)  # one value each: nothing to test
    # SAMARL 50/51/52 against SAMARL-PPO 90/91/92 at 360°: -40.0, CI below 0
    assert "| SR | 360° 10&5 | SAMARL-PPO < SAMARL | -40.0 | [-42.3, -37.7] | 3 / 3 | reversed |" in rows
    # SRNN's one 360° seed against the others' three, both ways: t(2) * 1 * sqrt(4/3)
    assert "| SR | 360° 10&5 | SAMARL-PPO < SAMARL-SRNN | -21.0 | [-26.0, -16.0] | 3 / 1 | reversed |" in rows
    # 9 pairs at 90° 10&3 (five methods, less ORCA-CADRL), 3 at 360°, none at 90° 10&5
    assert len(rows) == 12 and not any("90° 10&5" in line for line in rows)
    # the social score is compared on its own numbers: SAMARL 40/42/44 against SAMARL-PPO's 40 everywhere
    fsc = _ordering(md, "F_SC")
    assert len(fsc) == 12
    assert "| F_SC | 90° 10&3 | SAMARL-PPO < SAMARL | +2.0 | [-3.0, +7.0] | 3 / 3 | not separated |" in fsc
    assert "| F_SC | 360° 10&5 | SAMARL-PPO < SAMARL | +0.0 | [+0.0, +0.0] | 3 / 3 | no spread |" in fsc
    assert "## The paper's ordering" not in table_markdown(build_table(dirs[:1]))


def test_ordering_section_skips_missing_values_and_columns_outside_table1(tmp_path):
    dirs = {(m, c, k): fake_eval(tmp_path / f"{m}_{c}_{k}", m, c, (0.7 if m == "samarl" else 0.5) + 0.01 * k,
                                 40.0, learned=True, seed=k)
            for m in ("samarl-ppo", "samarl") for c in ("fov90_h10_r3", "fov360_h5_r1") for k in range(3)}
    # SAMARL's seed 0 on 90° 10&3 has no social score: it is left out of the F_SC comparison only
    path = dirs[("samarl", "fov90_h10_r3", 0)] / "summary.json"
    data = json.loads(path.read_text())
    data["social_score"]["value"] = None
    path.write_text(json.dumps(data))
    md = table_markdown(build_table(list(dirs.values()), only_present=True))  # a sweep's table
    # fov360_h5_r1 (a curriculum stage, no Table I column) is not compared; +20.0 with spread 1 each
    assert _ordering(md) == ["| SR | 90° 10&3 | SAMARL-PPO < SAMARL | +20.0 | [+17.7, +22.3] | 3 / 3 | holds |"]
    assert _ordering(md, "F_SC") == ["| F_SC | 90° 10&3 | SAMARL-PPO < SAMARL | +0.0 | [+0.0, +0.0] | 3 / 2 | no spread |"]


def test_the_hand_written_reference_row_is_marked_and_explained(tmp_path):
    dirs = [fake_eval(tmp_path / "a", "orca", "fov90_h10_r3", 0.0, -25.0),
            fake_eval(tmp_path / "b", "scripted", "fov90_h10_r3", 0.854, 60.0)]
    md = table_markdown(build_table(dirs, paper_grid=True))
    row = next(line for line in md.splitlines() if line.startswith("| Hand-written (FOV)‡ |"))
    assert "85.4 / —" in row and row.count("not evaluated yet") == 4
    assert "‡ hand-designed reference row (`baselines/scripted.py`" in md
    assert "$^\\ddagger$" in table_latex(build_table(dirs, paper_grid=True))
    # a table without such a row carries no such footnote
    assert "‡" not in table_markdown(build_table(dirs[:1], paper_grid=False))
