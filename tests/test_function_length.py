"""No function of the product is longer than 100 lines, numba kernels aside."""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("agents", "envs", "perception", "sampler", "brickpile", "experiments")
MAX_LINES = 100
KERNEL_DECORATORS = {"njit", "jit", "vectorize", "guvectorize", "stencil"}


def _is_kernel(node: ast.FunctionDef | ast.AsyncFunctionDef) -> bool:
    for deco in node.decorator_list:
        target = deco.func if isinstance(deco, ast.Call) else deco
        name = target.attr if isinstance(target, ast.Attribute) else getattr(target, "id", "")
        if name in KERNEL_DECORATORS:
            return True
    return False


def long_functions(source: str, limit: int = MAX_LINES) -> list[tuple[str, int]]:
    """(name, lines) of every function (nested ones too) longer than ``limit`` lines, from its
    ``def`` line to its last, that is not a numba kernel."""
    out = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef) and not _is_kernel(node):
            lines = node.end_lineno - node.lineno + 1
            if lines > limit:
                out.append((node.name, lines))
    return out


def test_long_functions_by_hand():
    body = "".join(f"    x{i} = {i}\n" for i in range(99))
    assert long_functions("def f():\n" + body) == []  # 100 lines
    assert long_functions("def f():\n" + body + "    return 0\n") == [("f", 101)]
    assert long_functions("@njit(cache=True)\ndef k():\n" + body + "    return 0\n") == []
    assert long_functions("@numba.njit\ndef k():\n" + body + "    return 0\n") == []
    nested = "class C:\n    def m(self):\n" + "".join(
        f"    {line}" for line in body.splitlines(True)
    )
    assert long_functions(nested + "        return 0\n") == [("m", 101)]


def test_no_function_of_the_product_is_longer_than_100_lines():
    found = []
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            found += [
                f"{path.relative_to(ROOT)}: {n} ({k} lines)"
                for n, k in long_functions(path.read_text())
            ]
    assert found == []
