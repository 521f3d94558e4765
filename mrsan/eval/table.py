"""Table I from evaluation folders, beside the paper's numbers (SPEC §8).

Each evaluation folder (``mrsan eval --out DIR``) holds ``run.json`` (method, config)
and ``summary.json`` (metrics). :func:`build_table` collects them into one entry per
(method, configuration); :func:`table_markdown`, :func:`table_csv` and
:func:`table_latex` render the paper's layout — success rate (%) and social score per
method × configuration — with the paper's value beside ours in every cell, the raw
metrics with 95 % CIs, and footnotes on privileged rows and training budgets. A method
with no evaluation shows "not trained yet" (learned methods) or "not evaluated yet"
(ORCA): never a number we did not measure. The table's rows, columns and the paper's
numbers are :mod:`mrsan.table1_definition`'s; the layout is this module's.

Several folders of one (method, configuration) whose checkpoints come from different
training seeds (``run.json``'s ``training_seed``) are seeds of one cell: the main table
gives their mean ± 95 % CI over seeds (Student t, :mod:`mrsan.eval.stats`) and the number
of seeds; the raw metrics keep one row per seed with its CI over test cases.
Where two of the paper's methods both have several seeds in a column, the Markdown table
also says whether the paper's ordering holds there: the difference of their means with its
95 % CI over seeds (:func:`ordering_rows`, :func:`mrsan.eval.stats.mean_diff_ci`).

Columns. The main table has a column for each of the paper's configurations that was
evaluated (in the paper's order), then one for each other configuration that was: a custom
scenario (suite ``custom-<hash>``) is named by its experiment name (the config's ``name:``,
or its file's stem where it has none; the hash label only where ``run.json`` records no
name). Two different scenarios of one name get ``NAME (custom-<hash>)`` each and a warning,
never one merged column; one scenario evaluated from files of different names is one column
(the same test cases), named ``A = B``. The paper's methods are rows, "not trained yet" where
missing, whenever one of the paper's columns is in the table; a table of custom columns only
has the rows that were evaluated. ``paper_grid=True`` draws the paper's full grid instead
(its three columns and every method; other configurations in the raw metrics only), as does
a table without any evaluation.
"""

from __future__ import annotations

import csv
import io
import itertools
import json
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mrsan.env.config import TABLE1_SETTINGS
from mrsan.eval import registry
from mrsan.eval.metrics import SOCIAL_LABEL
from mrsan.eval.stats import mean_diff_ci, seed_mean_ci
from mrsan.table1_definition import CONFIG_HEADERS, PAPER_CONFIGS, PAPER_ORDER, TABLE_METHODS, paper_value

DEFAULT_TITLE = "Table I: success rate and MR-SAN social score"
RAW_METRICS = ("success_rate", "collision_human_rate", "collision_robot_rate", "timeout_rate",
               "nav_time", "path_length", "min_human_dist", "discomfort_frequency", "jerk")


@dataclass
class Entry:
    method: str
    config: str
    folder: str
    run: dict[str, Any]
    summary: dict[str, Any]

    def metric(self, name: str) -> dict[str, Any]:
        return self.summary.get("metrics", {}).get(name, {})

    @property
    def social(self) -> dict[str, Any]:
        return self.summary.get("social_score", {})

    @property
    def seed(self) -> int | None:
        """Training seed of the evaluated checkpoint (None: a baseline, or not recorded)."""
        if "training_seed" in self.run:
            return self.run["training_seed"]
        from mrsan.eval.budget import training_seed

        return training_seed(self.checkpoint)

    @property
    def suite(self) -> str:
        """The test suite it was evaluated on (``run.json``'s ``config``: a Table I
        configuration or ``custom-<hash>``), whatever column it sits in."""
        return str(self.run.get("config", self.config))

    @property
    def checkpoint(self) -> str | None:
        """The evaluated checkpoint as a path to open (``run.json`` stores it relative to the
        repository root, or absolute in older files), None for a baseline."""
        stored = self.run.get("checkpoint")
        if not stored:
            return None
        from mrsan.stored_paths import resolve_stored

        return str(resolve_stored(stored))


