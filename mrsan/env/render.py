"""Drawing the arena with matplotlib: one frame as an RGB array, or a whole episode as a GIF.

Robots are drawn with their heading and FOV wedge, humans as grey discs, goals as stars,
and both leave trails. No display is needed (Agg canvas; GIFs via matplotlib's Pillow
writer). ``EpisodeTrace`` is the episode record that frames and animations draw from.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib import animation  # noqa: E402
from matplotlib.patches import Circle, Wedge  # noqa: E402

ROBOT_COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple",
                "tab:brown", "tab:pink", "tab:olive")


@dataclass
class EpisodeTrace:
    """Local-step record of one episode: robots [S, N, 5] (px, py, vx, vy, θ), humans [S, M, 4]."""

    robots: np.ndarray
    humans: np.ndarray
    robot_goals: np.ndarray
    robot_radius: float
    human_radius: float
    fov_deg: float
    sensor_range: float
    time_step: float
    arena_radius: float
    outcome: str = ""

    @classmethod
    def from_env(cls, env, outcome: str = "") -> "EpisodeTrace":
        w = env.unwrapped.world
        if not w.record:
            raise ValueError("this env does not record trajectories; create it with render_mode='rgb_array'")
        t = int(w.episode.t[0])
        cfg = w.cfg
        return cls(w.trace.robots[0, : t + 1].copy(), w.trace.humans[0, : t + 1].copy(),
                   w.robots.goal[0].copy(), cfg.robot_radius, cfg.human_radius, cfg.fov_deg,
                   cfg.sensor_range, cfg.time_step, cfg.circle_radius, outcome)


def draw_scene(ax, trace: EpisodeTrace, step: int, trail: int = 40, title: str | None = None) -> None:
    """Draw ``trace`` at local step ``step`` (with the last ``trail`` steps as trails)."""
    ax.clear()
    lim = trace.arena_radius + 1.5
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    lo = max(0, step - trail)
    humans = trace.humans[step]
    for j in range(humans.shape[0]):
        ax.plot(trace.humans[lo: step + 1, j, 0], trace.humans[lo: step + 1, j, 1],
                color="0.75", lw=0.8, zorder=1)
        ax.add_patch(Circle(humans[j, :2], trace.human_radius, fc="0.55", ec="0.3", zorder=3))
    robots = trace.robots[step]
    view = min(trace.sensor_range, lim * 0.6)
    for i in range(robots.shape[0]):
        c = ROBOT_COLORS[i % len(ROBOT_COLORS)]
        px, py, _, _, th = robots[i]
        gx, gy = trace.robot_goals[i]
        ax.plot(trace.robots[lo: step + 1, i, 0], trace.robots[lo: step + 1, i, 1], color=c, lw=1.2, zorder=2)
        ax.plot([gx], [gy], marker="*", ms=12, color=c, mec="k", zorder=2)
        if trace.fov_deg < 360:
            half = trace.fov_deg / 2
            ax.add_patch(Wedge((px, py), view, math.degrees(th) - half, math.degrees(th) + half,
                               fc=c, alpha=0.08, ec=None, zorder=0))
        ax.add_patch(Circle((px, py), trace.robot_radius, fc=c, ec="k", zorder=4))
        r = trace.robot_radius
        ax.plot([px, px + r * math.cos(th)], [py, py + r * math.sin(th)], color="k", lw=1.5, zorder=5)
    label = title if title is not None else f"t = {step * trace.time_step:.2f} s"
    if trace.outcome and step == trace.robots.shape[0] - 1:
        label += f"  [{trace.outcome}]"
    ax.set_title(label, fontsize=9)


def render_frame(env, size_px: int = 480) -> np.ndarray:
    """The env's current step as an RGB uint8 array [H, W, 3]."""
    trace = EpisodeTrace.from_env(env)
    fig, ax = plt.subplots(figsize=(size_px / 100, size_px / 100), dpi=100)
    draw_scene(ax, trace, trace.robots.shape[0] - 1)
    fig.canvas.draw()
    img = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
    plt.close(fig)
    return img


def save_gif(trace: EpisodeTrace, out: str | Path, fps: int = 8, every: int = 1) -> Path:
    """Animate a whole episode to ``out`` with matplotlib's Pillow writer."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(4.8, 4.8), dpi=80)
    steps = list(range(0, trace.robots.shape[0], every))
    if steps[-1] != trace.robots.shape[0] - 1:
        steps.append(trace.robots.shape[0] - 1)
    anim = animation.FuncAnimation(fig, lambda k: draw_scene(ax, trace, k), frames=steps)
    anim.save(str(out), writer=animation.PillowWriter(fps=fps))
    plt.close(fig)
    return out
