"""Trajectory figures (paper Fig. 4): one test case under several methods, side by side.

:func:`run_case` plays one case seed with one method in a recording env
(``render_mode="rgb_array"``, which keeps a local-step trace) and returns its
:class:`~mrsan.env.render.EpisodeTrace` and episode row. :func:`trajectories_figure`
draws the static figure — each robot's path with markers coloured by time (one per
second), humans' paths faint, starts (squares), goals (stars), a red X where a robot
collided — and :func:`trajectories_gif` the side-by-side animation (matplotlib's
Pillow writer, frames drawn by :func:`mrsan.env.render.draw_scene`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib import animation  # noqa: E402
from matplotlib.colors import Normalize  # noqa: E402

from mrsan.env.config import EnvConfig  # noqa: E402
from mrsan.env.render import ROBOT_COLORS, EpisodeTrace, draw_scene  # noqa: E402
from mrsan.eval import registry  # noqa: E402
from mrsan.eval.runner import make_eval_env, episode_env_config, robot_column, run_episode  # noqa: E402
from mrsan.eval.suites import config_name  # noqa: E402


@dataclass
class CaseResult:
    method: str
    label: str
    trace: EpisodeTrace
    row: dict[str, Any]

    @property
    def collided(self) -> list[int]:
        n = self.trace.robots.shape[1]
        return [i for i in range(n) if self.row.get(robot_column("collision", i))]


def run_case(method: str, checkpoint: str | None, env_cfg: EnvConfig, seed: int) -> CaseResult:
    """Play case ``seed`` of ``env_cfg`` with ``method``, recording every local step."""
    policy = registry.load_policy(method, checkpoint, env_cfg)
    env = make_eval_env(episode_env_config(method, env_cfg, policy), render_mode="rgb_array")
    row = run_episode(policy, env, seed, method, config_name(env_cfg))
    trace = EpisodeTrace.from_env(env, row["outcome"])
    if env.cfg.perception == "full":
        trace.fov_deg = 360.0  # sees all around: no FOV wedge
    return CaseResult(method, registry.get(method).display, trace, row)


def _limits(trace: EpisodeTrace) -> float:
    """Half the side of the square drawn: the arena and a margin, widened to hold every robot's path
    (the hand-written policy's lane runs at 7.5 m, outside the 5 m circle)."""
    reach = float(np.abs(trace.robots[..., :2]).max()) + 0.8 if trace.robots.size else 0.0
    return max(trace.arena_radius + 1.5, reach)


def _title(r: CaseResult) -> str:
    return f"{r.label}: {r.row['outcome']}, {r.row['time']:.1f} s"


def draw_trajectories(ax, r: CaseResult, norm: Normalize, cmap, marker_every: int, lim: float | None = None) -> Any:
    tr = r.trace
    lim = _limits(tr) if lim is None else lim
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    steps = tr.robots.shape[0]
    times = np.arange(steps) * tr.time_step
    for j in range(tr.humans.shape[1]):
        ax.plot(tr.humans[:, j, 0], tr.humans[:, j, 1], color="0.6", lw=0.8, alpha=0.45, zorder=1)
        ax.plot(tr.humans[-1, j, 0], tr.humans[-1, j, 1], "o", color="0.6", ms=4, alpha=0.6, zorder=1)
    sc = None
    idx = np.arange(0, steps, max(1, marker_every))
    for i in range(tr.robots.shape[1]):
        c = ROBOT_COLORS[i % len(ROBOT_COLORS)]
        xy = tr.robots[:, i, :2]
        ax.plot(xy[:, 0], xy[:, 1], color=c, lw=1.4, zorder=2)
        sc = ax.scatter(xy[idx, 0], xy[idx, 1], c=times[idx], cmap=cmap, norm=norm, s=18,
                        edgecolors=c, linewidths=0.8, zorder=3)
        ax.plot(xy[0, 0], xy[0, 1], "s", color=c, mec="k", ms=6, zorder=4)
        gx, gy = tr.robot_goals[i]
        ax.plot([gx], [gy], "*", color=c, mec="k", ms=13, zorder=4)
    for i in r.collided:
        x, y = tr.robots[-1, i, :2]
        ax.plot([x], [y], "x", color="red", ms=14, mew=3, zorder=6)
    ax.set_title(_title(r), fontsize=9)
    return sc


def trajectories_figure(results: Sequence[CaseResult], out: str | Path, marker_every_s: float = 1.0,
                        dpi: int = 120) -> Path:
    """Static side-by-side figure of one case under each method; returns ``out``."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    n = len(results)
    t_end = max(r.trace.robots.shape[0] - 1 for r in results) * results[0].trace.time_step
    norm = Normalize(0.0, max(t_end, 1e-6))
    cmap = plt.get_cmap("viridis")
    fig, axes = plt.subplots(1, n, figsize=(4.2 * n + 0.8, 4.4), squeeze=False)
    sc = None
    lim = max(_limits(r.trace) for r in results)  # one scale for every panel
    for ax, r in zip(axes[0], results):
        every = max(1, int(round(marker_every_s / r.trace.time_step)))
        sc = draw_trajectories(ax, r, norm, cmap, every, lim) or sc
    if sc is not None:
        cb = fig.colorbar(sc, ax=list(axes[0]), fraction=0.025, pad=0.02)
        cb.set_label("time (s)")
    seed = results[0].row["seed"]
    fig.suptitle(f"case {seed} ({results[0].row['config']})", fontsize=10)
    fig.savefig(out, dpi=dpi, bbox_inches="tight")
    plt.close(fig)
    return out


def trajectories_gif(results: Sequence[CaseResult], out: str | Path, fps: int = 8, every: int = 1) -> Path:
    """Side-by-side animation of one case under each method; returns ``out``."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    n = len(results)
    last = [r.trace.robots.shape[0] - 1 for r in results]
    frames = list(range(0, max(last) + 1, max(1, every)))
    if frames[-1] != max(last):
        frames.append(max(last))
    fig, axes = plt.subplots(1, n, figsize=(3.4 * n, 3.6), dpi=80, squeeze=False)
    fig.subplots_adjust(left=0.02, right=0.98, bottom=0.02, top=0.88, wspace=0.05)

    def draw(k: int) -> None:
        for ax, r, end in zip(axes[0], results, last):
            s = min(k, end)
            draw_scene(ax, r.trace, s, title=f"{r.label}\nt = {s * r.trace.time_step:.2f} s")
            if s == end:
                for i in r.collided:
                    x, y = r.trace.robots[end, i, :2]
                    ax.plot([x], [y], "x", color="red", ms=14, mew=3, zorder=6)

    anim = animation.FuncAnimation(fig, draw, frames=frames)
    anim.save(str(out), writer=animation.PillowWriter(fps=fps))
    plt.close(fig)
    return out
