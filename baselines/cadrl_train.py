"""CADRL training as in CrowdNav (``train.py``, ``utils/trainer.py``, ``utils/explorer.py``):
imitation learning on ORCA demonstrations (or the hand-written FOV-limited policy's), then deep
V-learning with ε-greedy exploration.

``train(experiment, out_dir)`` runs both phases on the experiment's env (forced to
``action_mode: direct``) with the numbers of its ``cadrl:`` section (:class:`CADRLConfig`),
one phase function each (:func:`imitation_phase`, :func:`v_learning_phase`, :func:`export`)
acting on one :class:`Training`:

1. **Imitation learning.** ``il_episodes`` episodes in which every robot drives with ORCA
   toward its goal on what it sees (its own FOV view: visible humans and robots, with their
   observed velocities as preferred velocities, ORCA radius r + 0.01 + ``il_safety_space``,
   the humans' other ORCA parameters; ``il_demonstrator``: ``full`` = ORCA sees everyone, ``fov``
   = its own view, ``scripted`` = the hand-written FOV-limited policy of :mod:`baselines.scripted`
   instead of ORCA), through the same dynamics as every method. Each robot
   state is stored with its discounted return Σ_t γ̄^{t−i} r_t, γ̄ = γ^{Δt·v_pref}, for the
   robot trajectories that end in the robot's own terminal event (goal or collision), as
   CrowdNav keeps only success/collision episodes. ``il_epochs`` epochs of SGD
   (lr ``il_learning_rate``, momentum 0.9) over that memory.
2. **Deep V-learning.** ``rl_episodes`` outer episodes; ε decays linearly from
   ``epsilon_start`` to ``epsilon_end`` over ``epsilon_decay`` episodes; each samples
   ``sample_episodes`` episodes with the current network, stores every active robot's state
   with the target r + γ̄·V_target(s') (just r on the robot's own terminal step; a robot
   whose episode was cut by someone else's collision or the time limit bootstraps), then runs
   ``train_batches`` SGD batches of ``batch_size`` (lr ``rl_learning_rate``, momentum 0.9)
   from a replay memory of ``capacity`` states (the IL states are its first content, as in
   CrowdNav). The target network is copied every ``target_update_interval`` episodes.
3. **Best point (ours, optional).** With ``validation_interval`` > 0 the greedy network plays
   ``validation_episodes`` cases of the config's validation suite after imitation and every
   ``validation_interval`` RL episodes, with the learned methods' validation
   (``mrsan.env.validation.run_validation``; one ``curve.csv`` row each); the best point by
   (team success, robot goal rate), the rule the learned methods' best policy follows, then by
   progress (closest approach to the goal), ties to the later, is kept in ``best/``. Validation
   never changes training: its episodes come from their own seed range and draw no random
   numbers.

Multi-robot: parameter sharing (one network for all robots) and experience from every robot.
A state with several neighbours is stored as all its visible pairs; its value is the min over
pairs (CADRL's composition), and the loss is (min_j V(pair_j) − target)².

Rewards are ``cadrl.reward``'s: CrowdNav's (rebuilt from the env's per-step info: own
collision, goal reached, closest surface distance to a human) or the env's SPEC §5 ones.

Output: the run folder every trainer writes (:mod:`mrsan.run_folder`), through the same
helpers as the learned methods' trainer::

    config.yaml                  the resolved experiment (env with action_mode: direct, cadrl)
    run.json                     method, name, budget, experiment file, each segment's git hash
                                 and command line; at the end finished, env steps, wall time
    curve.csv                    one row per validation point (updates = RL episodes so far)
    checkpoints/last.pt          model, target model, optimizer, counters, configs, git hash (no
                                 replay memory: a few hundred KB), written every
                                 ``checkpoint_minutes``, at each validation point and at the end
    checkpoints/last_state.json  its counters
    best/policy.pt, policy.json  the checkpoint of the best validation point and its metadata
    final/policy.pt, policy.json the checkpoint at the end of training and its metadata
    progress.csv                 CADRL's training log: phase il_demo / il / rl, episode, env
                                 steps, wall seconds, ε, success / collision / timeout rates and
                                 the mean discounted return over the episodes since the previous
                                 row, value loss in network units, replay size

Every ``.pt`` is a checkpoint that ``baselines.cadrl.load_policy`` reads (``mrsan eval --method
cadrl --checkpoint RUN/best/policy.pt``). Running again on the same ``out_dir`` resumes from
``checkpoints/last.pt``: the episode counter continues, the logs and the curve keep only rows
up to the checkpoint, and the replay memory is refilled with ``resume_refill_episodes``
episodes first. An interrupted imitation phase restarts (it is short and deterministic). Case
seeds come from the training range (below ``TRAIN_SEED_LIMIT``), derived from (seed, phase,
episode), so runs are reproducible. A folder in the layout before (``checkpoint.pt``,
``best.pt``, ``validation.csv``) is refused; ``scripts/migrate_cadrl_runs.py`` moves it to this one.

This module never imports the PPO stack (SB3, ``mrsan.marl.train``); it shares the run folder
(``mrsan.run_folder``) and the validation rollouts (``mrsan.env.validation``).
"""

from __future__ import annotations

import argparse
import copy
import csv
import io
import shutil
import sys
import time
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, Callable

import numpy as np
import torch
import yaml

from baselines.cadrl import (ADDED_KEYS, CHECKPOINT_KIND, CHECKPOINT_VERSION, JOINT_STATE_DIM, CADRLConfig,
                             CADRLPolicy, joint_pairs, make_cadrl_config, make_policy,
                             min_pair_value, neighbour_states, read_checkpoint)
