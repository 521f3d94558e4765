"""Learning curves (paper Fig. 3): validation success, collision rate and return vs env steps.

Each run folder holds ``curve.csv`` (written by training) and ``run.json``. Runs with the
same experiment name are seeds of one method; they are interpolated onto a common
env-step grid and drawn as mean ± 95 % CI (Student t over seeds; a single seed is drawn
as a plain line and labelled so).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import matplotlib.ticker  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from mrsan.eval.stats import t975  # noqa: E402

@dataclass
class Run:
    path: Path
    name: str
    curve: pd.DataFrame


def split_label(item: str | Path) -> tuple[str | None, Path]:
    """``LABEL=DIR`` -> (LABEL, DIR); a plain DIR (even one whose name holds "=") -> (None, DIR)."""
    if isinstance(item, str) and "=" in item and not Path(item).exists():
        label, path = item.rsplit("=", 1)  # a label may hold "=" (a sweep variant), a path not
        return label, Path(path)
    return None, Path(item)


def load_run(path: str | Path) -> Run:
    """A run folder; ``LABEL=DIR`` names its group ``LABEL`` (default: the run's name)."""
    label, path = split_label(path)
    curve_file = path / "curve.csv"
    if not curve_file.is_file():
        raise FileNotFoundError(f"{path} has no curve.csv; is it a training run folder?")
    curve = pd.read_csv(curve_file)
    if "collision_rate" not in curve:
        curve["collision_rate"] = curve["collision_human_rate"] + curve["collision_robot_rate"]
    if curve.empty:
        raise ValueError(f"{curve_file} has no rows yet (no validation has run)")
    info = path / "run.json"
    name = json.loads(info.read_text()).get("name", path.name) if info.exists() else path.name
    return Run(path, str(label or name), curve.sort_values("env_steps"))


def group_curves(runs: list[Run], metric: str, points: int = 100) -> dict[str, dict[str, np.ndarray]]:
    """name -> {x, mean, lo, hi, n}: runs interpolated onto a grid up to the shortest run."""
    groups: dict[str, list[Run]] = {}
    for r in runs:
        groups.setdefault(r.name, []).append(r)
    out = {}
    for name, members in groups.items():
        end = min(float(m.curve["env_steps"].max()) for m in members)
        start = max(float(m.curve["env_steps"].min()) for m in members)
        x = np.linspace(start, end, points) if end > start else np.array([end])
        ys = np.stack([np.interp(x, m.curve["env_steps"].to_numpy(float), m.curve[metric].to_numpy(float))
                       for m in members])
        mean = ys.mean(axis=0)
        if len(members) > 1:
            half = t975(len(members) - 1) * ys.std(axis=0, ddof=1) / math.sqrt(len(members))
        else:
            half = np.zeros_like(mean)
        out[name] = {"x": x, "mean": mean, "lo": mean - half, "hi": mean + half, "n": len(members)}
    return out


def curves_figure(run_dirs: list[str | Path] | dict[str, list[str | Path]], out: str | Path) -> Path:
    """Success, collision rate and return against env steps, mean ± 95 % CI over seeds.

    ``run_dirs``: run folders (``LABEL=DIR`` names a run's group), drawn as one row; or
    ``{row title: run folders}``, one row each (e.g. one per Table I configuration).
    """
    rows = run_dirs if isinstance(run_dirs, dict) else {"": run_dirs}
    fig, axes = plt.subplots(len(rows), 3, figsize=(14, 3.8 * len(rows)), squeeze=False)
    loaded = {title: [load_run(p) for p in dirs] for title, dirs in rows.items()}
    # one colour per group in every row, in order of first appearance
    names = list(dict.fromkeys(r.name for runs in loaded.values() for r in runs))
    cycle = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    colour = {n: cycle[i % len(cycle)] for i, n in enumerate(names)}
    for (title, runs), row_axes in zip(loaded.items(), axes):
        for ax, metric, label in ((row_axes[0], "success_rate", "validation success rate"),
                                  (row_axes[1], "collision_rate", "validation collision rate"),
                                  (row_axes[2], "mean_return", "validation return per robot")):
            for name, g in group_curves(runs, metric).items():
                seeds = f"{g['n']} seeds, 95% CI" if g["n"] > 1 else "1 seed"
                line, = ax.plot(g["x"], g["mean"], label=f"{name} ({seeds})", color=colour.get(name))
                if g["n"] > 1:
                    ax.fill_between(g["x"], g["lo"], g["hi"], color=line.get_color(), alpha=0.2)
            ax.set_xlabel("environment steps")
            ax.xaxis.set_major_formatter(matplotlib.ticker.EngFormatter(sep=""))  # 200k, 1M: no overlap
            ax.set_ylabel(label)
            ax.grid(alpha=0.3)
            if title:
                ax.set_title(title, fontsize=10)
        row_axes[0].set_ylim(-0.02, 1.02)
        row_axes[1].set_ylim(-0.02, 1.02)
        row_axes[0].legend(fontsize=8, loc="best")
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out