@dataclass
class Table:
    #: (method, configuration) -> its evaluations, one per training seed, in seed order
    entries: dict[tuple[str, str], list[Entry]] = field(default_factory=dict)
    methods: list[str] = field(default_factory=list)
    configs: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    #: True: only the rows and columns that have evaluations (a sweep's table)
    only_present: bool = False
    #: True: the paper's full grid (its three columns and every method, "not trained yet"
    #: where missing); False (with ``only_present`` False): the evaluated columns, the paper's
    #: rows where one of its columns is among them (module docstring)
    paper_grid: bool = False
    #: custom column -> {"suite": custom-<hash>, "names": [...], "env": {...}} (its footnote)
    custom: dict[str, dict[str, Any]] = field(default_factory=dict)
    #: the Markdown heading (and LaTeX caption)
    title: str = DEFAULT_TITLE
    #: paragraphs under the heading, before the table (what sets this table apart)
    notes: list[str] = field(default_factory=list)

    def evaluated(self, config: str) -> bool:
        return any(self.seeds(m, config) for m in self.methods)

    def main_configs(self) -> list[str]:
        if self.only_present:
            return [c for c in self.configs if self.evaluated(c)]
        if self.paper_grid or not self.entries:
            return list(PAPER_CONFIGS)
        return ([c for c in PAPER_CONFIGS if self.evaluated(c)]
                + [c for c in self.configs if c not in PAPER_CONFIGS and self.evaluated(c)])

    def main_methods(self) -> list[str]:
        cols = self.main_configs()
        if not self.only_present and any(c in PAPER_CONFIGS for c in cols):
            # the paper's rows (and their privileged variants) stay; a reference row only where evaluated
            return [m for m in self.methods
                    if (m in TABLE_METHODS and not _hand_designed(m)) or any(self.get(m, c) for c in cols)]
        return [m for m in self.methods if any(self.seeds(m, c) for c in cols)]

    def get(self, method: str, config: str) -> Entry | None:
        """The first seed's evaluation (None: not evaluated)."""
        seeds = self.entries.get((method, config))
        return seeds[0] if seeds else None

    def seeds(self, method: str, config: str) -> list[Entry]:
        return self.entries.get((method, config), [])


def load_entry(folder: str | Path, method: str | None = None, config: str | None = None) -> Entry:
    """An evaluation folder; ``method``/``config`` name its row/column instead of ``run.json``'s."""
    folder = Path(folder)
    run_path, sum_path = folder / "run.json", folder / "summary.json"
    for p in (run_path, sum_path):
        if not p.is_file():
            raise FileNotFoundError(f"{p} does not exist; is {str(folder)!r} an `mrsan eval --out` folder?")
    run = json.loads(run_path.read_text())
    kind = run.get("suite", {}).get("kind", "test")
    if kind != "test":
        raise ValueError(f"{folder} was evaluated on the {kind} suite; a table holds test-suite evaluations only")
    summary = json.loads(sum_path.read_text())
    return Entry(str(method or run["method"]), str(config or run["config"]), str(folder), run, summary)


def _scenario_text(env: dict[str, Any]) -> str:
    """'90° FOV, 6 humans, 2 robots' from a ``run.json``'s ``env``."""
    fov, humans, robots = env.get("fov_deg"), env.get("num_humans"), env.get("num_robots")
    parts = [f"{fov:g}° FOV" if isinstance(fov, (int, float)) else None,
             f"{humans} humans" if humans is not None else None, f"{robots} robots" if robots is not None else None]
    return ", ".join(p for p in parts if p)


