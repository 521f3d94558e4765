"""Experiment config files (``configs/*.yaml``): one file per experiment.

Top level keys: ``name``, ``method`` (a registry name), ``env`` (EnvConfig keys) and one
section per consumer (``eval``, ``train``, ``ppo``, ``model``, ``cadrl``). Each consumer
validates its own section into its dataclass; this module validates the top level and
the env section, so a typo anywhere is a one-line error.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, TypeVar

from mrsan.env.config import EnvConfig
from mrsan.typed_config import ConfigError, from_mapping, load_yaml, unknown_key_message

T = TypeVar("T")

TOP_LEVEL_KEYS = ("name", "method", "env", "eval", "train", "ppo", "model", "cadrl")


@dataclass(frozen=True)
class Experiment:
    path: str
    name: str
    method: str | None
    env: EnvConfig
    sections: dict[str, dict[str, Any]] = field(default_factory=dict)

    def section(self, key: str) -> dict[str, Any]:
        return dict(self.sections.get(key) or {})

    def parse(self, key: str, parser: Callable[[dict[str, Any]], T]) -> T:
        """Validate section ``key`` with ``parser``; its errors name this file first."""
        try:
            return parser(self.section(key))
        except ConfigError as err:
            raise ConfigError(f"{self.path}: {err}") from None


def load_experiment(path: str | Path, env_overrides: dict[str, Any] | None = None) -> Experiment:
    raw = load_yaml(path)
    unknown = sorted(set(raw) - set(TOP_LEVEL_KEYS), key=str)
    if unknown:
        raise ConfigError(f"{path}: {unknown_key_message(unknown[0], TOP_LEVEL_KEYS)}")
    for key in TOP_LEVEL_KEYS[2:]:
        if raw.get(key) is not None and not isinstance(raw[key], dict):
            raise ConfigError(f"{path}: {key}: must be a mapping of keys, got {raw[key]!r}")
    try:
        env = from_mapping(EnvConfig, dict(raw.get("env") or {}) | dict(env_overrides or {}), "env.")
    except ConfigError as err:
        raise ConfigError(f"{path}: {err}") from None
    sections = {k: dict(raw[k]) for k in TOP_LEVEL_KEYS[3:] if raw.get(k) is not None}
    return Experiment(str(path), str(raw.get("name", Path(path).stem)), raw.get("method"), env, sections)
