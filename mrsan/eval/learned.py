"""Learned methods (SAMARL, SAMARL-PPO, SAMARL-SRNN) behind the policy interface.

Each robot's action comes from the trained actor on its own local observation only
(``predict_local``; the ``global`` key is never read). A checkpoint whose observation
layout does not match the env is refused with a one-line error naming the mismatch.
"""

from __future__ import annotations

from typing import Mapping

import numpy as np
import torch

from mrsan.env.config import EnvConfig
from mrsan.env.observations import entity_dim
from mrsan.eval.policy import LocalObs, Policy
from mrsan.marl.checkpoint import load_policy_checkpoint

# env keys that change the observation or action layout: a checkpoint must match them
LAYOUT_KEYS = ("num_robots", "num_humans", "history", "action_mode", "decision_interval")
# env keys that change what an action does: the policy acts under the values it was trained with
# (a checkpoint written before a key existed was trained with its default)
ACTION_KEYS = {"macro_turn_zone": 0.0}


class LearnedPolicy(Policy):
    supports_batch = True

    def __init__(self, policy, meta: dict, source: str):
        self.policy = policy
        self.meta = meta
        self.source = source
        self.name = str(meta.get("method") or "learned")
        self.action_mode = meta["env"]["action_mode"]
        self.training_env_steps = meta.get("env_steps")
        # a best-validation policy (train.keep_best): the env steps of the run it was selected from
        self.selected_from_env_steps = meta.get("selected_from_env_steps")

    def required_env(self) -> dict:
        trained = self.meta["env"]
        return {"action_mode": self.action_mode, **{k: trained.get(k, d) for k, d in ACTION_KEYS.items()}}

    def check_env(self, env_cfg: EnvConfig, action_keys: bool = True) -> None:
        """A one-line error if ``env_cfg`` does not match the checkpoint's layout (and, with
        ``action_keys``, the action keys it acts under: an episode's env has them from
        :meth:`required_env`, a configuration file need not)."""
        trained = self.meta["env"]
        for key in LAYOUT_KEYS + (tuple(ACTION_KEYS) if action_keys else ()):
            if trained.get(key, ACTION_KEYS.get(key)) != getattr(env_cfg, key):
                raise ValueError(f"checkpoint {self.source} was trained with {key}={trained.get(key)!r} "
                                 f"but the env has {key}={getattr(env_cfg, key)!r}")
        # fov and full share a layout; belief's entity rows are wider (age, visible)
        was = trained.get("perception", "fov")
        if entity_dim(was) != entity_dim(env_cfg.perception):
            raise ValueError(f"checkpoint {self.source} was trained with perception={was!r} but the env has "
                             f"perception={env_cfg.perception!r} (entity rows {entity_dim(was)} vs "
                             f"{entity_dim(env_cfg.perception)} wide)")

    def reset(self, env_cfg: EnvConfig) -> None:
        self.check_env(env_cfg)
        super().reset(env_cfg)

    def act(self, observations: Mapping[str, LocalObs]) -> dict[str, np.ndarray]:
        agents = list(observations)
        batch = {k: np.stack([observations[a][k] for a in agents]) for k in observations[agents[0]]}
        actions = self.act_batch(batch)
        return {a: actions[i] for i, a in enumerate(agents)}

    def act_batch(self, observations: Mapping[str, np.ndarray]) -> np.ndarray:
        return self.policy.predict_local(observations, deterministic=True)


def load_policy(checkpoint: str | None, env_cfg: EnvConfig) -> LearnedPolicy:
    if not checkpoint:
        raise ValueError("learned methods need --checkpoint (a run folder or a shipped results/checkpoints/*.zip)")
    torch.set_num_threads(1)
    policy, meta = load_policy_checkpoint(checkpoint)
    learned = LearnedPolicy(policy, meta, str(checkpoint))
    learned.check_env(env_cfg, action_keys=False)  # its episodes run under its action keys (required_env)
    return learned
