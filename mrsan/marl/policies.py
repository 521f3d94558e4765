"""MAPPO actor-critic policy for SB3's PPO: decentralized actor, centralized critic (CTDE).

``MAPPOPolicy`` is an ``ActorCriticPolicy`` whose

* actor reads only the robot's own local observation (:data:`LOCAL_KEYS`) through
  ``features_extractor_class`` (default :class:`~mrsan.models.st_transformer.STTransformer`);
* critic reads ``global`` through its own extractor ``critic_extractor_class`` (default
  :class:`~mrsan.models.mlp.GlobalMLPExtractor`), so actor and critic share no parameter.

``centralized_critic=False`` gives the SAMARL-PPO row: the critic is a separate
extractor of the actor's class on the local observation.

``critic_reads_actor_features=True`` (config: ``model.critic_kwargs: {local_extractor: actor}``;
issue 29) gives the centralized critic the actor's view features, detached, beside its own
extractor's output, instead of a second extractor of its own over the same view: the actor's
extractor runs once per sample for both heads, the value loss never reaches the actor's
parameters, and the critic's trainable parameters are its joint-state extractor and heads.

Execution needs only the local keys: :meth:`MAPPOPolicy.actor_forward` takes a dict of
local tensors, :meth:`MAPPOPolicy.predict_local` takes numpy, and
:meth:`MAPPOPolicy.actor_module` returns an :class:`ActorModule` (an ``nn.Module``
sharing the actor's parameters) that ``torch.export.export`` can export.

PPO settings (the paper's and the default ones) live only in ``mrsan/marl/train_config.py``.
The action head's output gain 0.01 (paper §V-A) is
SB3's default with ``ortho_init=True`` (which also re-initialises every ``nn.Linear``
inside the extractors, orthogonal with gain sqrt(2) and zero bias).
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3.common.distributions import DiagGaussianDistribution
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.preprocessing import preprocess_obs
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor, MlpExtractor
from stable_baselines3.common.utils import is_vectorized_observation, obs_as_tensor
from stable_baselines3.common.type_aliases import Schedule
from torch import nn

from mrsan.models.mlp import GlobalMLPExtractor
from mrsan.env.observations import LOCAL_KEYS
from mrsan.models.st_transformer import STTransformer

#: Output-layer gain of the action head (paper §V-A; SB3's default with ortho_init).
ACTION_NET_GAIN = 0.01
# predict_local pads a batch to a multiple of this many rows: CPU kernels round differently
# for some batch sizes (1-6e-7 in the action), so without it an episode's actions would depend
# on how many robots/episodes share its forward pass. On AVX2 CPUs a minimum of 4 rows was
# enough; on an AVX-512 Xeon one row padded to 8 still differed from the same row in a 96-row
# batch by 1-4e-7, padded to 16 it did not; on an AVX-512 AMD EPYC even 17 rows differed from
# the same rows in a 96-row batch (1.2e-7, STTransformer; 4 of 180 batch sizes and offsets),
# and padding every batch to a multiple of 8 or 16 rows removed it for all three actors
# (tests/test_policies.py::test_predict_local_is_batch_invariant)
MIN_PREDICT_ROWS = 16


class DiscMean(nn.Module):
    """The Gaussian's mean inside the unit disc, direction kept: u -> u·tanh(|u|)/|u|.

    The env scales a sampled waypoint onto the disc by its norm (SPEC §3), so nothing bounds
    the mean's norm; PPO lets it drift outward, and the spread of *directions* shrinks as
    std/|mean| (a mean norm of 4 with std 0.6 explores ±9°). Bounding the mean keeps the
    exploration in direction alive. Only the mean is transformed, so the action's log-prob
    stays the plain Gaussian one (no change of variables).
    """

    def forward(self, u: torch.Tensor) -> torch.Tensor:
        norm = torch.linalg.vector_norm(u, dim=-1, keepdim=True)
        return u * (torch.tanh(norm) / norm.clamp_min(1e-6))


#: ``action_mean`` choices: the action head's output as the mean, or bounded by ``DiscMean``.
ACTION_MEANS = ("linear", "disc")


class MAPPOPolicy(ActorCriticPolicy):
    """Actor on the local observation, critic on ``global`` (or local, see ``centralized_critic``).

    All ``ActorCriticPolicy`` arguments apply, plus:

    :param critic_extractor_class: the critic's features extractor. Default:
        ``GlobalMLPExtractor`` when ``centralized_critic`` else ``features_extractor_class``.
    :param critic_extractor_kwargs: its kwargs. Default: ``{}`` when centralized, else
        ``features_extractor_kwargs``.
    :param centralized_critic: True: MAPPO / CTDE (critic reads ``global``); False: the
        SAMARL-PPO row (critic = a separate copy of the actor's extractor class).
    :param action_mean: ``linear`` (SB3's: the action head's output is the mean) or ``disc``
        (the mean is bounded to the unit disc, see ``DiscMean``).
    :param critic_reads_actor_features: the critic's input is its extractor's output and the
        actor extractor's features, detached (needs ``centralized_critic``; see the module doc).

    ``share_features_extractor`` must stay False (actor and critic never share parameters).
    """

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        lr_schedule: Schedule,
        net_arch: list[int] | dict[str, list[int]] | None = None,
        activation_fn: type[nn.Module] = nn.Tanh,
        ortho_init: bool = True,
        use_sde: bool = False,
        log_std_init: float = 0.0,
        full_std: bool = True,
        use_expln: bool = False,
        squash_output: bool = False,
        features_extractor_class: type[BaseFeaturesExtractor] = STTransformer,
        features_extractor_kwargs: dict[str, Any] | None = None,
        share_features_extractor: bool = False,
        normalize_images: bool = True,
        optimizer_class: type[torch.optim.Optimizer] = torch.optim.Adam,
        optimizer_kwargs: dict[str, Any] | None = None,
        critic_extractor_class: type[BaseFeaturesExtractor] | None = None,
        critic_extractor_kwargs: dict[str, Any] | None = None,
        centralized_critic: bool = True,
        action_mean: str = "linear",
        critic_reads_actor_features: bool = False,
    ):
        if share_features_extractor:
            raise ValueError("MAPPOPolicy never shares the features extractor between actor and critic")
        if critic_reads_actor_features and not centralized_critic:
            raise ValueError("critic_reads_actor_features needs centralized_critic=True (a local critic reading "
                             "only the actor's detached features could not learn features of its own)")
        self.critic_reads_actor_features = bool(critic_reads_actor_features)
        # plain attributes, read by _build() (which ActorCriticPolicy.__init__ calls)
        self.critic_extractor_class = critic_extractor_class
        self.critic_extractor_kwargs = critic_extractor_kwargs
        self.centralized_critic = bool(centralized_critic)
        if action_mean not in ACTION_MEANS:
            raise ValueError(f"action_mean={action_mean!r} is not allowed; choose one of {list(ACTION_MEANS)}")
        self.action_mean = action_mean
        super().__init__(
            observation_space,
            action_space,
            lr_schedule,
            net_arch=net_arch,
            activation_fn=activation_fn,
            ortho_init=ortho_init,
            use_sde=use_sde,
            log_std_init=log_std_init,
            full_std=full_std,
            use_expln=use_expln,
            squash_output=squash_output,
            features_extractor_class=features_extractor_class,
            features_extractor_kwargs=features_extractor_kwargs,
            share_features_extractor=False,
            normalize_images=normalize_images,
            optimizer_class=optimizer_class,
            optimizer_kwargs=optimizer_kwargs,
        )

    # --- construction -------------------------------------------------------------

    def _critic_class_and_kwargs(self) -> tuple[type[BaseFeaturesExtractor], dict[str, Any]]:
        cls = self.critic_extractor_class
        kwargs = self.critic_extractor_kwargs
        if cls is None:
            cls = GlobalMLPExtractor if self.centralized_critic else self.features_extractor_class
        if kwargs is None:
            kwargs = {} if (self.centralized_critic or self.critic_extractor_class is not None) else dict(self.features_extractor_kwargs)
        return cls, dict(kwargs)

    def make_critic_extractor(self) -> BaseFeaturesExtractor:
        cls, kwargs = self._critic_class_and_kwargs()
        return cls(self.observation_space, **kwargs)

    def _build_mlp_extractor(self) -> None:
        # SB3's MlpExtractor assumes one feature width; build the value side on the critic's.
        pi_dim = self.pi_features_extractor.features_dim
        vf_dim = self.vf_features_extractor.features_dim + (pi_dim if self.critic_reads_actor_features else 0)
        self.mlp_extractor = MlpExtractor(pi_dim, net_arch=self.net_arch, activation_fn=self.activation_fn, device=self.device)
        if vf_dim != pi_dim:
            vf_side = MlpExtractor(vf_dim, net_arch=self.net_arch, activation_fn=self.activation_fn, device=self.device)
            self.mlp_extractor.value_net = vf_side.value_net
            self.mlp_extractor.latent_dim_vf = vf_side.latent_dim_vf

    def _build(self, lr_schedule: Schedule) -> None:
        # replace the second copy of the actor's extractor that ActorCriticPolicy made
        # before the heads, the orthogonal init and the optimizer are built
        self.vf_features_extractor = self.make_critic_extractor()
        super()._build(lr_schedule)
        if self.action_mean == "disc":  # same Linear (already initialised, in the optimizer), bounded
            self.action_net = nn.Sequential(self.action_net, DiscMean())

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(
            dict(
                critic_extractor_class=self.critic_extractor_class,
                critic_extractor_kwargs=self.critic_extractor_kwargs,
                centralized_critic=self.centralized_critic,
                action_mean=self.action_mean,
                critic_reads_actor_features=self.critic_reads_actor_features,
            )
        )
        return data

    # --- observations -------------------------------------------------------------

    def obs_to_tensor(self, observation):
        """SB3's conversion, also for a zero-size key (``humans`` in a robots-only world).

        SB3 reshapes every key to ``(-1, *shape)``, which numpy cannot do for an empty array;
        when a key is empty the batch size is read from a non-empty key and given explicitly.
        """
        if isinstance(observation, dict) and isinstance(self.observation_space, spaces.Dict):
            shapes = {k: self.observation_space[k].shape for k in observation}
            sized = [k for k in observation if np.prod(shapes[k]) > 0]
            if sized and len(sized) < len(observation):
                k0 = sized[0]
                first = np.asarray(observation[k0])
                vectorized = is_vectorized_observation(first, self.observation_space[k0])
                batch = first.size // int(np.prod(shapes[k0]))
                arrays = {k: np.asarray(v).reshape((batch, *shapes[k])) for k, v in observation.items()}
                return obs_as_tensor(arrays, self.device), vectorized
        return super().obs_to_tensor(observation)

    # --- training-time extractors -------------------------------------------------

    def set_training_extractors(self, twins: Mapping[int, Any]) -> None:
        """Callables used in place of the extractors (keyed by ``id``) in ``extract_features``,
        i.e. in the rollout and the update only (``mrsan.marl.compiled``). A plain dict, so
        they are neither submodules nor saved."""
        self.__dict__["_training_extractors"] = dict(twins)

    def extract_features(self, obs, features_extractor: BaseFeaturesExtractor | None = None):
        """``(actor features, critic input)``, or one of them for ``features_extractor`` =
        the actor's or the critic's extractor. The critic's input is its extractor's output,
        followed by the actor's features (detached) under ``critic_reads_actor_features``."""
        twins = self.__dict__.get("_training_extractors") or {}
        if not twins and not self.critic_reads_actor_features:
            return super().extract_features(obs, features_extractor)
        pre = preprocess_obs(obs, self.observation_space, normalize_images=self.normalize_images)
        run = lambda m: twins.get(id(m), m)(pre)  # noqa: E731
        if features_extractor is not None and features_extractor is not self.vf_features_extractor:
            return run(features_extractor)
        pi = run(self.pi_features_extractor) if (features_extractor is None or self.critic_reads_actor_features) else None
        vf = self.critic_input(run(self.vf_features_extractor), pi)
        return (pi, vf) if features_extractor is None else vf

    def critic_input(self, critic_features: torch.Tensor, actor_features: torch.Tensor | None) -> torch.Tensor:
        """What the critic's MLP reads: its extractor's features, and under
        ``critic_reads_actor_features`` the actor's features detached (no value gradient
        reaches the actor)."""
        if not self.critic_reads_actor_features:
            return critic_features
        return torch.cat([critic_features, actor_features.detach()], dim=-1)

    def predict_values(self, obs) -> torch.Tensor:
        """The values, eagerly as SB3 computes them (never through the training twins: SB3
        calls this on batches of any size, the truncated episodes' last states, on which a
        static-shape compiled twin would recompile)."""
        if not self.critic_reads_actor_features:
            return super().predict_values(obs)
        pre = preprocess_obs(obs, self.observation_space, normalize_images=self.normalize_images)
        vf = self.critic_input(self.vf_features_extractor(pre), self.pi_features_extractor(pre))
        return self.value_net(self.mlp_extractor.forward_critic(vf))

    # --- parameter groups ---------------------------------------------------------

    def actor_parameters(self) -> list[nn.Parameter]:
        """Every parameter the action distribution depends on."""
        mods: list[nn.Module] = [self.pi_features_extractor, self.mlp_extractor.policy_net, self.action_net]
        params = [p for m in mods for p in m.parameters()]
        if isinstance(self.log_std, nn.Parameter):
            params.append(self.log_std)
        return params

    def critic_parameters(self) -> list[nn.Parameter]:
        """Every parameter the value depends on."""
        mods = [self.vf_features_extractor, self.mlp_extractor.value_net, self.value_net]
        return [p for m in mods for p in m.parameters()]

    # --- decentralized execution --------------------------------------------------

    @staticmethod
    def _local_tensors(obs: Mapping[str, Any], device: torch.device) -> dict[str, torch.Tensor]:
        missing = [k for k in LOCAL_KEYS if k not in obs]
        if missing:
            raise KeyError(f"local observation lacks {missing}")
        return {k: torch.as_tensor(obs[k], device=device).float() for k in LOCAL_KEYS}

    def actor_forward(self, local_obs: Mapping[str, torch.Tensor], deterministic: bool = True) -> torch.Tensor:
        """Actions from the local keys only (batched tensors; ``global`` is never needed).

        Returns the raw distribution output (not clipped to the action space), as
        ``ActorCriticPolicy._predict`` does.
        """
        features = self.pi_features_extractor(self._local_tensors(local_obs, self.device))
        latent = self.mlp_extractor.forward_actor(features)
        return self._get_action_dist_from_latent(latent).get_actions(deterministic=deterministic)

    def actor_mean(self, local_obs: Mapping[str, torch.Tensor]) -> torch.Tensor:
        """The action head's output (the Gaussian mean for Box actions) from the local keys."""
        features = self.pi_features_extractor(self._local_tensors(local_obs, self.device))
        return self.action_net(self.mlp_extractor.forward_actor(features))

    def predict_local(self, local_obs: Mapping[str, np.ndarray], deterministic: bool = True) -> np.ndarray:
        """Numpy in, numpy out, clipped to the action space like ``PPO.predict``.

        Accepts one observation (the space's shapes) or a batch. A row's action does not
        depend on the rest of the batch, bit for bit: every batch is padded to a multiple of
        :data:`MIN_PREDICT_ROWS` rows.
        """
        x = {k: np.asarray(local_obs[k], dtype=np.float32) for k in LOCAL_KEYS}
        single = x[LOCAL_KEYS[0]].ndim == len(self.observation_space[LOCAL_KEYS[0]].shape)
        if single:
            x = {k: v[None] for k, v in x.items()}
        rows = x[LOCAL_KEYS[0]].shape[0]
        padded = -(-rows // MIN_PREDICT_ROWS) * MIN_PREDICT_ROWS
        if rows < padded:  # repeat the last row: batch-size-independent rounding
            x = {k: np.concatenate([v, np.repeat(v[-1:], padded - rows, axis=0)]) for k, v in x.items()}
        if self.training:  # set_training_mode walks every module: once, not once per decision
            self.set_training_mode(False)
        with torch.no_grad():
            act = self.actor_forward(x, deterministic=deterministic).cpu().numpy()
        act = act[:rows].reshape((-1, *self.action_space.shape))
        if isinstance(self.action_space, spaces.Box):
            act = self.unscale_action(act) if self.squash_output else np.clip(act, self.action_space.low, self.action_space.high)
        return act[0] if single else act

    def actor_module(self, clip: bool = True) -> "ActorModule":
        """An ``nn.Module`` computing the deterministic action from the local tensors."""
        return ActorModule(self, clip=clip)


class ActorModule(nn.Module):
    """The deterministic actor alone: ``forward(local_obs_dict) -> action [B, act_dim]``.

    Shares the policy's actor modules (no copy): the Gaussian's mean, clipped to the Box
    action space's bounds with ``clip=True`` (what ``PPO.predict`` returns). Exportable with
    ``torch.export.export(module, (local_obs_dict,))``.
    """

    def __init__(self, policy: MAPPOPolicy, clip: bool = True):
        super().__init__()
        if not isinstance(policy.action_dist, DiagGaussianDistribution) or not isinstance(policy.action_space, spaces.Box):
            raise ValueError(f"ActorModule takes a Box action space with a Gaussian policy (the env's); got "
                             f"{type(policy.action_space).__name__} with {type(policy.action_dist).__name__}")
        self.features_extractor = policy.pi_features_extractor
        self.policy_net = policy.mlp_extractor.policy_net
        self.action_net = policy.action_net
        self.clip = bool(clip)
        space = policy.action_space
        self.register_buffer("low", torch.as_tensor(space.low, dtype=torch.float32).reshape(-1), persistent=False)
        self.register_buffer("high", torch.as_tensor(space.high, dtype=torch.float32).reshape(-1), persistent=False)

    def forward(self, local_obs: dict[str, torch.Tensor]) -> torch.Tensor:
        obs = {k: local_obs[k].float() for k in LOCAL_KEYS}
        out = self.action_net(self.policy_net(self.features_extractor(obs)))
        return torch.maximum(torch.minimum(out, self.high), self.low) if self.clip else out


__all__ = ["MAPPOPolicy", "ActorModule", "DiscMean", "ACTION_MEANS", "ACTION_NET_GAIN"]
