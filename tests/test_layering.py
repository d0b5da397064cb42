"""The import structure: the runtime packages stand without the experiments, and no modules
import each other in a circle."""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RUNTIME = ("agents", "envs", "perception", "sampler")
PACKAGES = (*RUNTIME, "experiments")

KNOWN_CIRCLES: set[frozenset[str]] = set()
"""Circles tolerated for now: none."""


def imported_modules(path: Path) -> set[str]:
    """Every module an ``import`` or ``from ... import`` statement of the file names, at any depth
    (imports inside functions count); ``from m import name`` also yields ``m.name`` (which is a
    module when ``name`` is a submodule)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.add(node.module)
            found |= {f"{node.module}.{alias.name}" for alias in node.names}
    return found


def project_modules(root: Path = ROOT) -> dict[str, Path]:
    out = {}
    for package in PACKAGES:
        for path in (root / package).rglob("*.py"):
            name = ".".join(path.relative_to(root).with_suffix("").parts)
            out[name.removesuffix(".__init__")] = path
    return out


def import_graph(modules: dict[str, Path]) -> dict[str, set[str]]:
    """Module -> the project modules it imports. ``from pkg import sub`` counts as importing the
    submodule alone, and a module's imports of its own parent packages are left out (Python
    runs those first in any case)."""
    graph = {}
    for name, path in modules.items():
        names = imported_modules(path)
        targets = {n for n in names if n in modules and n != name}
        targets -= {n.rpartition(".")[0] for n in targets if n.rpartition(".")[0] in targets}
        parents = {name.rsplit(".", k)[0] for k in range(1, name.count(".") + 1)}
        graph[name] = targets - parents
    return graph


def circles(graph: dict[str, set[str]]) -> list[frozenset[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on_stack, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            part = set()
            while True:
                w = stack.pop()
                on_stack.discard(w)
                part.add(w)
                if w == v:
                    break
            if len(part) > 1:
                out.append(frozenset(part))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_imported_modules_sees_nested_and_from_imports(tmp_path):
    src = tmp_path / "m.py"
    src.write_text("import os.path\ndef f():\n    from experiments.train import utility\n")
    assert imported_modules(src) == {"os.path", "experiments.train", "experiments.train.utility"}


def test_circles_finds_a_lazy_circle_and_ignores_imports_of_the_parent_package(tmp_path):
    (tmp_path / "agents").mkdir()
    (tmp_path / "agents" / "__init__.py").write_text("from agents.a import x\n")
    (tmp_path / "agents" / "a.py").write_text("from agents import b\nx = 1\n")
    (tmp_path / "agents" / "b.py").write_text("def f():\n    from agents.a import x\n")
    (tmp_path / "agents" / "c.py").write_text("from agents import a\n")
    graph = import_graph(project_modules(tmp_path))
    assert graph["agents.b"] == {"agents.a"} and graph["agents.c"] == {"agents.a"}
    assert circles(graph) == [frozenset({"agents.a", "agents.b"})]


def test_no_runtime_module_imports_experiments():
    offenders = []
    for package in RUNTIME:
        for path in sorted((ROOT / package).rglob("*.py")):
            names = imported_modules(path)
            bad = sorted(n for n in names if n == "experiments" or n.startswith("experiments."))
            offenders += [f"{path.relative_to(ROOT)}: {n}" for n in bad]
    assert offenders == []


def test_no_modules_import_each_other_in_a_circle():
    found = set(circles(import_graph(project_modules())))
    assert found - KNOWN_CIRCLES == set()
