"""Fixed case-seed suites (SPEC §7): 500 test cases per configuration, the same for every method.

The seed arithmetic lives in ``mrsan.env.seeds`` (training's validation needs it too and
must not import the evaluation package); this module wraps it into ``Suite`` objects.

Seed ranges (``mrsan.env.seeds``): training draws below ``TRAIN_SEED_LIMIT`` = 2^30;
validation suites live in [2^30, 2^30 + 2^29), test suites in [2^30 + 2^29, 2^31). Each
suite owns ``SUITE_SPAN`` = 2^20 consecutive seeds of its range:

    seed_k = BASE + index · SUITE_SPAN + k,   k = 0 … n−1   (BASE = TEST_SEED_BASE or VALIDATION_SEED_BASE)

Suite key. A suite is keyed by the env config's *scenario*: every EnvConfig key except
the ones a method may change without changing the test case (:data:`METHOD_KEYS`:
action mode, decision interval, perception, observation history, reward shaping).
So ``orca`` (direct actions, FOV), ``orca-full`` (perception: full) and a learned
method (macro actions) all get the very same seeds on one configuration.

* A scenario equal to Table I column ``index`` (``TABLE1_SETTINGS``, in order, on top of
  the EnvConfig defaults) is suite ``fov90_h10_r3`` (index 0), ``fov90_h10_r5`` (1),
  ``fov360_h10_r5`` (2).
* Any other scenario is ``custom-<hash>``: ``hash`` = the first 8 hex digits of the
  SHA-256 of the scenario's keys/values as sorted JSON, and its index is
  ``len(TABLE1_SETTINGS) + int(hash, 16) % (SLOTS − len(TABLE1_SETTINGS))`` with
  ``SLOTS = 2^29 / SUITE_SPAN = 512``. It is stable across runs, machines and Python
  versions (no ``hash()``), and never overlaps a Table I suite; two different custom
  scenarios may share a slot (1/509 chance), which only means they reuse seeds.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from mrsan.env.config import EnvConfig
from mrsan.env.seeds import SUITE_SPAN, TEST_SEED_BASE, VALIDATION_SEED_BASE, suite_key, suite_seeds

DEFAULT_EPISODES = 500
BASES = {"test": TEST_SEED_BASE, "validation": VALIDATION_SEED_BASE}

Kind = Literal["test", "validation"]


@dataclass(frozen=True)
class Suite:
    name: str  # config name: a TABLE1_SETTINGS key or "custom-<hash>"
    kind: str  # "test" or "validation"
    index: int  # slot within the range
    seeds: tuple[int, ...]

    def __len__(self) -> int:
        return len(self.seeds)

    @property
    def first_seed(self) -> int:
        return BASES[self.kind] + self.index * SUITE_SPAN


def config_name(cfg: EnvConfig) -> str:
    return suite_key(cfg)[0]


def make_suite(cfg: EnvConfig, episodes: int = DEFAULT_EPISODES, kind: Kind = "test") -> Suite:
    if int(episodes) < 1:
        raise ValueError(f"episodes={episodes} is not allowed; a suite holds 1 to {SUITE_SPAN} cases")
    name, index = suite_key(cfg)
    return Suite(name, kind, index, tuple(suite_seeds(cfg, episodes, kind)))


def test_suite(cfg: EnvConfig, episodes: int = DEFAULT_EPISODES) -> Suite:
    return make_suite(cfg, episodes, "test")


def validation_suite(cfg: EnvConfig, episodes: int = DEFAULT_EPISODES) -> Suite:
    return make_suite(cfg, episodes, "validation")


test_suite.__test__ = False  # not a pytest test when imported into test modules
