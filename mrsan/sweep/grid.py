"""Sweep grid files (``configs/sweeps/*.yaml``): methods × configurations × seeds × hyperparameters.

A grid file names::

    name: table1                      # the sweep; its folder defaults to runs/sweeps/<name>
    methods: [samarl, samarl-srnn]    # experiment files <config_dir>/<method>_<config>.yaml
    configs: [fov90_h10_r3]           #   ("-" in a method name becomes "_")
    seeds: [0, 1, 2]
    env_steps: 500000                 # training budget of every cell
    budgets: {fov360_h5_r1: 100000}   # optional: the budget of these configurations' cells instead
    eval_episodes: 500                # test-suite cases of each cell's evaluation
    set: {ppo.n_epochs: 5}            # SECTION.KEY: value for every cell
    method_set: {samarl: {ppo.n_epochs: 3}}   # optional: SECTION.KEY: value for the cells of one
                                      #   method (over set)
    config_set: {fov90_h10_r3: {train.imitate: scripted-macro}}   # optional: SECTION.KEY: value for the
                                      #   cells of one configuration (over set and method_set;
                                      #   curriculum_set and grid win)
    grid: {ppo.minibatches: [4, 8]}   # SECTION.KEY: [values]: one cell per combination
    ship: results/checkpoints         # optional (relative to the repository): copy each finished policy there, named as
                                      #   mrsan table1 expects (<file>_<config>[_s<K>].zip or .pt, with its .json)
    policy: best                      # learned cells: evaluate and ship the policy of the best validation
                                      #   point (train/best/, the default) or the last one (final)
    curriculum: {fov90_h10_r5: fov90_h10_r3}   # optional: these configurations' cells start their actor
                                      #   (train.init_actor_from) from the evaluated policy of the cell of the
                                      #   same method, seed and variant on the source configuration, which
                                      #   runs first (a source may start from another: a chain, never a
                                      #   cycle); curriculum_set: {SECTION.KEY: value} applies to them only;
                                      #   methods whose trainer takes no warm start (CADRL) train from scratch
    reuse: {fov360_h10_r5: {grid: configs/sweeps/table1.yaml, runs: results/runs/table1}}
                                      # optional: these configurations' cells are not trained here: each is
                                      #   the cell of the same name that the other grid expands (its experiment
                                      #   and overrides, its budget; this grid's set, method_set and config_set
                                      #   do not apply to it), whose done training run in `runs` is copied into
                                      #   this sweep and evaluated here like any cell (its folder's done.json says
                                      #   `reused_from`); a source cell not done, or trained with other settings
                                      #   than its grid's now, fails the cell with what to run

Each cell is one ``mrsan train`` run followed by its ``mrsan eval`` on the test suite, in the
folder ``<sweep>/<cell name>/``; :func:`expand` lists the cells (the first seed of every
(method, configuration, variant) before any second seed) and :func:`write_cell` writes a
cell's resolved experiment file.
"""

from __future__ import annotations

import itertools
import re
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

from mrsan.commands.train import trainer
from mrsan.table1_definition import LEARNED
from mrsan.typed_config import ConfigError, from_mapping, load_yaml
from mrsan.run_info import repository_root, write_atomic

#: sections of an experiment file that ``set`` and ``grid`` may address
OVERRIDABLE = ("env", "model", "ppo", "train", "cadrl", "eval")


@dataclass(frozen=True)
class GridFile:
    name: str
    methods: tuple[str, ...]
    configs: tuple[str, ...]
    seeds: tuple[int, ...] = (0,)
    env_steps: int | None = None          # None: the experiment file's own budget
    budgets: dict[str, int] = field(default_factory=dict)  # configuration -> its cells' budget
    eval_episodes: int = 500
    config_dir: str = "configs"           # relative to the grid file's repository (or absolute)
    set: dict[str, Any] = field(default_factory=dict)
    method_set: dict[str, dict[str, Any]] = field(default_factory=dict)  # method -> its cells' keys
    config_set: dict[str, dict[str, Any]] = field(default_factory=dict)  # configuration -> its cells' keys
    grid: dict[str, Any] = field(default_factory=dict)
    ship: str | None = None
    policy: Literal["best", "final"] = "best"
    curriculum: dict[str, str] = field(default_factory=dict)  # configuration -> source configuration
    curriculum_set: dict[str, Any] = field(default_factory=dict)
    reuse: dict[str, dict[str, str]] = field(default_factory=dict)  # configuration -> {grid, runs}
    cpus_per_cell: float = 1.0            # Ray resources of one cell
    gpus_per_cell: float = 0.0


