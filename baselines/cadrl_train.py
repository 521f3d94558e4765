"""CADRL training as in CrowdNav (``train.py``, ``utils/trainer.py``, ``utils/explorer.py``):
imitation learning on ORCA demonstrations, then deep V-learning with ε-greedy exploration.

``train(experiment, out_dir)`` runs both phases on the experiment's env (forced to
``action_mode: direct``) with the numbers of its ``cadrl:`` section (:class:`CADRLConfig`):

1. **Imitation learning.** ``il_episodes`` episodes in which every robot drives with ORCA
   toward its goal on what it sees (its own FOV view: visible humans and robots, with their
   observed velocities as preferred velocities, ORCA radius r + 0.01 + ``il_safety_space``,
   the humans' other ORCA parameters), through the same dynamics as every method. Each robot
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
   ``validation_interval`` RL episodes (``validation.csv``); the best point by (team success,
   robot goal rate), the rule the learned methods' best policy follows, then by progress
   (closest approach to the goal), ties to the later, is copied to ``best.pt``. Validation
   never changes training: its episodes come from their own seed range and draw no random
   numbers.

Multi-robot: parameter sharing (one network for all robots) and experience from every robot.
A state with several neighbours is stored as all its visible pairs; its value is the min over
pairs (CADRL's composition), and the loss is (min_j V(pair_j) − target)².

Rewards are ``cadrl.reward``'s: CrowdNav's (rebuilt from the env's per-step info: own
collision, goal reached, closest surface distance to a human) or the env's SPEC §5 ones.

Output in ``out_dir``: ``checkpoint.pt`` (model, target model, optimizer, counters, configs,
git hash; no replay memory, so it stays a few hundred KB), written every
``checkpoint_minutes``, at each validation point and at the end, ``best.pt`` (the checkpoint
of the best validation point) and ``progress.csv`` (phase il_demo / il / rl,
episode, env steps, wall seconds, ε, success / collision / timeout rates and the mean
discounted return over the episodes since the previous row, value loss in network units,
replay size). Running again on the same
``out_dir`` resumes from the checkpoint: the episode counter continues, the CSV keeps only
rows up to the checkpoint, and the replay memory is refilled with
``resume_refill_episodes`` episodes first. An interrupted imitation phase restarts (it is
short and deterministic). Case seeds come from the training range (below
``TRAIN_SEED_LIMIT``), derived from (seed, phase, episode), so runs are reproducible.

This module never imports the learning stack (``mrsan.marl``).
"""

from __future__ import annotations

import argparse
import copy
import csv
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np
import torch

from baselines.cadrl import (ADDED_KEYS, CHECKPOINT_KIND, CHECKPOINT_VERSION, JOINT_STATE_DIM, CADRLConfig,
                             CADRLPolicy, joint_pairs, make_cadrl_config, make_policy,
                             min_pair_value, neighbour_states, read_checkpoint)
from mrsan.env.config import EnvConfig
from mrsan.env.parallel_env import CircleCrossingEnv, episode_outcome
from mrsan.env.seeds import TRAIN_SEED_LIMIT, suite_seeds
from mrsan.env.world import play_batch
from mrsan.eval.policy import strip_global, velocity_action
from mrsan.experiment import Experiment, load_experiment
from mrsan.sim.orca import orca_step
from mrsan.typed_config import to_dict

CSV_FIELDS = ("phase", "episode", "env_steps", "wall_s", "epsilon", "episodes", "success_rate",
              "collision_rate", "timeout_rate", "mean_return", "loss", "memory")
VALIDATION_FIELDS = ("episode", "env_steps", "wall_s", "success_rate", "robot_goal_rate",
                     "closest_goal_distance", "collision_rate", "timeout_rate", "best")
