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
  observation masks — no ``global``, no simulator peek; under ``perception: belief`` the
  masks include believed agents at their extrapolated positions) moves with constant velocity. The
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
from numba import njit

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
    # robot's own FOV view; "scripted" = the hand-written FOV-limited policy (baselines/scripted.py,
    # own view and own memory: the v2 grid's demonstrator). The samples recorded are always the
    # robot's own FOV view.
    il_demonstrator: Literal["full", "fov", "scripted"] = "full"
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
    # --- best-point selection (ours; the learned methods' rule, mrsan/marl/callbacks.py): every
    # ``validation_interval`` RL episodes (and after imitation) the greedy network plays the first
    # ``validation_episodes`` cases of the config's validation suite (disjoint from the test
    # suite); the best point by (team success, robot goal rate, minus the closest approach to the
    # goal), ties to the later, is kept as best.pt. 0 = no validation (only the last network).
    validation_interval: int = 0
    validation_episodes: int = 64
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
        for key in ("il_episodes", "il_epochs", "rl_episodes", "resume_refill_episodes", "validation_interval"):
            need(getattr(self, key) >= 0, key, "must be >= 0")
        for key in ("batch_size", "train_batches", "sample_episodes", "target_update_interval",
                    "capacity", "log_interval", "validation_episodes"):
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
ADDED_KEYS = {"il_demonstrator": "fov", "validation_interval": 0, "validation_episodes": 64}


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
                layers.append(nn.ReLU(inplace=True))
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


@njit(cache=True, inline="always")
def _rotate_into(out, s, o):
    """CrowdNav's ``rotate()`` for one (self [9], other [5]) pair, written into ``out`` [13]."""
    dx = s[5] - s[0]
    dy = s[6] - s[1]
    rot = math.atan2(dy, dx)
    c, sn = math.cos(rot), math.sin(rot)
    rx = o[0] - s[0]
    ry = o[1] - s[1]
    out[0] = math.hypot(dx, dy)
    out[1] = s[7]
    out[2] = (s[8] - rot + math.pi) % (2.0 * math.pi) - math.pi
    out[3] = s[4]
    out[4] = s[2] * c + s[3] * sn
    out[5] = s[3] * c - s[2] * sn
    out[6] = rx * c + ry * sn
    out[7] = ry * c - rx * sn
    out[8] = o[2] * c + o[3] * sn
    out[9] = o[3] * c - o[2] * sn
    out[10] = o[4]
    out[11] = math.hypot(rx, ry)
    out[12] = s[4] + o[4]


@njit(cache=True)
def _rotate_rows(selfs, others):
    out = np.empty((selfs.shape[0], JOINT_STATE_DIM))
    for n in range(selfs.shape[0]):
        _rotate_into(out[n], selfs[n], others[n])
    return out


def rotate(self_state: np.ndarray, other: np.ndarray) -> np.ndarray:
    """CrowdNav's ``rotate()``: world-frame states -> the 13-dim agent-centric joint state.

    ``self_state`` [..., 9] = px, py, vx, vy, radius, gx, gy, v_pref, theta (world frame);
    ``other`` [..., 5] = px, py, vx, vy, radius (world frame, absolute position). Leading
    shapes broadcast. Output [..., 13] in ``JOINT_STATE_NAMES`` order.
    """
    s = np.asarray(self_state, dtype=np.float64)
    o = np.asarray(other, dtype=np.float64)
    lead = np.broadcast_shapes(s.shape[:-1], o.shape[:-1])
    s = np.ascontiguousarray(np.broadcast_to(s, lead + (9,))).reshape(-1, 9)
    o = np.ascontiguousarray(np.broadcast_to(o, lead + (5,))).reshape(-1, 5)
    return _rotate_rows(s, o).reshape(lead + (JOINT_STATE_DIM,))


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
        others[r, :M] = o["humans"][-1][:, :5]  # px, py, vx, vy, radius (belief rows have 7)
        others[r, M:] = o["robots"][-1][:, :5]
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


