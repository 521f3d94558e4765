"""MAPPO's update on top of SB3's PPO: active masks for parked robots, separate gradient clipping.

``MAPPO`` is SB3's ``PPO`` with one method replaced, ``train()`` (the update on a filled
rollout buffer). Two options make it differ from SB3's:

* ``active_masks``: a robot that is parked at its goal has its action ignored by the env
  (SPEC §5: it gets no reward of its own), so its samples carry no information about the
  policy. Its samples are left out of the policy and entropy terms (MAPPO's "death
  masking"); the value loss keeps them (a parked robot still receives the team bonus).
  Whether a sample is active is read from the observation the action was taken in: the
  robot's own at-goal flag in ``global`` (picked by its one-hot id), so no extra buffer is
  needed.
* ``separate_grad_clip``: the actor's and the critic's gradient norms are clipped to
  ``max_grad_norm`` separately (MAPPO), so a large value gradient does not throttle the
  actor's step (SB3 clips the joint norm).

* ``critic_warmup_updates``: for the first K updates only the value loss is minimised and
  the actor is left as it is (a run whose actor starts from another policy,
  ``train.init_actor_from``, would otherwise be steered by a critic that knows nothing yet).
  The actor's parameters are left out of those optimizer steps altogether (no gradient, so
  Adam keeps no state for them): zero gradients would advance Adam's step count with its
  moments at 0, and its bias correction would then make the actor's first steps after the
  warm-up about 5x larger than a fresh Adam's (issue 27: the first actor update of every
  warm-started run, approximate KL 0.50, wrecked a cloned actor).

* ``bc_coef``: a behaviour-cloning term, ``bc_coef`` × the squared error of the actor's mean
  against a demonstrator's actions on a mini-batch of demonstrations (``set_demonstrations``,
  from ``train.imitate``), added to every mini-batch's loss while the actor trains: PPO
  improves the cloned actor and the term keeps it near its demonstrator's behaviour (the
  demonstrations are not saved with the model; the trainer keeps them in the run folder).

* ``value_norm``: MAPPO's value normalisation. The critic learns the returns standardised by a
  running mean and variance of the returns (``ValueNorm``, MAPPO's debiased EMA), and its
  outputs are turned back into returns wherever SB3 reads them during a rollout (the values
  stored with each sample, truncated episodes' bootstrap values, the last values for GAE), so
  advantages and returns are computed in the reward's own scale as before. The statistics
  are updated once per update, from the rollout's returns, before its epochs (MAPPO updates
  them every mini-batch; once per update keeps the targets the same across the epochs). They
  are saved with the model, so a resumed run goes on with them; the policy file (the actor
  and the raw critic) is unchanged in layout, and no evaluation reads the critic.

With all five off, ``train()`` is SB3's own (the ``paper`` preset). The last update's
statistics (approximate KL, policy std, clip fraction, …) are kept in ``last_update``
for the training curve.
"""

from __future__ import annotations

from contextlib import contextmanager

import numpy as np
import torch as th
from stable_baselines3 import PPO
from stable_baselines3.common.utils import explained_variance
from torch.nn import functional as F

from mrsan.env.observations import GLOBAL_KEY
from mrsan.marl.imitation import actor_mse
from mrsan.models.obs_layout import split_global


def active_mask(global_obs: th.Tensor, num_robots: int, num_humans: int) -> th.Tensor:
    """1.0 for a robot still navigating, 0.0 for one parked at its goal ([B] float)."""
    robots, _humans, robot_id = split_global(global_obs, num_robots, num_humans)
    at_goal = (robots[..., -1] * robot_id).sum(-1)
    return (at_goal < 0.5).float()


class TrainingDiverged(ValueError):
    """A loss or a parameter became NaN/inf: the update that made it is not kept."""


def _masked_mean(x: th.Tensor, mask: th.Tensor) -> th.Tensor:
    return (x * mask).sum() / mask.sum().clamp(min=1.0)


