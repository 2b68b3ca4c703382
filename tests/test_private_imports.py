"""No module of the package imports a private (underscore) name of another module: shared pieces are
public and documented. Scans src/ with ``ast``."""

import ast
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(SRC).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def private_imports(tree: ast.AST, module: str, is_package: bool) -> list[str]:
    """``from rdabs.x import _y`` / ``from . import _y`` / ``import rdabs.x._y`` of another module."""
    found = []
    pkg = module if is_package else module.rpartition(".")[0]
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = pkg.split(".")[: len(pkg.split(".")) - (node.level - 1)]
                base = ".".join(anchor + ([base] if base else []))
            if not base.startswith("rdabs"):
                continue
            for alias in node.names:
                target_private = any(p.startswith("_") for p in base.split("."))
                if (alias.name.startswith("_") and alias.name != "__version__") or target_private:
                    found.append(f"{module}: from {base} import {alias.name}")
        elif isinstance(node, ast.Import):
            for alias in node.names:
                parts = alias.name.split(".")
                if parts[0] == "rdabs" and any(p.startswith("_") for p in parts[1:]):
                    found.append(f"{module}: import {alias.name}")
    return found


def test_private_import_detector_catches_every_form():
    src = (
        "from rdabs.rd.flat import _check_beta\n"
        "from rdabs.rd import _kernels as _k\n"
        "import rdabs.rd._kernels\n"
        "from ._common import FS\n"
        "from rdabs.rd.flat import fit_flat\n"
        "from . import figure1\n"
    )
    got = private_imports(ast.parse(src), "rdabs.figures.figure2", is_package=False)
    assert got == [
        "rdabs.figures.figure2: from rdabs.rd.flat import _check_beta",
        "rdabs.figures.figure2: from rdabs.rd import _kernels",
        "rdabs.figures.figure2: import rdabs.rd._kernels",
        "rdabs.figures.figure2: from rdabs.figures._common import FS",
    ]


def test_no_module_imports_a_private_name_of_another_module():
    bad = []
    for path in sorted(SRC.rglob("*.py")):
        module = _module_name(path)
        bad += private_imports(ast.parse(path.read_text(), str(path)), module, path.name == "__init__.py")
    assert not bad, "private names imported across modules:\n  " + "\n  ".join(bad)
