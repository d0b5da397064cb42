"""The import structure: each runtime package imports only the layers below it, none imports
the experiments, nothing imports the tests, and no modules import each other in a circle."""

import ast
import importlib
import warnings
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
RUNTIME = ("agents", "envs", "perception", "sampler", "brickpile")
PACKAGES = (*RUNTIME, "experiments")

FORBIDDEN = {
    "brickpile": {"agents", "envs", "perception", "sampler", "experiments"},
    "sampler": {"agents", "envs", "perception", "experiments", "brickpile"},
    "perception": {"agents", "envs", "experiments"},
    "envs": {"agents", "perception", "experiments"},
    "agents": {"experiments"},
    "experiments": set(),
}
"""Top-level packages each package must not import (on top of the tests, which none may)."""

TEMPORARY_SHIMS = {
    "perception.evaluate": "experiments.evaluate.perception",
    "perception.evaluate_osd": "experiments.evaluate.osd",
    "perception.osd": "experiments.evaluate.osd_scenes",
    "perception.quality": "experiments.evaluate.quality",
    "perception.plot": "experiments.evaluate.plot",
    "perception.frames": "experiments.evaluate.frames",
    "envs.sensor_stats": "experiments.train.sensor_stats",
    "envs.plugins": "brickpile.plugins",
}
"""Old paths of moved modules: each forwards to the new one lazily (only when a name is asked
for, with a DeprecationWarning) for one release. Those that moved up into the experiments are
the one upward arrow their package may have. Remove an entry with its module."""

KNOWN_CIRCLES: set[frozenset[str]] = set()
"""Circles tolerated for now: none."""


def _literal(node: ast.expr) -> str | None:
    return node.value if isinstance(node, ast.Constant) and isinstance(node.value, str) else None


def imported_modules(path: Path) -> set[str]:
    """Every module an ``import`` or ``from ... import`` statement of the file names, at any depth
    (imports inside functions count); ``from m import name`` also yields ``m.name`` (which is a
    module when ``name`` is a submodule). Modules named by a literal in
    ``importlib.import_module("m")`` or ``moved("old", "m")`` (the deprecation shims) count too."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.add(node.module)
            found |= {f"{node.module}.{alias.name}" for alias in node.names}
        elif isinstance(node, ast.Call) and node.args:
            func = node.func
            name = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", None)
            if name == "import_module":
                found.add(_literal(node.args[0]))
            elif name == "moved" and len(node.args) == 2:
                found.add(_literal(node.args[1]))
    return found - {None}


def names_of_test_modules() -> set[str]:
    """The names under which the tests' own modules can be imported (``tests`` and the helper
    modules pytest puts on the path, e.g. ``agents_cases``)."""
    names = {"tests"}
    for path in (ROOT / "tests").rglob("*.py"):
        names.add(path.stem)
    return names - {"__init__", "conftest"}


def layer_offences(root: Path = ROOT) -> list[str]:
    """``file: module`` for every import a package may not make (see :data:`FORBIDDEN`)."""
    tests = names_of_test_modules()
    out = []
    for package, forbidden in FORBIDDEN.items():
        for path in sorted((root / package).rglob("*.py")):
            module = ".".join(path.relative_to(root).with_suffix("").parts)
            allowed = TEMPORARY_SHIMS.get(module)
            for name in sorted(imported_modules(path)):
                top = name.partition(".")[0]
                if name == allowed or (allowed and allowed.startswith(name + ".")):
                    continue
                if top in forbidden or top in tests:
                    out.append(f"{path.relative_to(root)}: {name}")
    return out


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


def test_layer_offences_sees_an_import_inside_a_function(tmp_path):
    for package in FORBIDDEN:
        (tmp_path / package).mkdir()
    (tmp_path / "perception" / "a.py").write_text("import numpy\nfrom sampler import graph\n")
    (tmp_path / "perception" / "b.py").write_text("def f():\n    import envs.camera\n")
    (tmp_path / "sampler" / "c.py").write_text("from brickpile.interface import CameraInfo\n")
    (tmp_path / "agents" / "d.py").write_text(
        "import importlib\nimportlib.import_module('experiments')\n"
    )
    (tmp_path / "experiments" / "e.py").write_text("import agents_cases\n")
    assert layer_offences(tmp_path) == [
        "sampler/c.py: brickpile.interface",
        "sampler/c.py: brickpile.interface.CameraInfo",
        "perception/b.py: envs.camera",
        "agents/d.py: experiments",
        "experiments/e.py: agents_cases",
    ]


def test_every_package_imports_only_the_layers_below_it_and_no_tests():
    assert layer_offences() == []


def test_no_product_file_reaches_into_the_tests_by_path():
    found = []
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            for node in ast.walk(ast.parse(path.read_text(), str(path))):
                text = _literal(node) if isinstance(node, ast.expr) else None
                if text is not None and (text == "tests" or text.startswith("tests/")):
                    found.append(f"{path.relative_to(ROOT)}:{node.lineno}: {text!r}")
    assert found == []


@pytest.mark.parametrize("old", sorted(TEMPORARY_SHIMS))
def test_a_moved_module_still_gives_every_public_name_with_a_deprecation_warning(old):
    new = importlib.import_module(TEMPORARY_SHIMS[old])
    shim = importlib.import_module(old)
    names = [n for n in vars(new) if not n.startswith("_")]
    assert names
    for name in names:
        with pytest.warns(DeprecationWarning, match=f"{old} moved to {new.__name__}"):
            assert getattr(shim, name) is getattr(new, name)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(AttributeError, match="has no attribute 'no_such_name'"):
            shim.no_such_name  # noqa: B018
    path = ROOT / (old.replace(".", "/") + ".py")
    top = [
        n for n in ast.parse(path.read_text()).body if isinstance(n, ast.Import | ast.ImportFrom)
    ]
    assert [ast.unparse(n) for n in top] == ["from brickpile.deprecation import moved"]


def test_no_modules_import_each_other_in_a_circle():
    found = set(circles(import_graph(project_modules())))
    assert found - KNOWN_CIRCLES == set()


def test_no_module_imports_an_old_path_that_forwards():
    found = []
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            names = imported_modules(path)
            found += [
                f"{path.relative_to(ROOT)}: {n}" for n in sorted(names & set(TEMPORARY_SHIMS))
            ]
    assert found == []
