"""No function of the package is longer than :data:`MAX_FUNCTION_LINES` lines and no class longer
than :data:`MAX_CLASS_LINES` (docs/pipeline.md#code-size): each step of the method is a named,
separately readable function. Lines are counted from the ``def`` / ``class`` line to the last line
of the body (``end_lineno - lineno + 1`` of the ast node, docstring included). Scans src/ with ``ast``."""

import ast
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"
MAX_FUNCTION_LINES = 80
MAX_CLASS_LINES = 200


def oversized(tree: ast.AST, where: str) -> list[str]:
    """``where:line name (n lines)`` of every function over :data:`MAX_FUNCTION_LINES` and every class
    over :data:`MAX_CLASS_LINES` lines in ``tree`` (nested ones included)."""
    found = []
    for node in ast.walk(tree):
        n = getattr(node, "end_lineno", 0) - getattr(node, "lineno", 0) + 1
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef) and n > MAX_FUNCTION_LINES:
            found.append(f"{where}:{node.lineno} def {node.name} ({n} lines)")
        elif isinstance(node, ast.ClassDef) and n > MAX_CLASS_LINES:
            found.append(f"{where}:{node.lineno} class {node.name} ({n} lines)")
    return found


def test_detector_counts_functions_methods_and_classes():
    body = "\n".join(f"    x{i} = {i}" for i in range(MAX_FUNCTION_LINES - 1))
    long_fn = f"def f():\n{body}\n"  # exactly the limit
    assert oversized(ast.parse(long_fn), "m") == []
    assert oversized(ast.parse(long_fn + "    return 0\n"), "m") == [f"m:1 def f ({MAX_FUNCTION_LINES + 1} lines)"]
    method = "class C:\n" + "".join("    " + line + "\n" for line in (long_fn + "    return 0\n").splitlines())
    assert [s.split(" (")[0] for s in oversized(ast.parse(method), "m")] == ["m:2 def f"]
    methods = "".join(f"    def g{i}(self):\n        return {i}\n" for i in range(MAX_CLASS_LINES // 2))
    assert oversized(ast.parse("class C:\n" + methods), "m") == [f"m:1 class C ({MAX_CLASS_LINES + 1} lines)"]


def test_no_function_or_class_over_the_limits():
    files = sorted(SRC.rglob("*.py"))
    assert len(files) > 50, f"no package sources under {SRC}"
    found = []
    for path in files:
        found += oversized(ast.parse(path.read_text(encoding="utf-8")), str(path.relative_to(SRC)))
    assert not found, "split these by the steps they take:\n  " + "\n  ".join(found)
