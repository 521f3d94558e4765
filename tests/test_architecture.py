"""The house plan's import rules (docs/architecture.md), read from the sources' import statements,
lazy imports inside functions included: no cycle, and every layer imports only what lies below it."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def _modules() -> dict[str, Path]:
    out = {}
    for path in sorted([*ROOT.glob("mrsan/**/*.py"), *ROOT.glob("baselines/**/*.py")]):
        parts = path.relative_to(ROOT).with_suffix("").parts
        out[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return out


MODULES = _modules()


def _imports(path: Path) -> set[str]:
    """Every absolute import in ``path`` (``from a.b import c`` counts as ``a.b`` and ``a.b.c``)."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
            names.update(f"{node.module}.{alias.name}" for alias in node.names)
    return names


IMPORTS = {name: _imports(path) for name, path in MODULES.items()}
#: imports of the project's own modules only
GRAPH = {name: {m for m in names if m in MODULES and m != name} for name, names in IMPORTS.items()}


def _under(name: str, *prefixes: str) -> bool:
    return any(name == p or name.startswith(p + ".") for p in prefixes)


def _violations(layer: str, forbidden: tuple[str, ...], allowed: set[tuple[str, str]] = frozenset()) -> list[str]:
    return sorted(f"{m} imports {i}" for m, names in IMPORTS.items() if _under(m, layer)
                  for i in names if _under(i, *forbidden) and (m, i) not in allowed)


def test_the_rules_see_the_whole_package():
    assert {"mrsan.sim.orca", "mrsan.env.parallel_env", "mrsan.marl.train", "mrsan.eval.registry",
            "mrsan.cli", "baselines.cadrl"} <= set(MODULES)
    assert "mrsan.env.world" in GRAPH["mrsan.env.parallel_env"]  # a dependency the graph must see


def test_no_two_modules_import_each_other_directly_or_through_others():
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    cycles: list[list[str]] = []

    def visit(v: str) -> None:  # Tarjan's strongly connected components
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in GRAPH[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                comp.append(stack.pop())
                if comp[-1] == v:
                    break
            if len(comp) > 1:
                cycles.append(sorted(comp))

    for v in GRAPH:
        if v not in index:
            visit(v)
    assert cycles == []


def test_the_simulator_imports_no_torch_no_gym_and_no_layer_above_it():
    assert _violations("mrsan.sim", ("torch", "gymnasium", "pettingzoo", "stable_baselines3", "mrsan.env",
                                     "mrsan.models", "mrsan.marl", "mrsan.eval", "baselines")) == []


def test_the_env_imports_no_models_training_evaluation_or_torch():
    assert _violations("mrsan.env", ("torch", "stable_baselines3", "mrsan.models", "mrsan.marl", "mrsan.eval",
                                     "mrsan.bench", "mrsan.sweep", "baselines")) == []


def test_the_baselines_import_no_training_code():
    assert _violations("baselines", ("mrsan.marl", "mrsan.sweep", "mrsan.bench")) == []


def test_models_and_training_read_evaluation_only_for_the_demonstrator():
    allowed = {("mrsan.marl.imitation", "mrsan.eval.policy"), ("mrsan.marl.imitation", "mrsan.eval.registry"),
               ("mrsan.marl.imitation", "mrsan.eval.policy.strip_global"),
               ("mrsan.marl.imitation", "mrsan.eval.registry.load_policy")}
    assert _violations("mrsan.models", ("mrsan.marl", "mrsan.eval", "baselines")) == []
    assert _violations("mrsan.marl", ("mrsan.eval", "baselines"), allowed) == []


def test_nothing_below_the_cli_imports_it():
    for layer in ("mrsan.sim", "mrsan.env", "mrsan.models", "mrsan.marl", "mrsan.eval", "mrsan.bench", "baselines"):
        assert _violations(layer, ("mrsan.commands", "mrsan.cli")) == [], layer