def name_custom_columns(entries: list[Entry]) -> tuple[dict[str, str], dict[str, dict[str, Any]], list[str]]:
    """Column names of the custom suites among ``entries`` (suite -> column), each column's
    footnote data, and warnings. A suite is named by the experiment names ``run.json`` records
    for it (joined with " = " where files of different names share the scenario), else its
    ``custom-<hash>`` label; a name that two suites share, or that names a Table I
    configuration or another column, becomes ``NAME (custom-<hash>)`` for each of them."""
    names: dict[str, list[str]] = {}
    envs: dict[str, dict[str, Any]] = {}
    for e in entries:
        if e.suite in TABLE1_SETTINGS:
            continue
        found = names.setdefault(e.suite, [])
        exp = e.run.get("experiment")
        if exp and str(exp) not in found:
            found.append(str(exp))
        envs.setdefault(e.suite, e.run.get("env") or {})
    owners: dict[str, set[str]] = {}  # every name -> the suites it names
    for s, found in names.items():
        for n in found:
            owners.setdefault(n, set()).add(s)
    column, warnings = {}, []
    for s, found in names.items():
        label = " = ".join(sorted(found)) if found else s
        shared = [n for n in found if len(owners[n]) > 1 or n in TABLE1_SETTINGS or (n in names and n != s)]
        column[s] = f"{label} ({s})" if shared else label
    for n, suites in sorted(owners.items()):
        if len(suites) > 1:
            warnings.append(f"{len(suites)} different configurations are named {n!r}: columns "
                            + ", ".join(repr(column[s]) for s in sorted(suites)))
        elif n in TABLE1_SETTINGS or (n in names and n not in suites):
            warnings.append(f"configuration {next(iter(suites))} is named {n!r}, the name of another "
                            f"configuration: column {column[next(iter(suites))]!r}")
    custom = {column[s]: {"suite": s, "names": names[s], "env": envs[s]} for s in names}
    return column, custom, warnings


def build_table(folders: list[str | Path], labels: dict[str, tuple[str, str]] | None = None,
                only_present: bool = False, paper_grid: bool = False, title: str = DEFAULT_TITLE,
                notes: list[str] | None = None) -> Table:
    """Table from evaluation folders; ``labels`` maps a folder to its (row, column) (default: its
    method, and its configuration: a Table I one by its name, a custom one by
    :func:`name_custom_columns`); ``title`` and ``notes`` head the Markdown."""
    t = Table(only_present=only_present, paper_grid=paper_grid, title=title, notes=list(notes or []))
    loaded = [(f, load_entry(f, *(labels or {}).get(str(f), (None, None)))) for f in folders]
    named = [e for f, e in loaded if str(f) not in (labels or {})]
    column, t.custom, t.warnings = name_custom_columns(named)
    for f, e in loaded:
        if str(f) not in (labels or {}):
            e.config = column.get(e.suite, e.config)
        seeds = t.entries.setdefault((e.method, e.config), [])
        same = [old for old in seeds if old.seed == e.seed]
        for old in same:  # the same seed twice (or two of unknown seed): the later folder wins
            t.warnings.append(f"{e.method} on {e.config}: {f} replaces {old.folder}")
            seeds.remove(old)
        seeds.append(e)
    for seeds in t.entries.values():
        seeds.sort(key=lambda e: (e.seed is None, e.seed if e.seed is not None else 0))
    extra_m = sorted({m for m, _ in t.entries} - set(TABLE_METHODS))
    t.methods = list(TABLE_METHODS) + extra_m
    extra_c = sorted({c for _, c in t.entries} - set(TABLE1_SETTINGS))
    t.configs = list(TABLE1_SETTINGS) + extra_c
    return t


# ------------------------------------------------------------------ cell helpers
def _spec(method: str) -> registry.MethodSpec | None:
    """The method's registry entry (None: a method this process has not registered)."""
    try:
        return registry.get(method)
    except ValueError:
        return None


def _label(method: str) -> str:
    spec = _spec(method)
    if spec is None:
        return method
    return spec.display + ("†" if spec.privileged else "") + ("‡" if spec.hand_designed else "")


