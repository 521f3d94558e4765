"""The README's Table I is the one `make table1` writes, not a hand-edited copy of it."""

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
HEADER = "| Method | SR 90° 10&3 |"


def first_table(text: str, source: str) -> list[str]:
    """The rows of the first Markdown table whose header starts with HEADER."""
    lines = text.splitlines()
    starts = [k for k, line in enumerate(lines) if line.startswith(HEADER)]
    assert starts, f"{source}: no table starting with {HEADER!r}"
    rows = []
    for line in lines[starts[0]:]:
        if not line.startswith("|"):
            break
        rows.append(line)
    return rows


def test_first_table_reads_rows_until_the_first_non_table_line():
    text = f"intro\n{HEADER} x |\n|---|---|\n| ORCA | 1 |\n\n| other | 2 |\n"
    assert first_table(text, "t") == [f"{HEADER} x |", "|---|---|", "| ORCA | 1 |"]


def test_readme_table_matches_results_table1():
    readme = first_table((ROOT / "README.md").read_text(encoding="utf-8"), "README.md")
    table1 = first_table((ROOT / "results" / "table1.md").read_text(encoding="utf-8"),
                         "results/table1.md")
    assert readme == table1, (
        "README.md's Table I differs from results/table1.md (written by `make table1`); "
        "copy the table from results/table1.md into the README")
