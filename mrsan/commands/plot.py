"""``mrsan plot KIND ...``: figures. Each kind is a sub-subcommand of this module.

* ``mrsan plot trajectories --case SEED --config CONFIG --methods a,b [--checkpoints a=PATH,...]
  --out fig.png [--gif]``: one test case under two or more methods side by side (paper
  Fig. 4). ``--case`` is a case seed, or ``test:K`` / ``validation:K`` for the K-th case of
  the configuration's fixed suite. ``--gif`` also writes the animation next to the figure
  (``fig.gif``).

* ``mrsan plot curves RUN_DIR... --out curves.png``: validation success rate and return
  against env steps (paper Fig. 3), mean ± 95 % CI across seeds. A sweep folder gives one
  row per configuration with one band per method (its finished cells only); so do sweep cell
  folders (``cell.json`` beside ``train/``, or the ``train/`` itself) named one by one: the
  seeds of a method × configuration are one band without ``LABEL=DIR``.

Adding a kind: write ``_add_<kind>(sub)`` that creates its parser with
``set_defaults(_plot=<function taking args>)`` and call it in :func:`add_arguments`.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import dataclass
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


def sweep_cell(path: Path) -> tuple[dict, Path] | None:
    """(cell.json, its training run folder) for a sweep cell folder (``cell.json`` beside
    ``train/``) or a cell's ``train/`` folder; None for anything else."""
    from mrsan.sweep.cell import CELL_FILE

    for cell_dir, train in ((path, path / "train"), (path.parent, path)):
        if train.name == "train" and train.is_dir() and (cell_dir / CELL_FILE).is_file():
            try:
                return json.loads((cell_dir / CELL_FILE).read_text()), train
            except ValueError:
                raise ValueError(f"{cell_dir / CELL_FILE} is not readable JSON") from None
    return None


def _has_curve(train: Path) -> bool:
    curve = train / "curve.csv"
    return curve.is_file() and len(curve.read_text().splitlines()) > 1


@dataclass(frozen=True)
class _Curve:
    """One training run named on the command line (or found in a sweep folder)."""

    given: str  # as load_run reads it: DIR or LABEL=DIR
    folder: Path  # the run folder (a cell's train/)
    config: str | None = None  # a sweep cell's configuration; None for any other run
    group: str | None = None  # a sweep cell's group (method and variant)
    label: str | None = None  # LABEL of LABEL=DIR

    def item(self, by_config: bool) -> str:
        if self.config is None:
            return self.given
        group = self.label or (self.group if by_config else f"{self.group} on {self.config}")
        return f"{group}={self.folder}"


def curve_rows(dirs: list[str]) -> list[str] | dict[str, list[str]]:
    """What :func:`~mrsan.eval.curves.curves_figure` draws for ``mrsan plot curves DIR...``.

    A sweep cell — its folder (``cell.json`` beside ``train/``) or its ``train/`` — is its
    training run in the group of its method (and variant) on its configuration, so the seeds
    of one cell are one band without labels: "samarl on fov90_h10_r3" (``LABEL=CELL`` names the
    group instead). Other run folders are passed on as given (grouped by experiment name, or by
    ``LABEL=DIR``), all in one row. When a sweep folder is among the DIRs, there is one row per
    configuration, each with one band per method over the seeds of its finished cells (a
    cell still training is left out: averaged with finished seeds it would cut their band
    short); cells named on their own join their configuration's row, other runs the row
    "other runs". A run named twice (a cell on its own and in its sweep) counts once."""
    from mrsan.eval.curves import split_label
    from mrsan.sweep.run import is_sweep, sweep_cells

    curves: list[_Curve] = []
    by_config = False
    for d in dirs:
        label, path = split_label(d)
        if is_sweep(path):
            if label is not None:
                raise ValueError(f"{d}: a sweep folder takes no LABEL= (its cells group by method); "
                                 "label a cell folder instead")
            by_config = True
            for c in sweep_cells(path):
                train = Path(c["folder"]) / "train"
                if c["done"] and _has_curve(train):
                    curves.append(_Curve(str(train), train, c["config"], c["group"]))
            continue
        cell = sweep_cell(path)
        if cell is None:
            curves.append(_Curve(d, path, label=label))
            continue
        info, train = cell
        curves.append(_Curve(d, train, str(info.get("config") or train.parent.name),
                             str(info.get("group") or info.get("method") or train.parent.name), label))
    rows: dict[str, list[str]] = {}
    seen: set[Path] = set()
    for c in curves:
        if c.folder.resolve() in seen:
            continue
        seen.add(c.folder.resolve())
        rows.setdefault((c.config or "other runs") if by_config else "", []).append(c.item(by_config))
    if not by_config:
        return rows.get("", [])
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
    p.add_argument("runs", nargs="+", metavar="DIR",
                   help="training run folders (same experiment name = seeds; LABEL=DIR puts a run into "
                   "the group LABEL), `mrsan sweep` folders, or sweep cell folders (a cell's own folder "
                   "or its train/): sweep cells give one row per configuration and one band per method "
                   "over its seeds, without labels")
    p.add_argument("--out", required=True, help="figure path (.png, .pdf, ...)")
    p.set_defaults(_plot=_curves)


def add_arguments(p: argparse.ArgumentParser) -> None:
    sub = p.add_subparsers(dest="plot_kind", required=True, metavar="KIND")
    _add_trajectories(sub)
    _add_curves(sub)


def run(args: argparse.Namespace) -> int:
    return int(args._plot(args) or 0)