def _hand_designed(method: str) -> bool:
    spec = _spec(method)
    return spec is not None and spec.hand_designed


def _learned(method: str) -> bool:
    spec = _spec(method)
    return spec is None or spec.learned  # an unregistered method is taken for a learned one


def missing_text(method: str) -> str:
    """A learned method without a (shipped) checkpoint is "not trained yet"; a baseline or a
    privileged variant that reuses another row's checkpoint is "not evaluated yet"."""
    spec = _spec(method)
    privileged = spec is not None and spec.privileged
    return "not trained yet" if _learned(method) and not privileged else "not evaluated yet"


def ours(entry: Entry | None, key: str) -> float | None:
    """Our value in the table's unit: success rate in %, social score in points."""
    if entry is None:
        return None
    v = entry.metric("success_rate").get("value") if key == "success_rate" else entry.social.get("value")
    if v is None:
        return None
    return 100.0 * v if key == "success_rate" else float(v)


def seed_values(entries: list[Entry], key: str) -> list[float]:
    """Our value of every seed of one cell that has one, in the table's unit."""
    return [v for v in (ours(e, key) for e in entries) if v is not None]


def over_seeds(entries: list[Entry], key: str) -> dict[str, Any] | None:
    """Mean and 95 % CI over the seeds of one cell (``seed_mean_ci``), in the table's unit."""
    values = seed_values(entries, key)
    return seed_mean_ci(values) if values else None


def seed_text(entries: list[Entry], key: str) -> str:
    """"63.0" for one seed; "59.5 ± 8.9 (2)" — mean ± 95 % CI half-width (seeds) — for several."""
    agg = over_seeds(entries, key)
    if agg is None:
        return "—"
    if agg["n"] == 1:
        return _f(agg["mean"])
    return f"{_f(agg['mean'])} ± {_f(agg['half_width'])} ({agg['n']})"


def _f(x: float | None, digits: int = 1) -> str:
    return "—" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f"{x:.{digits}f}"


def _policy_meta(checkpoint: str | None) -> dict[str, Any]:
    """The metadata ``mrsan train`` writes beside a policy (``<policy>.json``), or {}."""
    if not checkpoint:
        return {}
    from mrsan.marl.checkpoint import resolve_checkpoint

    try:
        meta = json.loads(resolve_checkpoint(checkpoint).with_suffix(".json").read_text())
    except (OSError, ValueError):
        return {}
    return meta if isinstance(meta, dict) else {}


def _training_minutes(checkpoint: str | None) -> float | None:
    """Wall minutes the run trained until the evaluated policy (``wall_s`` in a learned
    policy's metadata, or in a CADRL checkpoint)."""
    if checkpoint and str(checkpoint).endswith(".pt"):
        from baselines.cadrl import read_checkpoint

        try:
            wall = read_checkpoint(checkpoint).get("wall_s")
        except ValueError:
            return None
    else:
        wall = _policy_meta(checkpoint).get("wall_s")
    return wall / 60.0 if isinstance(wall, (int, float)) and wall > 0 else None


def _warm_start(checkpoint: str | None) -> str | None:
    """'<the source's team> (<its env steps>)' for a policy whose actor started from another
    (``train.init_actor_from``, recorded in the policy's metadata), else None."""
    meta = _policy_meta(checkpoint)
    start = meta.get("init_actor_from")
    if not isinstance(start, dict):
        return None
    env = start.get("source_env") or {}
    steps = start.get("source_env_steps")
    fov = env.get('fov_deg')
    team = f"{fov:g}° " if isinstance(fov, (int, float)) else ""
    team += f"{env.get('num_humans', '?')}&{env.get('num_robots', '?')}"
    return f"a {team} policy" + (f" of {steps:.3g} env steps" if isinstance(steps, (int, float)) else "")


