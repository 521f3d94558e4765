"""Demonstrations: the actor pretrained by behaviour cloning on a hand-written policy's decisions
(``train.imitate``), before PPO starts (issue 27; CADRL's imitation phase does the same for
its value network). ``train.imitate_dagger`` rounds of DAgger (Ross et al. 2011) follow: the
cloned actor drives new training cases, the demonstrator labels the states it visits, and the
actor is fitted again on everything gathered, so it learns to recover from its own mistakes.

:func:`collect_demonstrations` plays a demonstrator (any registry method acting in the
run's action mode, e.g. ``scripted-macro``) on training case seeds (below
``TRAIN_SEED_LIMIT``, so never a validation or test case) and keeps, for every decision of
every robot still travelling, its local observation and the demonstrator's action.
:func:`behaviour_clone` fits the actor's Gaussian mean to those actions (mean squared
error, the actor's own parameters only, Adam) and then sets the policy's log-std to
``log_std`` (the exploration PPO starts from). The critic is untouched: pair it with
``ppo.critic_warmup_env_steps`` so that PPO's first updates do not pull the cloned actor
along a random critic.

The demonstrator is looked up through the method registry (``mrsan.eval.registry``, imported
lazily: the registry imports neither torch nor a baseline until a method is used) — the one
place where training reads from the evaluation layer (README, "Architecture").
"""

from __future__ import annotations

import math
import time

import numpy as np
import torch

from mrsan.env.config import EnvConfig
from mrsan.env.observations import LOCAL_KEYS
from mrsan.env.seeds import TRAIN_SEED_LIMIT
from mrsan.typed_config import ConfigError

#: offset of the demonstration cases' seed stream from the run's seed (disjoint from the
#: vec env's training draws only by chance, which is harmless: both are training cases)
DEMO_SEED_SALT = 104_729


def demonstration_seeds(seed: int, episodes: int) -> list[int]:
    """Training case seeds of the demonstrations of a run with seed ``seed``."""
    rng = np.random.default_rng(int(seed) + DEMO_SEED_SALT)
    return [int(s) for s in rng.integers(0, TRAIN_SEED_LIMIT, int(episodes))]


def collect_demonstrations(env_cfg: EnvConfig, demonstrator: str, seeds: list[int], actor=None) -> dict:
    """Local observations (batch first, one row per robot decision) and the demonstrator's
    actions, plus the outcome of whoever drove on these cases.

    With ``actor`` (a policy with ``predict_local``) the actor drives and the demonstrator only
    labels the states the actor visits (DAgger; the demonstrator still sees every frame, so its
    memory follows the episode)."""
    from mrsan.env.parallel_env import CircleCrossingEnv
    from mrsan.eval.policy import strip_global
    from mrsan.eval.registry import load_policy

    try:
        policy = load_policy(demonstrator, None, env_cfg)
    except ValueError as err:
        raise ConfigError(f"train.imitate={demonstrator!r}: {err}") from None
    if policy.action_mode != env_cfg.action_mode:
        raise ConfigError(f"train.imitate={demonstrator!r} acts in action_mode={policy.action_mode!r}, the run in "
                          f"{env_cfg.action_mode!r}; pick a demonstrator of the run's action space "
                          "(e.g. scripted-macro for macro waypoints)")
    env = CircleCrossingEnv(env_cfg)
    obs_rows: dict[str, list[np.ndarray]] = {k: [] for k in LOCAL_KEYS}
    actions: list[np.ndarray] = []
    successes = 0
    for seed in seeds:
        policy.reset(env_cfg)
        obs, _ = env.reset(seed=int(seed))
        infos: dict = {}
        while env.agents:
            local = strip_global(obs)
            act = policy.act(local)
            drive = act if actor is None else _actor_actions(actor, local)
            travelling = ~env.world.robots.reached[0]
            for i, agent in enumerate(env.agents):
                if travelling[i]:
                    for k in LOCAL_KEYS:
                        obs_rows[k].append(np.asarray(local[agent][k], dtype=np.float32))
                    actions.append(np.asarray(act[agent], dtype=np.float32))
            obs, _, _, _, infos = env.step(drive)
        successes += next(iter(infos.values()))["outcome"] == "success"
    if not actions:
        raise ConfigError(f"train.imitate={demonstrator!r}: no demonstration decisions were recorded")
    return {"obs": {k: np.stack(v) for k, v in obs_rows.items()}, "actions": np.stack(actions),
            "episodes": len(seeds), "success_rate": successes / max(len(seeds), 1)}