from baselines.scripted import ScriptedPolicy
from mrsan.env.config import EnvConfig
from mrsan.env.parallel_env import CircleCrossingEnv
from mrsan.env.seeds import TRAIN_SEED_LIMIT
from mrsan.eval.policy import strip_global, velocity_action
from mrsan.experiment import Experiment, load_experiment
from mrsan.env.validation import run_validation, validation_seeds
from mrsan.run_folder import (POLICY_META, CurveWriter, RunFolder, finish_run, jsonable, read_json,
                              record_segment, refuse_other_run)
from mrsan.run_info import git_hash, write_atomic, write_json
from mrsan.sim.orca import orca_step
from mrsan.typed_config import ConfigError, to_dict

CSV_FIELDS = ("phase", "episode", "env_steps", "wall_s", "epsilon", "episodes", "success_rate",
              "collision_rate", "timeout_rate", "mean_return", "loss", "memory")
# config keys that may change between a run and its resumption
RESUMABLE_KEYS = ("rl_episodes", "log_interval", "checkpoint_minutes", "resume_refill_episodes")
PHASE_IL, PHASE_RL, PHASE_REFILL = 1, 2, 3
CHECKPOINT_FILE, POLICY_FILE = "last.pt", "policy.pt"
#: the checkpoints of the layout before the common run folder (scripts/migrate_cadrl_runs.py moves them)
OLD_LAYOUT = ("checkpoint.pt", "best.pt")


# ----------------------------------------------------------------------------- replay
class ReplayMemory:
    """Ring buffer of (pairs [K, 13], mask [K], value) — CrowdNav's ReplayMemory, in arrays."""

    def __init__(self, capacity: int, k: int):
        self.capacity = int(capacity)
        self.pairs = np.zeros((self.capacity, k, JOINT_STATE_DIM), np.float32)
        self.mask = np.zeros((self.capacity, k), bool)
        self.value = np.zeros(self.capacity, np.float32)
        self.position = 0
        self.size = 0

    def __len__(self) -> int:
        return self.size

    def push(self, pairs: np.ndarray, mask: np.ndarray, values: np.ndarray) -> None:
        n = len(values)
        if n > self.capacity:  # only the newest fit
            pairs, mask, values = pairs[-self.capacity:], mask[-self.capacity:], values[-self.capacity:]
            n = self.capacity
        idx = (self.position + np.arange(n)) % self.capacity
        self.pairs[idx] = pairs
        self.mask[idx] = mask
        self.value[idx] = values
        self.position = int((self.position + n) % self.capacity)
        self.size = min(self.size + n, self.capacity)

    def batch(self, idx: np.ndarray):
        return (torch.from_numpy(self.pairs[idx]), torch.from_numpy(self.mask[idx]),
                torch.from_numpy(self.value[idx]))


# ----------------------------------------------------------------------------- demonstrator
class OrcaDemonstrator:
    """Robots drive with ORCA (CrowdNav's ORCA policy for the robot: the other agents'
    preferred velocities are their current ones).

    ``privileged=True``: ORCA sees every human and robot (the true state of the env), as
    CrowdNav's demonstrator does; ``False``: only the robot's own FOV view. Either way the
    returned ``selfs/others/mask`` are the robot's own view: what CADRL records and learns on.
    """

    def __init__(self, env_cfg: EnvConfig, safety_space: float, privileged: bool = True):
        self.cfg = env_cfg
        self.safety = safety_space
        self.privileged = privileged

    def desired_velocities(self, obs, agents, env=None) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        cfg = self.cfg
        selfs, others, mask, _ = neighbour_states(obs, agents, cfg)
        seen_others, seen_mask = others, mask
        if self.privileged:
            if env is None:
                raise ValueError("a privileged ORCA demonstrator needs the env (its true state)")
            seen_others, seen_mask = _true_neighbours(env.unwrapped, len(agents))
        R = len(agents)
        desired = np.zeros((R, 2))
        for r in range(R):
            s = selfs[r]
            to_goal = s[5:7] - s[0:2]
            d = float(np.hypot(*to_goal))
            if d < s[4]:
                continue
            pref = to_goal / d * s[7] if d > 1.0 else to_goal * s[7]
            vis = seen_others[r, seen_mask[r]]
            vis = vis[np.hypot(vis[:, 0] - s[0], vis[:, 1] - s[1]) < cfg.sensor_range * 2]
            pos = np.vstack([s[None, 0:2], vis[:, 0:2]])
            vel = np.vstack([s[None, 2:4], vis[:, 2:4]])
            prefs = np.vstack([pref[None], vis[:, 2:4]])
            radius = np.concatenate([[s[4]], vis[:, 4]]) + 0.01 + self.safety
            speed = np.concatenate([[s[7]], np.full(len(vis), s[7])])
            _, new_vel = orca_step(pos, vel, prefs, radius, speed, time_step=cfg.time_step,
                                   neighbor_dist=cfg.orca_neighbor_dist,
                                   max_neighbors=cfg.orca_max_neighbors,
                                   time_horizon=cfg.orca_time_horizon)
            desired[r] = new_vel[0]
        return selfs, others, mask, desired

    def reset(self) -> None:
        """ORCA keeps nothing between steps."""

    def decide(self, obs, agents, env=None) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict]:
        """The robots' views and their direct actions toward ORCA's velocities."""
        selfs, others, mask, desired = self.desired_velocities(obs, agents, env)
        return selfs, others, mask, {a: velocity_action(obs[a]["self"][-1], desired[r], self.cfg)
                                     for r, a in enumerate(agents)}