def _clone_phase(checkpoint: str | None) -> str | None:
    """'cloning <demonstrator> (...)' for a policy whose run cloned a demonstrator before PPO
    (``imitation`` in its metadata: ``mrsan.marl.train.imitation_summary``), else None."""
    cloned = _policy_meta(checkpoint).get("imitation")
    if not isinstance(cloned, dict):
        return None
    wall = cloned.get("wall_s")
    minutes = (f"; {'at least ' if cloned.get('wall_s_partial') else ''}{wall / 60:.0f} min more"
               if isinstance(wall, (int, float)) else "")
    return (f"cloning {cloned.get('demonstrator')} ({cloned.get('episodes')} demonstration episodes and "
            f"{cloned.get('dagger_rounds')} DAgger rounds{minutes})")


def budget_text(table: Table, method: str) -> str:
    """Training budget of a learned method's evaluated checkpoints (footnote text)."""
    found = []
    for c in table.configs:
        e = table.get(method, c)
        if e is None:
            continue
        b = e.run.get("training_budget")
        if not b and e.checkpoint:
            from mrsan.eval.budget import training_budget

            b = training_budget(e.checkpoint)
        text = f"{b['env_steps']:.3g} env steps" if b else "unknown"
        minutes = _training_minutes(e.checkpoint)
        if minutes is not None:
            text += f" in {minutes:.0f} min"
        if b and b.get("best_of_env_steps"):
            text += f" (best validation point of {b['best_of_env_steps']:.3g})"
        start = _warm_start(e.checkpoint)
        if start:
            text += f", after an actor start from {start}"
        cloned = _clone_phase(e.checkpoint)
        if cloned:
            text += f", after {cloned}"
        found.append(f"{c}: {text}")
    return "; ".join(found) if found else "not trained yet"


def footnotes(table: Table) -> list[str]:
    notes = [
        "Each cell: ours / paper (paper = the SAMARL paper's Table I; — = no paper value). "
        "Success rate in %, joint success over the configuration's fixed 500-case test suite.",
        f"Social score: {SOCIAL_LABEL}, our reconstruction of NaviSTAR's F_SC (SPEC §7); "
        "the paper's exact formula was never published, so its numbers are not 1:1 comparable.",
        "† privileged reference row (perception: full): robots see every agent within sensor "
        "range regardless of FOV (SPEC §6). The paper has no such row.",
        "A cell with several training seeds shows mean ± 95 % CI over the seeds (Student t) and, "
        "in parentheses, the number of seeds; a cell without shows its one checkpoint's value "
        "(its CI over test cases is in the raw metrics, one row per seed).",
    ]
    if any(_hand_designed(m) for m in table.main_methods()):
        notes.append("‡ hand-designed reference row (`baselines/scripted.py`; docs/study_90deg.md): a "
                     "hand-written policy that reads only the robot's own observation plus a memory it "
                     "keeps itself (turn in place at the start, a lane outside the humans' band, wait and "
                     "dash into the goal), tuned on validation cases only; not learned. The paper has no "
                     "such row.")
    for m in table.main_methods():
        if _learned(m):
            notes.append(f"Training budget, {_label(m).rstrip('†')} (env steps to the evaluated policy and the "
                         f"wall time of one CPU core they took): {budget_text(table, m)}.")
    main = table.main_configs()
    extra = [c for c in table.configs if c not in main and table.evaluated(c)]  # the paper grid's
    if extra:
        notes.append("Configurations outside Table I (raw metrics only): " + ", ".join(extra) + ".")
    custom = [c for c in main if c in table.custom]
    if custom:
        notes.append("Custom configurations, each column named by its config's `name:` (test suite: scenario): "
                     + "; ".join(f"{c}: {table.custom[c]['suite']}"
                                 + (f" ({s})" if (s := _scenario_text(table.custom[c]['env'])) else "")
                                 for c in custom) + ".")
    return notes


def _main_cells(table: Table, method: str, key: str) -> list[str]:
    cells = []
    for c in table.main_configs():
        seeds = table.seeds(method, c)
        mine = seed_text(seeds, key) if seeds else missing_text(method)
        p = paper_value(method, c, key)
        cells.append(f"{mine} / {p if p is not None else '—'}")
    return cells


