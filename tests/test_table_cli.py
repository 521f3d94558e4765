"""`mrsan table` on real ORCA evaluations of custom configurations: columns named by their
config's `name:`, no paper grid for a custom-only table, the Markdown on stdout without
`--out`, and the shipped results/table1.* never overwritten unless asked."""

import json
from pathlib import Path

import pytest

from mrsan import cli
from mrsan.commands import table as table_cmd
from mrsan.run_info import repository_root

CONFIG = """name: {name}
env:
  num_robots: 2
  num_humans: {humans}
  fov_deg: 90.0
  time_limit: 5.0
"""


def _eval(tmp_path, name, humans, method="orca", folder=None):
    cfg = tmp_path / f"{folder or name}.yaml"
    cfg.write_text(CONFIG.format(name=name, humans=humans))
    out = tmp_path / "eval" / f"{method}_{folder or name}"
    assert cli.main(["eval", "--method", method, "--config", str(cfg), "--episodes", "2", "--out", str(out),
                     "--no-progress"]) == 0
    return out


@pytest.fixture(scope="module")
def evals(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("table_cli")
    return {"orca": _eval(tmp, "my_crowd", 4), "orca-full": _eval(tmp, "my_crowd", 4, "orca-full"),
            "other": _eval(tmp, "my_crowd", 3, folder="other_crowd")}  # another scenario, the same name


def test_custom_only_table_has_its_named_columns_and_prints_without_out(evals, tmp_path, monkeypatch, capsys):
    assert json.loads((evals["orca"] / "run.json").read_text())["config"].startswith("custom-")
    monkeypatch.chdir(tmp_path)
    assert cli.main(["table", str(evals["orca"]), str(evals["orca-full"])]) == 0
    out, err = capsys.readouterr()
    assert list(tmp_path.iterdir()) == []  # nothing written without --out
    assert out.startswith("# Table I") and "printed only; --out STEM writes" in err
    assert "| Method | SR my_crowd | F_SC my_crowd |" in out
    main = out.split("\n\n")[1].splitlines()  # the main table: only the rows that were evaluated
    assert [line.split(" |")[0] for line in main[2:]] == ["| ORCA", "| ORCA (full view)†"]
    assert "not trained yet" not in out and "not evaluated yet" not in out and "Raw metrics" in out
    suite = json.loads((evals["orca"] / "run.json").read_text())["config"]
    assert f"my_crowd: {suite} (90° FOV, 4 humans, 2 robots)" in out

    assert cli.main(["table", str(evals["orca"]), str(evals["other"]), "--out", str(tmp_path / "t.md")]) == 0
    out, err = capsys.readouterr()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["t.csv", "t.md", "t.tex"]  # the .md suffix dropped
    md = (tmp_path / "t.md").read_text()
    other = json.loads((evals["other"] / "run.json").read_text())["config"]
    assert f"SR my_crowd ({suite})" in md and f"SR my_crowd ({other})" in md  # never merged
    assert "2 different configurations are named 'my_crowd'" in err

    # --paper-grid: the paper's three columns, the custom one in the raw metrics only
    assert cli.main(["table", str(evals["orca"]), "--paper-grid"]) == 0
    out = capsys.readouterr().out
    assert "| ORCA | not evaluated yet / 25 |" in out
    assert "Configurations outside Table I (raw metrics only): my_crowd." in out


def test_the_shipped_table_is_never_overwritten_unless_asked(evals, tmp_path, monkeypatch, capsys):
    shipped = [repository_root() / "results" / f"table1{s}" for s in (".md", ".csv", ".tex")]
    before = [p.read_bytes() if p.exists() else None for p in shipped]
    monkeypatch.chdir(repository_root())
    for out in ("results/table1", str(repository_root() / "results" / "table1.csv"), "results/../results/table1"):
        assert cli.main(["table", str(evals["orca"]), "--out", out]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "would overwrite the shipped Table I" in err and "--overwrite-shipped" in err
        assert str(repository_root() / "results" / "table1.*") in err
    assert [p.read_bytes() if p.exists() else None for p in shipped] == before

    # asked explicitly (or `mrsan table1`): written; shown on a stand-in for the shipped table
    fake = tmp_path / "repo" / "results"
    fake.mkdir(parents=True)
    monkeypatch.setattr(table_cmd, "shipped_table_paths",
                        lambda: [fake / f"table1{s}" for s in (".md", ".csv", ".tex")])
    assert cli.main(["table", str(evals["orca"]), "--out", str(fake / "table1")]) == 2
    assert cli.main(["table", str(evals["orca"]), "--out", str(fake / "table1"), "--overwrite-shipped"]) == 0
    assert (fake / "table1.md").is_file()
    (fake / "table1.md").unlink()
    # `mrsan table1` calls `mrsan table ... --out results/table1 --paper-grid --overwrite-shipped`
    rc = cli.main(["table", str(evals["orca"]), "--out", str(fake / "table1"), "--paper-grid", "--overwrite-shipped"])
    assert rc == 0 and "| SAMARL | not trained yet / 93 |" in (fake / "table1.md").read_text()
    assert Path(shipped[0]).exists() and [p.read_bytes() if p.exists() else None for p in shipped] == before


def test_title_and_notes_head_the_table_and_the_v2_table_is_shipped_too(evals, tmp_path, monkeypatch, capsys):
    out = tmp_path / "t"
    assert cli.main(["table", str(evals["orca"]), "--out", str(out), "--title", "My table",
                     "--note", "First paragraph.", "--note", "Second one."]) == 0
    md = (tmp_path / "t.md").read_text()
    assert md.startswith("# My table\n\nFirst paragraph.\n\nSecond one.\n\n| Method |")
    tex = (tmp_path / "t.tex").read_text()
    assert "\\caption{My table}" in tex and "% First paragraph." in tex
    assert cli.main(["table", str(evals["orca"]), "--out", str(tmp_path / "plain")]) == 0
    assert (tmp_path / "plain.md").read_text().startswith("# Table I: success rate and MR-SAN social score\n\n| Method |")
    monkeypatch.chdir(repository_root())
    capsys.readouterr()
    assert cli.main(["table", str(evals["orca"]), "--out", "results/table1_v2"]) == 2
    assert "would overwrite the shipped Table I" in capsys.readouterr().err