class ScriptedDemonstrator:
    """Robots drive with the hand-written FOV-limited policy (:mod:`baselines.scripted`, its
    direct actions) on their own view and its own memory, as in every evaluation of that
    policy; the recorded ``selfs/others/mask`` are the robot's own view, as for ORCA."""

    def __init__(self, env_cfg: EnvConfig):
        self.cfg = env_cfg
        self.policy = ScriptedPolicy(env_cfg)

    def reset(self) -> None:
        self.policy.reset(self.cfg)  # a new episode: no memory of the last one

    def decide(self, obs, agents, env=None) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict]:
        selfs, others, mask, _ = neighbour_states(obs, agents, self.cfg)
        return selfs, others, mask, self.policy.act({a: obs[a] for a in agents})


def make_demonstrator(env_cfg: EnvConfig, cadrl: CADRLConfig) -> "OrcaDemonstrator | ScriptedDemonstrator":
    """The imitation phase's demonstrator named by ``cadrl.il_demonstrator``."""
    if cadrl.il_demonstrator == "scripted":
        return ScriptedDemonstrator(env_cfg)
    return OrcaDemonstrator(env_cfg, cadrl.il_safety_space, privileged=cadrl.il_demonstrator == "full")


def _true_neighbours(env, R: int) -> tuple[np.ndarray, np.ndarray]:
    """Every human and every other robot, for each robot: [R, M + R - 1, 5] and an all-True mask."""
    robots, humans = env.robot_states(), env.human_states()
    rows = [np.vstack([humans, robots[[j for j in range(R) if j != r]][:, :5]]) for r in range(R)]
    others = np.stack(rows)
    return others, np.ones(others.shape[:2], dtype=bool)


# ----------------------------------------------------------------------------- episodes
def episode_seed(seed: int, phase: int, episode: int) -> tuple[int, np.random.Generator]:
    """Case seed (training range) and exploration RNG of one episode, from (seed, phase, episode)."""
    ss = np.random.SeedSequence([int(seed), int(phase), int(episode)])
    case = int(ss.generate_state(1, np.uint64)[0] % np.uint64(TRAIN_SEED_LIMIT))
    return case, np.random.default_rng(ss.spawn(1)[0])


def training_reward(env_reward: float, info: dict, cadrl: CADRLConfig, env_cfg: EnvConfig) -> float:
    """The reward CADRL learns from: the env's (SPEC §5) or CrowdNav's, rebuilt from ``info``
    (own collision, goal reached, closest surface distance to a human this step)."""
    if cadrl.reward == "env":
        return float(env_reward)
    if info["collision"] is not None:
        return cadrl.crowdnav_collision_penalty
    if info["reached_goal"]:
        return cadrl.crowdnav_success_reward
    d = info["min_human_distance"]
    if d < cadrl.crowdnav_discomfort_dist:
        return (d - cadrl.crowdnav_discomfort_dist) * cadrl.crowdnav_discomfort_factor * env_cfg.time_step
    return 0.0


def run_episode(env: CircleCrossingEnv, case_seed: int, *, policy: CADRLPolicy | None = None,
                demo: "OrcaDemonstrator | ScriptedDemonstrator | None" = None, epsilon: float = 0.0,
                rng: np.random.Generator | None = None,
                cadrl_cfg: CADRLConfig | None = None) -> dict[str, Any]:
    """One episode driven by ``demo`` (ORCA or the hand-written policy) or ``policy`` (ε-greedy CADRL).

    Returns per-robot trajectories (``pairs``, ``mask``, ``rewards``, ``terminal``), the
    joint states after the last step (``final_pairs``/``final_mask``), the outcome and the
    number of env steps.
    """
    cfg = env.cfg
    policy_cfg = cadrl_cfg or (policy.cfg if policy is not None else CADRLConfig())
    obs, _ = env.reset(seed=case_seed)
    if demo is not None:
        demo.reset()
    agents = list(env.possible_agents)
    R = len(agents)
    trajs = [{"pairs": [], "mask": [], "rewards": [], "terminal": False} for _ in range(R)]
    closed = np.zeros(R, bool)
    steps = 0
    info: dict = {}
    while env.agents:
        local = strip_global(obs)
        if demo is not None:
            selfs, others, mask, actions = demo.decide(local, agents, env)
            pairs, _ = joint_pairs(selfs, others, mask)
            parked = np.hypot(selfs[:, 5] - selfs[:, 0], selfs[:, 6] - selfs[:, 1]) < selfs[:, 4]
        else:
            d = policy.decide(local, agents, epsilon=epsilon, rng=rng)
            actions, pairs, mask, parked = d["actions"], d["pairs"], d["mask"], d["parked"]
        obs, rewards, _, _, info = env.step(actions)
        steps += int(info[agents[0]]["env_steps"])
        for r, a in enumerate(agents):
            if closed[r] or parked[r]:
                continue
            t = trajs[r]
            t["pairs"].append(pairs[r])
            t["mask"].append(mask[r])
            t["rewards"].append(training_reward(rewards[a], info[a], policy_cfg, cfg))
            if info[a]["reached_goal"] or info[a]["collision"] is not None:
                t["terminal"] = True
                closed[r] = True
    selfs, others, mask, _ = neighbour_states(strip_global(obs), agents, cfg)
    final_pairs, final_mask = joint_pairs(selfs, others, mask)
    return {"trajs": trajs, "final_pairs": final_pairs, "final_mask": final_mask,
            "outcome": info[agents[0]]["outcome"], "steps": steps}


def discounted_returns(rewards: np.ndarray, gamma_bar: float) -> np.ndarray:
    out = np.zeros(len(rewards))
    acc = 0.0
    for i in range(len(rewards) - 1, -1, -1):
        acc = rewards[i] + gamma_bar * acc
        out[i] = acc
    return out


