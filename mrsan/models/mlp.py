"""Flat MLP extractors: the actor-side baseline and the centralized critic's default.

``MLPExtractor`` concatenates the masked egocentric features of every frame and slot
(plus the masks) and runs an MLP: no structure, for ablations and benchmarks.
``GlobalMLPExtractor`` reads only ``global`` (the MAPPO critic's joint state, CTDE).
"""

from __future__ import annotations

from typing import Sequence

import torch
from gymnasium import spaces
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

from mrsan.env.observations import (E_PX, E_PY, ENTITY_DIM, GLOBAL_KEY, HUMANS_KEY, ROBOT_GLOBAL_DIM, S_GX, S_GY,
                                    S_PX, S_PY, S_THETA)
from mrsan.models.ego_features import ego_features, entity_feat_dim, self_feat_dim
from mrsan.models.obs_layout import obs_dims, split_global

#: Columns the critic derives per robot row: goal offset g - p (2), its length, cos/sin(θ).
DERIVED_ROBOT_DIM = 5


def _mlp(in_dim: int, net_arch: Sequence[int], activation_fn: type[nn.Module]) -> nn.Sequential:
    if len(net_arch) == 0:
        raise ValueError("net_arch needs at least one layer (its last width is features_dim)")
    layers: list[nn.Module] = []
    for width in net_arch:
        layers += [nn.Linear(in_dim, int(width)), activation_fn()]
        in_dim = int(width)
    return nn.Sequential(*layers)


class MLPExtractor(BaseFeaturesExtractor):
    """Flat baseline over the local observation (reads only the local keys).

    Input = egocentric self features of all L frames, human and robot features of all
    frames and slots (zero where masked) and the masks, concatenated.

    :param observation_space: per-robot Dict space (with or without ``global``)
    :param net_arch: hidden widths; the last one is ``features_dim``
    :param activation_fn: activation class
    :param arena_features: add the arena centre (heading frame) and the distance from it to
        the self features (``ego_features(arena=True)``; off: the layout older checkpoints have)
    """

    def __init__(
        self,
        observation_space: spaces.Dict,
        net_arch: Sequence[int] = (256, 128),
        activation_fn: type[nn.Module] = nn.ReLU,
        arena_features: bool = False,
    ):
        net_arch = tuple(int(w) for w in net_arch)
        super().__init__(observation_space, net_arch[-1] if net_arch else 1)
        dims = obs_dims(observation_space)
        hist, m, k = dims.history, dims.num_humans, dims.num_other
        self.arena_features = bool(arena_features)
        self.input_dim = (hist * (self_feat_dim(self.arena_features) + 1)
                          + hist * (m + k) * (entity_feat_dim(dims.entity_dim) + 1))
        self.net = _mlp(self.input_dim, net_arch, activation_fn)

    def forward(self, observations: dict[str, torch.Tensor]) -> torch.Tensor:
        sf, sm, hf, hm, rf, rm = ego_features(observations, arena=self.arena_features)
        b = sf.shape[0]
        x = torch.cat(
            [sf.reshape(b, -1), sm, hf.reshape(b, -1), hm.reshape(b, -1), rf.reshape(b, -1), rm.reshape(b, -1)],
            dim=-1,
        )
        return self.net(x)


