"""Method registry: names, lazy loaders, clear errors, full-view variants."""

import subprocess
import sys

import pytest

from mrsan.env.config import EnvConfig
from mrsan.eval import registry
from mrsan.eval.policy import Policy


def test_unknown_method_lists_registered_names():
    with pytest.raises(ValueError) as err:
        registry.get("nope")
    msg = str(err.value)
    assert "unknown method 'nope'" in msg
    for name in ("orca", "orca-full", "cadrl", "cadrl-full", "samarl-ppo", "samarl-srnn", "samarl"):
        assert name in msg


def test_builtin_names_and_variants():
    names = registry.registered_names()
    assert {"orca", "orca-full", "cadrl", "cadrl-full", "samarl-ppo", "samarl-srnn", "samarl"} <= set(names)
    cfg = EnvConfig(fov_deg=90.0)
    assert registry.method_env("orca", cfg) == cfg
    full = registry.method_env("orca-full", cfg)
    assert full.perception == "full" and full.fov_deg == 90.0
    assert registry.get("orca-full").privileged and not registry.get("orca").privileged
    assert registry.get("samarl").learned and not registry.get("orca").learned


def test_orca_full_loads_with_its_view_override():
    pol = registry.load_policy("orca-full", None, EnvConfig())
    assert isinstance(pol, Policy) and pol.action_mode == "direct"
    assert pol.env_cfg.perception == "full"


def test_methods_are_imported_only_when_used():
    """Importing the registry pulls in no baseline and no torch; loading ORCA imports ORCA only."""
    code = ("import sys; from mrsan.eval import registry; from mrsan.env.config import EnvConfig; "
            "before = sorted(m for m in sys.modules if m.startswith('baselines') or m == 'torch'); "
            "registry.load_policy('orca', None, EnvConfig()); "
            "after = sorted(m for m in sys.modules if m.startswith('baselines') or m == 'torch'); "
            "print(before, after)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True)
    before, after = out.stdout.strip().split("] [")
    assert before == "[" and "baselines.orca" in after and "torch" not in after and "cadrl" not in after


@pytest.mark.parametrize("loader", ["mrsan_no_such_module.sub:load_policy", "mrsan.eval:no_such_loader"])
def test_missing_loader_is_a_one_line_error(loader):
    registry.register("tmp-missing", loader)
    try:
        with pytest.raises(ValueError, match="method 'tmp-missing' is not available yet") as err:
            registry.load_policy("tmp-missing", None, EnvConfig())
        assert "\n" not in str(err.value)
    finally:
        registry.unregister("tmp-missing")


def test_cadrl_and_learned_errors_are_clear_when_missing():
    for name in ("cadrl", "samarl"):
        try:
            registry.get(name).resolve_loader()
        except ValueError as err:  # the module is not written yet
            assert f"method {name!r} is not available yet" in str(err)


def test_register_user_method():
    class Still(Policy):
        action_mode = "direct"

        def act(self, observations):
            return {a: [0.0, 0.0, 0.0] for a in observations}

    registry.register("still", lambda ckpt, cfg: Still(), env_overrides={"perception": "full"}, label="Still")
    try:
        pol = registry.load_policy("still", None, EnvConfig())
        assert pol.name == "still"
        assert registry.get("still").display == "Still" and registry.get("still").privileged
    finally:
        registry.unregister("still")
    with pytest.raises(ValueError):
        registry.register("", "x:y")