def il_samples(ep: dict, gamma_bar: float, scale: float):
    """IL targets: discounted return from each state, for robots with an own terminal event
    (divided by ``scale``: network units)."""
    for t in ep["trajs"]:
        if t["terminal"] and t["rewards"]:
            values = discounted_returns(np.asarray(t["rewards"]), gamma_bar) / scale
            yield np.stack(t["pairs"]), np.stack(t["mask"]), values


def rl_samples(ep: dict, gamma_bar: float, target: torch.nn.Module, scale: float):
    """RL targets: r + γ̄·V_target(s') (r alone on the robot's own terminal step), divided
    by ``scale`` (network units)."""
    for r, t in enumerate(ep["trajs"]):
        n = len(t["rewards"])
        if n == 0:
            continue
        pairs = np.stack(t["pairs"])
        mask = np.stack(t["mask"])
        nxt_p = np.concatenate([pairs[1:], ep["final_pairs"][r][None]])
        nxt_m = np.concatenate([mask[1:], ep["final_mask"][r][None]])
        with torch.no_grad():
            v_next = min_pair_value(target, torch.from_numpy(nxt_p), torch.from_numpy(nxt_m)).numpy()
        values = np.asarray(t["rewards"]) + gamma_bar * scale * v_next.astype(np.float64)
        if t["terminal"]:
            values[-1] = t["rewards"][-1]
        yield pairs, mask, values / scale




# ----------------------------------------------------------------------------- validation
def validation_key(metrics: dict[str, float]) -> list[float]:
    """Larger is better: the learned methods' key (team success, robot goal rate), then progress
    (minus the closest approach to the goal), which still ranks networks whose every team
    episode ends in a collision before any robot arrives (CADRL at 90°)."""
    return [metrics["success_rate"], metrics["robot_goal_rate"], -metrics["closest_goal_distance"]]


def episode_return(ep: dict, gamma_bar: float) -> float:
    """Mean over robots of the discounted return from the start (CrowdNav's 'total reward')."""
    rets = [discounted_returns(np.asarray(t["rewards"]), gamma_bar)[0] if t["rewards"] else 0.0
            for t in ep["trajs"]]
    return float(np.mean(rets))


# ----------------------------------------------------------------------------- optimisation
def make_optimizer(model: torch.nn.Module, lr: float, momentum: float) -> torch.optim.Optimizer:
    return torch.optim.SGD(model.parameters(), lr=lr, momentum=momentum)  # CrowdNav Trainer


def sgd_step(model, optimizer, memory: ReplayMemory, idx: np.ndarray) -> float:
    pairs, mask, values = memory.batch(idx)
    optimizer.zero_grad()
    loss = torch.nn.functional.mse_loss(min_pair_value(model, pairs, mask), values)
    loss.backward()
    optimizer.step()
    return float(loss.item())


def optimize_epochs(model, optimizer, memory, epochs: int, batch_size: int, rng) -> list[float]:
    losses = []
    for _ in range(epochs):
        perm = rng.permutation(len(memory))
        total = 0.0
        for start in range(0, len(perm), batch_size):
            idx = perm[start:start + batch_size]
            total += sgd_step(model, optimizer, memory, idx) * len(idx)
        losses.append(total / max(len(memory), 1))
    return losses


def optimize_batches(model, optimizer, memory, batches: int, batch_size: int, rng) -> float:
    if len(memory) < batch_size:
        return float("nan")
    total = 0.0
    for _ in range(batches):
        total += sgd_step(model, optimizer, memory, rng.integers(0, len(memory), batch_size))
    return total / batches


# ----------------------------------------------------------------------------- bookkeeping
class ProgressLog:
    """CADRL's training log ``progress.csv``, appended row by row; on resume trimmed to the
    checkpoint's counters (rows without a ``phase`` are RL-phase rows)."""

    def __init__(self, path: Path, fields: tuple[str, ...] = CSV_FIELDS):
        self.path = path
        self.fields = fields

    def trim(self, il_done: bool, rl_episode: int) -> None:
        if not self.path.exists():
            return
        with self.path.open(newline="") as fh:
            rows = list(csv.DictReader(fh))
        keep = [r for r in rows if il_done and (r.get("phase", "rl") != "rl" or int(r["episode"]) <= rl_episode)]
        self._write_all(keep)

    def _write_all(self, rows: list[dict]) -> None:
        with self.path.open("w", newline="") as fh:
            w = csv.DictWriter(fh, self.fields)
            w.writeheader()
            w.writerows(rows)

    def append(self, row: dict[str, Any]) -> None:
        new = not self.path.exists()
        with self.path.open("a", newline="") as fh:
            w = csv.DictWriter(fh, self.fields)
            if new:
                w.writeheader()
            w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in row.items()})


class Window:
    """Outcome statistics over the episodes since the last CSV row."""

    def __init__(self):
        self.outcomes: list[str] = []
        self.returns: list[float] = []
        self.losses: list[float] = []

    def add(self, ep: dict, ret: float) -> None:
        self.outcomes.append(ep["outcome"])
        self.returns.append(ret)

    def row(self) -> dict[str, Any]:
        n = max(len(self.outcomes), 1)
        losses = [x for x in self.losses if np.isfinite(x)]
        return {"episodes": len(self.outcomes),
                "success_rate": sum(o == "success" for o in self.outcomes) / n,
                "collision_rate": sum(o.startswith("collision") for o in self.outcomes) / n,
                "timeout_rate": sum(o == "timeout" for o in self.outcomes) / n,
                "mean_return": float(np.mean(self.returns)) if self.returns else float("nan"),
                "loss": float(np.mean(losses)) if losses else float("nan")}




# ----------------------------------------------------------------------------- the run
@dataclass
class Counters:
    """What a checkpoint records besides the networks and configs (under the same keys)."""

    il_done: bool = False
    rl_episode: int = 0
    env_steps: int = 0               # imitation demonstrations included
    wall_s: float = 0.0              # training wall time summed over segments, at the checkpoint
    validated: int | None = None     # the last validated RL episode
    best_key: list[float] | None = None  # validation_key of the best point
    best_episode: int | None = None  # its RL episode (its checkpoint is best/policy.pt)


