"""``mrsan table1``: the main job — evaluate every method on Table I's three configurations.

For each configuration (``configs/env/<config>.yaml`` of the repository, wherever the
command runs from) and each method it runs ``mrsan eval`` on the 500-case test suite into
``results/eval/<method>_<config>/``, using the shipped checkpoint
``results/checkpoints/<file>_<config>.{zip,pt}`` for learned methods — and every further
training seed shipped as ``<file>_<config>_s<K>.{zip,pt}``, evaluated into
``results/eval/<method>_<config>_s<K>/`` (the table gives mean ± CI over the seeds) — or
the user's own (``--checkpoint samarl=path/to/run``, which replaces the shipped seeds). A learned method without a checkpoint is skipped and
its cells say "not trained yet"; nothing is ever retrained here. Finally ``mrsan table``
writes ``results/table1.{md,csv,tex}``.

Table I v2 (issue 28): where ``<checkpoints>/v2/`` ships learned checkpoints (the v2 grid's,
``make reproduce-v2``), the learned rows are evaluated again from them into
``<eval-dir>/v2/`` and ``results/table1_v2.{md,csv,tex}`` is written: those rows beside the
strict table's non-learned rows (the same folders), headed by what the v2 recipe changed
(:data:`mrsan.table1_definition.V2_NOTES`). The strict table is written exactly as without it.

A privileged row (``orca-full``, ``cadrl-full``) on a 360° configuration is not evaluated
again: with a 360° field of view, full perception sees exactly what the robot's own view
sees, so its episodes are the FOV row's (tested). Its folder is derived from the FOV row's,
says so in ``run.json`` (``derived_from``) and is re-derived whenever that row changes.

Each cell is cached: its evaluation folder keeps ``cell.json``, the key it was made with
(method, configuration file, episodes, checkpoint hash, code version). A rerun with the same
key evaluates nothing and says so; a folder whose key no longer matches is stale and never
enters the table.

The methods (rows, in order), their checkpoint stems and kinds, and the configurations are
:mod:`mrsan.table1_definition`'s. This module is imported by every ``mrsan`` command (the CLI
builds all parsers), ``mrsan eval`` included, whose imported modules must all be hashed into
its cells' code version: so the definition is imported inside the functions that use it,
never at the top.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

from mrsan.env.config import TABLE1_SETTINGS
from mrsan.run_info import code_version, file_sha256, repository_root, write_json

CHECKPOINT_SUFFIXES = (".zip", ".pt")
CELL_FILE = "cell.json"


def shipped_checkpoint(folder: Path, stem: str, config: str) -> Path | None:
    for suffix in CHECKPOINT_SUFFIXES:
        path = folder / f"{stem}_{config}{suffix}"
        if path.is_file():
            return path
    return None


def shipped_seeds(folder: Path, stem: str, config: str) -> list[tuple[str, Path]]:
    """(folder suffix, checkpoint) of every shipped seed of a cell: ``("", <stem>_<config>.zip)``
    first, then ``("_s<K>", <stem>_<config>_s<K>.zip)`` in the order of K."""
    found = [("", p)] if (p := shipped_checkpoint(folder, stem, config)) else []
    extra = {}
    for path in folder.glob(f"{stem}_{config}_s*"):
        k = path.stem[len(f"{stem}_{config}_s"):]
        if k.isdigit() and path.suffix in CHECKPOINT_SUFFIXES and path.is_file():
            extra.setdefault(int(k), path)
    return found + [(f"_s{k}", extra[k]) for k in sorted(extra)]


def _repo_path(*parts: str) -> str:
    """A path in the repository, relative to the current directory when below it (stable in outputs)."""
    path = repository_root().joinpath(*parts)
    return os.path.relpath(path) if path.resolve().is_relative_to(Path.cwd().resolve()) else str(path)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--episodes", type=int, default=500, help="test cases per configuration (default 500)")
    p.add_argument("--workers", type=int, default=2, help="evaluation worker processes (default 2)")
    p.add_argument("--methods", default=None,
                   help="comma-separated subset of methods to (re)evaluate (default: every method of "
                        "Table I); the table shows every cell whose cached evaluation is still valid")
    p.add_argument("--checkpoint", action="append", default=[], metavar="METHOD[@CONFIG]=PATH",
                   help="use your own checkpoint or run folder for METHOD (in every configuration, or only "
                        f"in CONFIG: one of {', '.join(TABLE1_SETTINGS)}); repeatable")
    p.add_argument("--checkpoints", default=_repo_path("results", "checkpoints"),
                   help="folder of shipped checkpoints (default: the repository's)")
    p.add_argument("--eval-dir", default=_repo_path("results", "eval"), help="where evaluation folders go")
    p.add_argument("--out", default=_repo_path("results", "table1"), help="table path without suffix")
    p.add_argument("--fresh", action="store_true",
                   help="ignore the cache for the methods of --methods: re-evaluate them from scratch")


def parse_overrides(items: list[str]) -> dict[tuple[str, str], str]:
    """``["samarl=run", "cadrl@fov90_h10_r3=x.pt"]`` -> {(method, config): path} for every cell it names."""
    from mrsan.table1_definition import METHODS

    out: dict[tuple[str, str], str] = {}
    for item in items:
        target, sep, path = item.partition("=")
        method, _, config = target.partition("@")
        if not sep or not path or not method:
            raise ValueError(f"--checkpoint {item!r}: expected METHOD[@CONFIG]=PATH")
        if method not in METHODS or METHODS[method].stem is None:
            learned = [m for m, spec in METHODS.items() if spec.stem]
            raise ValueError(f"--checkpoint {item!r}: {method!r} takes no checkpoint here; choose one of "
                             f"{', '.join(learned)}")
        if config and config not in TABLE1_SETTINGS:
            raise ValueError(f"--checkpoint {item!r}: unknown configuration {config!r}; choose one of "
                             f"{', '.join(TABLE1_SETTINGS)}")
        if not Path(path).exists():
            raise FileNotFoundError(f"--checkpoint {item!r}: {path} does not exist")
        for c in ([config] if config else TABLE1_SETTINGS):
            out[(method, c)] = path
    return out


def method_kind(method: str) -> str:
    """Which code decides a row's numbers (``mrsan.run_info.RESULT_CODE_BY_KIND``): the kind whose
    hashed sources hold the module of the method's registry loader (a Table I method's declared
    ``kind`` in :mod:`mrsan.table1_definition` must agree)."""
    from mrsan.eval import registry
    from mrsan.run_info import RESULT_CODE_BY_KIND
    from mrsan.table1_definition import METHODS

    source = str(registry.get(method).loader).partition(":")[0].replace(".", "/") + ".py"
    kinds = [kind for kind, files in RESULT_CODE_BY_KIND.items() if source in files]
    if len(kinds) != 1:
        raise ValueError(f"{method}: its loader {source} is in {len(kinds)} kinds of result code, not one")
    if method in METHODS and METHODS[method].kind != kinds[0]:
        raise ValueError(f"{method}: mrsan/table1_definition.py says kind {METHODS[method].kind!r}, its registry "
                         f"loader {source} is {kinds[0]!r} code")
    return kinds[0]


def cell_key(method: str, config_file: Path, episodes: int, checkpoint: Path | None) -> dict:
    """What a cell's numbers depend on; equal keys mean the cached evaluation is still valid."""
    return {"method": method, "config": config_file.stem, "config_sha256": file_sha256(config_file),
            "episodes": int(episodes), "checkpoint_sha256": file_sha256(checkpoint) if checkpoint else None,
            "code": code_version(method_kind(method))}


