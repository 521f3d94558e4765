"""``mrsan plot KIND ...``: figures. Each kind is a sub-subcommand of this module.

* ``mrsan plot trajectories --case SEED --config CONFIG --methods a,b [--checkpoints a=PATH,...]
  --out fig.png [--gif]``: one test case under two or more methods side by side (paper
  Fig. 4). ``--case`` is a case seed, or ``test:K`` / ``validation:K`` for the K-th case of
  the configuration's fixed suite. ``--gif`` also writes the animation next to the figure
  (``fig.gif``).

* ``mrsan plot curves RUN_DIR... --out curves.png``: validation success rate and return
  against env steps (paper Fig. 3), mean ± 95 % CI across seeds. A sweep folder gives one
  row per configuration with one band per method (its finished cells only).

Adding a kind: write ``_add_<kind>(sub)`` that creates its parser with
``set_defaults(_plot=<function taking args>)`` and call it in :func:`add_arguments`.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from mrsan.env.config import TABLE1_SETTINGS


def _parse_case(text: str, env_cfg) -> int:
    from mrsan.eval.suites import make_suite

    kind, sep, k = text.partition(":")
    if sep:
        if kind not in ("test", "validation") or not k.isdigit():
            raise ValueError(f"--case {text!r} is not allowed; use a seed, test:K or validation:K")
        return make_suite(env_cfg, int(k) + 1, kind).seeds[int(k)]
    try:
        return int(text)
    except ValueError:
        raise ValueError(f"--case {text!r} is not allowed; use a seed, test:K or validation:K") from None


def _parse_checkpoints(text: str | None, methods: list[str]) -> dict[str, str]:
    out: dict[str, str] = {}
    for item in filter(None, (s.strip() for s in (text or "").split(","))):
        name, sep, path = item.partition("=")
        if not sep or not name or not path:
            raise ValueError(f"--checkpoints item {item!r} is not METHOD=PATH")
        if name not in methods:
            raise ValueError(f"--checkpoints names {name!r}, which is not in --methods {','.join(methods)}")
        out[name] = path
    return out


def _trajectories(args: argparse.Namespace) -> int:
    from mrsan.eval import registry
    from mrsan.eval.plots import run_case, trajectories_figure, trajectories_gif
    from mrsan.experiment import load_experiment

    methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    if not methods:
        raise ValueError("--methods needs at least one method name")
    for m in methods:
        registry.get(m)  # unknown names fail before anything runs
    checkpoints = _parse_checkpoints(args.checkpoints, methods)
    env_cfg = load_experiment(args.config).env
    seed = _parse_case(args.case, env_cfg)
    results = [run_case(m, checkpoints.get(m), env_cfg, seed) for m in methods]
    out = trajectories_figure(results, args.out)
    written = [out]
    if args.gif:
        written.append(trajectories_gif(results, Path(args.out).with_suffix(".gif"), fps=args.fps))
    for r in results:
        print(f"{r.label}: {r.row['outcome']} after {r.row['time']:.2f} s")
    print("wrote " + ", ".join(str(p) for p in written))
    return 0


def _add_trajectories(sub) -> None:
    p = sub.add_parser("trajectories", help="one test case under several methods (paper Fig. 4)")
    p.add_argument("--case", required=True, help="case seed, or test:K / validation:K (K-th suite case)")
    p.add_argument("--config", required=True, help="experiment YAML with an env: section")
    p.add_argument("--methods", required=True, help="comma-separated registry names, e.g. orca,orca-full")
    p.add_argument("--checkpoints", default=None, help="METHOD=PATH,... for learned methods")
    p.add_argument("--out", required=True, help="figure path (.png, .pdf, ...)")
    p.add_argument("--gif", action="store_true", help="also write the animation (same name, .gif)")
    p.add_argument("--fps", type=int, default=8, help="GIF frames per second (default 8)")
    p.set_defaults(_plot=_trajectories)


def curve_rows(dirs: list[str]) -> list[str] | dict[str, list[str]]:
    """Run folders as given, or — when a sweep folder is among them — one row per configuration,
    each finished sweep cell's training run in the group of its method (and variant). A cell
    still training is left out: averaged with finished seeds it would cut their band short."""
    from mrsan.sweep.run import is_sweep, sweep_cells

    if not any(is_sweep(d) for d in dirs):
        return dirs
    rows: dict[str, list[str]] = {}
    for d in dirs:
        if not is_sweep(d):
            rows.setdefault("other runs", []).append(d)
            continue
        for c in sweep_cells(d):
            if not c["done"]:
                continue
            train = Path(c["folder"]) / "train"
            if (train / "curve.csv").is_file() and len((train / "curve.csv").read_text().splitlines()) > 1:
                rows.setdefault(c["config"], []).append(f"{c['group']}={train}")
    if not rows:
        raise ValueError(f"no training curve yet in {', '.join(dirs)}")
    order = list(TABLE1_SETTINGS)  # Table I's column order first, then any other config
    return dict(sorted(rows.items(), key=lambda kv: (order.index(kv[0]) if kv[0] in order else len(order), kv[0])))


def _curves(args: argparse.Namespace) -> int:
    from mrsan.eval.curves import curves_figure

    print(f"wrote {curves_figure(curve_rows(args.runs), args.out)}")
    return 0


def _add_curves(sub) -> None:
    p = sub.add_parser("curves", help="learning curves of training runs (paper Fig. 3)")
    p.add_argument("runs", nargs="+", help="training run folders (same experiment name = seeds; "
                   "LABEL=DIR puts a run into the group LABEL), or `mrsan sweep` folders (one row per "
                   "configuration, one group per method)")
    p.add_argument("--out", required=True, help="figure path (.png, .pdf, ...)")
    p.set_defaults(_plot=_curves)


def add_arguments(p: argparse.ArgumentParser) -> None:
    sub = p.add_subparsers(dest="plot_kind", required=True, metavar="KIND")
    _add_trajectories(sub)
    _add_curves(sub)


def run(args: argparse.Namespace) -> int:
    return int(args._plot(args) or 0)