class Training:
    """One CADRL run being trained: its folder, env, networks, replay memory, counters and logs.

    The phase functions (:func:`imitation_phase`, :func:`refill_replay`, :func:`v_learning_phase`,
    :func:`export`) act on it; it checkpoints (:meth:`checkpoint`) and validates (:meth:`validate`).
    """

    def __init__(self, exp: Experiment, cfg: CADRLConfig, env_cfg: EnvConfig, run: RunFolder,
                 say: Callable[[str], None]):
        self.exp, self.cfg, self.env_cfg, self.run, self.say = exp, cfg, env_cfg, run, say
        self.checkpoint_path = run.ckpt / CHECKPOINT_FILE
        self.progress = ProgressLog(run.out / "progress.csv")
        self.curve: CurveWriter | None = None  # opened by open_run once the checkpoint is known
        self.env = CircleCrossingEnv(env_cfg)
        torch.manual_seed(cfg.seed)
        self.policy = make_policy(cfg, env_cfg)
        self.model = self.policy.model
        self.target = copy.deepcopy(self.model)
        self.gamma_bar = self.policy.gamma_bar
        self.memory = ReplayMemory(cfg.capacity, env_cfg.num_humans + max(env_cfg.num_robots - 1, 1))
        self.optimizer: torch.optim.Optimizer | None = None
        self.counters = Counters()
        self.val_seeds = validation_seeds(env_cfg, cfg.validation_episodes) if cfg.validation_interval else None
        self.saved: dict[str, Any] = {}  # the last checkpoint written or read, without its tensors
        self._clock = (time.monotonic(), 0.0)

    # -- clock and counters
    def start_clock(self) -> None:
        self._clock = (time.monotonic(), self.counters.wall_s)

    def wall(self) -> float:
        start, before = self._clock
        return before + time.monotonic() - start

    def budget_hit(self, env_steps: int | None) -> bool:
        return env_steps is not None and self.counters.env_steps >= env_steps

    # -- checkpoints
    def resume(self) -> None:
        """Networks, optimizer and counters from ``checkpoints/last.pt`` (the same settings only)."""
        data = read_checkpoint(self.checkpoint_path)
        _check_same_run(data, self.cfg, self.env_cfg, self.checkpoint_path)
        self.model.load_state_dict(data["model"])
        self.target.load_state_dict(data["target_model"])
        defaults = Counters()
        self.counters = Counters(**{f.name: data.get(f.name, getattr(defaults, f.name)) for f in fields(Counters)})
        if self.counters.il_done:
            self.optimizer = make_optimizer(self.model, self.cfg.rl_learning_rate, self.cfg.momentum)
            self.optimizer.load_state_dict(data["optimizer"])
        self.saved = _untensored(data)

    def checkpoint(self) -> None:
        """Write ``checkpoints/last.pt`` (networks, optimizer, counters, configs, git hash), then
        its state file, each atomically."""
        c = self.counters
        data = {"kind": CHECKPOINT_KIND, "version": CHECKPOINT_VERSION,
                "model": self.model.state_dict(), "target_model": self.target.state_dict(),
                "optimizer": self.optimizer.state_dict() if self.optimizer is not None else None,
                **{k: getattr(c, k) for k in ("il_done", "rl_episode", "env_steps", "validated", "best_key",
                                              "best_episode")},
                "wall_s": self.wall(),
                "cadrl_config": to_dict(self.cfg), "env_config": to_dict(self.env_cfg),
                "experiment": self.exp.name, "git": git_hash()}
        buffer = io.BytesIO()
        torch.save(data, buffer)
        write_atomic(self.checkpoint_path, buffer.getvalue())
        self.saved = _untensored(data)
        write_json(self.run.state, checkpoint_state(self.saved))

    def policy_metadata(self) -> dict[str, Any]:
        return policy_metadata(self.saved, self.exp.method)

    def keep_best(self, row: dict[str, Any] | None) -> None:
        """Copy the last checkpoint to ``best/`` (the best validation point, ``row`` its curve row)."""
        write_atomic(self.run.best / POLICY_FILE, self.checkpoint_path.read_bytes())
        write_json(self.run.best / POLICY_META, self.policy_metadata() | {
            "selected": "best validation point", "validation": jsonable(row or {})})

    # -- validation
    def validate(self, last: bool = False) -> None:
        """Validate the current network when due (every ``validation_interval`` RL episodes from 0,
        and at the end of training): a curve row, a checkpoint, and ``best/`` on a new best."""
        c, cfg = self.counters, self.cfg
        episode = c.rl_episode
        if not cfg.validation_interval or c.validated == episode:
            return
        if not last and episode % cfg.validation_interval:
            return
        metrics = run_validation(self.policy.act_batch, self.env_cfg, self.val_seeds)
        key = validation_key(metrics)
        best = c.best_key is None or key >= list(c.best_key)
        if best:
            c.best_key, c.best_episode = key, episode
        c.validated = episode
        row = {"env_steps": c.env_steps, "agent_steps": c.env_steps * self.env_cfg.num_robots, "updates": episode,
               "wall_s": round(self.wall(), 2), **metrics}
        self.curve.append(row)
        self.checkpoint()
        if best:
            self.keep_best(row)
        self.say(f"cadrl: validation at RL episode {episode}: success {metrics['success_rate']:.3f}, robot goal "
                 f"rate {metrics['robot_goal_rate']:.3f}{' (best so far)' if best else ''}")


