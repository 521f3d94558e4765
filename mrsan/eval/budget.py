"""The training budget (environment steps) and seed recorded behind a checkpoint, for tables and run.json."""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any


BUDGET_FILES = ("run.json", "metadata.json", "meta.json", "train.json")
BUDGET_KEYS = ("env_steps", "total_env_steps", "budget_env_steps", "training_env_steps")


def training_budget(checkpoint: str | None, policy: Any = None) -> dict[str, Any] | None:
    """The training budget (environment steps) behind a checkpoint, if recorded.

    Looked up, first hit wins: the policy's ``training_env_steps`` attribute; then in the
    checkpoint's JSON metadata — ``<checkpoint>.json``, or ``run.json`` / ``metadata.json`` /
    ``meta.json`` / ``train.json`` in the checkpoint folder (or the checkpoint itself if it
    is a folder) — the key ``env_steps`` (or ``total_env_steps``, ``budget_env_steps``,
    ``training_env_steps``), at top level or under ``train``.
    """
    steps = getattr(policy, "training_env_steps", None) if policy is not None else None
    if isinstance(steps, (int, float)) and steps > 0:
        out = {"env_steps": int(steps), "source": "policy"}
        of = getattr(policy, "selected_from_env_steps", None)
        if isinstance(of, (int, float)) and of > 0:  # the best validation point of a longer run
            out["best_of_env_steps"] = int(of)
        return out
    if not checkpoint:
        return None
    ck = Path(checkpoint)
    folder = ck if ck.is_dir() else ck.parent
    candidates = [ck.with_name(ck.name + ".json")] + [folder / f for f in BUDGET_FILES]
    for cand in candidates:
        if not cand.is_file():
            continue
        try:
            meta = json.loads(cand.read_text())
        except (OSError, ValueError):
            continue
        for scope in (meta, meta.get("train") if isinstance(meta, dict) else None):
            if isinstance(scope, dict):
                for key in BUDGET_KEYS:
                    v = scope.get(key)
                    if isinstance(v, (int, float)) and not isinstance(v, bool) and v > 0:
                        return {"env_steps": int(v), "source": str(cand)}
    return None


def training_seed(checkpoint: str | None) -> int | None:
    """The training seed behind a checkpoint, if recorded (None: unknown, e.g. a baseline).

    Looked up, first hit wins: ``seed`` in the checkpoint's metadata ``<checkpoint>.json``
    (written by ``mrsan train`` since seeds enter the tables); ``train.seed`` in the run
    folder's ``config.yaml`` when the checkpoint lies in a run folder (``final/policy.zip``);
    a ``_s<K>`` suffix of the file name (``samarl_fov90_h10_r3_s1.zip``).
    """
    if not checkpoint:
        return None
    ck = Path(checkpoint)
    meta_file = ck.with_suffix(".json") if ck.is_file() else next(
        (f for f in (ck / "final" / "policy.json", ck / "policy.json") if f.is_file()), ck / "final" / "policy.json")
    try:
        meta = json.loads(meta_file.read_text())
    except (OSError, ValueError):
        meta = {}
    if isinstance(meta.get("seed"), int) and not isinstance(meta.get("seed"), bool):
        return int(meta["seed"])
    run_dir = ck if ck.is_dir() else ck.parent.parent if ck.parent.name in ("final", "best") else None
    if run_dir is not None and (run_dir / "config.yaml").is_file():
        import yaml

        seed = (yaml.safe_load((run_dir / "config.yaml").read_text()) or {}).get("train", {}).get("seed")
        if isinstance(seed, int):
            return seed
    match = re.search(r"_s(\d+)$", ck.stem)
    return int(match.group(1)) if match else None
