"""CADRL baseline (Chen et al. 2017, as implemented in CrowdNav's ``crowd_nav/policy/cadrl.py``).

A pairwise value network V(s, õ) over the agent-centric *joint state* of the robot and one
other agent, composed over several neighbours by a minimum, and a one-step lookahead over
81 holonomic velocity actions:

* **joint state** (13 dims, CrowdNav's ``rotate()`` ordering): ``dg, v_pref, theta, radius,
  vx, vy, px1, py1, vx1, vy1, radius1, da, radius_sum``, rotated into the frame whose
  x-axis points from the robot to its goal. ``theta`` is the robot's heading relative to that
  axis (CrowdNav's "unicycle" entry; its holonomic variant zeroes it — our robots do have a
  heading, with turn limits and a FOV, so we keep it).
* **value network**: MLP 13→150→100→100→1 with ReLU (CrowdNav ``mlp_dims = 150, 100, 100, 1``).
* **actions**: stop + 5 exponentially spaced speeds ``(e^{(i+1)/5} − 1)/(e − 1)·v_pref`` ×
  16 headings uniform in [0, 2π) (holonomic, world frame) = 81.
* **lookahead**: the robot moves with the action's ideal velocity for one Δt; every agent it
  *sees* in its own current frame (humans and other robots inside its FOV and range, from the
  observation masks — no ``global``, no simulator peek) moves with constant velocity. The
  action's value is ``R(s') + γ^{Δt·v_pref} · min_j V(s', õ'_j)``, or just ``R(s')`` when the
  lookahead predicts a terminal event (goal reached or collision): a parked or collided robot
  gets nothing more in this env (CrowdNav always bootstraps; we do not add value past a
  terminal state).
* **lookahead reward** ``R`` (``cadrl.reward``): ``env`` follows the env's reward (SPEC §5,
  numbers read from EnvConfig), first matching case wins: goal reached (distance < radius)
  → ``reward_goal``; collision with any visible human or robot → ``reward_collision``;
  surface distance d to the closest visible human ≤ ``discomfort_dist`` →
  ``max(−1/d, discomfort_min_penalty)``; otherwise ``progress_weight``·(progress to the
  goal). The team bonus (all robots at goal) is not predicted: a robot cannot see the
  others' goals. ``crowdnav`` is CrowdNav's ``crowd_sim`` reward instead: collision → −0.25,
  goal → +1, d < 0.2 m → (d − 0.2)·0.5·Δt, otherwise 0. Either way distances are the
  closest approach during the step (CrowdNav's ``compute_reward``), not only the
  end-of-step positions the env checks, and training uses the same reward (for
  ``crowdnav`` rebuilt from the env's per-step info).
* **no visible neighbour**: the robot is paired with a dummy agent standing still
  ``sensor_range`` metres straight behind it (opposite its goal direction), so V is the value
  of the robot alone with an agent that never matters.

The chosen velocity goes through the robot dynamics of SPEC §2 via ``velocity_action``
(direct action mode): the lookahead assumes the ideal velocity, the env executes what the
acceleration and turning limits allow. Several robots share one network (parameter sharing);
each decides from its own observation only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, Mapping

import numpy as np
import torch
import torch.nn as nn

from mrsan.env.config import EnvConfig, make_env_config
from mrsan.env.observations import LOCAL_KEYS
from mrsan.eval.policy import LocalObs, Policy, velocity_action
from mrsan.typed_config import ConfigError, from_mapping, to_dict

SELF_STATE_DIM = 6
OTHER_STATE_DIM = 7
JOINT_STATE_DIM = SELF_STATE_DIM + OTHER_STATE_DIM  # 13
JOINT_STATE_NAMES = ("dg", "v_pref", "theta", "radius", "vx", "vy",
                     "px1", "py1", "vx1", "vy1", "radius1", "da", "radius_sum")
CHECKPOINT_KIND = "mrsan-cadrl"
CHECKPOINT_VERSION = 1


@dataclass(frozen=True)
class CADRLConfig:
    """Every CADRL number (the YAML ``cadrl:`` section). Defaults are CrowdNav's
    (``policy.config``, ``train.config``) except the episode budgets, scaled down to fit
    about 15 minutes of one CPU core per configuration (see the shipped configs)."""

    # --- policy (CrowdNav policy.config) ---
    gamma: float = 0.9
    mlp_dims: tuple[int, ...] = (150, 100, 100, 1)
    speed_samples: int = 5
    rotation_samples: int = 16
    # --- imitation learning (CrowdNav: il_episodes 3000, il_epochs 50, lr 0.01, safety 0.15) ---
    il_episodes: int = 3000
    il_epochs: int = 50
    il_learning_rate: float = 0.01
    il_safety_space: float = 0.15
    # who demonstrates in imitation: "full" = ORCA seeing every agent (privileged, CrowdNav's
    # practice: the demonstrator is not limited by the robot's sensor); "fov" = ORCA on the
    # robot's own FOV view. The samples recorded are always the robot's own FOV view.
    il_demonstrator: Literal["full", "fov"] = "full"
    # --- deep V-learning (CrowdNav train.config) ---
    rl_episodes: int = 10000
    rl_learning_rate: float = 0.001
    momentum: float = 0.9
    batch_size: int = 100
    train_batches: int = 100
    sample_episodes: int = 1
    target_update_interval: int = 50
    capacity: int = 100000
    epsilon_start: float = 0.5
    epsilon_end: float = 0.1
    epsilon_decay: int = 4000
    # --- reward CADRL learns and looks ahead with (see the module doc): "crowdnav" =
    # CrowdNav's crowd_sim reward (goal +1, collision -0.25, discomfort (d - 0.2)·0.5·Δt
    # below 0.2 m, otherwise 0), rebuilt from the env's per-step info; "env" = SPEC §5
    # numbers from EnvConfig.
    reward: Literal["env", "crowdnav"] = "crowdnav"
    # --- value units (ours): the network outputs V / value_scale. SPEC §5 rewards are ~20x
    # CrowdNav's; CrowdNav's SGD (lr 0.01) diverges on them unscaled, so with reward "env"
    # use value_scale 20 (= |reward_collision|). CrowdNav's reward needs none (1).
    value_scale: float = 1.0
    crowdnav_success_reward: float = 1.0
    crowdnav_collision_penalty: float = -0.25
    crowdnav_discomfort_dist: float = 0.2
    crowdnav_discomfort_factor: float = 0.5
    # --- bookkeeping (ours) ---
    log_interval: int = 10            # RL episodes per CSV row
    checkpoint_minutes: float = 3.0   # wall-clock interval between checkpoints
    resume_refill_episodes: int = 10  # replay is not checkpointed: refill it on resume
    seed: int = 0

    def validate(self) -> None:
        def need(ok: bool, key: str, allowed: str) -> None:
            if not ok:
                raise ConfigError(f"{key}={getattr(self, key)!r} is not allowed; {allowed}")

        need(0.0 < self.gamma <= 1.0, "gamma", "must be in (0, 1]")
        need(len(self.mlp_dims) >= 1 and self.mlp_dims[-1] == 1 and min(self.mlp_dims) >= 1,
             "mlp_dims", "a list of positive layer widths ending in 1")
        need(self.speed_samples >= 1, "speed_samples", "must be >= 1")
        need(self.rotation_samples >= 1, "rotation_samples", "must be >= 1")
        for key in ("il_episodes", "il_epochs", "rl_episodes", "resume_refill_episodes"):
            need(getattr(self, key) >= 0, key, "must be >= 0")
        for key in ("batch_size", "train_batches", "sample_episodes", "target_update_interval",
                    "capacity", "log_interval"):
            need(getattr(self, key) >= 1, key, "must be >= 1")
        need(self.epsilon_decay >= 0, "epsilon_decay", "must be >= 0")
        for key in ("epsilon_start", "epsilon_end"):
            need(0.0 <= getattr(self, key) <= 1.0, key, "must be in [0, 1]")
        for key in ("il_learning_rate", "rl_learning_rate", "checkpoint_minutes", "value_scale"):
            need(getattr(self, key) > 0.0, key, "must be > 0")
        need(0.0 <= self.momentum < 1.0, "momentum", "must be in [0, 1)")
        need(self.il_safety_space >= 0.0, "il_safety_space", "must be >= 0")

    @property
    def num_actions(self) -> int:
        return self.speed_samples * self.rotation_samples + 1

    def epsilon(self, episode: int) -> float:
        """CrowdNav's linear decay from ``epsilon_start`` to ``epsilon_end`` over ``epsilon_decay``."""
        if episode < self.epsilon_decay:
            return self.epsilon_start + (self.epsilon_end - self.epsilon_start) / self.epsilon_decay * episode
        return self.epsilon_end

    def replace(self, **changes: Any) -> "CADRLConfig":
        return make_cadrl_config(to_dict(self) | changes)