def _ci_text(m: dict[str, Any], pct: bool) -> str:
    k = 100.0 if pct else 1.0
    v, lo, hi = m.get("value"), m.get("ci_low"), m.get("ci_high")
    d = 1 if pct else 2
    if v is None:
        return "—"
    return f"{_f(k * v, d)} [{_f(lo * k if lo is not None else None, d)}, {_f(hi * k if hi is not None else None, d)}]"


def ordering_rows(table: Table) -> list[dict[str, Any]]:
    """For every one of the paper's columns and every pair of the paper's methods (lower before
    higher in :data:`PAPER_ORDER`) evaluated there, one of them with two or more seeds: our
    difference higher − lower over seeds with its 95 % CI
    (:func:`~mrsan.eval.stats.mean_diff_ci`; a method that is not learned, ORCA, is
    deterministic and its one value fixed), and whether the paper's ordering holds ("holds":
    the CI lies above 0), is reversed (below 0), is not separated, or cannot be tested
    because no side varies ("no spread")."""
    rows = []
    for key in ("success_rate", "social_score"):
        for c in (c for c in table.main_configs() if c in PAPER_CONFIGS):
            present = [m for m in PAPER_ORDER if table.seeds(m, c)]
            for low, high in itertools.combinations(present, 2):  # PAPER_ORDER's order: low before high
                d = mean_diff_ci(seed_values(table.seeds(low, c), key), seed_values(table.seeds(high, c), key),
                                 fixed_a=not _learned(low), fixed_b=not _learned(high))
                if d is None:
                    continue
                verdict = ("no spread" if not d["spread"] else "holds" if d["ci_low"] > 0
                           else "reversed" if d["ci_high"] < 0 else "not separated")
                rows.append({"metric": key, "config": c, "lower": low, "higher": high, **d, "verdict": verdict})
    return rows


