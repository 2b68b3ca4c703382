"""Code hashes of the pipeline stages, so that Snakemake reruns exactly the stages whose code changed.

Snakemake does not track the modules that a rule's script imports. Each rule therefore passes
``source_hash(stage)`` as a ``params`` entry, and each artifact records it. The hash covers the
*import closure* of the stage's runner module (:data:`rdabs.stages.registry.STAGES`): every
``rdabs`` module the runner imports, directly or through other modules, at module level or inside
a function, together with the packages (``__init__.py``) those imports execute. The closure is
computed from the source with :mod:`ast`, so it cannot drift from the code: editing, say,
``rdabs/rd/flat.py`` changes the hash of every stage whose runner reaches it, and of no other.
"""

from __future__ import annotations

import ast
import hashlib
from functools import cache
from pathlib import Path

import rdabs
from rdabs.stages.registry import stage as _registered_stage

PACKAGE = "rdabs"
PACKAGE_DIR = Path(rdabs.__file__).resolve().parent


def module_file(name: str) -> Path | None:
    """Source file of package module ``name`` (``rdabs.x.y``), or None if it is not one."""
    if name != PACKAGE and not name.startswith(PACKAGE + "."):
        return None
    if name == PACKAGE:
        return PACKAGE_DIR / "__init__.py"
    rel = Path(*name.split(".")[1:])
    for cand in (PACKAGE_DIR / rel.with_suffix(".py"), PACKAGE_DIR / rel / "__init__.py"):
        if cand.is_file():
            return cand
    return None


def _parents(name: str) -> list[str]:
    parts = name.split(".")
    return [".".join(parts[:k]) for k in range(1, len(parts))]


@cache
def direct_imports(name: str) -> frozenset[str]:
    """Package modules that module ``name``'s source imports anywhere (module level or inside a
    function), plus the packages that those imports execute. Relative imports are resolved."""
    path = module_file(name)
    if path is None:
        raise ModuleNotFoundError(f"{name!r} is not a module of the {PACKAGE} package")
    tree = ast.parse(path.read_text(), filename=str(path))
    is_pkg = path.name == "__init__.py"
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                mod = alias.name
                while mod and module_file(mod) is None:  # `import rdabs.x.name` is not valid, but be safe
                    mod = mod.rpartition(".")[0]
                if mod:
                    found.add(mod)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base_parts = name.split(".") if is_pkg else name.split(".")[:-1]
                base_parts = base_parts[: len(base_parts) - (node.level - 1)]
                base = ".".join(base_parts + ([node.module] if node.module else []))
            else:
                base = node.module or ""
            if module_file(base) is None:
                continue
            found.add(base)
            for alias in node.names:
                sub = f"{base}.{alias.name}"
                if module_file(sub) is not None:
                    found.add(sub)
    for mod in list(found):
        found.update(p for p in _parents(mod) if module_file(p) is not None)
    found.discard(name)
    return frozenset(found)


@cache
def import_closure(name: str) -> tuple[str, ...]:
    """Every package module that importing ``name`` can execute (``name`` and its packages
    included), sorted."""
    seen = {name, *(p for p in _parents(name) if module_file(p) is not None)}
    todo = list(seen)
    while todo:
        for dep in direct_imports(todo.pop()):
            if dep not in seen:
                seen.add(dep)
                todo.append(dep)
    return tuple(sorted(seen))


def stage_modules(stage: str) -> tuple[str, ...]:
    """The import closure of ``stage``'s runner module (:data:`rdabs.stages.registry.STAGES`)."""
    return import_closure(_registered_stage(stage).runner)


def hash_files(files, read=lambda p: p.read_bytes()) -> str:
    """sha256 over the package-relative names and bytes of ``files``, 16 hex digits."""
    h = hashlib.sha256()
    for f in sorted(files):
        h.update(f.relative_to(PACKAGE_DIR).as_posix().encode() + b"\0")
        h.update(read(f) + b"\0")
    return h.hexdigest()[:16]


@cache
def source_hash(stage: str) -> str:
    """Hash of the source of ``stage``: :func:`hash_files` over its :func:`stage_modules`."""
    return hash_files(module_file(m) for m in stage_modules(stage))
