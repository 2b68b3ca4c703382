"""The stage table sits below the store and provenance: walking the import graph (ast) from
:mod:`rdabs.store` and :mod:`rdabs.provenance` never reaches :mod:`rdabs.stages`."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import rdabs
from rdabs.stage_table import STAGES
from rdabs.stages import registry

PACKAGE_DIR = Path(rdabs.__file__).parent


def module_path(name: str) -> Path | None:
    """The source file of package module ``name`` (``rdabs.a.b``), None outside the package."""
    if name != "rdabs" and not name.startswith("rdabs."):
        return None
    base = PACKAGE_DIR.joinpath(*name.split(".")[1:])
    for p in (base.with_suffix(".py"), base / "__init__.py"):
        if p.is_file():
            return p
    return None


def imported(name: str) -> set[str]:
    """The package modules module ``name`` imports anywhere in its text (module level or inside
    functions), with the parent packages each import runs."""
    path = module_path(name)
    is_pkg = path.name == "__init__.py"
    pkg = name if is_pkg else name.rpartition(".")[0]
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        targets: list[str] = []
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                parts = pkg.split(".")
                base = ".".join(parts[: len(parts) - node.level + 1])
                mod = f"{base}.{node.module}" if node.module else base
            else:
                mod = node.module
            targets = [mod] + [f"{mod}.{a.name}" for a in node.names]
        for t in targets:
            parts = t.split(".")
            for i in range(1, len(parts) + 1):
                m = ".".join(parts[:i])
                if module_path(m) is not None:
                    out.add(m)
    return out


def import_closure(root: str) -> dict[str, str]:
    """Every package module reachable from ``root`` by imports -> the module that imports it."""
    seen = {root: root}
    todo = [root]
    while todo:
        m = todo.pop()
        for n in sorted(imported(m)):
            if n not in seen:
                seen[n] = m
                todo.append(n)
    return seen


@pytest.mark.parametrize("root", ["rdabs.store", "rdabs.provenance"])
def test_lower_layers_do_not_import_stages(root):
    reached = import_closure(root)
    assert "rdabs.stage_table" in reached
    upward = {m: by for m, by in reached.items() if m == "rdabs.stages" or m.startswith("rdabs.stages.")}
    assert not upward, f"{root} reaches the stage runners: " + ", ".join(
        f"{m} (imported by {by})" for m, by in upward.items()
    )


def test_walk_sees_stage_imports():
    # the walk itself: the runners' package is seen to import the stage table through the registry
    reached = import_closure("rdabs.stages")
    assert {"rdabs.stages.registry", "rdabs.stage_table"} <= set(reached)


def test_registry_is_the_table():
    assert registry.STAGES is STAGES
