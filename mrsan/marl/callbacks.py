"""SB3 callbacks of a training run: env-step accounting, validation curve, checkpoints, progress bar.

``TrainingState`` is shared by the callbacks and saved with every checkpoint, so a resumed
run continues its counters and its curve (``curve.csv``) without duplicate or lost rows.
Checkpoints are taken at the start of a rollout, i.e. right after a PPO update, so the saved
parameters have been trained on every env step counted so far.
"""

from __future__ import annotations

import json
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback
from tqdm.auto import tqdm

from mrsan.env.config import EnvConfig
from mrsan.env.validation import run_validation
from mrsan.run_folder import CURVE_FIELDS, CurveWriter  # noqa: F401 (re-exported: the curve every trainer writes)
from mrsan.run_info import write_json

#: statistics of the latest PPO update copied into the curve (MAPPO.last_update key -> column)
UPDATE_FIELDS = {"std": "policy_std", "approx_kl": "approx_kl", "clip_fraction": "clip_fraction",
                 "explained_variance": "explained_variance", "active_fraction": "active_fraction"}


@dataclass
class TrainingState:
    env_steps: int = 0
    next_eval_at: int = 0
    updates: int = 0
    wall_s: float = 0.0          # training wall time summed over all segments
    segments: int = 0
    recent_outcomes: list[str] = field(default_factory=list)
    recent_returns: list[float] = field(default_factory=list)  # per-robot mean, raw reward
    best_key: list[float] | None = None  # (success, robot goal rate) of the best validation point
    best_env_steps: int | None = None    # where it was (its policy is best/policy.zip)

    def train_success_rate(self) -> float | None:
        return float(np.mean([o == "success" for o in self.recent_outcomes])) if self.recent_outcomes else None

    def train_return(self) -> float | None:
        return float(np.mean(self.recent_returns)) if self.recent_returns else None

    def save(self, path: Path) -> None:
        write_json(path, asdict(self))

    @classmethod
    def load(cls, path: Path) -> "TrainingState":
        return cls(**json.loads(Path(path).read_text()))


class EnvStepCallback(BaseCallback):
    """Counts environment steps (one Δt of a team) from the env's infos; logs both units."""

    def __init__(self, state: TrainingState, num_copies: int, num_robots: int):
        super().__init__()
        self.state = state
        self.num_copies = num_copies
        self.num_robots = num_robots
        self._t0 = time.perf_counter()
        self._returns = np.zeros(num_copies)

    def _on_step(self) -> bool:
        infos = self.locals["infos"]
        raw = getattr(self.training_env, "get_original_reward", None)
        rewards = np.asarray(raw() if raw else self.locals["rewards"], float).reshape(self.num_copies, -1)
        self._returns += rewards.mean(axis=1)
        for k in range(self.num_copies):
            info = infos[k * self.num_robots]
            self.state.env_steps += int(info.get("env_steps", 0))
            if "outcome" in info:
                self.state.recent_outcomes = (self.state.recent_outcomes + [info["outcome"]])[-100:]
                self.state.recent_returns = (self.state.recent_returns + [float(self._returns[k])])[-100:]
                self._returns[k] = 0.0
        return True

    def _on_rollout_end(self) -> None:
        now = time.perf_counter()
        self.state.wall_s += now - self._t0
        self._t0 = now
        self.logger.record("time/env_steps", self.state.env_steps)
        self.logger.record("time/agent_steps", self.state.env_steps * self.num_robots)
        self.logger.record("time/env_steps_per_s_total", self.state.env_steps / max(self.state.wall_s, 1e-9))
        if self.state.recent_outcomes:
            self.logger.record("rollout/success_rate", self.state.train_success_rate())
            self.logger.record("rollout/robot_return", self.state.train_return())

    def _on_training_end(self) -> None:
        self.state.wall_s += time.perf_counter() - self._t0
        self._t0 = time.perf_counter()


