"""Table I, defined once: its methods, its configurations, each learned method's architecture
and the table's training budget (issue 30). ``mrsan table1``, ``mrsan table``
(:mod:`mrsan.eval.table`), the sweeps (:mod:`mrsan.sweep`), ``mrsan bench learn`` and the
trainer's model defaults (:mod:`mrsan.marl.train_config`) read it; nothing here runs anything.

* **Configurations**: the paper's three columns are ``TABLE1_SETTINGS`` of
  :mod:`mrsan.env.config` (imported, in the paper's order; their test suites are keyed by it),
  plus :data:`CURRICULUM_STAGE`, the first stage of the 90° columns' curriculum
  (``configs/sweeps/table1.yaml``, ``mrsan bench learn``'s S1), which is no column.
* **Methods**: one :class:`Method` per row, in the table's order: its kind of result code
  (``mrsan.run_info.RESULT_CODE_BY_KIND``), the stem of its shipped checkpoints
  (``results/checkpoints/<stem>_<config>[_s<K>].{zip,pt}``), the paper's numbers and, for
  the methods trained with PPO/MAPPO, the architecture its name picks. Row labels, and whether
  a method is learned or privileged, are the registry's (:mod:`mrsan.eval.registry`: an
  evaluation writes them into ``run.json``, so they stay in the hashed code).
* **Architectures**: :attr:`Method.model` is the ``model:`` section the method name stands for:
  a learned experiment's model keys not given are filled from it (explicit keys win;
  :func:`with_method_model`), so ``method: samarl-srnn`` with no model section builds the SRNN.
  :data:`TABLE1_MODEL` adds what the Table I cells train beyond it: SAMARL's critic reads the
  robot's own view through an ST-transformer of its own on the three columns (not on
  :data:`CURRICULUM_STAGE`, and not in the earlier runs of ``results/runs/`` that have no
  ``critic_kwargs``, so it is no method default: it is written in those three config files,
  and ``tests/test_table1_definition.py`` checks every ``configs/<method>_<config>.yaml``
  against :func:`cell_model`).
* **Budget**: :data:`ENV_STEPS` env steps per training stage (``TrainConfig.env_steps``'s
  default), :data:`CURRICULUM_STAGE`'s own :data:`CURRICULUM_ENV_STEPS`. Which configuration
  starts from which (the curriculum) is the sweep's grid file, ``configs/sweeps/table1.yaml``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

from mrsan.env.config import TABLE1_SETTINGS

# --- configurations ---------------------------------------------------------------------
#: the paper's columns, in its order (the keys of ``mrsan.env.config.TABLE1_SETTINGS``)
PAPER_CONFIGS: tuple[str, ...] = tuple(TABLE1_SETTINGS)
#: each column's two header lines (field of view; humans & robots)
CONFIG_HEADERS: dict[str, tuple[str, str]] = {"fov90_h10_r3": ("90°", "10&3"), "fov90_h10_r5": ("90°", "10&5"),
                                              "fov360_h10_r5": ("360°", "10&5")}
#: the curriculum's first stage: one robot, 5 humans, 360° (not a column)
CURRICULUM_STAGE: dict[str, dict[str, Any]] = {
    "fov360_h5_r1": {"fov_deg": 360.0, "num_humans": 5, "num_robots": 1},
}
#: every configuration a Table I cell trains on: the columns, then the curriculum stage
TRAINED_CONFIGS: dict[str, dict[str, Any]] = {**TABLE1_SETTINGS, **CURRICULUM_STAGE}

# --- budget -------------------------------------------------------------------------------
#: env steps of one training stage of a Table I cell (the paper: 1e7, which does not fit a
#: 2-core machine; configs/sweeps/table1.yaml says why 5e5)
ENV_STEPS = 500_000
#: the curriculum stage's budget and validation interval
CURRICULUM_ENV_STEPS = 100_000
CURRICULUM_EVAL_EVERY = 10_000


# --- methods ------------------------------------------------------------------------------
@dataclass(frozen=True)
class Method:
    name: str
    #: which code decides its numbers: a key of ``mrsan.run_info.RESULT_CODE_BY_KIND``
    #: (``mrsan.commands.table1.method_kind`` derives it from the registry and checks this)
    kind: Literal["orca", "cadrl", "scripted", "learned"]
    #: stem of its shipped checkpoints (None: needs none)
    stem: str | None = None
    #: the paper's Table I: success rate (%) and social score per PAPER_CONFIGS column
    #: (None: a row the paper does not have)
    paper: dict[str, tuple[int, int, int]] | None = None
    #: the model section the method name picks (None: not trained with PPO/MAPPO)
    model: dict[str, Any] | None = None
    #: a privileged row: the FOV row whose perception it replaces by full perception
    full_of: str | None = None


METHODS: dict[str, Method] = {m.name: m for m in (
    Method("orca", "orca", paper={"success_rate": (25, 21, 23), "social_score": (13, 8, 10)}),
    Method("orca-full", "orca", full_of="orca"),
    Method("cadrl", "cadrl", "cadrl", paper={"success_rate": (55, 54, 63), "social_score": (37, 31, 33)}),
    Method("cadrl-full", "cadrl", "cadrl", full_of="cadrl"),
    Method("samarl-ppo", "learned", "samarl_ppo",
           paper={"success_rate": (72, 71, 72), "social_score": (68, 65, 67)},
           model={"extractor": "st_transformer", "centralized_critic": False}),
    Method("samarl-srnn", "learned", "samarl_srnn",
           paper={"success_rate": (81, 82, 87), "social_score": (82, 75, 79)},
           model={"extractor": "srnn", "centralized_critic": True}),
    Method("samarl", "learned", "samarl",
           paper={"success_rate": (93, 89, 95), "social_score": (94, 85, 91)},
           model={"extractor": "st_transformer", "centralized_critic": True}),
    # the hand-written FOV-limited reference (issue 28; baselines/scripted.py, docs/study_90deg.md):
    # what a robot that reads only its own wedge, plus a memory it keeps itself, can reach
    Method("scripted", "scripted"),
)}
#: the table's rows, in its order
TABLE_METHODS: tuple[str, ...] = tuple(METHODS)
#: the paper's methods, worst first (Table I: ORCA < CADRL < SAMARL-PPO < SRNN < SAMARL)
PAPER_ORDER: tuple[str, ...] = tuple(m for m, spec in METHODS.items() if spec.paper)
#: methods trained with PPO/MAPPO, whose name picks their architecture
LEARNED: tuple[str, ...] = tuple(m for m, spec in METHODS.items() if spec.model is not None)

#: model keys the Table I columns' cells train on top of their method's architecture
#: (method -> keys; on every PAPER_CONFIGS column, not on the curriculum stage)
TABLE1_MODEL: dict[str, dict[str, Any]] = {
    # the critic reads the joint state and the robot's own view through an ST-transformer of
    # its own (Interpretations: "A centralized critic that also reads the robot's own view")
    "samarl": {"critic_kwargs": {"local_extractor": "st_transformer"}},
}


# --- Table I v2 (issue 28) ---------------------------------------------------------------------
#: the v2 grid (``configs/sweeps/table1_v2.yaml``) ships its learned rows' checkpoints in
#: ``results/checkpoints/<V2_FOLDER>/``; ``mrsan table1`` evaluates them into
#: ``results/eval/<V2_FOLDER>/`` and writes ``results/table1<V2_SUFFIX>.{md,csv,tex}``, the
#: non-learned rows (ORCA, CADRL, the hand-written reference) shared with the strict table
V2_FOLDER = "v2"
V2_SUFFIX = "_v2"
V2_TITLE = "Table I v2: the learned rows on the 90° study's recipe"
V2_NOTES = (
    "The learned rows of this table were trained by `make reproduce-v2` (`configs/sweeps/table1_v2.yaml`): "
    "at 90° each learned cell first clones the hand-written FOV-limited policy (DAgger, the best of "
    "5 rounds), then trains with PPO under a behaviour-cloning term, with arena features, a turn zone, "
    "a linear learning rate and a critic warm-up (docs/study_90deg.md), with 3 PPO epochs and, for "
    "SAMARL, a critic that reads the actor's own view. The 360° column is the strict grid's runs (pure RL "
    "from scratch, 5 epochs), reused: there the study changed nothing, and the 3 epochs lost "
    "(`results/runs/table1_v2_360_ep3/`). "
    "The learned 90° rows are therefore not pure RL: they start from a hand-designed demonstrator. "
    "The strict table (`results/table1.md`: the paper's protocol, pure RL) stays as it was. ORCA, CADRL "
    "and the hand-written reference are the strict table's evaluations (the perception did not change).",
)


def paper_value(method: str, config: str, key: str) -> int | None:
    """The paper's number of a cell (``key``: success_rate or social_score), None where it has none."""
    spec = METHODS.get(method)
    if spec is None or spec.paper is None or config not in PAPER_CONFIGS:
        return None
    return spec.paper[key][PAPER_CONFIGS.index(config)]


def checkpoint_stem(method: str) -> str:
    """The file stem of a method's shipped checkpoints (another method: its name, ``-`` as ``_``)."""
    spec = METHODS.get(method)
    return spec.stem if spec is not None and spec.stem else method.replace("-", "_")


def method_model(method: str | None) -> dict[str, Any]:
    """The model keys a method's name picks (``{}``: a method without an architecture here)."""
    spec = METHODS.get(method or "")
    return dict(spec.model) if spec is not None and spec.model is not None else {}


def with_method_model(method: str | None, section: dict[str, Any] | None) -> dict[str, Any]:
    """A ``model:`` section with the keys it does not give taken from the method's architecture."""
    return method_model(method) | dict(section or {})


def cell_model(method: str, config: str) -> dict[str, Any]:
    """The model keys of the Table I cell ``method`` × ``config`` beyond ModelConfig's defaults."""
    extra = TABLE1_MODEL.get(method, {}) if config in PAPER_CONFIGS else {}
    return method_model(method) | extra