def open_run(exp: Experiment, cfg: CADRLConfig, env_cfg: EnvConfig, out: Path, say: Callable[[str], None],
             env_steps: int | None = None) -> Training:
    """The run in ``out``: resumed from its checkpoint (logs, curve and ``best/`` as the checkpoint
    left them) or new; the resolved config written and this segment recorded in run.json (its
    budget: ``cadrl.rl_episodes`` and, when given, ``env_steps``)."""
    run = RunFolder(out)
    run.out.mkdir(parents=True, exist_ok=True)
    _refuse_foreign(run)
    resuming = (run.ckpt / CHECKPOINT_FILE).is_file()
    if not resuming:
        refuse_other_run(run)
    run.remove_stale_temporaries()
    t = Training(exp, cfg, env_cfg, run, say)
    if resuming:
        t.resume()
        _reconcile_best(t)
    c = t.counters
    if c.il_done:
        t.progress.trim(True, c.rl_episode)
    else:
        t.progress.path.unlink(missing_ok=True)
    t.curve = CurveWriter(run.curve, keep_until_env_steps=_validated_env_steps(run.curve, c.validated))
    if c.validated is None:
        for name in (POLICY_FILE, POLICY_META):
            (run.best / name).unlink(missing_ok=True)
    write_atomic(run.config, yaml.safe_dump(resolved_config(exp, cfg, env_cfg), sort_keys=False))
    record_segment(run, exp, budget_env_steps=env_steps, start_env_steps=c.env_steps, budget_rl_episodes=cfg.rl_episodes)
    if resuming:
        say(f"cadrl: resuming {out} at RL episode {c.rl_episode} "
            f"({c.env_steps} env steps, {c.wall_s / 60:.1f} min so far)")
    return t


def resolved_config(exp: Experiment, cfg: CADRLConfig, env_cfg: EnvConfig) -> dict[str, Any]:
    return {"name": exp.name, "method": exp.method, "env": to_dict(env_cfg), "cadrl": to_dict(cfg)}


def checkpoint_state(checkpoint: dict[str, Any]) -> dict[str, Any]:
    """``checkpoints/last_state.json`` of a checkpoint: its counters, wall seconds and git hash."""
    return {f.name: checkpoint.get(f.name, getattr(Counters(), f.name)) for f in fields(Counters)} | {
        "git": checkpoint.get("git")}


def policy_metadata(checkpoint: dict[str, Any], method: str = "cadrl") -> dict[str, Any]:
    """``policy.json`` of a checkpoint (``best/`` or ``final/``): the keys every trainer's policy
    metadata has (``mrsan.run_folder``), with the CADRL settings and the RL episode."""
    env, cadrl = dict(checkpoint["env_config"]), dict(checkpoint["cadrl_config"])
    steps = int(checkpoint.get("env_steps") or 0)
    return dict(method=method, name=checkpoint.get("experiment"), env=env, cadrl=cadrl, seed=cadrl.get("seed"),
                env_steps=steps, agent_steps=steps * int(env["num_robots"]), rl_episode=checkpoint.get("rl_episode"),
                wall_s=round(float(checkpoint.get("wall_s") or 0.0), 1), git=checkpoint.get("git"))


def _untensored(checkpoint: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in checkpoint.items() if k not in ("model", "target_model", "optimizer")}


# ----------------------------------------------------------------------------- phases
def imitation_phase(t: Training) -> None:
    """The demonstrator's episodes (``il_demonstrator``) into the replay memory (their discounted returns as targets), ``il_epochs``
    epochs of SGD on them, then the target network and the RL optimizer; checkpointed."""
    cfg, c = t.cfg, t.counters
    who = "hand-written policy" if cfg.il_demonstrator == "scripted" else f"ORCA ({cfg.il_demonstrator} view)"
    t.say(f"cadrl: imitation learning, {cfg.il_episodes} episodes of the {who}, {cfg.il_epochs} epochs")
    demo = make_demonstrator(t.env_cfg, cfg)
    win = Window()
    c.env_steps = 0
    for e in range(cfg.il_episodes):
        case, _ = episode_seed(cfg.seed, PHASE_IL, e)
        ep = run_episode(t.env, case, demo=demo, cadrl_cfg=cfg)
        c.env_steps += ep["steps"]
        win.add(ep, episode_return(ep, t.gamma_bar))
        for p, m, v in il_samples(ep, t.gamma_bar, cfg.value_scale):
            t.memory.push(p, m, v)
    t.progress.append({"phase": "il_demo", "episode": 0, "env_steps": c.env_steps, "wall_s": t.wall(),
                       "epsilon": "", **win.row(), "memory": len(t.memory)})
    t.say(f"cadrl: demonstrations: success {win.row()['success_rate']:.2f}, {len(t.memory)} states, {t.wall():.0f} s")
    il_opt = make_optimizer(t.model, cfg.il_learning_rate, cfg.momentum)
    rng = np.random.default_rng([cfg.seed, PHASE_IL])
    loss = float("nan")
    for epoch in range(cfg.il_epochs):
        loss = optimize_epochs(t.model, il_opt, t.memory, 1, cfg.batch_size, rng)[0]
        t.progress.append({"phase": "il", "episode": epoch + 1, "env_steps": c.env_steps, "wall_s": t.wall(),
                           "epsilon": "", "loss": loss, "memory": len(t.memory)})
    t.say(f"cadrl: imitation done, loss {loss:.4g}, {t.wall():.0f} s")
    t.target.load_state_dict(t.model.state_dict())
    t.optimizer = make_optimizer(t.model, cfg.rl_learning_rate, cfg.momentum)
    c.il_done = True
    t.checkpoint()