@dataclass(frozen=True)
class Cell:
    """One run of the grid: what to train and evaluate, and where."""

    name: str
    method: str
    config: str
    seed: int
    variant: dict[str, Any]               # this cell's values of the grid's hyperparameter lists
    experiment: Path                      # the experiment file it starts from
    overrides: dict[str, dict[str, Any]]  # section -> key -> value (set + variant)
    env_steps: int | None
    eval_episodes: int
    policy: str = "final"                 # learned cells: which policy is evaluated and shipped
    init_from: str | None = None          # the cell (same sweep) whose evaluated policy starts this actor
    reuse_from: str | None = None         # the done cell folder (another sweep's) whose training this cell takes

    @property
    def group(self) -> str:
        """The table row / curve group of the cell: the method, plus its variant if any."""
        if not self.variant:
            return self.method
        return self.method + " (" + ", ".join(f"{k}={v}" for k, v in self.variant.items()) + ")"


def _split_key(key: str, where: str) -> tuple[str, str]:
    section, dot, name = str(key).partition(".")
    if not dot or not name or section not in OVERRIDABLE:
        raise ConfigError(f"{where}: key {key!r} must be SECTION.KEY with SECTION one of {', '.join(OVERRIDABLE)}")
    return section, name


def _slug(value: Any) -> str:
    return re.sub(r"[^A-Za-z0-9.+-]+", "-", str(value)).strip("-")


def load_grid(path: str | Path) -> GridFile:
    """Validate a grid file (unknown keys, empty lists and malformed keys are one-line errors)."""
    raw = load_yaml(path)
    try:
        grid = from_mapping(GridFile, raw, "")
    except ConfigError as err:
        raise ConfigError(f"{path}: {err}") from None
    for key in ("methods", "configs", "seeds"):
        if not getattr(grid, key):
            raise ConfigError(f"{path}: {key}: must list at least one entry")
        if len(set(getattr(grid, key))) != len(getattr(grid, key)):
            raise ConfigError(f"{path}: {key}: lists an entry twice: {list(getattr(grid, key))}")
    for key in grid.set:
        _split_key(key, f"{path}: set")
    for field_name, what, listed in (("method_set", "method", "methods"), ("config_set", "configuration", "configs")):
        for name, keys in getattr(grid, field_name).items():
            if name not in getattr(grid, listed):
                raise ConfigError(f"{path}: {field_name}: {what} {name!r} is not one of {listed} "
                                  f"{list(getattr(grid, listed))}")
            if not isinstance(keys, dict):
                raise ConfigError(f"{path}: {field_name}: {name}: must be a mapping of SECTION.KEY: value, got {keys!r}")
            for key in keys:
                _split_key(key, f"{path}: {field_name}: {name}")
    for key, values in grid.grid.items():
        _split_key(key, f"{path}: grid")
        if not isinstance(values, list) or not values:
            raise ConfigError(f"{path}: grid: {key}: must be a non-empty list of values, got {values!r}")
    for target, source in grid.curriculum.items():
        for what, config in (("configuration", target), ("source", source)):
            if config not in grid.configs:
                raise ConfigError(f"{path}: curriculum: {what} {config!r} is not one of configs {list(grid.configs)}")
    for key in grid.curriculum_set:
        _split_key(key, f"{path}: curriculum_set")
    for config, spec in grid.reuse.items():
        where = f"{path}: reuse: {config}"
        if config not in grid.configs:
            raise ConfigError(f"{path}: reuse: configuration {config!r} is not one of configs {list(grid.configs)}")
        if not isinstance(spec, dict) or sorted(spec) != ["grid", "runs"] or not all(
                isinstance(v, str) and v for v in spec.values()):
            raise ConfigError(f"{where}: must be {{grid: <grid file>, runs: <its sweep folder>}}, got {spec!r}")
        if config in grid.curriculum:
            raise ConfigError(f"{where}: a reused configuration is trained by the other grid, so it cannot also "
                              "start from this grid's curriculum")
        if grid.grid:
            raise ConfigError(f"{where}: reuse takes whole cells; it cannot be combined with grid: {list(grid.grid)}")
    curriculum_depth(grid.curriculum, str(path))  # refuses a cycle
    if grid.env_steps is not None and grid.env_steps < 1:
        raise ConfigError(f"{path}: env_steps={grid.env_steps} must be >= 1")
    for config, steps in grid.budgets.items():
        if config not in grid.configs:
            raise ConfigError(f"{path}: budgets: configuration {config!r} is not one of configs {list(grid.configs)}")
        if isinstance(steps, bool) or not isinstance(steps, int) or steps < 1:
            raise ConfigError(f"{path}: budgets: {config}={steps!r} must be an integer >= 1")
    if grid.eval_episodes < 1:
        raise ConfigError(f"{path}: eval_episodes={grid.eval_episodes} must be >= 1")
    return grid


