"""Only what reproduces a table or resumes an unfinished run is tracked (issue 30): a finished run's
intermediate checkpoints (``checkpoints/``) leave the tree once it ends (they stay in history);
``final/`` and ``best/`` keep what evaluates and what a curriculum starts from."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest

from mrsan.run_info import repository_root

ROOT = repository_root()


def tracked_checkpoint_folders() -> set[Path]:
    done = subprocess.run(["git", "ls-files", "results/runs"], cwd=ROOT, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    return {Path(f).parent.parent for f in done.stdout.split() if Path(f).parent.name == "checkpoints"}


def test_no_finished_run_keeps_its_intermediate_checkpoints_in_git():
    if not (ROOT / ".git").exists():
        pytest.skip("not a git checkout")
    finished = []
    for run in sorted(tracked_checkpoint_folders()):
        info = ROOT / run / "run.json"
        if info.is_file() and json.loads(info.read_text()).get("finished"):
            finished.append(str(run))
    assert not finished, (f"{len(finished)} finished run(s) still track checkpoints/ (git rm -r them; final/ and "
                          "best/ hold what evaluates): " + ", ".join(finished[:8]))