def full_view_is_fov_view(method: str, config: str) -> bool:
    """A privileged row whose perception adds nothing: the configuration already sees 360°."""
    from mrsan.table1_definition import METHODS

    privileged = method in METHODS and METHODS[method].full_of is not None
    return privileged and float(TABLE1_SETTINGS[config].get("fov_deg", 0.0)) >= 360.0


def derive_full_view(base: Path, folder: Path, method: str) -> None:
    """Write ``folder`` (the privileged ``method``) from the FOV row's evaluation ``base``."""
    import pandas as pd

    from mrsan.eval import registry
    from mrsan.eval.metrics import summary_markdown
    from mrsan.run_info import write_atomic

    spec = registry.get(method)
    folder.mkdir(parents=True, exist_ok=True)
    episodes = pd.read_csv(base / "episodes.csv")
    episodes["method"] = method
    summary = json.loads((base / "summary.json").read_text())
    summary["method"] = method
    run = json.loads((base / "run.json").read_text())
    run.update(method=method, label=spec.display, privileged=spec.privileged,
               derived_from={"folder": str(base), "reason": "at a 360° field of view, perception: full sees "
                             "what the robot's own view sees; the episodes are the FOV row's"})
    write_atomic(folder / "episodes.csv", episodes.to_csv(index=False))
    write_json(folder / "summary.json", summary)
    write_atomic(folder / "summary.md", summary_markdown(summary, f"{spec.display} on {run['config']} (test suite)"))
    write_json(folder / "run.json", run)