def _actor_actions(actor, local: dict) -> dict:
    """The actor's deterministic actions for every robot of one env."""
    agents = list(local)
    batch = {k: np.stack([local[a][k] for a in agents]) for k in LOCAL_KEYS}
    acts = actor.predict_local(batch, deterministic=True)
    return {a: acts[i] for i, a in enumerate(agents)}


def merge(a: dict, b: dict) -> dict:
    """Two demonstration sets as one."""
    return {"obs": {k: np.concatenate([a["obs"][k], b["obs"][k]]) for k in a["obs"]},
            "actions": np.concatenate([a["actions"], b["actions"]]),
            "episodes": a["episodes"] + b["episodes"], "success_rate": a["success_rate"]}


def _actor_mean_parameters(policy) -> list[torch.nn.Parameter]:
    """The parameters of the actor's mean (its extractor, policy MLP and action head)."""
    return [p for p in policy.actor_parameters() if p is not getattr(policy, "log_std", None)]


def actor_mse(policy, obs: dict, target: torch.Tensor) -> torch.Tensor:
    """The squared error of the actor's mean against ``target`` actions, summed over action
    components and averaged over the batch (behaviour cloning's loss, and ``ppo.bc_coef``'s term)."""
    return ((policy.actor_mean(obs) - target) ** 2).sum(dim=-1).mean()


def behaviour_clone(policy, data: dict, *, epochs: int, batch_size: int = 256, learning_rate: float = 1e-3,
                    log_std: float | None = None, seed: int = 0, lr_schedule: str = "constant") -> dict:
    """Fit ``policy``'s actor mean to ``data``'s actions; returns the fit's record.

    ``lr_schedule="cosine"`` decays the step size from ``learning_rate`` to 0 over the fit's
    steps, so that the fit ends at a settled point rather than wherever the last constant-size
    steps left it."""
    obs = {k: torch.as_tensor(v) for k, v in data["obs"].items()}
    target = torch.as_tensor(data["actions"])
    n = target.shape[0]
    params = _actor_mean_parameters(policy)
    opt = torch.optim.Adam(params, lr=learning_rate)
    total_steps = int(epochs) * math.ceil(n / batch_size)
    step = 0
    gen = torch.Generator().manual_seed(int(seed))
    policy.set_training_mode(True)

    def mse_on(idx: torch.Tensor) -> torch.Tensor:
        return actor_mse(policy, {k: v[idx] for k, v in obs.items()}, target[idx])

    def full_mse() -> float:
        policy.set_training_mode(False)
        with torch.no_grad():
            chunks = [mse_on(torch.arange(i, min(i + 4096, n))) * min(4096, n - i) for i in range(0, n, 4096)]
        policy.set_training_mode(True)
        return float(sum(chunks) / n)

    start = time.perf_counter()
    before = full_mse()
    losses = []
    for _ in range(int(epochs)):
        perm = torch.randperm(n, generator=gen)
        total = 0.0
        for i in range(0, n, batch_size):
            idx = perm[i:i + batch_size]
            loss = mse_on(idx)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            torch.nn.utils.clip_grad_norm_(params, 1.0)
            if lr_schedule == "cosine":
                for group in opt.param_groups:
                    group["lr"] = learning_rate * 0.5 * (1.0 + math.cos(math.pi * step / total_steps))
            opt.step()
            step += 1
            total += float(loss.detach()) * len(idx)
        losses.append(total / n)
    after = full_mse()
    if log_std is not None and isinstance(getattr(policy, "log_std", None), torch.nn.Parameter):
        with torch.no_grad():
            policy.log_std.fill_(float(log_std))
    policy.set_training_mode(False)
    if not math.isfinite(after):
        raise ConfigError("train.imitate: behaviour cloning diverged (non-finite loss); lower train.imitate_lr")
    return {"samples": int(n), "epochs": int(epochs), "mse_before": before, "mse_after": after,
            "epoch_losses": [round(x, 6) for x in losses], "wall_s": round(time.perf_counter() - start, 1),
            "log_std": log_std, "lr_schedule": lr_schedule}
