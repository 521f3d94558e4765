"""Deployable policy checkpoints: the trained policy alone plus a metadata file.

``export_policy(model, path, meta)`` writes ``path`` (SB3 ``policy.save``: weights and
constructor arguments, no optimizer, no rollout data — small enough to ship) and
``path.with_suffix('.json')`` (method, env config, training budget, git hash).
``load_policy_checkpoint(path)`` reads both back and checks them; a run folder (its final
policy), its ``final/`` or ``best/`` folder or a ``.zip`` path are all accepted.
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
    raise FileNotFoundError(f"no policy checkpoint at {str(path)!r}; give a run folder, its final/ or best/ folder "
                            f"or a {POLICY_FILE}-style .zip written by mrsan train")


def _is_training_checkpoint(file: Path) -> bool:
    """An SB3 model zip (``checkpoints/last.zip``, ``final/model.zip``): it holds the optimizer too."""
    import zipfile

    try:
        with zipfile.ZipFile(file) as zf:
            return "policy.optimizer.pth" in zf.namelist()
    except zipfile.BadZipFile:
        raise ValueError(f"corrupt or truncated checkpoint {file}") from None


def _load_training_checkpoint(file: Path):
    """The policy of a training checkpoint plus metadata from its run folder (config.yaml)."""
    import yaml

    from mrsan.marl.mappo import MAPPO

    run_dir = file.parent.parent
    config = run_dir / "config.yaml"
    if not config.is_file():
        raise ValueError(f"training checkpoint {file} is not inside a run folder (no {config}); "
                         "evaluate the run's final/policy.zip instead")
    resolved = yaml.safe_load(config.read_text())
    state_file = file.with_name("last_state.json")
    env_steps = json.loads(state_file.read_text())["env_steps"] if state_file.is_file() else None
    model = MAPPO.load(str(file), device="cpu")
    policy = model.policy
    policy.set_training_mode(False)
    meta = dict(method=resolved.get("method"), name=resolved.get("name"), env=resolved["env"],
                model=resolved.get("model"), env_steps=env_steps, source="training checkpoint")
    return policy, meta


def load_policy_checkpoint(path: str | Path):
    """-> (MAPPOPolicy on CPU in eval mode, metadata dict).

    Accepts a deployable ``policy.zip`` (with its ``.json``) or a training checkpoint
    (``checkpoints/last.zip`` of a run folder, e.g. to evaluate a run that is still training).
    """
    from mrsan.marl.policies import MAPPOPolicy

    file = resolve_checkpoint(path)
    if _is_training_checkpoint(file):
        return _load_training_checkpoint(file)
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