#: keys added after checkpoints were first written, with the value those checkpoints used
ADDED_KEYS = {"il_demonstrator": "fov"}


def make_cadrl_config(data: Mapping[str, Any] | None = None, **overrides: Any) -> CADRLConfig:
    merged = dict(data or {})
    merged.update(overrides)
    return from_mapping(CADRLConfig, merged, prefix="cadrl.")


# ----------------------------------------------------------------------------- network
class ValueNetwork(nn.Module):
    """CrowdNav's ``ValueNetwork``: an MLP with ReLU between layers, none after the last."""

    def __init__(self, input_dim: int = JOINT_STATE_DIM, mlp_dims: tuple[int, ...] = (150, 100, 100, 1)):
        super().__init__()
        dims = [input_dim, *mlp_dims]
        layers: list[nn.Module] = []
        for i in range(len(dims) - 1):
            layers.append(nn.Linear(dims[i], dims[i + 1]))
            if i != len(dims) - 2:
                layers.append(nn.ReLU())
        self.value_network = nn.Sequential(*layers)

    def forward(self, state: torch.Tensor) -> torch.Tensor:
        return self.value_network(state)


def min_pair_value(model: nn.Module, pairs: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """min over valid pairs of the network output: pairs [..., K, 13], mask [..., K] -> [...]
    (in network units: multiply by ``value_scale`` for V in reward units)."""
    v = model(pairs).squeeze(-1)
    v = v.masked_fill(~mask, float("inf"))
    return v.min(dim=-1).values


# ----------------------------------------------------------------------------- geometry
def build_action_space(v_pref: float, speed_samples: int = 5, rotation_samples: int = 16) -> np.ndarray:
    """[1 + S·R, 2] world-frame velocities: stop first, then every (heading, speed) pair in
    CrowdNav's ``itertools.product(rotations, speeds)`` order."""
    speeds = [(math.exp((i + 1) / speed_samples) - 1.0) / (math.e - 1.0) * v_pref
              for i in range(speed_samples)]
    rotations = np.linspace(0.0, 2.0 * np.pi, rotation_samples, endpoint=False)
    acts = [(0.0, 0.0)]
    for rot in rotations:
        for s in speeds:
            acts.append((s * math.cos(rot), s * math.sin(rot)))
    return np.asarray(acts, dtype=np.float64)


def rotate(self_state: np.ndarray, other: np.ndarray) -> np.ndarray:
    """CrowdNav's ``rotate()``: world-frame states -> the 13-dim agent-centric joint state.

    ``self_state`` [..., 9] = px, py, vx, vy, radius, gx, gy, v_pref, theta (world frame);
    ``other`` [..., 5] = px, py, vx, vy, radius (world frame, absolute position). Leading
    shapes broadcast. Output [..., 13] in ``JOINT_STATE_NAMES`` order.
    """
    s = np.asarray(self_state, dtype=np.float64)
    o = np.asarray(other, dtype=np.float64)
    dx = s[..., 5] - s[..., 0]
    dy = s[..., 6] - s[..., 1]
    rot = np.arctan2(dy, dx)
    c, sn = np.cos(rot), np.sin(rot)
    dg = np.hypot(dx, dy)
    v_pref = s[..., 7]
    vx = s[..., 2] * c + s[..., 3] * sn
    vy = s[..., 3] * c - s[..., 2] * sn
    radius = s[..., 4]
    theta = (s[..., 8] - rot + np.pi) % (2.0 * np.pi) - np.pi
    rx = o[..., 0] - s[..., 0]
    ry = o[..., 1] - s[..., 1]
    vx1 = o[..., 2] * c + o[..., 3] * sn
    vy1 = o[..., 3] * c - o[..., 2] * sn
    px1 = rx * c + ry * sn
    py1 = ry * c - rx * sn
    radius1 = o[..., 4]
    da = np.hypot(rx, ry)
    parts = (dg, v_pref, theta, radius, vx, vy, px1, py1, vx1, vy1, radius1, da, radius + radius1)
    shape = np.broadcast_shapes(*(p.shape for p in parts))
    return np.stack([np.broadcast_to(p, shape) for p in parts], axis=-1)


def dummy_agent(self_state: np.ndarray, distance: float, radius: float) -> np.ndarray:
    """[..., 5] a still agent ``distance`` m straight behind the robot (away from its goal)."""
    s = np.asarray(self_state, dtype=np.float64)
    dx = s[..., 0] - s[..., 5]
    dy = s[..., 1] - s[..., 6]
    n = np.hypot(dx, dy)
    far = n > 1e-6
    ux = np.where(far, dx / np.where(far, n, 1.0), -np.cos(s[..., 8]))
    uy = np.where(far, dy / np.where(far, n, 1.0), -np.sin(s[..., 8]))
    out = np.zeros(s.shape[:-1] + (5,))
    out[..., 0] = s[..., 0] + distance * ux
    out[..., 1] = s[..., 1] + distance * uy
    out[..., 4] = radius
    return out


def neighbour_states(obs: Mapping[str, LocalObs], agents: list[str], env_cfg: EnvConfig):
    """Stack the robots' own current frames.

    Returns ``self`` [R, 9] (world frame), ``others`` [R, K, 5] (absolute positions, world
    velocities; humans first, then robots), ``mask`` [R, K] (visible, or the dummy when none
    is), ``human`` [R, K] (slot is a visible human). Reads only the keys of each robot's own
    observation (``global`` is never touched).
    """
    R = len(agents)
    first = obs[agents[0]]
    M = first["humans"].shape[-2]
    Kr = first["robots"].shape[-2]
    K = M + Kr
    selfs = np.empty((R, 9))
    others = np.zeros((R, K, 5))
    mask = np.zeros((R, K), dtype=bool)
    human = np.zeros((R, K), dtype=bool)
    for r, a in enumerate(agents):
        o = obs[a]
        s = np.asarray(o["self"][-1], dtype=np.float64)
        selfs[r] = s
        hm = np.asarray(o["humans_mask"][-1]) > 0.5
        rm = np.asarray(o["robots_mask"][-1]) > 0.5
        others[r, :M] = o["humans"][-1]
        others[r, M:] = o["robots"][-1]
        others[r, :, :2] += s[:2]
        mask[r, :M] = hm
        mask[r, M:] = rm
        human[r, :M] = hm
    none = ~mask.any(axis=1)
    if none.any():
        others[none, 0] = dummy_agent(selfs[none], env_cfg.sensor_range, env_cfg.human_radius)
        mask[none, 0] = True
    return selfs, others, mask, human


def joint_pairs(selfs: np.ndarray, others: np.ndarray, mask: np.ndarray):
    """[R, K, 13] float32 joint states of the current frame (invalid slots: zeros) and mask."""
    pairs = rotate(selfs[:, None, :], others).astype(np.float32)
    pairs[~mask] = 0.0
    return pairs, mask


def _closest_approach(rel: np.ndarray, rel_v: np.ndarray, dt: float) -> np.ndarray:
    """Distance from the origin to the segment rel → rel + rel_v·dt (CrowdNav point_to_segment)."""
    ex = rel_v * dt
    l2 = (ex ** 2).sum(-1)
    t = np.where(l2 > 0, -(rel * ex).sum(-1) / np.where(l2 > 0, l2, 1.0), 0.0)
    t = np.clip(t, 0.0, 1.0)
    p = rel + t[..., None] * ex
    return np.hypot(p[..., 0], p[..., 1])


def heading_after(theta: np.ndarray, vel: np.ndarray, speed: np.ndarray, cfg: EnvConfig) -> np.ndarray:
    """Heading the dynamics reach when tracking velocity ``vel`` (SPEC §2 turn limits)."""
    cmd = np.where(np.hypot(vel[..., 0], vel[..., 1]) > 1e-9, np.arctan2(vel[..., 1], vel[..., 0]), theta)
    if cfg.min_turn_radius <= 0:
        lim = np.full_like(speed, cfg.max_turn)
    else:
        lim = np.where(speed < cfg.rotate_in_place_speed, cfg.max_turn,
                       np.minimum(cfg.max_turn, speed * cfg.time_step / cfg.min_turn_radius))
    d = (cmd - theta + np.pi) % (2 * np.pi) - np.pi
    d = np.clip(d, -lim, lim)
    return (theta + d + np.pi) % (2 * np.pi) - np.pi


# ----------------------------------------------------------------------------- policy
#: robots per value-network pass in ``act_batch``
BATCH_ROBOTS = 16


class CADRLPolicy(Policy):
    """CADRL behind the evaluation interface (``action_mode = "direct"``)."""

    name = "cadrl"
    action_mode = "direct"
    supports_batch = True

    def __init__(self, model: ValueNetwork, cfg: CADRLConfig, env_cfg: EnvConfig,
                 trained_env: EnvConfig | None = None):
        self.model = model
        self.cfg = cfg
        self.env_cfg = env_cfg
        self.trained_env = trained_env
        self.epsilon = 0.0
        self.rng = np.random.default_rng()
        self._actions: np.ndarray | None = None
        self._actions_vpref: float | None = None

    # --- Policy interface
    def reset(self, env_cfg: EnvConfig) -> None:
        self.env_cfg = env_cfg

    def act(self, observations: Mapping[str, LocalObs]) -> dict[str, np.ndarray]:
        agents = list(observations)
        if not agents:
            return {}
        decision = self.decide(observations, agents)
        return decision["actions"]

    def act_batch(self, observations: Mapping[str, np.ndarray]) -> np.ndarray:
        """Every robot of every episode in one decision: one value-network pass for all of them.

        Each row depends only on that robot's own observation, as in ``act``.
        """
        n = int(np.asarray(observations["self"]).shape[0])
        out = np.zeros((n, 3))
        for start in range(0, n, BATCH_ROBOTS):  # bounded chunks: the pair tensors stay in cache
            rows = list(range(start, min(start + BATCH_ROBOTS, n)))
            actions = self.decide({r: {k: observations[k][r] for k in LOCAL_KEYS} for r in rows}, rows)["actions"]
            out[rows] = np.stack([actions[r] for r in rows])
        return out

    # --- internals (also used by training)
    def action_space_for(self, v_pref: float) -> np.ndarray:
        if self._actions is None or self._actions_vpref != v_pref:
            self._actions = build_action_space(v_pref, self.cfg.speed_samples, self.cfg.rotation_samples)
            self._actions_vpref = v_pref
        return self._actions

    @property
    def gamma_bar(self) -> float:
        """Per-step discount γ^{Δt·v_pref} (CrowdNav), with the robots' v_pref."""
        return self.cfg.gamma ** (self.env_cfg.time_step * self.env_cfg.robot_v_pref)

    def decide(self, observations: Mapping[str, LocalObs], agents: list[str],
               epsilon: float | None = None, rng: np.random.Generator | None = None) -> dict[str, Any]:
        """Choose every robot's action. Returns ``actions`` (id -> env action), ``index`` [R]
        (chosen action index, −1 when parked), ``pairs`` / ``mask`` (the current joint states)
        and ``parked`` [R]."""
        cfg = self.env_cfg
        eps = self.epsilon if epsilon is None else epsilon
        rng = self.rng if rng is None else rng
        selfs, others, mask, human = neighbour_states(observations, agents, cfg)
        pairs, _ = joint_pairs(selfs, others, mask)
        R = len(agents)
        dg = np.hypot(selfs[:, 5] - selfs[:, 0], selfs[:, 6] - selfs[:, 1])
        parked = dg < selfs[:, 4]
        index = np.full(R, -1, dtype=np.int64)
        desired = np.zeros((R, 2))
        active = np.flatnonzero(~parked)
        if active.size:
            # per-robot action sets: CrowdNav's speeds scale with each robot's own v_pref
            acts = self.action_space_for(1.0)[None] * selfs[active, 7][:, None, None]   # [r, A, 2]
            A = acts.shape[1]
            greedy = np.ones(active.size, dtype=bool)
            if eps > 0.0:
                greedy = rng.random(active.size) >= eps
                rand_idx = rng.integers(0, A, size=active.size)
                index[active[~greedy]] = rand_idx[~greedy]
            g = np.flatnonzero(greedy)
            if g.size:
                values = self.action_values(selfs[active[g]], others[active[g]], mask[active[g]],
                                            human[active[g]], acts[g])
                index[active[g]] = np.argmax(values, axis=1)
            desired[active] = acts[np.arange(active.size), index[active]]
        actions = {a: velocity_action(observations[a]["self"][-1], desired[r], cfg)
                   for r, a in enumerate(agents)}
        return {"actions": actions, "index": index, "pairs": pairs, "mask": mask, "parked": parked}

    def action_values(self, selfs, others, mask, human, acts) -> np.ndarray:
        """[R, A] one-step lookahead value of every action (``acts`` [R, A, 2]) for every robot."""
        cfg = self.env_cfg
        dt = cfg.time_step
        R, K = mask.shape
        A = acts.shape[1]
        # robot: ideal velocity of the action for one step
        nxt = np.broadcast_to(selfs[:, None, :], (R, A, 9)).copy()
        nxt[..., 0] += acts[..., 0] * dt
        nxt[..., 1] += acts[..., 1] * dt
        nxt[..., 2] = acts[..., 0]
        nxt[..., 3] = acts[..., 1]
        speed = np.hypot(selfs[:, 2], selfs[:, 3])
        nxt[..., 8] = heading_after(selfs[:, None, 8], acts, speed[:, None], cfg)
        # others: constant velocity
        onext = others.copy()
        onext[..., 0] += others[..., 2] * dt
        onext[..., 1] += others[..., 3] * dt
        # reward of the propagated state
        rel = others[:, None, :, :2] - selfs[:, None, None, :2]                   # [R,1,K,2]
        rel_v = others[:, None, :, 2:4] - acts[:, :, None, :]                     # [R,A,K,2]
        dmin = _closest_approach(np.broadcast_to(rel, rel_v.shape), rel_v, dt)    # [R,A,K]
        surf = dmin - selfs[:, None, None, 4] - others[:, None, :, 4]
        m = np.broadcast_to(mask[:, None, :], surf.shape)
        collide = (np.where(m, surf, np.inf) < 0.0).any(-1)
        hs = np.where(np.broadcast_to(human[:, None, :], surf.shape), surf, np.inf).min(-1)
        dg0 = np.hypot(selfs[:, 5] - selfs[:, 0], selfs[:, 6] - selfs[:, 1])[:, None]
        dg1 = np.hypot(nxt[..., 5] - nxt[..., 0], nxt[..., 6] - nxt[..., 1])
        reached = dg1 < selfs[:, None, 4]
        if self.cfg.reward == "crowdnav":
            c = self.cfg
            reward = np.where(collide, c.crowdnav_collision_penalty,
                              np.where(reached, c.crowdnav_success_reward,
                                       np.where(hs < c.crowdnav_discomfort_dist,
                                                (hs - c.crowdnav_discomfort_dist)
                                                * c.crowdnav_discomfort_factor * dt, 0.0)))
        else:
            disc = np.maximum(-1.0 / np.maximum(hs, 1e-9), cfg.discomfort_min_penalty)
            reward = np.where(reached, cfg.reward_goal,
                              np.where(collide, cfg.reward_collision,
                                       np.where(hs <= cfg.discomfort_dist, disc,
                                                cfg.progress_weight * (dg0 - dg1))))
        terminal = reached | collide
        # value of the propagated state: min over visible neighbours
        # the network runs on visible (robot, neighbour) pairs only; the rest never count
        seen = np.broadcast_to(mask[:, None, :], (R, A, K))
        r_idx, a_idx, k_idx = np.nonzero(seen)
        pairs = rotate(nxt[r_idx, a_idx], onext[r_idx, k_idx]).astype(np.float32)   # [P, 13]
        v = np.full((R, A, K), np.inf)
        with torch.no_grad():
            v[r_idx, a_idx, k_idx] = self.model(torch.from_numpy(pairs)).squeeze(-1).numpy()
        v = v.min(-1) * self.cfg.value_scale
        return reward + np.where(terminal, 0.0, self.gamma_bar * v)


# ----------------------------------------------------------------------------- checkpoints
def make_policy(cfg: CADRLConfig, env_cfg: EnvConfig, state_dict: dict | None = None) -> CADRLPolicy:
    model = ValueNetwork(JOINT_STATE_DIM, tuple(cfg.mlp_dims))
    if state_dict is not None:
        model.load_state_dict(state_dict)
    model.eval()
    return CADRLPolicy(model, cfg, env_cfg)


def read_checkpoint(checkpoint: str | Path | None) -> dict[str, Any]:
    """Load a CADRL checkpoint dict; any problem is a one-line ValueError."""
    if checkpoint is None:
        raise ValueError("cadrl needs a checkpoint (a .pt file written by baselines.cadrl_train)")
    path = Path(checkpoint)
    if not path.is_file():
        raise ValueError(f"CADRL checkpoint {str(path)!r} does not exist")
    try:
        data = torch.load(path, map_location="cpu", weights_only=True)  # tensors and plain types only: no code runs
    except Exception as err:  # noqa: BLE001 - any unreadable file is the same user error
        raise ValueError(f"CADRL checkpoint {str(path)!r} cannot be read: "
                         f"{type(err).__name__}: {str(err).splitlines()[0] if str(err) else ''}") from None
    if not isinstance(data, dict) or data.get("kind") != CHECKPOINT_KIND:
        raise ValueError(f"{str(path)!r} is not a CADRL checkpoint (no kind={CHECKPOINT_KIND!r})")
    for key in ("model", "cadrl_config", "env_config"):
        if key not in data:
            raise ValueError(f"CADRL checkpoint {str(path)!r} lacks {key!r}")
    return data


def load_policy(checkpoint: str | Path | None, env_cfg: EnvConfig) -> CADRLPolicy:
    """Registry loader: the CADRL policy of ``checkpoint`` driving envs of ``env_cfg``.

    The network is pairwise, so one checkpoint drives any number of robots and humans, any
    FOV and either perception mode (``cadrl-full``); the env it was trained on is kept as
    ``policy.trained_env``. Raises a one-line ValueError for a missing or unreadable file,
    a file that is not a CADRL checkpoint, or weights that do not fit the stored config.
    """
    data = read_checkpoint(checkpoint)
    try:
        cfg = make_cadrl_config(ADDED_KEYS | dict(data["cadrl_config"]))
        trained_env = make_env_config(data["env_config"])
    except ConfigError as err:
        raise ValueError(f"CADRL checkpoint {str(checkpoint)!r} has a bad config: {err}") from None
    try:
        policy = make_policy(cfg, env_cfg, data["model"])
    except (RuntimeError, KeyError, TypeError) as err:
        raise ValueError(f"CADRL checkpoint {str(checkpoint)!r} weights do not fit the network "
                         f"{list(cfg.mlp_dims)}: {str(err).splitlines()[0]}") from None
    policy.trained_env = trained_env
    return policy


__all__ = ["CADRLConfig", "CADRLPolicy", "ValueNetwork", "build_action_space", "rotate",
           "load_policy", "make_cadrl_config", "make_policy", "read_checkpoint", "min_pair_value",
           "JOINT_STATE_DIM", "JOINT_STATE_NAMES"]
