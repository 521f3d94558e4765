"""Run provenance and safe writes: git hash, command line, atomic file replacement.

Every run folder (training or evaluation) records its resolved config, the git hash and
the command line; files are written to a temporary name and renamed, so an interrupted
run never leaves a half-written file over a good one.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any


def git_hash() -> str:
    """Commit of the source tree (with ``-dirty`` if it has uncommitted changes), or 'unknown'."""
    root = Path(__file__).resolve().parent.parent
    try:
        rev = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True,
                             timeout=5, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=root,
                               capture_output=True, text=True, timeout=5).stdout.strip()
        return rev + ("-dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def provenance() -> dict[str, Any]:
    return {"git": git_hash(), "command": " ".join([Path(sys.argv[0]).name] + sys.argv[1:]),
            "time": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "python": sys.version.split()[0]}


def atomic_write_text(path: str | Path, text: str) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    tmp.write_text(text)
    os.replace(tmp, path)
    return path


def atomic_write_json(path: str | Path, data: Any) -> Path:
    return atomic_write_text(path, json.dumps(data, indent=2, default=str) + "\n")