# config keys that may change between a run and its resumption
RESUMABLE_KEYS = ("rl_episodes", "log_interval", "checkpoint_minutes", "resume_refill_episodes")
PHASE_IL, PHASE_RL, PHASE_REFILL = 1, 2, 3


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
                demo: OrcaDemonstrator | None = None, epsilon: float = 0.0,
                rng: np.random.Generator | None = None,
                cadrl_cfg: CADRLConfig | None = None) -> dict[str, Any]:
    """One episode driven by ``demo`` (ORCA) or ``policy`` (ε-greedy CADRL).

    Returns per-robot trajectories (``pairs``, ``mask``, ``rewards``, ``terminal``), the
    joint states after the last step (``final_pairs``/``final_mask``), the outcome and the
    number of env steps.
    """
    cfg = env.cfg
    policy_cfg = cadrl_cfg or (policy.cfg if policy is not None else CADRLConfig())
    obs, _ = env.reset(seed=case_seed)
    agents = list(env.possible_agents)
    R = len(agents)
    trajs = [{"pairs": [], "mask": [], "rewards": [], "terminal": False} for _ in range(R)]
    closed = np.zeros(R, bool)
    steps = 0
    info: dict = {}
    while env.agents:
        local = strip_global(obs)
        if demo is not None:
            selfs, others, mask, desired = demo.desired_velocities(local, agents, env)
            pairs, _ = joint_pairs(selfs, others, mask)
            parked = np.hypot(selfs[:, 5] - selfs[:, 0], selfs[:, 6] - selfs[:, 1]) < selfs[:, 4]
            actions = {a: velocity_action(local[a]["self"][-1], desired[r], cfg) for r, a in enumerate(agents)}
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


def validation_metrics(policy: CADRLPolicy, env_cfg: EnvConfig, seeds: list[int]) -> dict[str, float]:
    """The greedy policy on ``seeds``, all episodes stepped together: the joint outcome rates
    (SPEC §7), the fraction of robots at their goal at the end and each robot's closest
    approach to its goal (m, mean; 0 once reached)."""
    world, _, _ = play_batch(env_cfg, seeds, policy.act_batch)
    outcomes = [episode_outcome(world.episode.collision[e], bool(world.robots.reached[e].all()))
                for e in range(len(seeds))]
    n = max(len(outcomes), 1)
    return {"success_rate": sum(o == "success" for o in outcomes) / n,
            "robot_goal_rate": float(world.robots.reached.mean()),
            "closest_goal_distance": float(np.where(world.robots.reached, 0.0, world.closest_goal_distance).mean()),
            "collision_rate": sum(o.startswith("collision") for o in outcomes) / n,
            "timeout_rate": sum(o == "timeout" for o in outcomes) / n}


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
def git_hash() -> str:
    here = Path(__file__).resolve().parent
    try:
        h = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True,
                           timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=here,
                               capture_output=True, text=True, timeout=10).stdout.strip()
        return (h + ("-dirty" if dirty else "")) if h else "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def save_checkpoint(path: Path, state: dict[str, Any]) -> None:
    tmp = path.with_suffix(".tmp")
    torch.save(state, tmp)
    os.replace(tmp, path)


class ProgressLog:
    """A CSV appended row by row (``progress.csv``, ``validation.csv``); on resume trimmed to
    the checkpoint's counters (rows without a ``phase`` are RL-phase rows)."""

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