class ValueNorm:
    """Running mean and variance of the value targets (MAPPO's ``ValueNorm``: an EMA with
    ``beta`` close to 1, debiased, so that early on it is close to the mean of all targets seen).

    ``normalize`` / ``denormalize`` take numpy arrays or torch tensors; the variance is clamped
    at ``min_var`` so that a rollout with constant returns does not blow targets up. ``MAPPO``
    updates it once per PPO update (MAPPO's code: once per mini-batch), so with this ``beta`` it
    is in effect the mean and variance of all returns of the run so far. With it, the logged
    ``train/value_loss`` is in standardised units, not comparable with a run without it.
    """

    def __init__(self, beta: float = 0.99999, epsilon: float = 1e-5, min_var: float = 1e-2):
        self.beta, self.epsilon, self.min_var = float(beta), float(epsilon), float(min_var)
        self.running_mean = self.running_mean_sq = self.debiasing_term = 0.0

    def update(self, targets) -> None:
        x = np.asarray(targets, dtype=np.float64).ravel()
        if x.size == 0 or not np.isfinite(x).all():
            raise TrainingDiverged(f"value targets must be finite and non-empty (got {x.size} values, "
                                   f"{int((~np.isfinite(x)).sum())} non-finite)")
        w = self.beta
        self.running_mean = w * self.running_mean + (1 - w) * float(x.mean())
        self.running_mean_sq = w * self.running_mean_sq + (1 - w) * float((x * x).mean())
        self.debiasing_term = w * self.debiasing_term + (1 - w)

    def mean_std(self) -> tuple[float, float]:
        if self.debiasing_term == 0.0:
            return 0.0, 1.0  # nothing seen yet: the identity
        d = max(self.debiasing_term, self.epsilon)
        mean, mean_sq = self.running_mean / d, self.running_mean_sq / d
        return mean, float(np.sqrt(max(mean_sq - mean * mean, self.min_var)))

    def normalize(self, x):
        mean, std = self.mean_std()
        return (x - mean) / std

    def denormalize(self, x):
        mean, std = self.mean_std()
        return x * std + mean


@contextmanager
def _values_denormalized(policy, value_norm: ValueNorm):
    """While a rollout is collected, the policy's values come out in the returns' scale."""
    forward, predict_values = policy.forward, policy.predict_values
    own = {k: policy.__dict__[k] for k in ("forward", "predict_values") if k in policy.__dict__}  # e.g. a profiler's

    def denormalized_forward(*args, **kwargs):
        actions, values, log_prob = forward(*args, **kwargs)
        return actions, value_norm.denormalize(values), log_prob

    def denormalized_predict_values(*args, **kwargs):
        return value_norm.denormalize(predict_values(*args, **kwargs))

    policy.forward, policy.predict_values = denormalized_forward, denormalized_predict_values
    try:
        yield
    finally:
        del policy.forward, policy.predict_values  # back to the class's methods ...
        policy.__dict__.update(own)  # ... or to what was set on the instance before


