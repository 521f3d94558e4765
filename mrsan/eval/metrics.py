"""Summary metrics with bootstrap CIs, and the MR-SAN social score F̂_SC (SPEC §7).

Every statistic here is a ratio of sums over episodes, so a bootstrap resample is a
vector of episode *counts* C (how often each episode was drawn) and the statistic is
``(C @ numerator) / (C @ denominator)``: all 2000 resamples cost one matrix product.
The point estimate is the same formula with C = 1. CIs are 95 % percentile intervals
over ``N_BOOT`` = 2000 resamples of the episodes (RNG seed ``BOOT_SEED`` = 0), so they
are reproducible.

Social score — "F_SC (reconstruction)". NaviSTAR never published F_SC as code; this is
SPEC §7 term by term, with one deviation (README, Interpretations): K2 and the σ-mean are
taken over the *successful* episodes, like F_T. Read literally (K2 over all episodes,
K1 = successes), K2/K1 is unbounded — ORCA at 90° scored −11271 — so no score could be
compared with the paper's 0–100 scale. For robot i over the episode set
(d_u = ``discomfort_dist``, t_max = episode limit ``time_limit``):

* F_T^i = clip(1 − mean_{successes} (t_i − t_min,i)/(t_max − t_min,i), 0, 1), with t_i the
  robot's own reach time and t_min,i = |start_i − goal_i| / v_pref;
* F_SCC^i = 1 − ½·(mean_{uncomfortable successes} σ(d_u / Σ_t d_t − 1) + K2^i / K1),
  where a success is *uncomfortable* for robot i if the robot ever came closer than d_u
  to a human while navigating (``discomfort_steps_i > 0``; parked steps do not count),
  Σ_t d_t is the sum of its surface distances over its discomfort steps, K2^i the number
  of its uncomfortable successes (so K2/K1 ∈ [0, 1]), σ the logistic function;
* F_F = −(collisions + timeouts) / episodes (episode outcomes, the same for every robot);
* F_SC^i = 100·(0.35·F_T^i + 0.65·F_SCC^i + 0.25·F_F); F̂_SC = Σ_i F_SC^i / N, so
  F̂_SC ∈ [−25, 100].

"Successes" are joint successes (every robot reached its goal, SPEC §7), so t_i exists
for every robot of every success, and K1 = number of joint successes.

Edge cases (our definitions, the paper gives none):

* K1 = 0 (no success): F_T = 0 and F_SCC = 0 — no time or social credit without a
  success — so F̂_SC = 25·F_F = −25 when every episode fails.
* no uncomfortable success (K2 = 0): the σ-mean is 0 (nothing to penalize).
* Σ_t d_t ≤ 0 (possible only after an overlap): σ(·) := 1, the limit of the term as
  Σ_t d_t → 0⁺ (maximal discomfort).

``social_terms(..., k2_over="all")`` keeps the literal reading for diagnostics.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd

from mrsan.eval.runner import num_robots_of, robot_column

SOCIAL_LABEL = "F_SC (reconstruction)"
W_T, W_SCC, W_F = 0.35, 0.65, 0.25
N_BOOT = 2000
BOOT_SEED = 0
CI_LEVEL = 0.95


# ------------------------------------------------------------------ episode arrays
def episode_arrays(df: pd.DataFrame) -> dict[str, np.ndarray]:
    """The per-episode ([n]) and per-episode-per-robot ([n, N]) arrays metrics read."""
    n_rob = num_robots_of(df)

    def per_robot(name: str, dtype=float) -> np.ndarray:
        return np.stack([df[robot_column(name, i)].to_numpy(dtype=dtype) for i in range(n_rob)], axis=1)

    outcome = df["outcome"].astype(str).to_numpy()
    return {
        "success": (outcome == "success").astype(float),
        "collision_human": (outcome == "collision_human").astype(float),
        "collision_robot": (outcome == "collision_robot").astype(float),
        "timeout": (outcome == "timeout").astype(float),
        "time": df["time"].to_numpy(dtype=float),
        "steps": df["steps"].to_numpy(dtype=float),
        "reach_time": per_robot("reach_time"),
        "t_min": per_robot("t_min"),
        "path_length": per_robot("path_length"),
        "min_human_dist": per_robot("min_human_dist"),
        "discomfort_steps": per_robot("discomfort_steps"),
        "discomfort_dist_sum": per_robot("discomfort_dist_sum"),
        "jerk": per_robot("jerk"),
    }


def _safe_ratio(num: np.ndarray, den: np.ndarray) -> np.ndarray:
    num, den = np.broadcast_arrays(np.asarray(num, float), np.asarray(den, float))
    out = np.full(num.shape, np.nan)
    np.divide(num, den, out=out, where=den > 0)
    return out


def _logistic(x: np.ndarray) -> np.ndarray:
    return 0.5 * (1.0 + np.tanh(0.5 * x))  # = 1/(1+e^-x), no overflow


# ------------------------------------------------------------------ social score
def social_terms(ep: dict[str, np.ndarray], t_max: float, d_u: float,
                 counts: np.ndarray | None = None, k2_over: str = "successes") -> dict[str, np.ndarray]:
    """Every term of F̂_SC; with ``counts`` [B, n] one value per bootstrap resample.

    Returns arrays shaped [B, N] (per robot) or [B] (F_F, K1, F_SC_hat); B = 1 without
    ``counts``. ``k2_over="successes"`` is a diagnostic variant (not the score): K2 and
    the σ-mean only over joint successes, which bounds K2/K1 by 1.
    """
    succ = ep["success"]
    n = succ.shape[0]
    C = np.ones((1, n)) if counts is None else np.asarray(counts, float)
    fail = ep["collision_human"] + ep["collision_robot"] + ep["timeout"]
    # F_T over joint successes
    ratio = (ep["reach_time"] - ep["t_min"]) / (t_max - ep["t_min"])
    ratio = np.where(succ[:, None] > 0, ratio, 0.0)  # reach_time is NaN off successes
    K1 = C @ succ  # [B]
    mean_ratio = _safe_ratio(C @ ratio, K1[:, None])
    F_T = np.where(K1[:, None] > 0, np.clip(1.0 - mean_ratio, 0.0, 1.0), 0.0)
    # F_SCC over uncomfortable episodes
    unc = (ep["discomfort_steps"] > 0).astype(float)
    if k2_over == "successes":
        unc = unc * succ[:, None]
    elif k2_over != "all":
        raise ValueError(f"k2_over={k2_over!r} is not allowed; use 'all' or 'successes'")
    dsum = ep["discomfort_dist_sum"]
    inv = np.divide(d_u, dsum, out=np.zeros_like(dsum), where=dsum > 0)
    sig = np.where(dsum > 0, _logistic(inv - 1.0), 1.0) * unc
    K2 = C @ unc  # [B, N]
    mean_sig = np.where(K2 > 0, _safe_ratio(C @ sig, K2), 0.0)
    k_ratio = K2 / np.maximum(K1, 1.0)[:, None]
    F_SCC = np.where(K1[:, None] > 0, 1.0 - 0.5 * (mean_sig + k_ratio), 0.0)
    # F_F: collisions + timeouts over all episodes
    F_F = -(C @ fail) / C.sum(axis=1)
    F_SC = 100.0 * (W_T * F_T + W_SCC * F_SCC + W_F * F_F[:, None])
    return {"F_T": F_T, "F_SCC": F_SCC, "F_F": F_F, "K1": K1, "K2": K2, "mean_sigma": mean_sig,
            "F_SC": F_SC, "F_SC_hat": F_SC.mean(axis=1)}


def social_score(df: pd.DataFrame, t_max: float, d_u: float = 0.45) -> float:
    """F̂_SC (reconstruction) of an episodes table."""
    return float(social_terms(episode_arrays(df), t_max, d_u)["F_SC_hat"][0])


# ------------------------------------------------------------------ summary
def _metric_parts(ep: dict[str, np.ndarray]) -> dict[str, tuple[np.ndarray, np.ndarray, str, str]]:
    """name -> (numerator[n], denominator[n], unit, what it averages over)."""
    one = np.ones_like(ep["success"])
    succ = ep["success"]
    N = ep["path_length"].shape[1]
    coll = ep["collision_human"] + ep["collision_robot"]
    mind = np.nanmin(np.where(np.isnan(ep["min_human_dist"]), np.inf, ep["min_human_dist"]), axis=1)
    has_mind = np.isfinite(mind)
    mind = np.where(has_mind, mind, 0.0)
    nav = np.nan_to_num(ep["time"]) * succ
    return {
        "success_rate": (succ, one, "fraction", "episodes"),
        "collision_rate": (coll, one, "fraction", "episodes"),
        "collision_human_rate": (ep["collision_human"], one, "fraction", "episodes"),
        "collision_robot_rate": (ep["collision_robot"], one, "fraction", "episodes"),
        "timeout_rate": (ep["timeout"], one, "fraction", "episodes"),
        "nav_time": (nav, succ, "s", "successful episodes (episode time)"),
        "path_length": (ep["path_length"].mean(axis=1) * succ, succ, "m",
                        "successful episodes, mean over robots"),
        "path_length_all": (ep["path_length"].mean(axis=1), one, "m", "all episodes, mean over robots"),
        "min_human_dist": (mind, has_mind.astype(float), "m",
                           "episodes, closest surface distance of any robot to any human"),
        "discomfort_steps": (ep["discomfort_steps"].mean(axis=1), one, "steps",
                             "episodes, per robot"),
        "discomfort_frequency": (ep["discomfort_steps"].sum(axis=1), ep["steps"] * N, "fraction",
                                 "robot-steps closer than d_u"),
        "jerk": (ep["jerk"].mean(axis=1), one, "m/s^3", "episodes, mean over robots"),
    }


def bootstrap_counts(n: int, n_boot: int = N_BOOT, seed: int = BOOT_SEED) -> np.ndarray:
    """[n_boot, n] multiplicities of each episode in each resample (with replacement)."""
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, n, size=(n_boot, n))
    flat = idx + np.arange(n_boot)[:, None] * n
    return np.bincount(flat.ravel(), minlength=n_boot * n).reshape(n_boot, n).astype(float)


def _ci(samples: np.ndarray) -> tuple[float, float]:
    s = samples[np.isfinite(samples)]
    if s.size == 0:
        return math.nan, math.nan
    a = (1.0 - CI_LEVEL) / 2.0
    lo, hi = np.quantile(s, [a, 1.0 - a])
    return float(lo), float(hi)


def _num(x: Any) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None


def summarize(df: pd.DataFrame, t_max: float, d_u: float = 0.45, n_boot: int = N_BOOT,
              seed: int = BOOT_SEED) -> dict[str, Any]:
    """JSON-ready summary: outcome counts, raw metrics and F̂_SC, each with a 95 % CI."""
    ep = episode_arrays(df)
    n = int(ep["success"].shape[0])
    N = int(ep["path_length"].shape[1])
    C = bootstrap_counts(n, n_boot, seed) if n > 0 and n_boot > 0 else np.zeros((0, n))
    metrics: dict[str, Any] = {}
    for name, (num, den, unit, over) in _metric_parts(ep).items():
        value = float(_safe_ratio(num.sum(), den.sum()))
        boots = _safe_ratio(C @ num, C @ den) if len(C) else np.array([])
        lo, hi = _ci(boots)
        metrics[name] = {"value": _num(value), "ci_low": _num(lo), "ci_high": _num(hi),
                         "unit": unit, "over": over}
    point = social_terms(ep, t_max, d_u)
    boot = social_terms(ep, t_max, d_u, C) if len(C) else None
    lo, hi = _ci(boot["F_SC_hat"]) if boot is not None else (math.nan, math.nan)
    per_robot = [{k: _num(point[k][0, i]) for k in ("F_SC", "F_T", "F_SCC", "K2", "mean_sigma")}
                 for i in range(N)]
    social = {
        "label": SOCIAL_LABEL,
        "value": _num(point["F_SC_hat"][0]), "ci_low": _num(lo), "ci_high": _num(hi),
        "F_F": _num(point["F_F"][0]), "K1": _num(point["K1"][0]),
        "per_robot": per_robot,
        "d_u": d_u, "t_max": t_max,
        "weights": {"F_T": W_T, "F_SCC": W_SCC, "F_F": W_F},
    }
    outcomes = {o: int(c) for o, c in df["outcome"].value_counts().items()}
    return {"episodes": n, "num_robots": N, "outcomes": outcomes, "metrics": metrics,
            "social_score": social,
            "bootstrap": {"resamples": int(n_boot), "seed": int(seed), "level": CI_LEVEL}}


def _fmt(x: float | None, pct: bool = False, digits: int = 2) -> str:
    if x is None:
        return "—"
    return f"{100 * x:.1f}" if pct else f"{x:.{digits}f}"


def summary_markdown(summary: dict[str, Any], title: str = "") -> str:
    """A readable Markdown rendering of :func:`summarize`'s output."""
    lines = [f"# {title}" if title else "# Evaluation summary", ""]
    lines.append(f"{summary['episodes']} episodes, {summary['num_robots']} robots; outcomes: "
                 + ", ".join(f"{k} {v}" for k, v in sorted(summary["outcomes"].items())))
    lines.append("")
    s = summary["social_score"]
    lines.append(f"**{s['label']}**: {_fmt(s['value'], digits=1)} "
                 f"[{_fmt(s['ci_low'], digits=1)}, {_fmt(s['ci_high'], digits=1)}]  "
                 f"(F_F = {_fmt(s['F_F'], digits=3)}, K1 = {_fmt(s['K1'], digits=0)})")
    lines += ["", "| robot | F_SC | F_T | F_SCC | K2 | mean σ |", "|---|---|---|---|---|---|"]
    for i, r in enumerate(s["per_robot"]):
        lines.append(f"| {i} | {_fmt(r['F_SC'], digits=1)} | {_fmt(r['F_T'], digits=3)} | "
                     f"{_fmt(r['F_SCC'], digits=3)} | {_fmt(r['K2'], digits=0)} | "
                     f"{_fmt(r['mean_sigma'], digits=3)} |")
    lines += ["", "| metric | value | 95 % CI | unit | over |", "|---|---|---|---|---|"]
    for name, m in summary["metrics"].items():
        pct = m["unit"] == "fraction"
        unit = "%" if pct else m["unit"]
        lines.append(f"| {name} | {_fmt(m['value'], pct)} | [{_fmt(m['ci_low'], pct)}, "
                     f"{_fmt(m['ci_high'], pct)}] | {unit} | {m['over']} |")
    b = summary["bootstrap"]
    lines += ["", f"CIs: {int(100 * b['level'])} % percentile bootstrap over episodes, "
              f"{b['resamples']} resamples, seed {b['seed']}.", ""]
    return "\n".join(lines)