# ----------------------------------------------------------------------------- train
def train(experiment: Experiment | str | Path, out_dir: str | Path, *, episodes: int | None = None,
          env_steps: int | None = None, il_episodes: int | None = None, seed: int | None = None,
          log: Callable[[str], None] | None = print) -> Path:
    """Train CADRL for ``experiment`` (an :class:`Experiment` or a config path) into ``out_dir``.

    ``episodes`` overrides ``cadrl.rl_episodes`` (the deep V-learning episode target),
    ``il_episodes`` overrides ``cadrl.il_episodes``, ``seed`` overrides ``cadrl.seed``;
    ``env_steps`` (optional) stops the RL phase at the end of the episode in which the
    total number of environment steps (IL demonstrations included) reaches it. Running
    again on the same ``out_dir`` resumes from ``out_dir/checkpoint.pt``. Returns the path
    of the final checkpoint, loadable with ``baselines.cadrl.load_policy``.
    """
    torch.set_num_threads(1)
    say = log or (lambda _msg: None)
    exp = experiment if isinstance(experiment, Experiment) else load_experiment(experiment)
    overrides: dict[str, Any] = {}
    if episodes is not None:
        overrides["rl_episodes"] = int(episodes)
    if il_episodes is not None:
        overrides["il_episodes"] = int(il_episodes)
    if seed is not None:
        overrides["seed"] = int(seed)
    cfg = exp.parse("cadrl", lambda s: make_cadrl_config(s, **overrides))
    env_cfg = exp.env if exp.env.action_mode == "direct" else exp.env.replace(action_mode="direct")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    ckpt_path = out / "checkpoint.pt"
    best_path = out / "best.pt"
    progress = ProgressLog(out / "progress.csv")
    val_log = ProgressLog(out / "validation.csv", VALIDATION_FIELDS)

    env = CircleCrossingEnv(env_cfg)
    torch.manual_seed(cfg.seed)
    policy = make_policy(cfg, env_cfg)
    model = policy.model
    target = copy.deepcopy(model)
    gamma_bar = policy.gamma_bar
    k = env_cfg.num_humans + max(env_cfg.num_robots - 1, 1)
    memory = ReplayMemory(cfg.capacity, k)
    state = {"il_done": False, "rl_episode": 0, "env_steps": 0, "wall_s": 0.0}
    # validation (cadrl.validation_interval > 0): the last validated RL episode and the best point
    state.update({"validated": None, "best_key": None, "best_episode": None})
    optimizer = None

    if ckpt_path.exists():
        data = read_checkpoint(ckpt_path)
        _check_same_run(data, cfg, env_cfg, ckpt_path)
        model.load_state_dict(data["model"])
        target.load_state_dict(data["target_model"])
        state.update({k_: data.get(k_, state[k_]) for k_ in state})
        if state["il_done"]:
            optimizer = make_optimizer(model, cfg.rl_learning_rate, cfg.momentum)
            optimizer.load_state_dict(data["optimizer"])
        progress.trim(state["il_done"], state["rl_episode"])
        _reconcile_best(state, ckpt_path, best_path)
        say(f"cadrl: resuming {out} at RL episode {state['rl_episode']} "
            f"({state['env_steps']} env steps, {state['wall_s'] / 60:.1f} min so far)")
    else:
        progress.trim(False, 0)
    if progress.path.exists() and not state["il_done"]:
        progress.path.unlink()
    # validation rows up to the last validation point the checkpoint recorded
    val_log.trim(state["il_done"], -1 if state["validated"] is None else state["validated"])
    if not state["il_done"] or state["validated"] is None:
        val_log.path.unlink(missing_ok=True)
        best_path.unlink(missing_ok=True)
    val_seeds = suite_seeds(env_cfg, cfg.validation_episodes, "validation") if cfg.validation_interval else []

    start = time.monotonic()
    wall0 = state["wall_s"]

    def wall() -> float:
        return wall0 + time.monotonic() - start

    def checkpoint() -> None:
        save_checkpoint(ckpt_path, {
            "kind": CHECKPOINT_KIND, "version": CHECKPOINT_VERSION,
            "model": model.state_dict(), "target_model": target.state_dict(),
            "optimizer": optimizer.state_dict() if optimizer is not None else None,
            **{k_: state[k_] for k_ in ("il_done", "rl_episode", "env_steps", "validated", "best_key",
                                        "best_episode")},
            "wall_s": wall(),
            "cadrl_config": to_dict(cfg), "env_config": to_dict(env_cfg),
            "experiment": exp.name, "git": git_hash(),
        })

    def validation_point(last: bool = False) -> None:
        """Validate the current network (due every ``validation_interval`` RL episodes from 0, and
        at the end of training), record it, checkpoint, and copy the checkpoint to best.pt on a
        new best."""
        episode = state["rl_episode"]
        if not cfg.validation_interval or state["validated"] == episode:
            return
        if not last and episode % cfg.validation_interval:
            return
        metrics = validation_metrics(policy, env_cfg, val_seeds)
        key = validation_key(metrics)
        best = state["best_key"] is None or key >= list(state["best_key"])
        if best:
            state["best_key"], state["best_episode"] = key, episode
        state["validated"] = episode
        val_log.append({"episode": episode, "env_steps": state["env_steps"], "wall_s": wall(), **metrics,
                        "best": int(best)})
        checkpoint()
        if best:
            _copy_atomic(ckpt_path, best_path)
        say(f"cadrl: validation at RL episode {episode}: success {metrics['success_rate']:.3f}, robot goal "
            f"rate {metrics['robot_goal_rate']:.3f}{' (best so far)' if best else ''}")

    # ---------------------------------------------------------------- imitation learning
    if not state["il_done"]:
        say(f"cadrl: imitation learning, {cfg.il_episodes} ORCA episodes ({cfg.il_demonstrator} view), "
            f"{cfg.il_epochs} epochs")
        demo = OrcaDemonstrator(env_cfg, cfg.il_safety_space, privileged=cfg.il_demonstrator == "full")
        win = Window()
        state["env_steps"] = 0
        for e in range(cfg.il_episodes):
            case, _ = episode_seed(cfg.seed, PHASE_IL, e)
            ep = run_episode(env, case, demo=demo, cadrl_cfg=cfg)
            state["env_steps"] += ep["steps"]
            win.add(ep, episode_return(ep, gamma_bar))
            for p, m, v in il_samples(ep, gamma_bar, cfg.value_scale):
                memory.push(p, m, v)
        progress.append({"phase": "il_demo", "episode": 0, "env_steps": state["env_steps"],
                         "wall_s": wall(), "epsilon": "", **win.row(), "memory": len(memory)})
        say(f"cadrl: ORCA demos: success {win.row()['success_rate']:.2f}, "
            f"{len(memory)} states, {wall():.0f} s")
        il_opt = make_optimizer(model, cfg.il_learning_rate, cfg.momentum)
        rng = np.random.default_rng([cfg.seed, PHASE_IL])
        for epoch in range(cfg.il_epochs):
            loss = optimize_epochs(model, il_opt, memory, 1, cfg.batch_size, rng)[0]
            progress.append({"phase": "il", "episode": epoch + 1, "env_steps": state["env_steps"],
                             "wall_s": wall(), "epsilon": "", "loss": loss, "memory": len(memory)})
        say(f"cadrl: imitation done, loss {loss if cfg.il_epochs else float('nan'):.4g}, {wall():.0f} s")
        target.load_state_dict(model.state_dict())
        optimizer = make_optimizer(model, cfg.rl_learning_rate, cfg.momentum)
        state["il_done"] = True
        checkpoint()
    elif state["rl_episode"] < cfg.rl_episodes and cfg.resume_refill_episodes > 0 and not _budget_hit(state, env_steps):
        eps = cfg.epsilon(state["rl_episode"])
        for e in range(cfg.resume_refill_episodes):
            case, rng = episode_seed(cfg.seed, PHASE_REFILL, state["rl_episode"] * 1000 + e)
            ep = run_episode(env, case, policy=policy, epsilon=eps, rng=rng)
            state["env_steps"] += ep["steps"]
            for p, m, v in rl_samples(ep, gamma_bar, target, cfg.value_scale):
                memory.push(p, m, v)
        say(f"cadrl: replay refilled with {cfg.resume_refill_episodes} episodes ({len(memory)} states)")

    # ---------------------------------------------------------------- deep V-learning
    last_ckpt = time.monotonic()
    win = Window()
    try:
        validation_point()  # the imitation network (episode 0), or a point a killed run left undone
        while state["rl_episode"] < cfg.rl_episodes and not _budget_hit(state, env_steps):
            episode = state["rl_episode"]
            eps = cfg.epsilon(episode)
            for s in range(cfg.sample_episodes):
                case, rng = episode_seed(cfg.seed, PHASE_RL, episode * cfg.sample_episodes + s)
                ep = run_episode(env, case, policy=policy, epsilon=eps, rng=rng)
                state["env_steps"] += ep["steps"]
                win.add(ep, episode_return(ep, gamma_bar))
                for p, m, v in rl_samples(ep, gamma_bar, target, cfg.value_scale):
                    memory.push(p, m, v)
            win.losses.append(optimize_batches(model, optimizer, memory, cfg.train_batches,
                                               cfg.batch_size, rng))
            state["rl_episode"] = episode = episode + 1
            if episode % cfg.target_update_interval == 0:
                target.load_state_dict(model.state_dict())
            if episode % cfg.log_interval == 0 or episode == cfg.rl_episodes:
                row = win.row()
                progress.append({"phase": "rl", "episode": episode, "env_steps": state["env_steps"],
                                 "wall_s": wall(), "epsilon": eps, **row, "memory": len(memory)})
                say(f"cadrl: episode {episode}/{cfg.rl_episodes} eps {eps:.3f} success "
                    f"{row['success_rate']:.2f} collision {row['collision_rate']:.2f} return "
                    f"{row['mean_return']:.2f} loss {row['loss']:.3g} ({wall() / 60:.1f} min)")
                win = Window()
            validation_point()
            if time.monotonic() - last_ckpt >= cfg.checkpoint_minutes * 60.0:
                checkpoint()
                last_ckpt = time.monotonic()
    except KeyboardInterrupt:
        checkpoint()
        say(f"cadrl: interrupted; checkpoint at RL episode {state['rl_episode']} in {ckpt_path}")
        raise
    validation_point(last=True)
    checkpoint()
    best = f"; best validation point: RL episode {state['best_episode']}" if state["best_episode"] is not None else ""
    say(f"cadrl: done, {state['rl_episode']} RL episodes, {state['env_steps']} env steps, "
        f"{wall() / 60:.1f} min -> {ckpt_path}{best}")
    return ckpt_path


