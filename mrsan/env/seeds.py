"""Disjoint case-seed ranges and suite seeds.

Training draws case seeds below ``TRAIN_SEED_LIMIT``; validation and test suites use
their own fixed ranges above it, so no test case is ever trained on. A suite is keyed by
the config's scenario (see ``mrsan.eval.suites`` for the full rule): Table I column i
owns slot i of each range, any other scenario a slot chosen by a stable hash.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json

from mrsan.env.config import TABLE1_SETTINGS, EnvConfig

TRAIN_SEED_LIMIT = 2**30
VALIDATION_SEED_BASE = 2**30
TEST_SEED_BASE = 2**30 + 2**29
SUITE_SPAN = 2**20  # seeds reserved per suite (per configuration)

METHOD_KEYS = frozenset({
    "action_mode", "decision_interval", "macro_turn_zone", "perception", "belief_forget_s", "history", "gamma",
    "reward_all_reached", "reward_goal", "reward_collision", "discomfort_min_penalty",
    "progress_weight", "progress_shaping",
})
"""EnvConfig keys that do not change which test case a seed makes."""

SLOTS = (2 ** 29) // SUITE_SPAN  # suites per range


def scenario(cfg: EnvConfig) -> dict:
    """The keys/values that define the test cases of ``cfg`` (all but METHOD_KEYS)."""
    return {k: v for k, v in dataclasses.asdict(cfg).items() if k not in METHOD_KEYS}


def _table1_scenarios() -> list[tuple[str, dict]]:
    return [(name, scenario(EnvConfig().replace(**setting))) for name, setting in TABLE1_SETTINGS.items()]


def suite_key(cfg: EnvConfig) -> tuple[str, int]:
    """(config name, slot index) of ``cfg``'s scenario."""
    sc = scenario(cfg)
    for index, (name, ref) in enumerate(_table1_scenarios()):
        if sc == ref:
            return name, index
    digest = hashlib.sha256(json.dumps(sc, sort_keys=True).encode()).hexdigest()[:8]
    n_table = len(TABLE1_SETTINGS)
    return f"custom-{digest}", n_table + int(digest, 16) % (SLOTS - n_table)


def suite_seeds(cfg: EnvConfig, episodes: int, kind: str = "test") -> list[int]:
    """The first ``episodes`` case seeds of ``cfg``'s test or validation suite."""
    bases = {"test": TEST_SEED_BASE, "validation": VALIDATION_SEED_BASE}
    if kind not in bases:
        raise ValueError(f"suite kind {kind!r} is not allowed; choose one of {sorted(bases)}")
    if not 0 <= int(episodes) <= SUITE_SPAN:
        raise ValueError(f"episodes={episodes} is not allowed; a suite holds 0 to {SUITE_SPAN} cases")
    first = bases[kind] + suite_key(cfg)[1] * SUITE_SPAN
    return list(range(first, first + int(episodes)))