def ordering_markdown(table: Table) -> list[str]:
    """The ordering section of ``table_markdown`` (empty without a pair to compare)."""
    rows = ordering_rows(table)
    if not rows:
        return []
    lines = ["", "## The paper's ordering, where the seeds separate it", "",
             "Per column, each pair of methods the paper ranks (lower < higher) where one row at least has "
             "two or more training seeds: our mean difference higher − lower over seeds and its 95 % CI. "
             "Both rows with several seeds: Welch's CI (degrees of freedom rounded down). Against ORCA, "
             "which is not trained (deterministic on the fixed suite): its one value is fixed and the CI "
             "is the other row's CI over seeds. Against a trained row of one seed (one draw): that seed "
             "is given the other row's spread over seeds. Test-case noise is left out (the raw metrics "
             "give it), and each line is its own 95 % CI, without correction for the many comparisons. "
             "*holds*: the CI lies above 0; *reversed*: below 0; *no spread*: neither row varies, so "
             "nothing is tested.", "",
             "| Metric | Column | Paper's order | Difference (points) | 95 % CI | Seeds | Verdict |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        head = " ".join(CONFIG_HEADERS.get(r["config"], (r["config"], ""))).strip()
        metric = "SR" if r["metric"] == "success_rate" else "F_SC"
        lines.append(f"| {metric} | {head} | {_label(r['lower'])} < {_label(r['higher'])} | {r['diff']:+.1f} | "
                     f"[{r['ci_low']:+.1f}, {r['ci_high']:+.1f}] | {r['n_a']} / {r['n_b']} | {r['verdict']} |")
    return lines


# ------------------------------------------------------------------ renderers
def table_markdown(table: Table) -> str:
    heads = [" ".join(CONFIG_HEADERS.get(c, (c, ""))).strip() for c in table.main_configs()]
    lines = [f"# {table.title}", ""]
    for note in table.notes:
        lines += [note, ""]
    lines += ["| Method | " + " | ".join(f"SR {h}" for h in heads) + " | "
             + " | ".join(f"F_SC {h}" for h in heads) + " |",
             "|---" * (1 + 2 * len(heads)) + "|"]
    for m in table.main_methods():
        lines.append(f"| {_label(m)} | " + " | ".join(_main_cells(table, m, "success_rate")) + " | "
                     + " | ".join(_main_cells(table, m, "social_score")) + " |")
    lines += [""] + [f"{i + 1}. {n}" for i, n in enumerate(footnotes(table))]
    lines += ordering_markdown(table)
    # raw metrics
    lines += ["", "## Raw metrics (value [95 % bootstrap CI])", "",
              "| Method | Config | Seed | Episodes | Success % | Coll. human % | Coll. robot % | Timeout % | "
              "Nav time s | Path length m | Min dist m | Discomfort % | Jerk m/s³ | "
              f"{SOCIAL_LABEL} |", "|---" * 14 + "|"]
    for m in table.methods:
        for c in table.configs:
            for e in table.seeds(m, c):
                cells = [_ci_text(e.metric(k), pct=e.metric(k).get("unit") == "fraction") for k in RAW_METRICS]
                s = e.social
                sc = "—" if s.get("value") is None else (f"{_f(s['value'])} [{_f(s.get('ci_low'))}, "
                                                          f"{_f(s.get('ci_high'))}]")
                seed = "—" if e.seed is None else str(e.seed)
                lines.append(f"| {_label(m)} | {c} | {seed} | {e.summary.get('episodes', '?')} | "
                             + " | ".join(cells) + f" | {sc} |")
    return "\n".join(lines) + "\n"


CSV_FIELDS = ["method", "label", "config", "status", "training_seed", "episodes", "folder", "checkpoint",
              "training_env_steps", "success_rate", "success_rate_ci_low", "success_rate_ci_high",
              "paper_success_rate", "social_score", "social_score_ci_low", "social_score_ci_high",
              "paper_social_score", "seeds", "success_rate_seed_mean", "success_rate_seed_ci_low",
              "success_rate_seed_ci_high", "social_score_seed_mean", "social_score_seed_ci_low",
              "social_score_seed_ci_high"]


def table_csv(table: Table) -> str:
    fields = list(CSV_FIELDS)
    main_cols, main_rows = table.main_configs(), table.main_methods()
    for k in RAW_METRICS[1:]:
        fields += [k, f"{k}_ci_low", f"{k}_ci_high"]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=fields, lineterminator="\n")
    w.writeheader()
    for m in table.methods:
        for c in table.configs:
            seeds = table.seeds(m, c)
            if not seeds and (table.only_present or m not in TABLE_METHODS or m not in main_rows
                              or c not in main_cols):
                continue
            base: dict[str, Any] = {"method": m, "label": _label(m), "config": c,
                                    "paper_success_rate": paper_value(m, c, "success_rate"),
                                    "paper_social_score": paper_value(m, c, "social_score")}
            if not seeds:
                w.writerow(base | {"status": missing_text(m)})
                continue
            base["seeds"] = len(seeds)
            for key in ("success_rate", "social_score"):  # the same over-seeds values on every seed's row
                agg = over_seeds(seeds, key) or {}
                for suffix, src in (("mean", "mean"), ("ci_low", "ci_low"), ("ci_high", "ci_high")):
                    v = agg.get(src)
                    base[f"{key}_seed_{suffix}"] = None if v is None else round(v, 6)
            for e in seeds:
                row = dict(base)
                b = e.run.get("training_budget") or {}
                row.update(status="evaluated", training_seed=e.seed, episodes=e.summary.get("episodes"),
                           folder=e.folder, checkpoint=e.run.get("checkpoint"), training_env_steps=b.get("env_steps"))
                for k in RAW_METRICS:
                    mm = e.metric(k)
                    scale = 100.0 if mm.get("unit") == "fraction" else 1.0
                    for suffix, src in (("", "value"), ("_ci_low", "ci_low"), ("_ci_high", "ci_high")):
                        v = mm.get(src)
                        row[k + suffix] = None if v is None else round(scale * v, 6)
                s = e.social
                for suffix, src in (("", "value"), ("_ci_low", "ci_low"), ("_ci_high", "ci_high")):
                    v = s.get(src)
                    row["social_score" + suffix] = None if v is None else round(v, 6)
                w.writerow(row)
    return buf.getvalue()


