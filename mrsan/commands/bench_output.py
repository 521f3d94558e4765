"""Where a benchmark writes its results: ``--out`` alone is the repository's
``results/bench/<what>.json`` (found from the package, not the current directory), ``--out PATH``
is PATH. Used by the ``mrsan bench`` command, which hands each benchmark its resolved path."""

from __future__ import annotations

from pathlib import Path

from mrsan.run_info import repository_root

#: ``--out`` given without a path
DEFAULT_OUT = "<repository results/bench>"


def resolve_out(out: str | None, what: str) -> Path | None:
    if out is None:
        return None
    path = repository_root() / "results" / "bench" / f"{what}.json" if out == DEFAULT_OUT else Path(out)
    if path.is_dir():  # refused before the benchmark runs, not after half an hour of training
        raise ValueError(f"--out {out}: is a folder; give the path of a .json file to write, or --out alone "
                         f"for the repository's results/bench/{what}.json (learn: --runs names the runs' folder)")
    return path
