"""The documentation's tables are the ones the commands write, not hand-edited copies of them:
Table I in README.md and docs/results.md (`make table1` → results/table1.md, then
results/table1_v2.md where a page shows Table I v2 too), and the per-run
tables of the two sweeps in docs/results.md (`mrsan sweep … --status` →
results/runs/{table1,cadrl}/runs.md); and the README links every docs page."""

import re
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


def _check_table1(*page: str):
    shown = tables(_read(*page), TABLE1_HEADER)
    table1 = tables(_read("results", "table1.md"), TABLE1_HEADER)
    name = "/".join(page)
    assert len(table1) == 1 and shown[:1] == table1, (
        f"{name}'s Table I differs from results/table1.md (written by `make table1`); "
        f"copy the table from results/table1.md into {name}")
    # a second one, where the page shows it, is Table I v2
    v2 = tables(_read("results", "table1_v2.md"), TABLE1_HEADER)
    assert len(shown) <= 2 and shown[1:] in ([], v2), (
        f"{name}'s second Table I differs from results/table1_v2.md (written by `make table1`); "
        f"copy the table from results/table1_v2.md into {name}")


def test_readme_table1_matches_results_table1():
    _check_table1("README.md")


def test_docs_results_table1_matches_results_table1():
    _check_table1("docs", "results.md")


def test_docs_results_run_tables_match_the_sweeps_runs_md():
    shown = tables(_read("docs", "results.md"), RUNS_HEADER)
    sweeps = []
    for name in ("table1", "cadrl"):
        found = tables(_read("results", "runs", name, "runs.md"), RUNS_HEADER)
        assert found, f"results/runs/{name}/runs.md has no table starting with {RUNS_HEADER!r}"
        sweeps.append(found[0])
    assert shown == sweeps, (
        "docs/results.md's per-run tables differ from results/runs/table1/runs.md and "
        "results/runs/cadrl/runs.md (written by `mrsan sweep … --status`); copy them into docs/results.md")


def test_readme_links_every_docs_page_and_every_relative_link_resolves():
    readme = _read("README.md")
    pages = [Path("README.md")] + sorted(p.relative_to(ROOT) for p in ROOT.joinpath("docs").glob("*.md"))
    for page in pages[1:]:
        assert f"]({page.as_posix()})" in readme, f"README.md does not link {page.as_posix()}"
    for page in pages:
        for target in re.findall(r"\]\(([^)\s]+)\)", _read(*page.parts)):
            path = target.split("#")[0]
            if path and "://" not in target:
                assert ROOT.joinpath(page.parent, path).exists(), f"{page.as_posix()} links {target}, which does not exist"
