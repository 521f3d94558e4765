"""Method registry: a method name -> a loader that builds its :class:`~mrsan.eval.policy.Policy`.

A loader is ``loader(checkpoint: str | None, env_cfg: EnvConfig) -> Policy``. Built-in
methods are registered by *import path* (``"module:function"``) and imported only when
used, so ``import mrsan.eval.registry`` pulls in neither torch nor a baseline:

==============  ==========================================  =====================================
name            loader                                      env overrides
==============  ==========================================  =====================================
``orca``        ``baselines.orca:load_policy``              —
``orca-full``   ``baselines.orca:load_policy``              ``perception: full`` (privileged)
``scripted``    ``baselines.scripted:load_policy``          — (hand-written, FOV only)
``scripted-macro`` ``baselines.scripted:load_macro_policy`` — (the same, macro waypoints)
``cadrl``       ``baselines.cadrl:load_policy``             —
``cadrl-full``  ``baselines.cadrl:load_policy``             ``perception: full`` (privileged)
``samarl-ppo``  ``mrsan.eval.learned:load_policy``         —
``samarl-srnn`` ``mrsan.eval.learned:load_policy``         —
``samarl``      ``mrsan.eval.learned:load_policy``         —
==============  ==========================================  =====================================

Variants (SPEC §6 reference rows). A registry entry carries ``env_overrides``: EnvConfig
keys that the method changes on top of the evaluated configuration. ``orca-full`` is
the ORCA loader with ``perception: full`` — its robots see every agent within sensor
range regardless of FOV. The test case (the suite's seeds) is still the requested
configuration's, since perception does not change the scenario (see
:mod:`mrsan.eval.suites`), so ``orca`` and ``orca-full`` face the very same cases and
land in the same Table I column. :func:`method_env` applies the overrides; the runner
and every command use it, so a variant never needs its own config file.

User methods: ``register("mine", loader)`` with a callable or a ``"module:attr"`` string
(and optionally ``env_overrides=``, ``label=``, ``learned=``, ``hand_designed=``).
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass, field
from typing import Any, Callable, Union

from mrsan.env.config import EnvConfig

Loader = Callable[[Union[str, None], EnvConfig], Any]


@dataclass(frozen=True)
class MethodSpec:
    name: str
    loader: Union[str, Loader]  # "module:attr" (imported lazily) or a callable
    env_overrides: dict[str, Any] = field(default_factory=dict)
    label: str = ""  # display name in tables and figures
    learned: bool = False  # needs a checkpoint (trained method)
    privileged: bool = False  # a reference row that sees more than the FOV
    hand_designed: bool = False  # a hand-written reference policy (neither learned nor a paper baseline)

    @property
    def display(self) -> str:
        return self.label or self.name

    def resolve_loader(self) -> Loader:
        if callable(self.loader):
            return self.loader
        module_name, _, attr = str(self.loader).partition(":")
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as err:
            # only "this module (or a parent package) does not exist" is "not available";
            # a missing dependency *inside* an existing module is a real error.
            if err.name and (module_name == err.name or module_name.startswith(err.name + ".")):
                raise ValueError(f"method {self.name!r} is not available yet: module "
                                 f"{module_name!r} does not exist") from None
            raise
        fn = getattr(module, attr or "load_policy", None)
        if fn is None:
            raise ValueError(f"method {self.name!r} is not available yet: {module_name} has no "
                             f"{attr or 'load_policy'!r}")
        return fn


_REGISTRY: dict[str, MethodSpec] = {}

FULL_VIEW = {"perception": "full"}


def register(name: str, loader: Union[str, Loader], *, env_overrides: dict[str, Any] | None = None,
             label: str = "", learned: bool = False, privileged: bool | None = None,
             hand_designed: bool = False, replace: bool = True) -> MethodSpec:
    """Register (or replace) method ``name``; returns its spec."""
    if not name or not isinstance(name, str):
        raise ValueError(f"method name must be a non-empty string, got {name!r}")
    if not replace and name in _REGISTRY:
        raise ValueError(f"method {name!r} is already registered")
    overrides = dict(env_overrides or {})
    if privileged is None:
        privileged = overrides.get("perception") == "full"
    spec = MethodSpec(name, loader, overrides, label, learned, bool(privileged), bool(hand_designed))
    _REGISTRY[name] = spec
    return spec


def unregister(name: str) -> None:
    _REGISTRY.pop(name, None)


def registered_names() -> list[str]:
    return list(_REGISTRY)


def get(name: str) -> MethodSpec:
    try:
        return _REGISTRY[name]
    except KeyError:
        raise ValueError(f"unknown method {name!r}; registered methods: "
                         f"{', '.join(registered_names())}") from None


def method_env(name: str, env_cfg: EnvConfig) -> EnvConfig:
    """``env_cfg`` with the method's env overrides applied (e.g. ``perception: full``)."""
    spec = get(name)
    return env_cfg.replace(**spec.env_overrides) if spec.env_overrides else env_cfg


def load_policy(name: str, checkpoint: str | None, env_cfg: EnvConfig):
    """Build method ``name``'s policy for ``env_cfg`` (overrides are applied here too)."""
    spec = get(name)
    policy = spec.resolve_loader()(checkpoint, method_env(name, env_cfg))
    if not getattr(policy, "name", None) or policy.name == "policy":
        policy.name = name
    return policy


# --- built-in methods ----------------------------------------------------------------
_MARL = "mrsan.eval.learned:load_policy"
register("orca", "baselines.orca:load_policy", label="ORCA")
register("orca-full", "baselines.orca:load_policy", env_overrides=FULL_VIEW, label="ORCA (full view)")
register("scripted", "baselines.scripted:load_policy", label="Hand-written (FOV)", hand_designed=True)
register("scripted-macro", "baselines.scripted:load_macro_policy", label="Hand-written (FOV, macro actions)",
         hand_designed=True)
register("cadrl", "baselines.cadrl:load_policy", label="CADRL", learned=True)
register("cadrl-full", "baselines.cadrl:load_policy", env_overrides=FULL_VIEW,
         label="CADRL (full view)", learned=True)
register("samarl-ppo", _MARL, label="SAMARL-PPO", learned=True)
register("samarl-srnn", _MARL, label="SAMARL-SRNN", learned=True)
register("samarl", _MARL, label="SAMARL", learned=True)
