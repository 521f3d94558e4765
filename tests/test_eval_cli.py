"""`mrsan eval`, `mrsan table` and `mrsan plot trajectories` end to end on a tiny config."""

import json

import pandas as pd

from mrsan import cli

CONFIG = """name: tiny
method: orca
env:
  num_robots: 2
  num_humans: 4
  fov_deg: 360.0
  time_limit: 6.0
eval:
  episodes: 3
"""


def test_eval_table_plot_end_to_end(tmp_path, capsys):
    cfg = tmp_path / "tiny.yaml"
    cfg.write_text(CONFIG)
    out = tmp_path / "ev"
    rc = cli.main(["eval", "--config", str(cfg), "--episodes", "4", "--out", str(out), "--no-progress"])
    assert rc == 0
    df = pd.read_csv(out / "episodes.csv")
    assert len(df) == 4 and set(df["method"]) == {"orca"}
    summary = json.loads((out / "summary.json").read_text())
    assert summary["episodes"] == 4 and summary["social_score"]["label"] == "F_SC (reconstruction)"
    run = json.loads((out / "run.json").read_text())
    assert run["method"] == "orca" and run["resolved_env"]["action_mode"] == "direct"
    assert run["suite"]["episodes"] == 4 and run["wall_time_s"] > 0 and "git" in run
    assert (out / "summary.md").read_text().startswith("# ORCA on custom-")
    assert not list(out.glob(".*tmp"))  # no temporary files left
    # second method, then the table
    out2 = tmp_path / "ev2"
    assert cli.main(["eval", "--method", "orca-full", "--config", str(cfg), "--episodes", "2",
                     "--out", str(out2), "--no-progress"]) == 0
    assert json.loads((out2 / "run.json").read_text())["resolved_env"]["perception"] == "full"
    stem = tmp_path / "t" / "table1"
    assert cli.main(["table", str(out), str(out2), "--out", str(stem)]) == 0
    md = (tmp_path / "t" / "table1.md").read_text()
    # a custom configuration is its own column, named by its name:, with the rows it has
    assert "| Method | SR tiny | F_SC tiny |" in md and "not trained yet" not in md
    # figure + gif of one case under two methods
    fig = tmp_path / "fig.png"
    assert cli.main(["plot", "trajectories", "--case", "test:1", "--config", str(cfg),
                     "--methods", "orca,orca-full", "--out", str(fig), "--gif"]) == 0
    assert fig.stat().st_size > 1000 and fig.with_suffix(".gif").stat().st_size > 1000


def test_cli_errors_are_one_line(tmp_path, capsys):
    cfg = tmp_path / "tiny.yaml"
    cfg.write_text(CONFIG)
    assert cli.main(["eval", "--method", "nope", "--config", str(cfg), "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("mrsan: error: unknown method 'nope'") and err.count("\n") == 1
    assert cli.main(["plot", "trajectories", "--case", "bad", "--config", str(cfg), "--methods", "orca",
                     "--out", str(tmp_path / "f.png")]) == 2