def narrow(grid: GridFile, *, seeds: list[int] | None = None, methods: list[str] | None = None,
           configs: list[str] | None = None) -> GridFile:
    """The grid with its seeds replaced, or its methods or configurations narrowed to a subset of
    the file's (a name not in the file is a one-line ConfigError). A narrowed curriculum cell
    still starts from its source cell, which must be done already or be in the subset."""
    changes: dict[str, tuple] = {}
    if seeds is not None:
        changes["seeds"] = tuple(seeds)
    for key, names in (("methods", methods), ("configs", configs)):
        if names is None:
            continue
        allowed = getattr(grid, key)
        unknown = [n for n in names if n not in allowed]
        if unknown or not names:
            raise ConfigError(f"--{key} {','.join(names)}: {', '.join(unknown) or 'none'} not in the grid file's "
                              f"{key} (choose from {', '.join(allowed)})")
        changes[key] = tuple(n for n in allowed if n in names)  # the file's order
    return replace(grid, **changes)


def curriculum_depth(curriculum: dict[str, str], where: str = "grid") -> dict[str, int]:
    """How many sources each configuration's cells start after (0: from scratch); a one-line
    ConfigError for a cycle (a configuration that, source by source, starts from itself)."""
    depth: dict[str, int] = {}
    for config in curriculum:
        chain = [config]
        while chain[-1] in curriculum:
            nxt = curriculum[chain[-1]]
            if nxt in chain:
                raise ConfigError(f"{where}: curriculum: {' -> '.join(chain + [nxt])} is a cycle")
            chain.append(nxt)
        depth[config] = len(chain) - 1
    return depth


def grid_root(grid_path: str | Path) -> Path:
    """The repository a grid file lies in (the nearest folder above it with a pyproject.toml)."""
    here = Path(grid_path).resolve().parent
    for root in (here, *here.parents):
        if (root / "pyproject.toml").is_file():
            return root
    return repository_root()


def config_dir(grid: GridFile, grid_path: str | Path) -> Path:
    """The experiment folder: absolute, or relative to the grid file's repository root."""
    return grid_root(grid_path) / grid.config_dir  # an absolute config_dir stays itself


def ship_dir(grid: GridFile, grid_path: str | Path) -> Path | None:
    """Where finished policies are copied (``ship``), relative to the grid file's repository root."""
    return None if grid.ship is None else grid_root(grid_path) / grid.ship