def copy_evaluation(base: Path, folder: Path, checkpoint: Path | None) -> None:
    """Write ``folder`` from ``base``, the evaluation of a byte-identical checkpoint with the same
    suite and code (the v2 table's cells that are the strict table's runs): its episodes as they
    are, its run record naming this cell's checkpoint file and where the episodes come from."""
    from mrsan.run_info import write_atomic
    from mrsan.stored_paths import stored_path

    folder.mkdir(parents=True, exist_ok=True)
    for name in ("episodes.csv", "summary.json", "summary.md"):
        if (base / name).is_file():
            write_atomic(folder / name, (base / name).read_text())
    run = json.loads((base / "run.json").read_text())
    run.update(checkpoint=stored_path(checkpoint) if checkpoint else None,
               derived_from={"folder": stored_path(base), "reason": "the same checkpoint bytes, test suite and "
                             "code: the same episodes (evaluation is deterministic)"})
    write_json(folder / "run.json", run)


def cached(folder: Path, key: dict) -> bool:
    try:
        saved = json.loads((folder / CELL_FILE).read_text())
    except (OSError, ValueError):
        return False
    return saved == key and (folder / "episodes.csv").is_file() and (folder / "run.json").is_file()


def checkpoint_file(path: str | Path) -> Path:
    """A checkpoint file, or the policy file of a run folder (its ``final/``) or of its ``final/``
    or ``best/`` folder."""
    from mrsan.marl.checkpoint import resolve_checkpoint
    from mrsan.run_folder import policy_file

    p = Path(path)
    if p.is_file():
        return p
    return policy_file(p / "final") or policy_file(p) or resolve_checkpoint(p)


def evaluate_cells(args: argparse.Namespace, methods: list[str], checkpoints: Path, eval_dir: Path,
                   overrides: dict[tuple[str, str], str], shared: dict[tuple[str, str], list[Path]] | None = None,
                   tag: str = "", evaluated: list[Path] | None = None) -> list[Path] | int:
    """Evaluate (or find cached) every cell of one table; its evaluation folders, or ``mrsan eval``'s
    non-zero exit code. ``shared`` gives the cells of rows taken from another table as they are
    (the v2 table's non-learned rows: the strict table's folders); a cell whose key (checkpoint
    bytes, suite, code) is that of one of the folders ``evaluated`` takes its episodes
    (:func:`copy_evaluation`) instead of playing them again."""
    from mrsan.cli import main as cli
    from mrsan.table1_definition import METHODS

    configs = Path(_repo_path("configs", "env"))
    cells: list[Path] = []  # evaluation folders that enter the table
    for config in TABLE1_SETTINGS:
        config_file = configs / f"{config}.yaml"
        for method in METHODS:
            if shared is not None and (method, config) in shared:
                cells += shared[(method, config)]
                continue
            stem = METHODS[method].stem
            seeds: list[tuple[str, Path | None]] = [("", None)]
            if stem is not None:
                given = overrides.get((method, config))
                seeds = ([("", checkpoint_file(given))] if given
                         else shipped_seeds(checkpoints, stem, config))
                if not seeds:
                    print(f"{method} on {config}{tag}: no checkpoint in {checkpoints} -> not trained yet")
                    continue
            for suffix, ckpt in seeds:
                name = f"{method} on {config}{tag}" + (f" (seed file {ckpt.name})" if suffix else "")
                folder = eval_dir / f"{method}_{config}{suffix}"
                key = cell_key(method, config_file, args.episodes, ckpt)
                if full_view_is_fov_view(method, config):
                    base = eval_dir / f"{METHODS[method].full_of}_{config}{suffix}"
                    if base not in cells:
                        print(f"{name}: derived from {base}, which is not in the table -> left out")
                        continue
                    key["derived_from"] = json.loads((base / CELL_FILE).read_text())
                    if not cached(folder, key):
                        (folder / CELL_FILE).unlink(missing_ok=True)
                        derive_full_view(base, folder, method)
                        write_json(folder / CELL_FILE, key)
                    print(f"{name}: same episodes as {base} (360° view: full perception adds nothing)")
                    cells.append(folder)
                    continue
                if cached(folder, key) and not (args.fresh and method in methods):
                    print(f"{name}: cached ({folder}; same checkpoint, suite and code)")
                    cells.append(folder)
                    continue
                same = [base for base in evaluated or [] if cached(base, key)]
                if same:
                    (folder / CELL_FILE).unlink(missing_ok=True)
                    copy_evaluation(same[0], folder, ckpt)
                    write_json(folder / CELL_FILE, key)
                    print(f"{name}: same episodes as {same[0]} (the same checkpoint bytes)")
                    cells.append(folder)
                    continue
                if method not in methods:
                    if folder.is_dir():
                        print(f"{name}: {folder} is stale (other checkpoint, suite or code) and "
                              "is left out; add it to --methods to re-evaluate")
                    continue
                cmd = ["eval", "--method", method, "--config", str(config_file), "--episodes",
                       str(args.episodes), "--workers", str(args.workers), "--out", str(folder)]
                if ckpt is not None:
                    cmd += ["--checkpoint", str(ckpt)]
                (folder / CELL_FILE).unlink(missing_ok=True)  # a half-done evaluation is never "cached"
                code = cli(cmd)
                if code:
                    return code
                write_json(folder / CELL_FILE, key)
                cells.append(folder)
    return cells