def _tex(s: str) -> str:
    return (s.replace("\\", "\\textbackslash{}").replace("&", "\\&").replace("%", "\\%")
            .replace("_", "\\_").replace("#", "\\#").replace("°", "$^\\circ$").replace("†", "$^\\dagger$")
            .replace("‡", "$^\\ddagger$")
            .replace("—", "--").replace("±", "$\\pm$"))


def table_latex(table: Table) -> str:
    def cell(m: str, c: str, key: str) -> str:
        seeds = table.seeds(m, c)
        p = paper_value(m, c, key)
        mine = ("\\textit{" + missing_text(m) + "}") if not seeds else _tex(seed_text(seeds, key))
        return f"{mine} ({p if p is not None else '--'})"

    cols = table.main_configs()
    n = len(cols)
    lines = [
        "% Table I: ours (paper). Generated by `mrsan table`; F_SC is our reconstruction (SPEC 7).",
        "\\begin{table}[h]", "\\centering",
        "\\caption{" + ("Simulation results: ours (paper)" if table.title == DEFAULT_TITLE else _tex(table.title))
        + "}",
        "\\begin{scriptsize}", "\\begin{tabular}{" + "c" * (2 * n + 2) + "}",
        f"\\hline & \\multicolumn{{{n}}}{{c}}{{Success Rate}} & & \\multicolumn{{{n}}}{{c}}{{MR-SAN Social Score "
        "(reconstruction)} \\\\",
        f"\\cline{{2-{n + 1}}} \\cline{{{n + 3}-{2 * n + 2}}} Methods & \\multicolumn{{{n}}}{{c}}{{FOV\\&Human\\&Robot}} & & "
        f"\\multicolumn{{{n}}}{{c}}{{FOV\\&Human\\&Robot}} \\\\",
        "& " + " & ".join(_tex(CONFIG_HEADERS.get(c, (c, ""))[0]) for c in cols) + " & & "
        + " & ".join(_tex(CONFIG_HEADERS.get(c, (c, ""))[0]) for c in cols) + " \\\\",
        "& " + " & ".join(_tex(CONFIG_HEADERS.get(c, (c, ""))[1]) for c in cols) + " & & "
        + " & ".join(_tex(CONFIG_HEADERS.get(c, (c, ""))[1]) for c in cols) + " \\\\",
        "\\hline",
    ]
    for m in table.main_methods():
        lines.append(_tex(_label(m)) + " & " + " & ".join(cell(m, c, "success_rate") for c in cols)
                     + " & & " + " & ".join(cell(m, c, "social_score") for c in cols) + " \\\\")
    lines += ["\\hline", "\\end{tabular}", "\\end{scriptsize}", "\\label{table:ours}", "\\end{table}"]
    lines += ["% " + n for n in [*table.notes, *footnotes(table)]]
    return "\n".join(lines) + "\n"


def write_table(table: Table, out_stem: str | Path) -> list[Path]:
    """Write ``<out_stem>.md``, ``.csv`` and ``.tex`` atomically; returns the paths."""
    from mrsan.run_info import write_atomic

    stem = Path(out_stem)
    paths = []
    for suffix, text in ((".md", table_markdown(table)), (".csv", table_csv(table)),
                         (".tex", table_latex(table))):
        paths.append(write_atomic(stem.with_name(stem.name + suffix), text))
    for w in table.warnings:
        print(f"mrsan table: warning: {w}", file=sys.stderr)
    return paths
