"""The training budget (environment steps) and seed recorded behind a checkpoint, for tables and run.json.

Both trainers write the same metadata (``mrsan/run_folder.py``): a checkpoint file
``<name>.zip`` or ``<name>.pt`` has ``<name>.json`` beside it (``final/policy.json``, or a
shipped ``results/checkpoints/<stem>_<config>[_s<K>].json``) with ``env_steps`` and ``seed``;
a run folder given as the checkpoint means its ``final/`` policy. A loaded policy knows its own
budget (``training_env_steps``, read from that metadata or from a CADRL ``.pt`` itself).
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any


def _metadata_file(checkpoint: str | Path) -> Path:
    """The metadata of a checkpoint file, or of a run folder's (or policy folder's) policy."""
    ck = Path(checkpoint)
    if ck.is_dir():
        return next((f for f in (ck / "final" / "policy.json", ck / "policy.json") if f.is_file()),
                    ck / "final" / "policy.json")
    return ck.with_suffix(".json")


def _metadata(checkpoint: str | Path) -> dict[str, Any]:
    try:
        meta = json.loads(_metadata_file(checkpoint).read_text())
    except (OSError, ValueError):
        return {}
    return meta if isinstance(meta, dict) else {}


def _count(value: Any) -> int | None:
    return int(value) if isinstance(value, (int, float)) and not isinstance(value, bool) and value > 0 else None


def training_budget(checkpoint: str | None, policy: Any = None) -> dict[str, Any] | None:
    """The training budget (environment steps) behind a checkpoint, if recorded: the loaded
    policy's ``training_env_steps``, else ``env_steps`` in the checkpoint's metadata. A best
    validation point of a longer run also gives that run's length (``best_of_env_steps``)."""
    if policy is not None and _count(getattr(policy, "training_env_steps", None)):
        out = {"env_steps": _count(policy.training_env_steps), "source": "policy"}
        of = _count(getattr(policy, "selected_from_env_steps", None))
        if of:
            out["best_of_env_steps"] = of
        return out
    if not checkpoint:
        return None
    steps = _count(_metadata(checkpoint).get("env_steps"))
    return {"env_steps": steps, "source": str(_metadata_file(checkpoint))} if steps else None


def training_seed(checkpoint: str | None) -> int | None:
    """The training seed behind a checkpoint, if recorded (None: unknown, e.g. a baseline).

    ``seed`` in the checkpoint's metadata; for a policy of a run folder (``final/``, ``best/``)
    whose metadata predates the seed, the folder's ``config.yaml`` (``train.seed``); for a
    shipped file without metadata (a CADRL ``.pt``), the shipped name's ``_s<K>`` (seed 0 has
    none: ``mrsan.commands.table1.shipped_seeds``).
    """
    if not checkpoint:
        return None
    ck = Path(checkpoint)
    seed = _metadata(ck).get("seed")
    if isinstance(seed, int) and not isinstance(seed, bool):
        return seed
    run_dir = ck if ck.is_dir() else ck.parent.parent if ck.parent.name in ("final", "best") else None
    if run_dir is not None and (run_dir / "config.yaml").is_file():
        import yaml

        seed = (yaml.safe_load((run_dir / "config.yaml").read_text()) or {}).get("train", {}).get("seed")
        if isinstance(seed, int):
            return seed
    match = re.search(r"_s(\d+)$", ck.stem)
    return int(match.group(1)) if match else None