def _copy_atomic(src: Path, dst: Path) -> None:
    tmp = dst.with_suffix(".tmp")
    shutil.copyfile(src, tmp)
    os.replace(tmp, dst)


def _reconcile_best(state: dict, ckpt_path: Path, best_path: Path) -> None:
    """After a resume: best.pt must hold the checkpoint's best point. A run killed between its
    checkpoint at a new best and the copy gets the copy now (the checkpoint is that point)."""
    best = state["best_episode"]
    if best is None:
        return
    have = read_checkpoint(best_path)["rl_episode"] if best_path.exists() else None
    if have == best:
        return
    if state["rl_episode"] != best:
        raise ValueError(f"{best_path} holds RL episode {have} but the run's best validation point is "
                         f"{best}, which {ckpt_path} cannot restore; use a new out dir")
    _copy_atomic(ckpt_path, best_path)


def _budget_hit(state: dict, env_steps: int | None) -> bool:
    return env_steps is not None and state["env_steps"] >= env_steps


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
    p.add_argument("--copy-to", default=None, help="also copy the final checkpoint here")
    args = p.parse_args(argv)
    try:
        exp = load_experiment(args.config)
        out = args.out or str(Path("runs") / exp.name)
        path = train(exp, out, episodes=args.episodes, env_steps=args.env_steps,
                     il_episodes=args.il_episodes, seed=args.seed)
        if args.copy_to:
            Path(args.copy_to).parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(path, args.copy_to)
            print(f"cadrl: copied {path} -> {args.copy_to}")
    except ValueError as err:  # ConfigError is a ValueError
        print(f"cadrl_train: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