class MAPPO(PPO):
    """SB3 PPO with MAPPO's active masks and separate actor/critic gradient clipping.

    :param active_masks: leave parked robots' samples out of the policy and entropy terms
    :param separate_grad_clip: clip the actor's and the critic's gradient norms separately
    :param critic_warmup_updates: updates at the start that train the critic only
    :param bc_coef: weight of the behaviour-cloning term (0: none)
    :param value_norm: the critic learns standardised returns (``ValueNorm``)
    :param num_robots: N (to read the at-goal flags in ``global``)
    :param num_humans: M (ditto)
    All other arguments are SB3 ``PPO``'s.
    """

    def __init__(self, *args, active_masks: bool = False, separate_grad_clip: bool = False,
                 critic_warmup_updates: int = 0, num_robots: int = 1, num_humans: int = 0,
                 bc_coef: float = 0.0, value_norm: bool = False, **kwargs):
        self.active_masks = bool(active_masks)
        self.value_normalizer = ValueNorm() if value_norm else None
        self.bc_coef = float(bc_coef)
        self.demonstrations: dict | None = None
        self.critic_warmup_updates = int(critic_warmup_updates)
        self.separate_grad_clip = bool(separate_grad_clip)
        self.num_robots, self.num_humans = int(num_robots), int(num_humans)
        self.last_update: dict[str, float] = {}
        super().__init__(*args, **kwargs)

    def _excluded_save_params(self) -> list[str]:
        return super()._excluded_save_params() + ["demonstrations", "_bc_generator"]

    def set_demonstrations(self, data: dict, seed: int = 0) -> None:
        """The demonstrations of the behaviour-cloning term: ``{"obs": {key: [S, ...]}, "actions": [S, A]}``."""
        self.demonstrations = {"obs": {k: th.as_tensor(v) for k, v in data["obs"].items()},
                               "actions": th.as_tensor(data["actions"])}
        self._bc_generator = th.Generator().manual_seed(int(seed))

    def _bc_loss(self, batch_size: int) -> th.Tensor:
        """The squared error of the actor's mean on a random mini-batch of demonstrations."""
        demos = self.demonstrations
        idx = th.randint(0, demos["actions"].shape[0], (batch_size,), generator=self._bc_generator)
        return actor_mse(self.policy, {k: v[idx] for k, v in demos["obs"].items()}, demos["actions"][idx])

    def collect_rollouts(self, *args, **kwargs) -> bool:
        if getattr(self, "value_normalizer", None) is None:
            return super().collect_rollouts(*args, **kwargs)
        with _values_denormalized(self.policy, self.value_normalizer):
            return super().collect_rollouts(*args, **kwargs)

    def train(self) -> None:
        if self.bc_coef > 0 and self.demonstrations is None:
            raise ValueError("ppo.bc_coef > 0 but no demonstrations were given (MAPPO.set_demonstrations)")
        value_norm = getattr(self, "value_normalizer", None)
        if value_norm is not None:
            value_norm.update(self.rollout_buffer.returns)
        if not (self.active_masks or self.separate_grad_clip or self.critic_warming_up() or self.bc_coef > 0
                or value_norm is not None):
            super().train()
            self._remember_sb3_stats()
        else:
            self._masked_train()
        self._check_finite()

    def critic_warming_up(self) -> bool:
        """True while the update about to run trains the critic only."""
        return self._n_updates // max(self.n_epochs, 1) < getattr(self, "critic_warmup_updates", 0)

    def _check_finite(self) -> None:
        """Raise ``TrainingDiverged`` naming the first non-finite parameter (checked after every update)."""
        for name, param in self.policy.named_parameters():
            if not th.isfinite(param).all():
                raise TrainingDiverged(f"training stopped: parameter {name} became NaN/inf in update "
                                       f"{self._n_updates // max(self.n_epochs, 1)}; lower ppo.learning_rate "
                                       "or check the reward for huge values")

    # ------------------------------------------------------------------------------
    def _remember_sb3_stats(self) -> None:
        values = self.logger.name_to_value
        self.last_update = {k: float(values[f"train/{k}"]) for k in ("approx_kl", "clip_fraction", "std",
                                                                      "explained_variance", "value_loss")
                            if f"train/{k}" in values}
        self.last_update["active_fraction"] = 1.0

    def _masked_train(self) -> None:
        """One PPO update (n_epochs passes over the buffer in mini-batches), CleanRL style."""
        policy = self.policy
        policy.set_training_mode(True)
        self._update_learning_rate(policy.optimizer)
        clip_range = self.clip_range(self._current_progress_remaining)
        actor_weight = 0.0 if self.critic_warming_up() else 1.0  # 0: the actor gets no gradient
        actor_params_all = policy.actor_parameters() if actor_weight == 0 else []
        if self.separate_grad_clip:  # MAPPOPolicy: actor and critic share no parameter
            actor_params, critic_params = policy.actor_parameters(), policy.critic_parameters()

        use_bc = getattr(self, "bc_coef", 0.0) > 0 and actor_weight > 0
        value_norm = getattr(self, "value_normalizer", None)
        pg_losses, value_losses, entropy_losses, clip_fractions, approx_kls, actives = [], [], [], [], [], []
        bc_losses = []
        first_update, epochs_done, stop = self._n_updates, 0, False
        for _epoch in range(self.n_epochs):
            for batch in self.rollout_buffer.get(self.batch_size):
                values, log_prob, entropy = policy.evaluate_actions(batch.observations, batch.actions)
                values = values.flatten()
                if self.active_masks and GLOBAL_KEY in batch.observations:
                    mask = active_mask(batch.observations[GLOBAL_KEY], self.num_robots, self.num_humans)
                else:
                    mask = th.ones_like(log_prob)
                n_active = mask.sum().clamp(min=1.0)

                # advantages normalized over the active samples only
                adv = batch.advantages
                if self.normalize_advantage and mask.sum() > 1:
                    mean = _masked_mean(adv, mask)
                    std = th.sqrt(_masked_mean((adv - mean) ** 2, mask) * n_active / (n_active - 1).clamp(min=1.0))
                    adv = (adv - mean) / (std + 1e-8)

                log_ratio = log_prob - batch.old_log_prob
                ratio = th.exp(log_ratio)
                with th.no_grad():
                    approx_kl = float(_masked_mean((ratio - 1) - log_ratio, mask))
                if self.target_kl is not None and actor_weight > 0 and approx_kl > 1.5 * self.target_kl:
                    stop = True  # SB3's early stop, before the step
                    break
                surrogate = th.min(adv * ratio, adv * th.clamp(ratio, 1 - clip_range, 1 + clip_range))
                policy_loss = -_masked_mean(surrogate, mask)
                entropy_loss = -_masked_mean(entropy if entropy is not None else -log_prob, mask)
                targets = batch.returns if value_norm is None else value_norm.normalize(batch.returns)
                value_loss = F.mse_loss(targets, values)  # parked robots still get the team bonus

                loss = actor_weight * (policy_loss + self.ent_coef * entropy_loss) + self.vf_coef * value_loss
                if use_bc:
                    bc_loss = self._bc_loss(len(log_prob))
                    loss = loss + self.bc_coef * bc_loss
                    bc_losses.append(float(bc_loss.detach()))
                if not th.isfinite(loss):
                    raise TrainingDiverged(f"training stopped: the loss became {float(loss)} in update "
                                           f"{self._n_updates // max(self.n_epochs, 1) + 1} (policy "
                                           f"{float(policy_loss):.3g}, value {float(value_loss):.3g}, entropy "
                                           f"{float(entropy_loss):.3g}); lower ppo.learning_rate or check the reward")
                policy.optimizer.zero_grad()
                loss.backward()
                if actor_weight == 0:
                    # the actor sits out of the optimizer step, so that Adam keeps no state for it: with
                    # zero gradients instead, its step count would run on while its moment estimates stay
                    # 0, and the bias correction would then make the first actor updates ~5x too large
                    for p in actor_params_all:
                        p.grad = None
                if self.separate_grad_clip:
                    th.nn.utils.clip_grad_norm_(actor_params, self.max_grad_norm)
                    th.nn.utils.clip_grad_norm_(critic_params, self.max_grad_norm)
                else:
                    th.nn.utils.clip_grad_norm_(policy.parameters(), self.max_grad_norm)
                policy.optimizer.step()

                approx_kls.append(approx_kl)
                with th.no_grad():
                    clip_fractions.append(float(_masked_mean((th.abs(ratio - 1) > clip_range).float(), mask)))
                pg_losses.append(float(policy_loss.detach()))
                value_losses.append(float(value_loss.detach()))
                entropy_losses.append(float(entropy_loss.detach()))
                actives.append(float(mask.mean()))
            epochs_done += 1
            if stop:
                break
        # _n_updates counts epochs as in SB3, n_epochs per update even when the update stopped
        # early, so that updates = _n_updates // n_epochs stays the count of updates
        self._n_updates = first_update + self.n_epochs

        stats = {"approx_kl": float(np.mean(approx_kls)), "clip_fraction": float(np.mean(clip_fractions)),
                 "policy_gradient_loss": float(np.mean(pg_losses)), "value_loss": float(np.mean(value_losses)),
                 "entropy_loss": float(np.mean(entropy_losses)), "active_fraction": float(np.mean(actives)),
                 "explained_variance": float(explained_variance(self.rollout_buffer.values.flatten(),
                                                                self.rollout_buffer.returns.flatten()))}
        if bc_losses:
            stats["bc_loss"] = float(np.mean(bc_losses))
        if value_norm is not None:
            stats["value_norm_mean"], stats["value_norm_std"] = value_norm.mean_std()
        if hasattr(policy, "log_std"):
            stats["std"] = float(th.exp(policy.log_std.detach()).mean())
        for k, v in stats.items():
            self.logger.record(f"train/{k}", v)
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/clip_range", clip_range)
        self.logger.record("train/actor_frozen", 1.0 - actor_weight)
        self.logger.record("train/epochs_done", epochs_done)
        self.last_update = stats
