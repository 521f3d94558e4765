"""Warm start: a new run's actor initialised from another run's policy (``train.init_actor_from``).

The actor (its features extractor, policy MLP, action head and log-std) is copied from a
policy checkpoint; the critic starts fresh, since a centralized critic's input (the joint
state) changes with the team size, while the extractors' parameters do not depend on how
many humans or robots they attend over. This makes a curriculum possible, e.g. five robots
at 90° starting from the policy learned with three. Only a fresh run is initialised; a
resumed run continues from its own checkpoint.
"""

from __future__ import annotations

from pathlib import Path

import torch

from mrsan.stored_paths import stored_path
from mrsan.run_info import repository_root
from mrsan.typed_config import ConfigError

#: state-dict prefixes of the parameters the action distribution depends on (MAPPOPolicy.actor_parameters)
ACTOR_PREFIXES = ("features_extractor.", "pi_features_extractor.", "mlp_extractor.policy_net.", "action_net.",
                  "log_std")


def resolve_source(source: str) -> Path:
    """The checkpoint path: as given, or relative to the repository root."""
    path = Path(source)
    if path.exists() or path.is_absolute():
        return path
    return repository_root() / path


def init_actor_from(policy, source: str, model_section: dict) -> dict:
    """Copy the actor of the policy at ``source`` into ``policy``; returns what was copied (its
    ``source`` relative to the repository root when inside it: ``mrsan.stored_paths``).

    Refused with a one-line ConfigError when the source's model differs in anything but the
    critic (extractor, its kwargs, the policy layers, the action mean) or a tensor's shape differs.
    """
    from mrsan.marl.checkpoint import load_policy_checkpoint

    path = resolve_source(source)
    try:
        src_policy, meta = load_policy_checkpoint(path)
    except (FileNotFoundError, ValueError) as err:
        raise ConfigError(f"train.init_actor_from={source!r}: {err}") from None
    src_model = meta.get("model") or {}
    for key in ("extractor", "extractor_kwargs", "pi_layers", "action_mean"):
        mine, theirs = model_section.get(key), src_model.get(key)
        if isinstance(mine, (list, tuple)) or isinstance(theirs, (list, tuple)):
            mine, theirs = list(mine or []), list(theirs or [])
        if mine != theirs:
            raise ConfigError(f"train.init_actor_from={source!r}: its model.{key}={theirs!r} differs from this "
                              f"run's {mine!r}; the actor can only start from a policy of the same architecture")
    own = policy.state_dict()
    copied = {}
    for name, tensor in src_policy.state_dict().items():
        if not name.startswith(ACTOR_PREFIXES):
            continue
        if name not in own or own[name].shape != tensor.shape:
            raise ConfigError(f"train.init_actor_from={source!r}: actor tensor {name} has shape "
                              f"{tuple(tensor.shape)}, this run's has "
                              f"{tuple(own[name].shape) if name in own else 'none'}")
        copied[name] = tensor
    missing = [n for n in own if n.startswith(ACTOR_PREFIXES) and n not in copied]
    if missing:
        raise ConfigError(f"train.init_actor_from={source!r}: the source has no {missing[0]}")
    with torch.no_grad():
        policy.load_state_dict(copied, strict=False)
    return {"source": stored_path(path), "tensors": len(copied), "source_env_steps": meta.get("env_steps"),
            "source_env": {k: (meta.get("env") or {}).get(k) for k in ("num_robots", "num_humans", "fov_deg")}}
