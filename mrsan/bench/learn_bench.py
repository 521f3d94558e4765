"""The learning benchmark: a fixed ladder of tasks, each trained from scratch and validated.

``mrsan bench learn [--stages S1,S3] [--seeds K] [--method samarl] [--preset paper]
[--set ppo.minibatches=4] [--label NAME]`` trains every (stage, seed) with ``mrsan train``'s
own code and defaults, validates every ``eval_every`` env steps on the stage's fixed
validation cases, and records per run: the curve (joint success and diagnostics vs env
steps), env steps and wall seconds to first reach 50 % and 80 % validation success (None:
not reached), the best and the final point, and env-steps/s. Results are merged into
``results/bench/learn.json`` under their label (so an A/B of two settings sits side by side)
and drawn in ``results/figures/learning_ladder.png``.

Each record also holds ``diagnostics``: the behaviour diagnostics (:mod:`mrsan.eval.behaviour`)
of the run's best policy (``best/``, else ``final/``) on the stage's validation cases: where the
robots drive (median distance from the centre, share of robot-time in the humans' band),
collisions in the first second against the start floor, human collisions never seen, timeouts,
waypoint directions. They cost seconds per run (measured: 4 s for the 64 cases of 90° 10&5,
6 s with loading, on a shared 2-core machine) and are kept in the run folder (``diagnostics.json``), so reading a
finished run back does not play them again. ``--report`` shows the key columns.

Run folders live under ``runs/bench_learn/<label>/`` (not committed): an interrupted benchmark
resumes every run from its checkpoint, and a finished run is read back, not retrained.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
from dataclasses import dataclass
from pathlib import Path

import pandas as pd
import yaml

from mrsan.env.config import TABLE1_SETTINGS
from mrsan.run_info import provenance, write_json
from mrsan.table1_definition import (CURRICULUM_ENV_STEPS, CURRICULUM_EVAL_EVERY, CURRICULUM_STAGE, ENV_STEPS,
                                     LEARNED, method_model)
from mrsan.typed_config import ConfigError


@dataclass(frozen=True)
class Stage:
    name: str
    description: str
    env: dict
    env_steps: int
    eval_every: int


#: The ladder (issue 7): from one robot in a light crowd to Table I's hardest columns. S1 is
#: Table I's curriculum stage, S3 and S4 its 90° columns, at the table's budget
#: (mrsan/table1_definition.py); S2 is the benchmark's own.
STAGES: dict[str, Stage] = {s.name: s for s in (
    Stage("S1", "1 robot, 5 humans, 360°", dict(CURRICULUM_STAGE["fov360_h5_r1"]), CURRICULUM_ENV_STEPS,
          CURRICULUM_EVAL_EVERY),
    Stage("S2", "3 robots, 10 humans, 360°", {"fov_deg": 360, "num_humans": 10, "num_robots": 3}, 300_000, 25_000),
    Stage("S3", "90°, 10 humans & 3 robots (Table I)", dict(TABLE1_SETTINGS["fov90_h10_r3"]), ENV_STEPS, 50_000),
    Stage("S4", "90°, 10 humans & 5 robots (Table I)", dict(TABLE1_SETTINGS["fov90_h10_r5"]), ENV_STEPS, 50_000),
)}

#: method -> its model section: Table I's learned methods with the architecture their name picks
#: (mrsan/table1_definition.py), and the benchmark's yardstick, the MLP extractor
METHODS = {**{m: method_model(m) for m in LEARNED}, "mlp": {"extractor": "mlp", "centralized_critic": True}}

THRESHOLDS = (0.5, 0.8)


def parse_set(items: list[str] | None) -> dict[str, dict]:
    """``["ppo.minibatches=4", "model.log_std_init=-1"]`` -> ``{"ppo": {...}, "model": {...}}``."""
    out: dict[str, dict] = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        section, dot, field = key.partition(".")
        if not sep or not dot or section not in ("ppo", "model", "train", "env"):
            raise ConfigError(f"--set {item!r}: expected SECTION.KEY=VALUE with SECTION one of env, model, ppo, train")
        out.setdefault(section, {})[field] = _scalar(value)
    return out


def _scalar(text: str):
    """YAML scalar, except that ``5e-4`` (a string to PyYAML, which wants ``5.0e-4``) is a float."""
    value = yaml.safe_load(text)
    if isinstance(value, str):
        try:
            return float(value)
        except ValueError:
            return value
    return value


def stage_experiment(stage: Stage, method: str, seed: int, sections: dict[str, dict], env_steps: int | None,
                     eval_every: int | None, eval_episodes: int) -> dict:
    if method not in METHODS:
        raise ConfigError(f"--method {method!r} is not known; choose one of {sorted(METHODS)}")
    train = {"env_steps": int(env_steps or stage.env_steps), "eval_every_env_steps": int(eval_every or stage.eval_every),
             "eval_episodes": eval_episodes, "progress_bar": False, "seed": seed}
    return {"name": f"bench_{method}_{stage.name}_s{seed}", "method": method,
            "env": dict(stage.env, **sections.get("env", {})),
            "model": dict(METHODS[method], **sections.get("model", {})),
            "ppo": dict(sections.get("ppo", {})),
            "train": dict(train, **sections.get("train", {}))}


def first_reach(curve: pd.DataFrame, threshold: float) -> dict | None:
    hit = curve[curve["success_rate"] >= threshold]
    if hit.empty:
        return None
    row = hit.iloc[0]
    return {"env_steps": int(row["env_steps"]), "wall_s": float(row["wall_s"])}


def summarize_run(run_dir: Path) -> dict:
    """The benchmark record of one finished run folder."""
    info = json.loads((run_dir / "run.json").read_text())
    curve = pd.read_csv(run_dir / "curve.csv")
    cols = [c for c in ("env_steps", "wall_s", "success_rate", "collision_human_rate", "collision_robot_rate",
                        "timeout_rate", "robot_goal_rate", "closest_goal_distance", "final_goal_distance",
                        "discomfort_fraction", "mean_return", "policy_std", "approx_kl") if c in curve]
    best = curve.loc[curve["success_rate"].idxmax()]
    final = curve.iloc[-1]
    return {"env_steps": int(info["env_steps"]), "wall_s": float(info["wall_s"]),
            "env_steps_per_s": float(info["env_steps_per_s"]),
            "reach": {f"{int(t * 100)}": first_reach(curve, t) for t in THRESHOLDS},
            "best": {"env_steps": int(best["env_steps"]), "success_rate": float(best["success_rate"])},
            "final": {"env_steps": int(final["env_steps"]), "success_rate": float(final["success_rate"])},
            "collapse_points": float(best["success_rate"] - final["success_rate"]),
            "curve": curve[cols].astype(float).round(4).to_dict(orient="list")}


DIAGNOSTICS_FILE = "diagnostics.json"


def run_diagnostics(run_dir: Path, env: dict, episodes: int) -> dict | None:
    """Behaviour diagnostics of the run's best policy (else its final one) on the stage's
    validation cases (``episodes`` of them, as in training); None when the run has no policy.
    Cached in ``run_dir/diagnostics.json`` for that policy and those cases."""
    import time

    from mrsan.env.config import make_env_config
    from mrsan.eval.behaviour import behaviour_records, start_floor, summarize_behaviour
    from mrsan.env.validation import validation_seeds

    which = next((w for w in ("best", "final") if (run_dir / w / "policy.zip").is_file()), None)
    if which is None or episodes < 1:
        return None
    meta = json.loads((run_dir / which / "policy.json").read_text())
    key = {"policy": which, "policy_env_steps": meta.get("env_steps"), "cases": "validation", "episodes": int(episodes)}
    cache = run_dir / DIAGNOSTICS_FILE
    if cache.is_file():
        old = json.loads(cache.read_text())
        if {k: old.get(k) for k in key} == key:
            return old
    from mrsan.eval.learned import load_policy

    t0 = time.perf_counter()
    env_cfg = make_env_config(env)
    policy = load_policy(str(run_dir / which), env_cfg)
    seeds = [int(s) for s in validation_seeds(env_cfg, int(episodes))]
    rec = behaviour_records(policy, env_cfg.replace(action_mode=policy.action_mode), seeds)
    out = dict(key, **summarize_behaviour(rec, start_floor(env_cfg, seeds)),
               seconds=round(time.perf_counter() - t0, 2))
    write_json(cache, out)
    return out


def run_one(stage: Stage, method: str, seed: int, label: str, sections: dict, runs_root: Path, *,
            env_steps: int | None, eval_every: int | None, eval_episodes: int) -> dict:
    from mrsan.experiment import load_experiment
    from mrsan.marl.train import RESUMABLE_TRAIN_CHANGES, resolved_config, train
    from mrsan.marl.train_config import learned_method, with_added_keys

    data = stage_experiment(stage, method, seed, sections, env_steps, eval_every, eval_episodes)
    run_dir = runs_root / label / f"{method}_{stage.name}_s{seed}"
    run_dir.mkdir(parents=True, exist_ok=True)
    cfg_path = run_dir / "experiment.yaml"
    cfg_path.write_text(yaml.safe_dump(data, sort_keys=False))
    exp = load_experiment(cfg_path)
    resolved = resolved_config(exp, learned_method(exp))
    saved_path = run_dir / "config.yaml"
    if saved_path.exists():
        saved = with_added_keys(yaml.safe_load(saved_path.read_text()))
        # settings that change neither the training nor its budget (keep_best, compile, the bar)
        cosmetic = set(RESUMABLE_TRAIN_CHANGES) - {"env_steps"}
        same_run = lambda train: {k: v for k, v in (train or {}).items() if k not in cosmetic}  # noqa: E731
        changed = [k for k in ("env", "model", "ppo") if saved.get(k) != resolved[k]]
        changed += ["train"] if same_run(saved.get("train")) != same_run(resolved["train"]) else []
        if changed:
            raise ConfigError(f"{run_dir} holds a run with other {'/'.join(changed)} settings than label "
                              f"{label!r} asks for now; pick another --label or delete that folder")
    info_path = run_dir / "run.json"
    info = json.loads(info_path.read_text()) if info_path.exists() else {}
    if not (info.get("finished") and info.get("env_steps", 0) >= data["train"]["env_steps"]):
        train(exp, run_dir, progress_bar=False)
    record = summarize_run(run_dir)
    record.update(label=label, method=method, stage=stage.name, seed=seed,
                  settings={k: resolved[k] for k in ("model", "ppo", "train")})
    diagnostics = run_diagnostics(run_dir, resolved["env"], int(resolved["train"]["eval_episodes"]))
    if diagnostics is not None:
        record["diagnostics"] = diagnostics
    return record


def merge_results(path: Path | None, records: list[dict]) -> dict:
    """Add ``records`` to the JSON at ``path`` (if any), replacing runs with the same (label, method, stage, seed)."""
    old = json.loads(path.read_text()) if path and path.exists() else {}
    key = lambda r: (r["label"], r["method"], r["stage"], r["seed"])  # noqa: E731
    runs = {key(r): r for r in old.get("runs", [])}
    runs.update({key(r): r for r in records})
    return {"machine": {"python": platform.python_version(), "cpu_count": os.cpu_count()},
            "git": provenance()["git"],
            "stages": {s.name: {"description": s.description, "env": s.env, "env_steps": s.env_steps,
                                "eval_every": s.eval_every} for s in STAGES.values()},
            "thresholds": list(THRESHOLDS),
            "runs": sorted(runs.values(), key=lambda r: (r["stage"], r["label"], r["method"], r["seed"]))}


def plot_ladder(results: dict, path: Path) -> Path:
    """Validation success vs env steps, one panel per stage, one colour per (label, method)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    stages = sorted({r["stage"] for r in results["runs"]})
    fig, axes = plt.subplots(1, len(stages), figsize=(5.6 * len(stages), 5.2), squeeze=False)
    groups = sorted({(r["label"], r["method"]) for r in results["runs"]})
    colours = {g: plt.cm.tab10(i % 10) for i, g in enumerate(groups)}
    for ax, stage in zip(axes[0], stages):
        for group in groups:
            runs = [r for r in results["runs"] if r["stage"] == stage and (r["label"], r["method"]) == group]
            if not runs:
                continue
            for r in runs:
                ax.plot(np.array(r["curve"]["env_steps"]) / 1e3, np.array(r["curve"]["success_rate"]) * 100,
                        color=colours[group], alpha=0.35 if len(runs) > 1 else 1.0, lw=1)
            if len(runs) > 1:
                n = min(len(r["curve"]["env_steps"]) for r in runs)
                mean = np.mean([np.array(r["curve"]["success_rate"][:n]) for r in runs], axis=0) * 100
                ax.plot(np.array(runs[0]["curve"]["env_steps"][:n]) / 1e3, mean, color=colours[group], lw=2)
            ax.plot([], [], color=colours[group], lw=2, label=f"{group[0]} / {group[1]} (n={len(runs)})")
        desc = results["stages"].get(stage, {}).get("description", "")
        ax.set_title(f"{stage}: {desc}", fontsize=9)
        ax.set_xlabel("env steps (k)")
        ax.set_ylim(-2, 102)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=2, frameon=False)
    axes[0][0].set_ylabel("validation joint success (%)\n(thin: one seed, thick: mean)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.stem + ".tmp.png")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    os.replace(tmp, path)
    return path


def format_table(records: list[dict]) -> str:
    """One line per run; the last four columns are its best policy's diagnostics on the validation
    cases (median distance from the centre, % in the band, % first-second collisions / the start
    floor's %, % of human hits never seen)."""
    lines = [f"{'stage':5s} {'label':14s} {'method':12s} {'seed':>4s} {'best %':>7s} {'final %':>7s} "
             f"{'to 50 %':>10s} {'to 80 %':>10s} {'env-steps/s':>11s} {'r med':>6s} {'band %':>6s} "
             f"{'1st-s / floor %':>15s} {'unseen %':>8s}"]
    for r in records:
        reach = lambda t: "-" if r["reach"][t] is None else f"{r['reach'][t]['env_steps'] / 1e3:.0f}k"  # noqa: E731
        med, band, first, unseen = diagnostics_columns([r])
        first = first.replace(" (", " / ").rstrip(")")
        lines.append(f"{r['stage']:5s} {r['label']:14s} {r['method']:12s} {r['seed']:4d} "
                     f"{100 * r['best']['success_rate']:7.1f} {100 * r['final']['success_rate']:7.1f} "
                     f"{reach('50'):>10s} {reach('80'):>10s} {r['env_steps_per_s']:11.0f} {med:>6s} {band:>6s} "
                     f"{first:>15s} {unseen:>8s}")
    return "\n".join(lines)


def diagnostics_columns(runs: list[dict]) -> list[str]:
    """The --report's behaviour columns, means over the runs that have diagnostics (best policy,
    validation cases): median distance from the centre (m), % of robot-time in the humans' band,
    % first-second collisions (the start floor's %), % of human hits by a never-seen human."""
    import numpy as np

    diags = [r["diagnostics"] for r in runs if r.get("diagnostics")]

    def mean(get, scale=1.0, fmt="{:.1f}"):
        vals = [get(d) for d in diags]
        vals = [v for v in vals if v is not None]
        return fmt.format(scale * float(np.mean(vals))) if vals else "-"

    if not diags:
        return ["-"] * 4
    return [mean(lambda d: d["radius"]["median"], fmt="{:.2f}"),
            mean(lambda d: d["band"]["share_inside"], 100),
            f"{mean(lambda d: d['first_second']['collision_rate'], 100)} "
            f"({mean(lambda d: d['first_second'].get('floor_rate'), 100)})",
            mean(lambda d: d["human_collisions"]["never_seen_share"], 100)]


def summary_markdown(results: dict) -> str:
    """Per (stage, label, method): seeds, mean best and final validation success, collapse,
    env steps to 50 % / 80 % (runs that reached it), env-steps/s, and the best policies' behaviour
    diagnostics on the validation cases (:func:`diagnostics_columns`) — as a Markdown table."""
    import numpy as np

    rows = ["| stage | variant | method | seeds | best % (mean, per seed) | final % (mean) | to 50 % | to 80 % "
            "| env-steps/s | median r (m) | in band % | 1st-s coll. % (floor %) | human hits never seen % |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    groups: dict[tuple, list[dict]] = {}
    for r in results["runs"]:
        groups.setdefault((r["stage"], r["label"], r["method"]), []).append(r)

    def reach(runs, t):
        hits = [r["reach"][t]["env_steps"] for r in runs if r["reach"][t] is not None]
        return f"{np.mean(hits) / 1e3:.0f}k ({len(hits)}/{len(runs)})" if hits else f"not reached (0/{len(runs)})"

    for (stage, label, method), runs in sorted(groups.items()):
        best = [100 * r["best"]["success_rate"] for r in runs]
        final = [100 * r["final"]["success_rate"] for r in runs]
        rows.append(f"| {stage} | {label} | {method} | {len(runs)} | {np.mean(best):.1f} "
                    f"({', '.join(f'{b:.0f}' for b in best)}) | {np.mean(final):.1f} | {reach(runs, '50')} | "
                    f"{reach(runs, '80')} | {np.mean([r['env_steps_per_s'] for r in runs]):.0f} | "
                    f"{' | '.join(diagnostics_columns(runs))} |")
    return "\n".join(rows)


def only_labels(results: dict, labels: str | None) -> dict:
    """``results`` with the runs of the comma-separated ``labels`` only (all when None)."""
    if not labels:
        return results
    keep = {x.strip() for x in labels.split(",") if x.strip()}
    return dict(results, runs=[r for r in results["runs"] if r["label"] in keep])


def run_learn_bench(args: argparse.Namespace) -> int:
    if getattr(args, "report", False):  # reads the results file (``mrsan bench`` resolved --out)
        path = Path(args.out)
        if not path.is_file():
            raise FileNotFoundError(f"{path}: no learning benchmark results yet; run `mrsan bench learn` first")
        results = only_labels(json.loads(path.read_text()), getattr(args, "only", None))
        print(summary_markdown(results))
        if args.figure:
            print(f"wrote {plot_ladder(results, Path(args.figure))}")
        return 0
    names = [s.strip() for s in (args.stages or "S1,S2,S3,S4").split(",") if s.strip()]
    unknown = [s for s in names if s not in STAGES]
    if unknown:
        raise ConfigError(f"--stages: unknown stage {unknown[0]!r}; choose from {', '.join(STAGES)}")
    if args.seeds < 1:
        raise ConfigError(f"--seeds={args.seeds} must be >= 1")
    sections = parse_set(args.set)
    if args.preset:
        sections.setdefault("ppo", {})["preset"] = args.preset
    label = args.label or (args.preset or "default")
    status = sys.stderr if args.json else sys.stdout  # with --json, stdout carries only the JSON
    runs_root = Path(args.runs or "runs/bench_learn")
    records = []
    for name in names:
        for seed in range(args.first_seed, args.first_seed + args.seeds):
            record = run_one(STAGES[name], args.method, seed, label, sections, runs_root,
                             env_steps=args.env_steps, eval_every=args.eval_every, eval_episodes=args.eval_episodes)
            records.append(record)
            print(format_table([record]).splitlines()[-1], flush=True, file=status)
    out = Path(args.out) if args.out else None
    results = merge_results(out, records)
    if args.json:
        print(json.dumps({"runs": [{k: v for k, v in r.items() if k != "curve"} for r in records]}, indent=2))
    else:
        print(format_table(records))
    if out:
        print(f"wrote {write_json(out, results)}", file=status)
    if args.figure:
        print(f"wrote {plot_ladder(results, Path(args.figure))}", file=status)
    return 0
