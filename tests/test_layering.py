"""The runtime packages stand without the experiments: none of them imports ``experiments``."""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RUNTIME = ("agents", "envs", "perception", "sampler")


def imported_modules(path: Path) -> set[str]:
    """Every module an ``import`` or ``from ... import`` statement of the file names, at any depth
    (imports inside functions count)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.add(node.module)
    return found


def test_imported_modules_sees_nested_and_from_imports(tmp_path):
    src = tmp_path / "m.py"
    src.write_text("import os.path\ndef f():\n    from experiments.train import utility\n")
    assert imported_modules(src) == {"os.path", "experiments.train"}


def test_no_runtime_module_imports_experiments():
    offenders = []
    for package in RUNTIME:
        for path in sorted((ROOT / package).rglob("*.py")):
            names = imported_modules(path)
            bad = sorted(n for n in names if n == "experiments" or n.startswith("experiments."))
            offenders += [f"{path.relative_to(ROOT)}: {n}" for n in bad]
    assert offenders == []
