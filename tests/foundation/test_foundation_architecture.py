"""The layout is the data flow: estimation stages never see the simulator, the
baselines, the I/O layer, the report or the CLI (so ground truth cannot leak in)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import tireforce

ROOT = Path(tireforce.__file__).parent
STAGES = [
    "sensors",
    "conditioning",
    "kinematics",
    "friction",
    "road",
    "forces",
    "pipeline",
    "assembly",
    "stage",
    "outputs",
    "training",
    "config",
    "modelstore",
    "sofnn",
    "physics",
    "params",
    "contract",
    "types",
    "learners",
]
#: (module, import) pairs allowed despite FORBIDDEN: the learner registry names the paper's
#: comparison learner, imported only when a model asks for it by name.
ALLOWED = {("learners.py", "tireforce.baselines.kmeans_rbf")}
FORBIDDEN = [
    "tireforce.simulator",
    "tireforce.baselines",
    "tireforce.io",
    "tireforce.report",
    "tireforce.cli",
    "tireforce.evaluation",
]


def _modules(stage: str):
    p = ROOT / stage
    if p.is_dir():
        yield from p.rglob("*.py")
    elif (ROOT / f"{stage}.py").exists():
        yield ROOT / f"{stage}.py"


def _imports(path: Path):
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            yield from (a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            yield node.module


@pytest.mark.parametrize("stage", STAGES)
def test_stage_does_not_import_forbidden(stage):
    bad = []
    for path in _modules(stage):
        for name in _imports(path):
            if (str(path.relative_to(ROOT)), name) in ALLOWED:
                continue
            if any(name == f or name.startswith(f + ".") for f in FORBIDDEN):
                bad.append(f"{path.relative_to(ROOT)} imports {name}")
    assert not bad, bad


def test_nothing_imports_the_cli():
    bad = []
    for path in ROOT.rglob("*.py"):
        if "cli" in path.relative_to(ROOT).parts or path.name == "__main__.py":
            continue
        bad += [
            f"{path.relative_to(ROOT)}: {n}"
            for n in _imports(path)
            if n.startswith("tireforce.cli")
        ]
    assert not bad, bad


@pytest.mark.parametrize("stage", STAGES)
def test_no_dynamic_imports(stage):
    """Every import of the estimator is a statement the scan above can see: no
    ``importlib`` (its ``resources`` for package data aside), no ``__import__``."""
    bad = []
    for path in _modules(stage):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                names = [f"{node.module}.{a.name}" for a in node.names]
            elif isinstance(node, ast.Name) and node.id == "__import__":
                names = ["__import__"]
            elif isinstance(node, ast.Attribute) and node.attr == "__import__":
                names = ["__import__"]
            bad += [
                f"{path.relative_to(ROOT)}: {n}"
                for n in names
                if n.split(".")[0] in ("importlib", "__import__")
                and not n.startswith("importlib.resources")
            ]
    assert not bad, bad


def _module_graph():
    """tireforce module -> the tireforce modules it imports at module level (not in functions)."""
    graph = {}
    for path in ROOT.rglob("*.py"):
        rel = path.relative_to(ROOT.parent).with_suffix("")
        name = ".".join(rel.parts[:-1] if rel.name == "__init__" else rel.parts)
        deps = set()
        for node in ast.parse(path.read_text()).body:
            if isinstance(node, ast.Import):
                deps |= {a.name for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.module:
                deps.add(node.module)
        graph[name] = {d for d in deps if d.startswith("tireforce")}
    return graph


def test_no_import_circle_among_the_estimator_modules():
    """The estimator's modules import each other without a circle (package inits aside:
    ``tireforce.x`` importing its own submodules is not a circle)."""
    graph = _module_graph()
    prefixes = tuple(f"tireforce.{s}" for s in STAGES)

    def targets(dep):
        return {m for m in graph if m == dep} or set()

    state: dict[str, int] = {}
    cycle: list[str] = []

    def visit(m, stack):
        state[m] = 1
        for dep in sorted(graph.get(m, ())):
            for t in targets(dep):
                if t.startswith(m + ".") or not t.startswith(prefixes):
                    continue  # a package importing its own submodule
                if state.get(t) == 1:
                    cycle.extend(stack[stack.index(t) :] + [t] if t in stack else [m, t])
                    return True
                if state.get(t) is None and visit(t, [*stack, t]):
                    return True
        state[m] = 2
        return False

    for m in sorted(graph):
        if m.startswith(prefixes) and state.get(m) is None and visit(m, [m]):
            break
    assert not cycle, " -> ".join(cycle)