class GlobalMLPExtractor(BaseFeaturesExtractor):
    """MLP over the ``global`` joint state (the centralized critic; local keys ignored).

    Besides the raw vector it derives, per robot, the goal offset g-p, its length and
    cos/sin(theta), and puts *this* robot's row (picked by the one-hot id) in front, so
    the critic need not learn the indexing.

    :param observation_space: Dict space with ``global`` (and ``humans`` to read M from),
        or pass ``num_robots``/``num_humans`` explicitly
    :param net_arch: hidden widths; the last one is ``features_dim``
    :param position_scale: factor applied to every position (robots' and humans' x, y, the
        robots' goals) before the MLP, e.g. ``1 / circle_radius`` so that a Tanh layer does
        not start saturated on raw metres; 1.0 (default) reads raw world coordinates
    :param local_net_arch: if given, hidden widths of an ``MLPExtractor`` over this robot's own
        egocentric (local) observation, whose features are appended: MAPPO's agent-specific
        global state (joint state + the agent's own view); None (default): ``global`` only
    :param local_extractor: instead of that MLP, an actor extractor by config name
        (``st_transformer``, ``srnn``, ``mlp``; its own parameters, never the actor's) over
        the local observation, with ``local_extractor_kwargs``; exclusive with ``local_net_arch``.
        (``model.critic_kwargs.local_extractor: actor`` never reaches this class: the policy then
        feeds the critic the actor's features, ``MAPPOPolicy(critic_reads_actor_features=True)``)
    """

    def __init__(
        self,
        observation_space: spaces.Dict,
        net_arch: Sequence[int] = (256, 128),
        activation_fn: type[nn.Module] = nn.Tanh,
        num_robots: int | None = None,
        num_humans: int | None = None,
        position_scale: float = 1.0,
        local_net_arch: Sequence[int] | None = None,
        local_extractor: str | None = None,
        local_extractor_kwargs: dict | None = None,
    ):
        net_arch = tuple(int(w) for w in net_arch)
        if local_extractor is not None and local_net_arch:
            raise ValueError("critic_kwargs: give local_net_arch or local_extractor, not both")
        if local_extractor is not None:
            from mrsan.models import get_extractor_class

            local = get_extractor_class(local_extractor)(observation_space, **dict(local_extractor_kwargs or {}))
        else:
            local = MLPExtractor(observation_space, local_net_arch) if local_net_arch else None
        super().__init__(observation_space, (net_arch[-1] if net_arch else 1) + (local.features_dim if local else 0))
        self.local = local
        g = observation_space[GLOBAL_KEY].shape[0]
        if num_humans is None:
            num_humans = observation_space[HUMANS_KEY].shape[1] if HUMANS_KEY in observation_space.spaces else None
        if num_robots is None:
            if num_humans is None:
                raise ValueError("pass num_humans (the space has no 'humans' key to read it from)")
            num_robots = obs_dims(observation_space).num_robots
        self.num_robots, self.num_humans = int(num_robots), int(num_humans)
        self.robot_row = ROBOT_GLOBAL_DIM + DERIVED_ROBOT_DIM
        self.input_dim = g + (self.num_robots + 1) * self.robot_row
        self.net = _mlp(self.input_dim, net_arch, activation_fn)
        scale = torch.ones(g)
        if position_scale != 1.0:
            n, m = self.num_robots, self.num_humans
            for i in range(n):
                for col in (S_PX, S_PY, S_GX, S_GY):
                    scale[i * ROBOT_GLOBAL_DIM + col] = position_scale
            for j in range(m):
                for col in (E_PX, E_PY):
                    scale[n * ROBOT_GLOBAL_DIM + j * ENTITY_DIM + col] = position_scale
        self.register_buffer("input_scale", scale, persistent=False)

    def forward(self, observations: dict[str, torch.Tensor]) -> torch.Tensor:
        gv = observations[GLOBAL_KEY].float() * self.input_scale
        robots, _humans, rid = split_global(gv, self.num_robots, self.num_humans)
        dg = robots[..., S_GX:S_GY + 1] - robots[..., S_PX:S_PY + 1]
        dist = torch.sqrt((dg * dg).sum(-1, keepdim=True) + 1e-8)
        th = robots[..., S_THETA:S_THETA + 1]
        rows = torch.cat([robots, dg, dist, torch.cos(th), torch.sin(th)], dim=-1)  # [B, N, 15]
        own = (rid.unsqueeze(-1) * rows).sum(1)  # [B, 15]
        b = gv.shape[0]
        joint = self.net(torch.cat([gv, own, rows.reshape(b, -1)], dim=-1))
        return joint if self.local is None else torch.cat([joint, self.local(observations)], dim=-1)
