"""Run provenance and safe writes: git hash, command line, atomic file replacement.

Every run folder (training or evaluation) records its resolved config, the git hash and
the command line; files are written to a temporary name and renamed, so an interrupted
run never leaves a half-written file over a good one.
"""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any


#: the folder holding the ``mrsan`` package (the checkout, for an editable install)
PACKAGE_ROOT = Path(__file__).resolve().parent.parent


def repository_root() -> Path:
    """The checkout this package runs from (an editable install), else the current directory."""
    root = PACKAGE_ROOT
    return root if (root / "pyproject.toml").is_file() and (root / "configs").is_dir() else Path.cwd()


def file_sha256(path: str | Path) -> str:
    h = hashlib.sha256()
    with Path(path).open("rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


#: the sources that decide an evaluation's numbers: everything ``mrsan eval`` runs, common to
#: every method (simulator, env, evaluation harness, configs) ...
RESULT_CODE_COMMON = ("mrsan/__init__.py", "mrsan/sim/", "mrsan/env/", "mrsan/experiment.py",
                      "mrsan/typed_config.py", "mrsan/run_info.py", "mrsan/stored_paths.py", "mrsan/numba_cache.py",
                      "mrsan/eval/__init__.py",
                      "mrsan/eval/budget.py", "mrsan/eval/metrics.py", "mrsan/eval/policy.py",
                      "mrsan/eval/registry.py", "mrsan/eval/runner.py", "mrsan/eval/suites.py")
#: ... and per kind of method (ORCA rows, CADRL rows, learned rows)
RESULT_CODE_BY_KIND = {
    "orca": ("baselines/__init__.py", "baselines/orca.py"),
    "cadrl": ("baselines/__init__.py", "baselines/cadrl.py"),
    "scripted": ("baselines/__init__.py", "baselines/scripted.py", "mrsan/eval/behaviour.py"),
    "learned": ("mrsan/eval/learned.py", "mrsan/marl/__init__.py", "mrsan/marl/checkpoint.py",
                "mrsan/marl/policies.py", "mrsan/models/"),
}
#: all of it. The CLI entry points, training, benchmarks, sweeps, plots and tables are not in
#: it, so changing them keeps cached evaluations valid. tests/test_table1_cmd.py checks that
#: every module an evaluation of each kind imports is listed for that kind (or is an entry point).
RESULT_CODE = RESULT_CODE_COMMON + tuple(sorted({f for files in RESULT_CODE_BY_KIND.values() for f in files}))
#: entry points an evaluation passes through that are not hashed (argument parsing, printing)
ENTRY_POINTS = ("mrsan/cli.py", "mrsan/commands/")


def result_code(kind: str | None = None) -> tuple[str, ...]:
    """The source prefixes behind one kind of method's results (None: every kind's)."""
    if kind is None:
        return RESULT_CODE
    if kind not in RESULT_CODE_BY_KIND:
        raise ValueError(f"kind {kind!r} is not known; choose one of {sorted(RESULT_CODE_BY_KIND)}")
    return RESULT_CODE_COMMON + RESULT_CODE_BY_KIND[kind]


def code_version(kind: str | None = None) -> str:
    """Hash of the Python sources that decide one kind of method's results (:func:`result_code`).

    Unlike the git hash it ignores docs, configs, result files and every other module, so a
    commit that only touches those keeps cached evaluations valid, and a change to CADRL's
    code leaves the ORCA and learned rows' caches alone.
    """
    root = PACKAGE_ROOT
    prefixes = result_code(kind)
    h = hashlib.sha256()
    for pkg in ("mrsan", "baselines"):
        for f in sorted((root / pkg).rglob("*.py")):
            rel = f.relative_to(root).as_posix()
            if not rel.startswith(prefixes):
                continue
            h.update(rel.encode())
            h.update(f.read_bytes())
    return h.hexdigest()[:16]


def git_info() -> dict[str, Any]:
    """Commit hash and dirty flag of the checkout this package runs from (None if not a repo)."""
    root = PACKAGE_ROOT

    def git(*args: str) -> str | None:
        try:
            out = subprocess.run(["git", *args], cwd=root, capture_output=True, text=True, timeout=10)
        except (OSError, subprocess.SubprocessError):
            return None
        return out.stdout.strip() if out.returncode == 0 else None

    commit = git("rev-parse", "HEAD")
    status = git("status", "--porcelain", "--untracked-files=no")
    return {"commit": commit, "dirty": bool(status) if status is not None else None}


def git_hash() -> str:
    """``git_info`` as one string: the commit, ``-dirty`` if changed, or 'unknown'."""
    info = git_info()
    if not info["commit"]:
        return "unknown"
    return info["commit"] + ("-dirty" if info["dirty"] else "")


def provenance() -> dict[str, Any]:
    return {"git": git_hash(), "command": " ".join([Path(sys.argv[0]).name] + sys.argv[1:]),
            "time": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "python": sys.version.split()[0]}


def write_atomic(path: str | Path, data: str | bytes) -> Path:
    """Write ``data`` to ``path`` via a temporary file in the same folder, fsync and rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    mode = "wb" if isinstance(data, bytes) else "w"
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, mode) as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o644)  # mkstemp makes 0600; results are meant to be read by anyone
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
    return path


def write_json(path: str | Path, data: Any) -> Path:
    return write_atomic(path, json.dumps(data, indent=2, default=str) + "\n")
