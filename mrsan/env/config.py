"""The environment's config: every world, dynamics, perception and reward number (SPEC §1–§5).

``EnvConfig`` is the single home of these defaults. Its YAML keys are the keyword
arguments of ``mrsan.make_env``; unknown keys are errors.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Literal, Mapping

import numpy as np

from mrsan.sim.scenarios import sample_circle_crossing
from mrsan.typed_config import ConfigError, from_mapping


@dataclass(frozen=True)
class EnvConfig:
    # --- world (SPEC §1) ---
    num_robots: int = 3
    num_humans: int = 10
    time_step: float = 0.25
    time_limit: float = 50.0
    circle_radius: float = 5.0
    spawn_noise: float = 0.5
    spawn_clearance: float = 0.2
    human_radius: float = 0.3
    human_v_pref: float = 1.0
    human_goal_changing: bool = True
    robot_radius: float = 0.3
    robot_v_pref: float = 1.0
    # --- humans' ORCA (SPEC §1) ---
    orca_neighbor_dist: float = 10.0
    orca_max_neighbors: int = 10
    orca_time_horizon: float = 5.0
    orca_time_horizon_obst: float = 5.0
    orca_safety_space: float = 0.15
    # --- robot dynamics (SPEC §2) ---
    max_accel: float = 5.0
    max_turn_deg: float = 15.0
    min_turn_radius: float = 1.0
    rotate_in_place_speed: float = 0.05
    # --- actions (SPEC §3) ---
    action_mode: Literal["macro", "direct"] = "macro"
    decision_interval: int = 2
    # waypoints shorter than this fraction of the disc turn the robot in place toward their
    # direction (brake, then rotate) and the rest of the disc maps onto the whole disc; 0: off
    # (SPEC §3 as written: every waypoint is driven to)
    macro_turn_zone: float = 0.0
    # --- perception / observations (SPEC §4, §6) ---
    fov_deg: float = 90.0
    sensor_range: float = 10.0
    # fov: what the wedge and range show now; full: everything within range (privileged);
    # belief: fov plus each unseen agent's last seen state, extrapolated, for belief_forget_s
    perception: Literal["fov", "full", "belief"] = "fov"
    belief_forget_s: float = 3.0
    history: int = 5
    # --- reward (SPEC §5) ---
    gamma: float = 0.99
    reward_all_reached: float = 5.0
    reward_goal: float = 10.0
    reward_collision: float = -20.0
    discomfort_dist: float = 0.45
    discomfort_min_penalty: float = -5.0
    progress_weight: float = 2.0
    # paper: w·(d_{t-1} − d_t) (SPEC §5); potential: w·(d_{t-1} − γ·d_t), policy-invariant shaping
    progress_shaping: Literal["paper", "potential"] = "paper"

    def validate(self) -> None:
        def need(ok: bool, key: str, allowed: str) -> None:
            if not ok:
                raise ConfigError(f"{key}={getattr(self, key)!r} is not allowed; {allowed}")

        need(self.num_robots >= 1, "num_robots", "need at least 1 robot")
        need(self.num_humans >= 0, "num_humans", "need 0 or more humans")
        need(0.0 < self.fov_deg <= 360.0, "fov_deg", "FOV must be in (0, 360] degrees")
        need(self.sensor_range > 0, "sensor_range", "must be > 0")
        need(self.belief_forget_s > 0, "belief_forget_s", "must be > 0")
        need(self.time_step > 0, "time_step", "must be > 0")
        need(self.time_limit >= self.time_step, "time_limit", "must be >= time_step")
        need(self.decision_interval >= 1, "decision_interval", "must be >= 1")
        need(0.0 <= self.macro_turn_zone < 1.0, "macro_turn_zone", "must be in [0, 1)")
        need(self.history >= 1, "history", "must be >= 1")
        need(self.max_accel > 0, "max_accel", "must be > 0")
        need(0 < self.max_turn_deg <= 180, "max_turn_deg", "must be in (0, 180]")
        need(self.min_turn_radius >= 0, "min_turn_radius", "must be >= 0")
        need(self.robot_v_pref > 0, "robot_v_pref", "must be > 0")
        need(self.human_v_pref > 0, "human_v_pref", "must be > 0")
        need(self.robot_radius > 0, "robot_radius", "must be > 0")
        need(self.human_radius > 0, "human_radius", "must be > 0")
        need(self.orca_max_neighbors >= 0, "orca_max_neighbors", "must be >= 0")
        need(0 < self.gamma <= 1, "gamma", "must be in (0, 1]")
        need(self.discomfort_dist > 0, "discomfort_dist", "must be > 0")
        need(self.circle_radius > 0, "circle_radius", "must be > 0")
        need(self.spawn_noise >= 0, "spawn_noise", "must be >= 0")
        need(self.spawn_clearance >= 0, "spawn_clearance", "must be >= 0")
        need(self.time_limit / self.time_step <= 1e6, "time_limit", "must be at most 1e6 time steps")
        self._check_placeable()

    def _check_placeable(self) -> None:
        """Every agent must fit on the start circle: try one placement (a fixed draw)."""
        try:
            sample_circle_crossing(np.random.default_rng(0), self.num_robots, self.num_humans,
                                   circle_radius=self.circle_radius, noise=self.spawn_noise,
                                   clearance=self.spawn_clearance, robot_radius=self.robot_radius,
                                   human_radius=self.human_radius)
        except ValueError:
            raise ConfigError(
                f"num_robots + num_humans={self.num_robots + self.num_humans} is not allowed: that many "
                f"agents do not fit on a circle of radius {self.circle_radius} m (radii "
                f"{self.robot_radius}/{self.human_radius} m, clearance {self.spawn_clearance} m); use "
                "fewer agents or a larger circle_radius") from None

    # --- derived values (never stored twice) ---
    @property
    def max_steps(self) -> int:
        """Episode limit in environment (local) steps."""
        return int(round(self.time_limit / self.time_step))

    @property
    def steps_per_decision(self) -> int:
        return self.decision_interval if self.action_mode == "macro" else 1

    @property
    def max_turn(self) -> float:
        return math.radians(self.max_turn_deg)

    @property
    def human_orca_radius(self) -> float:
        return self.human_radius + 0.01 + self.orca_safety_space

    @property
    def waypoint_radius(self) -> float:
        """Macro-action waypoints lie in a disc of radius v_pref·T·Δt (SPEC §3)."""
        return self.robot_v_pref * self.decision_interval * self.time_step

    def replace(self, **changes: Any) -> "EnvConfig":
        return make_env_config(dataclasses.asdict(self) | changes)


def make_env_config(data: Mapping[str, Any] | None = None, **overrides: Any) -> EnvConfig:
    """Validate a mapping of YAML keys (plus keyword overrides) into an EnvConfig."""
    merged = dict(data or {})
    merged.update(overrides)
    return from_mapping(EnvConfig, merged)


ENV_KEYS = tuple(f.name for f in dataclasses.fields(EnvConfig))

# The three Table I columns (SPEC §7).
TABLE1_SETTINGS: dict[str, dict[str, Any]] = {
    "fov90_h10_r3": {"fov_deg": 90.0, "num_humans": 10, "num_robots": 3},
    "fov90_h10_r5": {"fov_deg": 90.0, "num_humans": 10, "num_robots": 5},
    "fov360_h10_r5": {"fov_deg": 360.0, "num_humans": 10, "num_robots": 5},
}