def refill_replay(t: Training, env_steps: int | None) -> None:
    """After a resume (the replay memory is not checkpointed): ``resume_refill_episodes`` episodes
    of the current network into the memory, when V-learning has episodes left."""
    cfg, c = t.cfg, t.counters
    if c.rl_episode >= cfg.rl_episodes or cfg.resume_refill_episodes <= 0 or t.budget_hit(env_steps):
        return
    eps = cfg.epsilon(c.rl_episode)
    for e in range(cfg.resume_refill_episodes):
        case, rng = episode_seed(cfg.seed, PHASE_REFILL, c.rl_episode * 1000 + e)
        ep = run_episode(t.env, case, policy=t.policy, epsilon=eps, rng=rng)
        c.env_steps += ep["steps"]
        for p, m, v in rl_samples(ep, t.gamma_bar, t.target, cfg.value_scale):
            t.memory.push(p, m, v)
    t.say(f"cadrl: replay refilled with {cfg.resume_refill_episodes} episodes ({len(t.memory)} states)")


def v_learning_phase(t: Training, env_steps: int | None) -> None:
    """Deep V-learning until ``rl_episodes`` (or ``env_steps``): each RL episode samples
    ``sample_episodes`` ε-greedy episodes into the replay memory and runs ``train_batches`` SGD
    batches; the target network follows every ``target_update_interval`` episodes; a log row every
    ``log_interval``, validation when due, a checkpoint every ``checkpoint_minutes``."""
    cfg, c = t.cfg, t.counters
    last_checkpoint = time.monotonic()
    win = Window()
    t.validate()  # the imitation network (episode 0), or a point a killed run left undone
    while c.rl_episode < cfg.rl_episodes and not t.budget_hit(env_steps):
        episode = c.rl_episode
        eps = cfg.epsilon(episode)
        for s in range(cfg.sample_episodes):
            case, rng = episode_seed(cfg.seed, PHASE_RL, episode * cfg.sample_episodes + s)
            ep = run_episode(t.env, case, policy=t.policy, epsilon=eps, rng=rng)
            c.env_steps += ep["steps"]
            win.add(ep, episode_return(ep, t.gamma_bar))
            for p, m, v in rl_samples(ep, t.gamma_bar, t.target, cfg.value_scale):
                t.memory.push(p, m, v)
        # the batches draw from the last sampled episode's generator (reproducible from (seed, episode))
        win.losses.append(optimize_batches(t.model, t.optimizer, t.memory, cfg.train_batches, cfg.batch_size, rng))
        c.rl_episode = episode = episode + 1
        if episode % cfg.target_update_interval == 0:
            t.target.load_state_dict(t.model.state_dict())
        if episode % cfg.log_interval == 0 or episode == cfg.rl_episodes:
            row = win.row()
            t.progress.append({"phase": "rl", "episode": episode, "env_steps": c.env_steps, "wall_s": t.wall(),
                               "epsilon": eps, **row, "memory": len(t.memory)})
            t.say(f"cadrl: episode {episode}/{cfg.rl_episodes} eps {eps:.3f} success {row['success_rate']:.2f} "
                  f"collision {row['collision_rate']:.2f} return {row['mean_return']:.2f} loss {row['loss']:.3g} "
                  f"({t.wall() / 60:.1f} min)")
            win = Window()
        t.validate()
        if time.monotonic() - last_checkpoint >= cfg.checkpoint_minutes * 60.0:
            t.checkpoint()
            last_checkpoint = time.monotonic()


def export(t: Training) -> None:
    """The end of training: the last validation point, the last checkpoint, ``final/`` (that
    checkpoint and its metadata), best/'s provenance and run.json's summary."""
    t.validate(last=True)
    t.checkpoint()
    run, c = t.run, t.counters
    write_atomic(run.final / POLICY_FILE, t.checkpoint_path.read_bytes())
    write_json(run.final / POLICY_META, t.policy_metadata())
    if (run.best / POLICY_META).is_file():  # the run it was selected from
        write_json(run.best / POLICY_META, read_json(run.best / POLICY_META) | {"selected_from_env_steps": c.env_steps})
    finish_run(run, env_steps=c.env_steps, agent_steps=c.env_steps * t.env_cfg.num_robots, wall_s=t.saved["wall_s"])


# ----------------------------------------------------------------------------- train
def train(experiment: Experiment | str | Path, out_dir: str | Path, *, episodes: int | None = None,
          env_steps: int | None = None, il_episodes: int | None = None, seed: int | None = None,
          progress_bar: bool | None = None, log: Callable[[str], None] | None = print) -> Path:
    """Train CADRL for ``experiment`` (an :class:`Experiment` or a config path) into the run
    folder ``out_dir``; returns that folder (its ``final/policy.pt`` loads with
    ``baselines.cadrl.load_policy``).

    ``episodes`` overrides ``cadrl.rl_episodes`` (the deep V-learning episode target),
    ``il_episodes`` overrides ``cadrl.il_episodes``, ``seed`` overrides ``cadrl.seed``;
    ``env_steps`` (optional) stops the RL phase at the end of the episode in which the
    total number of environment steps (IL demonstrations included) reaches it. Running
    again on the same ``out_dir`` resumes from its ``checkpoints/last.pt``. ``progress_bar`` is
    accepted for ``mrsan train``'s sake: CADRL prints a line per ``log_interval`` instead.
    """
    del progress_bar
    torch.set_num_threads(1)
    say = log or (lambda _msg: None)
    exp = experiment if isinstance(experiment, Experiment) else load_experiment(experiment)
    overrides = {k: int(v) for k, v in (("rl_episodes", episodes), ("il_episodes", il_episodes), ("seed", seed))
                 if v is not None}
    cfg = exp.parse("cadrl", lambda s: make_cadrl_config(s, **overrides))
    env_cfg = exp.env if exp.env.action_mode == "direct" else exp.env.replace(action_mode="direct")
    t = open_run(exp, cfg, env_cfg, Path(out_dir), say, env_steps)
    t.start_clock()
    if not t.counters.il_done:
        imitation_phase(t)
    else:
        refill_replay(t, env_steps)
    try:
        v_learning_phase(t, env_steps)
    except KeyboardInterrupt:
        t.checkpoint()
        say(f"cadrl: interrupted; checkpoint at RL episode {t.counters.rl_episode} in {t.checkpoint_path}")
        raise
    export(t)
    c = t.counters
    best = f"; best validation point: RL episode {c.best_episode}" if c.best_episode is not None else ""
    say(f"cadrl: done, {c.rl_episode} RL episodes, {c.env_steps} env steps, "
        f"{t.wall() / 60:.1f} min -> {t.run.out}{best}")
    return t.run.out


