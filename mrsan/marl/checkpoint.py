"""Deployable policy checkpoints: the trained policy alone plus a metadata file.

``export_policy(model, path, meta)`` writes ``path`` (SB3 ``policy.save``: weights and
constructor arguments, no optimizer, no rollout data — small enough to ship) and
``path.with_suffix('.json')`` (method, env config, training budget, git hash).
``load_policy_checkpoint(path)`` reads both back and checks them; a run folder, its
``final/`` folder or a ``.zip`` path are all accepted.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from mrsan.run_info import write_json

POLICY_FILE = "policy.zip"


def export_policy(policy, path: str | Path, meta: dict[str, Any]) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.tmp.zip")
    policy.save(str(tmp))
    tmp.replace(path)
    write_json(path.with_suffix(".json"), meta)
    return path


def resolve_checkpoint(path: str | Path) -> Path:
    p = Path(path)
    for candidate in (p, p / "final" / POLICY_FILE, p / POLICY_FILE):
        if candidate.is_file():
            return candidate
    raise FileNotFoundError(f"no policy checkpoint at {str(path)!r}; give a run folder, its final/ folder "
                            f"or a {POLICY_FILE}-style .zip written by mrsan train")


def load_policy_checkpoint(path: str | Path):
    """-> (MAPPOPolicy on CPU in eval mode, metadata dict)."""
    from mrsan.marl.policies import MAPPOPolicy

    file = resolve_checkpoint(path)
    meta_file = file.with_suffix(".json")
    if not meta_file.is_file():
        raise ValueError(f"checkpoint {file} has no metadata file {meta_file.name}; it was not written by mrsan train")
    meta = json.loads(meta_file.read_text())
    try:
        policy = MAPPOPolicy.load(str(file), device="cpu")
    except Exception as err:  # a zip that is not an SB3 policy, or a different class
        raise ValueError(f"checkpoint {file} is not a mrsan policy ({type(err).__name__}: {err})") from None
    policy.set_training_mode(False)
    return policy, meta