def expand(grid: GridFile, grid_path: str | Path) -> list[Cell]:
    """Every cell of the grid, seed-major: the first seed of every cell before any second seed."""
    folder = config_dir(grid, grid_path)
    keys = list(grid.grid)
    variants = [dict(zip(keys, combo)) for combo in itertools.product(*(grid.grid[k] for k in keys))]
    cells = []
    # curriculum sources before the configurations that start from them (otherwise the file's order)
    depth = curriculum_depth(grid.curriculum)
    configs = sorted(grid.configs, key=lambda c: depth.get(c, 0))
    for seed in grid.seeds:
        for method, config, variant in itertools.product(grid.methods, configs, variants):
            if config in grid.reuse:
                cells.append(_reused_cell(grid, grid_path, method, config, int(seed)))
                continue
            experiment = folder / f"{method.replace('-', '_')}_{config}.yaml"
            if not experiment.is_file():
                raise ConfigError(f"method {method!r} with configuration {config!r} needs the experiment file "
                                  f"{experiment}, which does not exist")
            overrides: dict[str, dict[str, Any]] = {}
            extra = grid.curriculum_set if config in grid.curriculum else {}
            for key, value in {**grid.set, **grid.method_set.get(method, {}), **grid.config_set.get(config, {}),
                               **extra, **variant}.items():
                section, name = _split_key(key, "grid")
                overrides.setdefault(section, {})[name] = value
            tag = "".join(f"_{_split_key(k, 'grid')[1]}-{_slug(v)}" for k, v in variant.items())
            source = grid.curriculum.get(config) if trainer(method).warm_starts else None
            budget = grid.budgets.get(config, grid.env_steps)
            cells.append(Cell(f"{method}_{config}{tag}_s{seed}", method, config, int(seed), variant,
                              experiment, overrides, budget, grid.eval_episodes, grid.policy,
                              f"{method}_{source}{tag}_s{seed}" if source else None))
    return cells


def _reused_cell(grid: GridFile, grid_path: str | Path, method: str, config: str, seed: int) -> Cell:
    """The cell of another grid (``reuse``) that trains this one: its experiment, overrides and budget;
    this grid's test suite size and evaluated policy; ``reuse_from``: its folder in that grid's sweep."""
    from mrsan.stored_paths import stored_path

    spec, root = grid.reuse[config], grid_root(grid_path)
    source_path = root / spec["grid"]
    where = f"{grid_path}: reuse: {config}"
    if not source_path.is_file():
        raise ConfigError(f"{where}: grid file {spec['grid']} does not exist")
    source = load_grid(source_path)
    for what, name, listed in (("method", method, source.methods), ("configuration", config, source.configs)):
        if name not in listed:
            raise ConfigError(f"{where}: {spec['grid']} has no {what} {name!r} (it has {', '.join(listed)})")
    if config in source.curriculum or source.grid:
        raise ConfigError(f"{where}: {spec['grid']} trains {config!r} from a curriculum or over grid: values; "
                          "only from-scratch cells of one setting can be reused")
    (cell,) = expand(narrow(source, seeds=[seed], methods=[method], configs=[config]), source_path)
    return replace(cell, eval_episodes=grid.eval_episodes, policy=grid.policy,
                   reuse_from=stored_path(root / spec["runs"] / cell.name))


def cell_experiment(cell: Cell) -> dict[str, Any]:
    """The cell's experiment: its file with the grid's overrides applied (validated on write)."""
    raw = load_yaml(cell.experiment)
    for section, values in cell.overrides.items():
        base = raw.get(section) or {}
        if not isinstance(base, dict):
            raise ConfigError(f"{cell.experiment}: {section}: must be a mapping of keys")
        raw[section] = {**base, **values}
    raw["name"] = cell.name
    return raw


def write_cell(cell: Cell, folder: Path) -> Path:
    """Write ``<folder>/experiment.yaml`` and check it parses as the trainer will read it."""
    import yaml

    from mrsan.experiment import load_experiment

    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "experiment.yaml"
    text = yaml.safe_dump(cell_experiment(cell), sort_keys=False)
    if not path.exists() or path.read_text() != text:
        write_atomic(path, text)
    exp = load_experiment(path)
    if "model" in exp.sections or exp.method in LEARNED:  # learned: every section key checked before anything runs
        from mrsan.marl.train_config import learned_method

        learned_method(exp)
    return path