# ----------------------------------------------------------------------------- checks
def _refuse_foreign(run: RunFolder) -> None:
    """Refuse a folder in CADRL's layout before the common run folder (to migrate first) or one
    holding another trainer's checkpoint."""
    old = [name for name in OLD_LAYOUT if (run.out / name).exists()]
    if old:
        raise ConfigError(f"{run.out} holds a CADRL run in the layout before the common run folder "
                          f"({', '.join(old)}); move it with `python scripts/migrate_cadrl_runs.py {run.out}` "
                          "and rerun (nothing was changed)")
    other = [p.name for p in run.ckpt.glob("last.*") if p.name != CHECKPOINT_FILE]
    if other:
        raise ConfigError(f"{run.out} holds another trainer's checkpoint ({', '.join(other)}); choose another "
                          "--out (nothing was changed)")


def _validated_env_steps(curve: Path, validated: int | None) -> int | None:
    """The env steps of the curve row of RL episode ``validated`` (the checkpoint's last validation
    point; rows past it were written after the checkpoint); None: no validation point yet, -1: its
    row is missing."""
    if validated is None:
        return None
    try:
        with curve.open(newline="") as fh:
            rows = [r for r in csv.DictReader(fh) if int(float(r["updates"])) == validated]
    except (OSError, KeyError, ValueError):
        rows = []
    return int(float(rows[-1]["env_steps"])) if rows else -1


def _curve_row(curve: Path, episode: int) -> dict | None:
    try:
        with curve.open(newline="") as fh:
            rows = [r for r in csv.DictReader(fh) if int(float(r["updates"])) == episode]
    except (OSError, KeyError, ValueError):
        rows = []
    return rows[-1] if rows else None


def _reconcile_best(t: Training) -> None:
    """After a resume: ``best/policy.pt`` must hold the checkpoint's best point. A run killed between
    its checkpoint at a new best and the copy gets the copy now (the checkpoint is that point)."""
    best = t.counters.best_episode
    if best is None:
        return
    path = t.run.best / POLICY_FILE
    have = read_checkpoint(path)["rl_episode"] if path.exists() else None
    if have == best:
        return
    if t.counters.rl_episode != best:
        raise ValueError(f"{path} holds RL episode {have} but the run's best validation point is "
                         f"{best}, which {t.checkpoint_path} cannot restore; use a new out dir")
    t.keep_best(_curve_row(t.run.curve, best))


def _check_same_run(data: dict, cfg: CADRLConfig, env_cfg: EnvConfig, path: Path) -> None:
    have = ADDED_KEYS | dict(data["cadrl_config"])
    want = to_dict(cfg)
    for key in RESUMABLE_KEYS:
        have.pop(key, None)
        want.pop(key, None)
    if data.get("il_done"):
        have.pop("il_episodes", None)
        want.pop("il_episodes", None)
    diff = sorted(k for k in set(have) | set(want) if have.get(k) != want.get(k))
    if diff:
        raise ValueError(f"{path} was trained with other cadrl settings ({diff[0]}: "
                         f"{have.get(diff[0])!r} there, {want.get(diff[0])!r} now); use a new out dir")
    have_env, want_env = dict(data["env_config"]), to_dict(env_cfg)
    diff = sorted(k for k in set(have_env) | set(want_env) if have_env.get(k) != want_env.get(k))
    if diff:
        raise ValueError(f"{path} was trained on another env ({diff[0]}: {have_env.get(diff[0])!r} "
                         f"there, {want_env.get(diff[0])!r} now); use a new out dir")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m baselines.cadrl_train",
                                description="Train CADRL (imitation of ORCA, then deep V-learning).")
    p.add_argument("config", help="experiment YAML (configs/cadrl_*.yaml)")
    p.add_argument("--out", default=None, help="run directory (default runs/<experiment name>); "
                                               "an existing one is resumed")
    p.add_argument("--episodes", type=int, default=None, help="override cadrl.rl_episodes")
    p.add_argument("--il-episodes", type=int, default=None, help="override cadrl.il_episodes")
    p.add_argument("--env-steps", type=int, default=None, help="stop RL at this many env steps")
    p.add_argument("--seed", type=int, default=None, help="override cadrl.seed")
    p.add_argument("--copy-to", default=None, help="also copy the final checkpoint (final/policy.pt) here")
    args = p.parse_args(argv)
    try:
        exp = load_experiment(args.config)
        out = args.out or str(Path("runs") / exp.name)
        run = train(exp, out, episodes=args.episodes, env_steps=args.env_steps,
                    il_episodes=args.il_episodes, seed=args.seed)
        if args.copy_to:
            Path(args.copy_to).parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(run / "final" / POLICY_FILE, args.copy_to)
            print(f"cadrl: copied {run / 'final' / POLICY_FILE} -> {args.copy_to}")
    except ValueError as err:  # ConfigError is a ValueError
        print(f"cadrl_train: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
