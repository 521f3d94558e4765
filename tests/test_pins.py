"""The packages whose private API the toolkit overrides are pinned to the tested minor version."""

import tomllib
from importlib.metadata import version
from pathlib import Path

import pytest
from packaging.requirements import Requirement

ROOT = Path(__file__).resolve().parents[1]
PRIVATE = ("stable-baselines3", "supersuit")


@pytest.mark.parametrize("name", PRIVATE)
def test_private_api_dependencies_are_pinned_and_installed_within_the_pin(name):
    deps = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["dependencies"]
    req = next(Requirement(d) for d in deps if Requirement(d).name.lower() == name)
    ops = {s.operator for s in req.specifier}
    assert ">=" in ops and "<" in ops, f"{name} must have a lower and an upper bound: {req}"
    assert req.specifier.contains(version(name)), f"installed {name} {version(name)} is outside {req}"