@njit(cache=True)
def _lookahead_kernel(selfs, others, mask, human, acts, dt, max_turn, min_turn_radius, rotate_in_place_speed,
                      crowdnav, r_goal, r_collision, dd, min_penalty, progress_weight):
    """The geometry of CADRL's one-step lookahead for every robot r and action a (see
    ``CADRLPolicy.action_values``): the robot moves with the action's velocity for one Δt
    (heading within the SPEC §2 turn limits), every visible neighbour k at constant velocity.

    Returns ``reward`` [R, A] (the lookahead reward, closest approach during the step),
    ``terminal`` [R, A] (goal reached or collision) and ``pairs`` [P, 13], the joint states
    after the step of every visible (r, a, k), in (r, a, k) order.
    """
    R, K = mask.shape
    A = acts.shape[1]
    n_seen = np.zeros(R, dtype=np.int64)
    for r in range(R):
        for k in range(K):
            if mask[r, k]:
                n_seen[r] += 1
    pairs = np.empty((A * n_seen.sum(), JOINT_STATE_DIM), dtype=np.float32)
    reward = np.empty((R, A))
    terminal = np.zeros((R, A), dtype=np.bool_)
    nxt = np.empty(9)
    onext = np.empty(5)
    row = np.empty(JOINT_STATE_DIM)
    p = 0
    for r in range(R):
        s = selfs[r]
        speed = math.hypot(s[2], s[3])
        if min_turn_radius <= 0.0 or speed < rotate_in_place_speed:
            lim = max_turn
        else:
            lim = min(max_turn, speed * dt / min_turn_radius)
        dg0 = math.hypot(s[5] - s[0], s[6] - s[1])
        for a in range(A):
            vx, vy = acts[r, a, 0], acts[r, a, 1]
            for q in range(9):
                nxt[q] = s[q]
            nxt[0] += vx * dt
            nxt[1] += vy * dt
            nxt[2] = vx
            nxt[3] = vy
            cmd = math.atan2(vy, vx) if math.hypot(vx, vy) > 1e-9 else s[8]
            d = (cmd - s[8] + math.pi) % (2.0 * math.pi) - math.pi
            d = min(max(d, -lim), lim)
            nxt[8] = (s[8] + d + math.pi) % (2.0 * math.pi) - math.pi
            collide = False
            hs = np.inf
            for k in range(K):
                if not mask[r, k]:
                    continue
                o = others[r, k]
                # closest approach during the step (CrowdNav point_to_segment)
                relx, rely = o[0] - s[0], o[1] - s[1]
                ex, ey = (o[2] - vx) * dt, (o[3] - vy) * dt
                l2 = ex * ex + ey * ey
                t = -(relx * ex + rely * ey) / l2 if l2 > 0.0 else 0.0
                t = min(max(t, 0.0), 1.0)
                surf = math.hypot(relx + t * ex, rely + t * ey) - s[4] - o[4]
                if surf < 0.0:
                    collide = True
                if human[r, k] and surf < hs:
                    hs = surf
                onext[0] = o[0] + o[2] * dt
                onext[1] = o[1] + o[3] * dt
                onext[2], onext[3], onext[4] = o[2], o[3], o[4]
                _rotate_into(row, nxt, onext)
                for q in range(JOINT_STATE_DIM):
                    pairs[p, q] = row[q]
                p += 1
            dg1 = math.hypot(nxt[5] - nxt[0], nxt[6] - nxt[1])
            reached = dg1 < s[4]
            if crowdnav:
                if collide:
                    rew = r_collision
                elif reached:
                    rew = r_goal
                elif hs < dd:
                    rew = (hs - dd) * min_penalty * dt  # min_penalty carries the discomfort factor here
                else:
                    rew = 0.0
            else:
                if reached:
                    rew = r_goal
                elif collide:
                    rew = r_collision
                elif hs <= dd:
                    rew = max(-1.0 / max(hs, 1e-9), min_penalty)
                else:
                    rew = progress_weight * (dg0 - dg1)
            reward[r, a] = rew
            terminal[r, a] = reached or collide
    return reward, terminal, pairs, n_seen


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
        self.training_env_steps: int | None = None  # set from the checkpoint by load_policy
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
        """[R, A] one-step lookahead value of every action (``acts`` [R, A, 2]) for every robot:
        R(s') + γ̄·min_k V(s', õ'_k) over the visible neighbours k, or R(s') alone at a terminal s'."""
        cfg, c = self.env_cfg, self.cfg
        R, A = acts.shape[0], acts.shape[1]
        if c.reward == "crowdnav":
            rewards = (True, c.crowdnav_success_reward, c.crowdnav_collision_penalty, c.crowdnav_discomfort_dist,
                       c.crowdnav_discomfort_factor, 0.0)
        else:
            rewards = (False, cfg.reward_goal, cfg.reward_collision, cfg.discomfort_dist,
                       cfg.discomfort_min_penalty, cfg.progress_weight)
        reward, terminal, pairs, n_seen = _lookahead_kernel(
            np.ascontiguousarray(selfs, dtype=np.float64), np.ascontiguousarray(others, dtype=np.float64),
            np.ascontiguousarray(mask, dtype=np.bool_), np.ascontiguousarray(human, dtype=np.bool_),
            np.ascontiguousarray(acts, dtype=np.float64), cfg.time_step, cfg.max_turn, cfg.min_turn_radius,
            cfg.rotate_in_place_speed, *rewards)
        # the network runs on visible (robot, neighbour) pairs only, grouped by (robot, action)
        with torch.no_grad():
            v = self.model(torch.from_numpy(pairs)).squeeze(-1).numpy().astype(np.float64)
        counts = np.repeat(n_seen, A)                       # pairs per (r, a), in (r, a) order
        vmin = np.full(R * A, np.inf)
        has = counts > 0
        if has.any():
            starts = np.concatenate(([0], np.cumsum(counts)[:-1]))[has]
            vmin[has] = np.minimum.reduceat(v, starts)
        vmin = vmin.reshape(R, A) * c.value_scale
        return reward + np.where(terminal, 0.0, self.gamma_bar * vmin)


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
    steps = data.get("env_steps")  # demonstration + RL episodes (baselines.cadrl_train)
    if isinstance(steps, int) and steps > 0:
        policy.training_env_steps = steps
    return policy


__all__ = ["CADRLConfig", "CADRLPolicy", "ValueNetwork", "build_action_space", "rotate",
           "load_policy", "make_cadrl_config", "make_policy", "read_checkpoint", "min_pair_value",
           "JOINT_STATE_DIM", "JOINT_STATE_NAMES"]