class ValidationCallback(BaseCallback):
    """Every ``every`` env steps, run the fixed validation suite; log it and append to the curve."""

    def __init__(self, state: TrainingState, cfg: EnvConfig, seeds: np.ndarray, every: int,
                 curve: CurveWriter, num_robots: int, on_row=None):
        super().__init__()
        self.state, self.cfg, self.seeds, self.every = state, cfg, seeds, every
        self.curve = curve
        self.num_robots = num_robots
        self.on_row = on_row  # called with each curve row once it is written (keeping the best policy)

    def _predict(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        return self.model.policy.predict_local(obs, deterministic=True)  # actor only, no `global`

    def evaluate_now(self) -> dict:
        stats = run_validation(self._predict, self.cfg, self.seeds)
        train_success = self.state.train_success_rate()
        row = dict(stats, env_steps=self.state.env_steps, agent_steps=self.state.env_steps * self.num_robots,
                   updates=self.state.updates, wall_s=round(self.state.wall_s, 2),
                   train_success_rate="" if train_success is None else train_success)
        update = getattr(self.model, "last_update", None) or {}
        row.update({col: round(update[key], 6) for key, col in UPDATE_FIELDS.items() if key in update})
        for k, v in stats.items():
            self.logger.record(f"val/{k}", v)
        self.curve.append(row)
        self.state.next_eval_at = self.state.env_steps + self.every
        if self.on_row is not None:
            self.on_row(row)
        return row

    def _on_rollout_start(self) -> None:
        if len(self.seeds) and self.state.env_steps >= self.state.next_eval_at:
            self.evaluate_now()

    def _on_step(self) -> bool:
        return True


def selection_key(row: dict) -> list[float]:
    """How validation points are ranked: joint success, then the per-robot goal rate."""
    return [float(row["success_rate"]), float(row["robot_goal_rate"])]


class BestPolicyKeeper:
    """Keeps the policy of the best validation point so far (``selection_key``; ties go to the later).

    On a new best it first saves a full checkpoint (whose state names the new best), then
    exports the policy: a run killed between the two resumes from exactly that policy and
    :meth:`reconcile` writes the export again, so ``best/`` always matches the state.
    """

    def __init__(self, state: TrainingState, save_checkpoint, export_best):
        self.state, self.save_checkpoint, self.export_best = state, save_checkpoint, export_best

    def __call__(self, row: dict) -> None:
        key = selection_key(row)
        if self.state.best_key is not None and key < list(self.state.best_key):
            return
        self.state.best_key, self.state.best_env_steps = key, int(row["env_steps"])
        self.save_checkpoint()
        self.export_best(row)

    def reconcile(self, exported_env_steps: int | None, row: dict | None) -> None:
        """After a resume: re-export when ``best/`` does not hold the state's best policy.

        That happens only when the run stopped between the checkpoint and the export, and
        then the resumed parameters are that policy (``row``: its curve row)."""
        best = self.state.best_env_steps
        if best is None or exported_env_steps == best:
            return
        if best != self.state.env_steps or row is None:
            raise RuntimeError(f"best/ holds the policy of {exported_env_steps} env steps but the run's best "
                               f"validation point is {best}, which the checkpoint cannot restore")
        self.export_best(row)


class CheckpointCallback(BaseCallback):
    """Saves model + VecNormalize + state every ``minutes`` (after an update) and at the end."""

    def __init__(self, state: TrainingState, save_fn, minutes: float):
        super().__init__()
        self.state, self.save_fn, self.seconds = state, save_fn, minutes * 60.0
        self._last = time.perf_counter()

    def _on_rollout_start(self) -> None:
        self.state.updates = int(getattr(self.model, "_n_updates", 0)) // max(int(self.model.n_epochs), 1)
        if time.perf_counter() - self._last >= self.seconds:
            self.save_fn()
            self._last = time.perf_counter()

    def _on_step(self) -> bool:
        return True


class ProgressBarCallback(BaseCallback):
    """One progress bar for a whole training command, in env steps (the unit of ``--env-steps``).

    It starts at the resumed env step count, spans every ``learn()`` call of the command and
    shows the training success rate and per-robot return of the last 100 episodes.
    """

    def __init__(self, state: TrainingState, total_env_steps: int, enabled: bool = True):
        super().__init__()
        self.state = state
        self.bar = tqdm(total=total_env_steps, initial=state.env_steps, unit=" env steps", unit_scale=True,
                        dynamic_ncols=True, disable=not enabled, file=sys.stderr)

    def _on_step(self) -> bool:
        if self.state.env_steps > self.bar.total:  # the last rollout overshoots the budget a little
            self.bar.total = self.state.env_steps
        self.bar.update(self.state.env_steps - self.bar.n)
        return True

    def _on_rollout_end(self) -> None:
        success, ret = self.state.train_success_rate(), self.state.train_return()
        if success is not None:
            self.bar.set_postfix_str(f"success {success:.0%}, return {ret:.1f}", refresh=False)

    def close(self) -> None:
        self.bar.close()
