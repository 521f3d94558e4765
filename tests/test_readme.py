"""The README's tables are the ones the commands write, not hand-edited copies of them:
Table I (`make table1` → results/table1.md) and the per-run tables of the two sweeps
(`mrsan sweep … --status` → results/runs/{table1,cadrl}/runs.md)."""

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TABLE1_HEADER = "| Method | SR 90° 10&3 |"
RUNS_HEADER = "| method | config | seed 0 |"


def tables(text: str, header: str) -> list[list[str]]:
    """Every Markdown table whose header line starts with ``header``, as lists of rows."""
    lines = text.splitlines()
    found = []
    for start in (k for k, line in enumerate(lines) if line.startswith(header)):
        rows = []
        for line in lines[start:]:
            if not line.startswith("|"):
                break
            rows.append(line)
        found.append(rows)
    return found


def _read(*parts: str) -> str:
    return ROOT.joinpath(*parts).read_text(encoding="utf-8")


def test_tables_reads_rows_until_the_first_non_table_line():
    text = f"intro\n{RUNS_HEADER} x |\n|---|---|\n| a | 1 |\n\n| other | 2 |\n{RUNS_HEADER} y |\n"
    assert tables(text, RUNS_HEADER) == [[f"{RUNS_HEADER} x |", "|---|---|", "| a | 1 |"], [f"{RUNS_HEADER} y |"]]
    assert tables(text, TABLE1_HEADER) == []


def test_readme_table1_matches_results_table1():
    readme = tables(_read("README.md"), TABLE1_HEADER)
    table1 = tables(_read("results", "table1.md"), TABLE1_HEADER)
    assert len(table1) == 1 and readme[:1] == table1, (
        "README.md's Table I differs from results/table1.md (written by `make table1`); "
        "copy the table from results/table1.md into the README")


def test_readme_run_tables_match_the_sweeps_runs_md():
    readme = tables(_read("README.md"), RUNS_HEADER)
    sweeps = []
    for name in ("table1", "cadrl"):
        found = tables(_read("results", "runs", name, "runs.md"), RUNS_HEADER)
        assert found, f"results/runs/{name}/runs.md has no table starting with {RUNS_HEADER!r}"
        sweeps.append(found[0])
    assert readme == sweeps, (
        "README.md's per-run tables differ from results/runs/table1/runs.md and results/runs/cadrl/runs.md "
        "(written by `mrsan sweep … --status`); copy them into the README")