def has_learned_checkpoint(folder: Path) -> bool:
    """Whether ``folder`` ships a checkpoint of one of the PPO-trained rows in some column."""
    from mrsan.table1_definition import LEARNED, METHODS

    return any(shipped_seeds(folder, METHODS[m].stem, c) for m in LEARNED for c in TABLE1_SETTINGS)


def run(args: argparse.Namespace) -> int:
    from mrsan.eval.runner import shared_workers

    with shared_workers(args.workers):  # the workers start once for every cell, not once per cell
        return _run(args)


def _run(args: argparse.Namespace) -> int:
    from mrsan.cli import main as cli
    from mrsan.table1_definition import LEARNED, METHODS, V2_FOLDER, V2_NOTES, V2_SUFFIX, V2_TITLE

    methods = [m for m in (args.methods or ",".join(METHODS)).split(",") if m]
    unknown = [m for m in methods if m not in METHODS]
    if unknown:
        raise ValueError(f"--methods has {unknown[0]!r}; Table I methods are {', '.join(METHODS)}")
    overrides = parse_overrides(args.checkpoint)
    eval_dir = Path(args.eval_dir)
    cells = evaluate_cells(args, methods, Path(args.checkpoints), eval_dir, overrides)
    if isinstance(cells, int):
        return cells
    if not cells:
        raise ValueError("nothing was evaluated")
    # the shipped table's writer: the paper's grid, and results/table1.* may be replaced
    code = cli(["table", *map(str, cells), "--out", args.out, "--paper-grid", "--overwrite-shipped"])
    v2_checkpoints = Path(args.checkpoints) / V2_FOLDER
    if code or not has_learned_checkpoint(v2_checkpoints):
        return code
    # Table I v2: the v2 grid's learned rows beside the strict table's other rows
    shared: dict[tuple[str, str], list[Path]] = {}
    for folder in cells:
        run_info = json.loads((folder / "run.json").read_text())
        if run_info["method"] not in LEARNED:
            shared.setdefault((run_info["method"], run_info["config"]), []).append(folder)
    for method in METHODS:  # a non-learned row missing from the strict table stays missing here
        for config in TABLE1_SETTINGS:
            if method not in LEARNED:
                shared.setdefault((method, config), [])
    v2_cells = evaluate_cells(args, methods, v2_checkpoints, eval_dir / V2_FOLDER, {}, shared, tag=" (v2)",
                              evaluated=cells)
    if isinstance(v2_cells, int):
        return v2_cells
    notes = [arg for note in V2_NOTES for arg in ("--note", note)]
    return cli(["table", *map(str, v2_cells), "--out", args.out + V2_SUFFIX, "--paper-grid", "--overwrite-shipped",
                "--title", V2_TITLE, *notes])
