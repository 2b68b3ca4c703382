"""Code hashes that follow what a job's result depends on (docs/pipeline.md#code-hashes).

Snakemake does not track the package code a rule's script runs, so every job carries a *code hash*
in its params (``code``), every recipe includes it and every artifact records it (``source_hash``).
The hash of a job covers the package code its result can depend on, and nothing else:

* **Units.** The package is read as *units*: each top-level function, class (with all its
  methods) and module-level name of every module, and each module's *import-time effects* (the
  top-level statements that do something when the module is imported: bare calls, ``if`` / ``try``
  blocks, assignments into other objects, a definition under a package decorator, an assignment
  whose value calls package code, a function or a class).
* **Closure.** From the job's *roots* (its runner function and the scripts' entry points,
  :data:`ENTRY_POINTS`) the closure follows every name a unit uses (``f``, ``mod.f``,
  ``pkg.sub.C``), resolved through the imports of its module and the imports inside the unit
  (re-exports in ``__init__`` modules followed to the definition), to the unit that defines it.
  A class counts whole. A module-level table counts with every value in it (a dict of functions
  reaches all of them). A package module used as a value (``getattr(mod, name)``, ``vars(mod)``,
  passed to a function), or an attribute of it the index cannot find, counts whole. Every module
  the closure imports (at module level or inside a used function), and its packages, adds its
  import-time effects. Names in annotations do not count (they are never evaluated).
* **Dispatch tables.** A table written ``T = keyed_by("<key>", {...})`` is a registry that a job
  looks up by a value of its own: for a job whose *context* gives ``<key>`` (the values its params
  select, e.g. ``domain_kind: ["taxi"]`` for Taxi's ``mdp`` job) it counts only those entries:
  their values, described from the imported table (every field, recursively), the package
  functions and classes they hold (followed as roots) and what building the table calls. A
  lookup by a constant (``T["x"]``) adds ``"x"``. Where a used unit does anything else with ``T``
  than ``T[x]``, ``T.get(x)`` or ``x in T`` (an error message inside ``raise`` aside), or where an
  entry holds a value that cannot be described or mapped to a unit, the table counts whole.
* **Normalised text.** Each unit enters the hash as its AST (:func:`ast.dump`, no positions) with
  every string statement (docstrings) removed: comments, docstrings, blank lines and formatting
  never change a hash.

:func:`code_hash` is the hash of a set of roots and a context, :func:`source_hash` that of a job of
a registered stage (:data:`rdabs.stage_table.STAGES`; its context from the job's params,
``PipelineStage.context``). ``tests/workflow/test_code_hashes.py`` checks the closures against the
calls the quick run's jobs make (traced), and that a one-statement change to each traced function
changes the hash of every job that called it.

**Stored hashes.** A job the workflow starts takes its hash from those the Snakemake process
computed and stored for the same package files and environment (:func:`save_code_hashes`, keyed by
:func:`package_digest`; :data:`CACHE_ENV`) instead of parsing the package again, and computes it
where none is stored (docs/pipeline.md#code-hash-store).
"""

from __future__ import annotations

import ast
import hashlib
import importlib
import json
import os
import sys
import sysconfig
import types
from collections.abc import Callable, Iterable, Mapping
from contextlib import contextmanager, suppress
from dataclasses import dataclass, fields, is_dataclass
from functools import cache, partial
from pathlib import Path

import rdabs

PACKAGE = "rdabs"
PACKAGE_DIR = Path(rdabs.__file__).resolve().parent

SCHEME = "rdabs-code-units/1"
"""Version of the rule above: part of every hash, so that a change of the rule reruns everything."""

ENTRY_POINTS = ("rdabs.stages:run_from_snakemake", "rdabs.stages:make_link_from_snakemake")
"""The functions the workflow scripts call besides their runner (with it, or to make an alias
instead): roots of every job."""

EFFECTS = "<effects>"
"""Unit name of a module's import-time effects."""

MODULE_ATTRS = frozenset({"__file__", "__name__", "__path__", "__spec__", "__package__", "__loader__"})
"""Attributes every module has that are not code: a use of one is not a use of the module's code."""


def keyed_by(key: str, table: dict) -> dict:
    """Declare ``table`` a dispatch table looked up by the job's ``key`` (module docstring): returns
    ``table`` itself. Write it as a module-level ``NAME = keyed_by("key", {...})``, or after the
    table as ``NAME = keyed_by("key", NAME)``."""
    return table


# ----------------------------------------------------------------------------------------------
# modules of the package
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Package:
    """A Python package read from source: its ``name`` and folder ``root``."""

    name: str
    root: Path

    def file(self, module: str) -> Path | None:
        """Source file of module ``module`` (``pkg.x.y``) of this package, or None if it is not one."""
        return _source_file(self.root, self.name, module)

    def module_name(self, path) -> str | None:
        """The module whose source file is ``path``, or None."""
        try:
            rel = Path(path).resolve().relative_to(self.root)
        except ValueError:
            return None
        if rel.suffix != ".py":
            return None
        parts = [self.name, *rel.with_suffix("").parts]
        if parts[-1] == "__init__":
            parts.pop()
        return ".".join(parts)

    def modules(self) -> list[str]:
        """Every module of the package, sorted."""
        return sorted(m for m in (self.module_name(f) for f in self.root.rglob("*.py")) if m is not None)


@cache
def _source_file(root: Path, package: str, module: str) -> Path | None:
    if module == package:
        cands = [root / "__init__.py"]
    elif module.startswith(package + "."):
        rel = Path(*module.split(".")[1:])
        cands = [root / rel.with_suffix(".py"), root / rel / "__init__.py"]
    else:
        return None
    return next((c for c in cands if c.is_file()), None)


RDABS = Package(PACKAGE, PACKAGE_DIR)


def module_file(name: str) -> Path | None:
    """Source file of package module ``name`` (``rdabs.x.y``), or None if it is not one."""
    return RDABS.file(name)


def module_name(path) -> str | None:
    """The package module whose source file is ``path``, or None."""
    return RDABS.module_name(path)


def all_modules() -> list[str]:
    """Every module of the package, sorted."""
    return RDABS.modules()


def _parents(name: str) -> list[str]:
    parts = name.split(".")
    return [".".join(parts[:k]) for k in range(1, len(parts))]


def _strip_strings(tree: ast.AST) -> ast.AST:
    """Remove every statement that is a bare string (docstrings, attribute docstrings): no-ops."""
    for node in ast.walk(tree):
        for name in ("body", "orelse", "finalbody"):
            body = getattr(node, name, None)
            if isinstance(body, list):
                body[:] = [
                    s
                    for s in body
                    if not (
                        isinstance(s, ast.Expr) and isinstance(s.value, ast.Constant) and isinstance(s.value.value, str)
                    )
                ]
    return tree


def _bound_names(stmt: ast.stmt) -> list[str]:
    """Names a top-level statement binds in its module (not inside nested functions or classes)."""
    out: list[str] = []

    def targets(t):
        if isinstance(t, ast.Name):
            out.append(t.id)
        elif isinstance(t, (ast.Tuple, ast.List)):
            for e in t.elts:
                targets(e)
        elif isinstance(t, ast.Starred):
            targets(t.value)

    def visit(s):
        if isinstance(s, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            out.append(s.name)
            return
        if isinstance(s, ast.Assign):
            for t in s.targets:
                targets(t)
        elif isinstance(s, (ast.AnnAssign, ast.AugAssign)):
            targets(s.target)
        elif isinstance(s, (ast.For, ast.AsyncFor)):
            targets(s.target)
        elif isinstance(s, (ast.With, ast.AsyncWith)):
            for item in s.items:
                if item.optional_vars is not None:
                    targets(item.optional_vars)
        elif isinstance(s, (ast.Import, ast.ImportFrom)):
            for a in s.names:
                if a.name != "*":
                    out.append(a.asname or a.name.split(".")[0])
        elif isinstance(s, ast.Try) or type(s).__name__ == "TryStar":
            for h in s.handlers:
                if h.name:
                    out.append(h.name)
        for name in ("body", "orelse", "finalbody", "handlers"):
            for sub in getattr(s, name, None) or []:
                if isinstance(sub, ast.ExceptHandler):
                    for x in sub.body:
                        visit(x)
                elif isinstance(sub, ast.stmt):
                    visit(sub)

    visit(stmt)
    return out


def _is_simple_assignment(stmt: ast.stmt) -> bool:
    """An assignment to names only (a unit; not an effect by itself)."""

    def names_only(t):
        if isinstance(t, ast.Name):
            return True
        if isinstance(t, (ast.Tuple, ast.List)):
            return all(names_only(e) for e in t.elts)
        if isinstance(t, ast.Starred):
            return names_only(t.value)
        return False

    if isinstance(stmt, ast.Assign):
        return all(names_only(t) for t in stmt.targets)
    if isinstance(stmt, (ast.AnnAssign, ast.AugAssign)):
        return names_only(stmt.target)
    return False


class _RefVisitor(ast.NodeVisitor):
    def __init__(self):
        self.chains: list = []
        self.imports: list = []

    def visit_Attribute(self, node):
        chain, cur = [], node
        while isinstance(cur, ast.Attribute):
            chain.append(cur.attr)
            cur = cur.value
        if isinstance(cur, ast.Name):
            self.chains.append(((cur.id, *reversed(chain)), node))
        else:
            self.visit(cur)

    def visit_Name(self, node):
        if not isinstance(node.ctx, ast.Store):
            self.chains.append(((node.id,), node))

    def visit_Import(self, node):
        self.imports.append(node)

    visit_ImportFrom = visit_Import

    # annotations are never evaluated (from __future__ import annotations): they use nothing
    def visit_arg(self, node):
        return None

    def _function(self, node):
        for d in node.decorator_list:
            self.visit(d)
        for d in node.args.defaults + [d for d in node.args.kw_defaults if d is not None]:
            self.visit(d)
        for s in node.body:
            self.visit(s)

    visit_FunctionDef = visit_AsyncFunctionDef = _function

    def visit_Lambda(self, node):
        for d in node.args.defaults + [d for d in node.args.kw_defaults if d is not None]:
            self.visit(d)
        self.visit(node.body)

    def visit_AnnAssign(self, node):
        self.visit(node.target)
        if node.value is not None:
            self.visit(node.value)


def _set_parents(tree: ast.AST) -> None:
    for parent in ast.walk(tree):
        for child in ast.iter_child_nodes(parent):
            child._rdabs_parent = parent  # type: ignore[attr-defined]


def _parent(node):
    return getattr(node, "_rdabs_parent", None)


class Module:
    """One parsed module: its units, import bindings, import-time effects and dispatch tables."""

    def __init__(self, name: str, text: str, pkg: Package = RDABS):
        self.name = name
        self.pkg = pkg
        path = pkg.file(name)
        self.is_package = path is not None and path.name == "__init__.py"
        tree = _strip_strings(ast.parse(text, filename=str(path)))
        _set_parents(tree)
        self.units: dict[str, list[ast.stmt]] = {}
        self.bindings: dict[str, tuple] = {}  # name -> ("module", m) | ("member", m, attr) | ("external", m, attr)
        self.executes: set[str] = set()  # package modules its top-level imports execute
        self.stars: list[str] = []
        self.effects: list[ast.stmt] = []  # always effects
        self.maybe_effects: list[ast.stmt] = []  # effects if they call package code (decided on use)
        self.keyed: dict[str, str] = {}  # dispatch table name -> context key
        self.functions: set[str] = set()  # names bound by a def
        for stmt in tree.body:
            self._top(stmt)
        # building a dispatch table is counted with its entries (CodeIndex.closure), not as an effect
        keyed = {id(st) for n in self.keyed for st in self.units[n]}
        self.maybe_effects = [st for st in self.maybe_effects if id(st) not in keyed]

    # -- reading ---------------------------------------------------------------------------------

    def base_of(self, node: ast.ImportFrom) -> str:
        if not node.level:
            return node.module or ""
        parts = self.name.split(".") if self.is_package else self.name.split(".")[:-1]
        parts = parts[: len(parts) - (node.level - 1)]
        return ".".join(parts + ([node.module] if node.module else []))

    def import_bindings(self, node) -> tuple[dict, set[str], list[str]]:
        """``(bindings, executed package modules, star-imported modules)`` of an import statement."""
        binds, execs, stars = {}, set(), []
        if isinstance(node, ast.Import):
            for a in node.names:
                mod = a.name
                if self.pkg.file(mod) is None:
                    binds[a.asname or mod.split(".")[0]] = ("external", mod, None)
                    continue
                execs.update([*_parents(mod), mod])
                # `import a.b.c` binds a; `import a.b.c as x` binds x to a.b.c
                binds[a.asname or mod.split(".")[0]] = ("module", mod if a.asname else mod.split(".")[0])
        else:
            base = self.base_of(node)
            if self.pkg.file(base) is None:
                for a in node.names:
                    if a.name != "*":
                        binds[a.asname or a.name] = ("external", base, a.name)
                return binds, execs, stars
            execs.update([*_parents(base), base])
            for a in node.names:
                if a.name == "*":
                    stars.append(base)
                    continue
                if self.pkg.file(f"{base}.{a.name}") is not None:
                    execs.add(f"{base}.{a.name}")
                binds[a.asname or a.name] = ("member", base, a.name)
        return binds, execs, stars

    def _top(self, stmt: ast.stmt) -> None:
        if isinstance(stmt, (ast.Import, ast.ImportFrom)):
            if isinstance(stmt, ast.ImportFrom) and stmt.module == "__future__":
                return
            binds, execs, stars = self.import_bindings(stmt)
            self.bindings.update(binds)
            self.executes |= execs
            self.stars += stars
            return
        names = _bound_names(stmt)
        for n in names:
            self.units.setdefault(n, []).append(stmt)
        if isinstance(stmt, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            if isinstance(stmt, (ast.FunctionDef, ast.AsyncFunctionDef)):
                self.functions.add(stmt.name)
            if stmt.decorator_list:
                self.maybe_effects.append(stmt)
            return
        if _is_simple_assignment(stmt):
            key = self._keyed_key(stmt)
            if key is not None:
                self.keyed[names[0]] = key
            else:
                self.maybe_effects.append(stmt)
            return
        # anything else runs at import and may change state: an effect (its imports bind names too)
        self.effects.append(stmt)
        for node in ast.walk(stmt):
            if isinstance(node, (ast.Import, ast.ImportFrom)) and not (
                isinstance(node, ast.ImportFrom) and node.module == "__future__"
            ):
                binds, execs, stars = self.import_bindings(node)
                for k, v in binds.items():
                    self.bindings.setdefault(k, v)
                self.executes |= execs
                self.stars += stars

    def _keyed_key(self, stmt) -> str | None:
        """The key of ``NAME = keyed_by("key", {...})``, else None."""
        value = stmt.value
        if not (isinstance(stmt, (ast.Assign, ast.AnnAssign)) and isinstance(value, ast.Call)):
            return None
        if isinstance(stmt, ast.Assign) and not (len(stmt.targets) == 1 and isinstance(stmt.targets[0], ast.Name)):
            return None
        f, marker = value.func, f"{__name__}.{keyed_by.__name__}"
        if isinstance(f, ast.Name):
            ok = _dotted(self.bindings.get(f.id)) == marker or f"{self.name}.{f.id}" == marker
        elif isinstance(f, ast.Attribute) and isinstance(f.value, ast.Name):
            ok = f"{_dotted(self.bindings.get(f.value.id))}.{f.attr}" == marker
        else:
            ok = False
        if not ok or len(value.args) != 2 or value.keywords:
            return None
        key = value.args[0]
        if isinstance(key, ast.Constant) and isinstance(key.value, str):
            return key.value
        return None


def _dotted(binding) -> str | None:
    """The dotted name an import binding refers to (``rdabs.provenance.keyed_by``)."""
    if binding is None:
        return None
    if binding[0] == "module":
        return binding[1]
    return binding[1] if binding[2] is None else f"{binding[1]}.{binding[2]}"


class _Undescribable(Exception):
    pass


@dataclass(frozen=True)
class Closure:
    """The code one job can run: ``units`` (module, name), the dispatch ``tables`` counted by entry
    ((module, name) -> keys), the ``whole`` modules used as values, the ``executed`` modules and the
    resulting ``digest`` (16 hex digits)."""

    units: frozenset
    tables: dict
    whole: frozenset
    executed: frozenset
    digest: str
    external: bool = False
    """Whether a described table entry refers to code outside the package (its description, and so
    the digest, can then change with an installed library: such a hash is never stored)."""


class CodeIndex:
    """The package's modules, parsed on demand from ``read(path) -> str`` (default: the files), and
    the closures of roots over them."""

    def __init__(self, read: Callable[[Path], str] | None = None, package: Package = RDABS):
        self.read = read or (lambda p: p.read_text())
        self.pkg = package
        self._modules: dict[str, Module] = {}
        self._targets: dict[int, tuple] = {}  # id of a statement of one of _modules -> its targets

    def module(self, name: str) -> Module:
        if name not in self._modules:
            path = self.pkg.file(name)
            if path is None:
                raise ModuleNotFoundError(f"{name!r} is not a module of the {self.pkg.name} package")
            self._modules[name] = Module(name, self.read(path), self.pkg)
        return self._modules[name]

    def with_source(self, module: str, text: str) -> CodeIndex:
        """This index with ``module`` read from ``text`` (every other parsed module shared)."""
        other = CodeIndex(self.read, self.pkg)
        other._modules = {k: v for k, v in self._modules.items() if k != module}
        other._modules[module] = Module(module, text, self.pkg)
        return other

    def has_unit(self, module: str, name: str) -> bool:
        return self.pkg.file(module) is not None and name in self.module(module).units

    # -- references --------------------------------------------------------------------------------

    @staticmethod
    def refs(stmt: ast.stmt) -> tuple:
        """``(chains, imports)`` of a statement (cached on the node: it depends on its text only)."""
        cached = getattr(stmt, "_rdabs_refs", None)
        if cached is None:
            v = _RefVisitor()
            v.visit(stmt)
            cached = stmt._rdabs_refs = (v.chains, v.imports)  # type: ignore[attr-defined]
        return cached

    @staticmethod
    def dump(stmt: ast.stmt) -> str:
        """The statement's syntax tree without positions (cached on the node)."""
        cached = getattr(stmt, "_rdabs_dump", None)
        if cached is None:
            cached = stmt._rdabs_dump = ast.dump(stmt, include_attributes=False)  # type: ignore[attr-defined]
        return cached

    def _follow(self, binding, rest, depth=0):
        if binding is None or binding[0] == "external" or depth > 50:
            return None
        if binding[0] == "module":
            return self._walk_module(binding[1], rest, depth)
        return self._walk_member(binding[1], binding[2], rest, depth)

    def _walk_module(self, mod, rest, depth):
        if not rest:
            return ("module", mod)
        return self._walk_member(mod, rest[0], rest[1:], depth)

    def _walk_member(self, mod, attr, rest, depth):
        if attr in MODULE_ATTRS:
            return None
        info = self.module(mod)
        if attr in info.units:
            return ("unit", mod, attr, tuple(rest))
        if attr in info.bindings:
            return self._follow(info.bindings[attr], rest, depth + 1)
        sub = f"{mod}.{attr}"
        if self.pkg.file(sub) is not None:
            return self._walk_module(sub, rest, depth + 1)
        for s in info.stars:
            t = self._walk_member(s, attr, rest, depth + 1)
            if t is not None and t != ("module", s):
                return t
        if "__getattr__" in info.units:
            return ("unit", mod, "__getattr__", tuple(rest))
        return ("module", mod)  # an attribute the index cannot find: the whole module

    def resolve(self, mod: str, chain: tuple, local: Mapping) -> list:
        """What ``chain`` (``("registry", "kind")``) used in module ``mod`` refers to: a list of
        ``("unit", m, name, rest)`` and ``("module", m)`` (the whole module); empty for a local,
        builtin or outside name. A name both defined and imported at module level (an import in a
        ``try`` block with a fallback) refers to both."""
        name, rest = chain[0], chain[1:]
        if name in local:
            t = self._follow(local[name], rest)
            return [t] if t is not None else []
        info = self.module(mod)
        out = []
        if name in info.units:
            out.append(("unit", mod, name, tuple(rest)))
        if name in info.bindings:
            t = self._follow(info.bindings[name], rest)
            if t is not None:
                out.append(t)
        if not out:
            for s in info.stars:
                t = self._walk_member(s, name, rest, 1)
                if t is not None and t != ("module", s):
                    out.append(t)
                    break
        return out

    def _stmt_targets(self, mod: str, stmt: ast.stmt):
        """``(targets, executed modules)`` of one statement: each resolved chain with its node
        (cached: the statements live as long as this index's modules)."""
        key = id(stmt)
        if key not in self._targets:
            self._targets[key] = self._resolve_stmt(mod, stmt)
        return self._targets[key]

    def _resolve_stmt(self, mod: str, stmt: ast.stmt):
        chains, imports = self.refs(stmt)
        info = self.module(mod)
        local, execs = {}, set()
        for node in imports:
            if isinstance(node, ast.ImportFrom) and node.module == "__future__":
                continue
            binds, ex, stars = info.import_bindings(node)
            local.update({k: v for k, v in binds.items() if v is not None})
            execs |= ex
            execs |= set(stars)
        out = []
        for chain, node in chains:
            out += [(t, node) for t in self.resolve(mod, chain, local)]
        return out, execs

    # -- closure -----------------------------------------------------------------------------------

    def closure(self, roots: Iterable[str], context: Mapping | None = None) -> Closure:
        """The closure of ``roots`` (``"module:name"``) under ``context`` (key -> values selecting
        entries of dispatch tables; module docstring)."""
        context = {k: tuple(sorted({str(x) for x in v})) for k, v in (context or {}).items()}
        roots = sorted(set(roots))
        forced: set = set()
        while True:
            result, misuse = self._closure(roots, context, forced)
            if not misuse - forced:
                return result
            forced |= misuse

    def _closure(self, roots, context, forced):
        """One walk from ``roots``: ``(closure, set())``, or ``(None, tables)`` when some narrowed
        tables are misused or undescribable (then counted whole, ``forced``)."""
        walk = _ClosureWalk(self, roots, context, forced)
        while True:
            walk.drain()
            misuse = _misuses(walk.uses, walk.narrowed)
            if misuse - forced:
                return None, misuse
            bad = walk.select_entries()
            if bad is not None:
                return None, bad
            if not walk.todo and not walk.exec_todo:
                break
        return walk.result(), set()

    def describe_entry(self, tab, key) -> tuple[str, list]:
        """The description text of entry ``key`` of dispatch table ``tab`` and the package code it refers to."""
        mod = importlib.import_module(tab[0])
        table = getattr(mod, tab[1])
        if not isinstance(table, Mapping):
            raise _Undescribable(tab)
        if key not in table:
            raise KeyError(f"{tab[0]}.{tab[1]} has no entry {key!r}; entries: {sorted(table)}")
        refs: list = []
        text = json.dumps(_describe(table[key], refs, self.pkg), sort_keys=True, separators=(",", ":"))
        return text, refs


def _misuses(uses, narrowed) -> set:
    """The narrowed tables some used unit does more with than a lookup."""
    bad = set()
    for tab, node, rest in uses:
        if tab in narrowed and _lookup_key(node, rest) is None:
            bad.add(tab)
    return bad


def _constant_keys(uses, tab) -> set:
    """The constant keys the used units look up in table ``tab``."""
    out = set()
    for t, node, rest in uses:
        if t == tab:
            k = _lookup_key(node, rest)
            if isinstance(k, str) and k != "?":
                out.add(k)
    return out


class _ClosureWalk:
    """One walk of :meth:`CodeIndex.closure`: the units, whole modules, executed modules and
    selected dispatch-table entries reached from the roots so far, and the work left to do."""

    def __init__(self, index: CodeIndex, roots, context, forced):
        self.index, self.context, self.forced = index, context, forced
        self.units: set = set()
        self.whole: set = set()
        self.executed: set = set()
        self.narrowed: dict = {}  # (m, n) -> set of keys
        self.described: dict = {}  # (m, n, key) -> description text
        self.uses: list = []  # (table, node, rest) of every use of a dispatch table
        self.todo: list = []
        self.exec_todo: list = []
        for r in roots:
            mod, _, name = r.partition(":")
            if not index.has_unit(mod, name):
                raise KeyError(f"code root {r!r}: module {mod} defines no {name!r}")
            self.todo.append((mod, name))

    def use_whole(self, m):
        """Count module ``m`` whole: executed, and every unit of it."""
        if m not in self.whole:
            self.whole.add(m)
            self.exec_todo.append(m)
            self.todo.extend((m, n) for n in self.index.module(m).units)

    def add_stmt(self, mod, stmt):
        """Queue what statement ``stmt`` of module ``mod`` refers to and the modules it imports."""
        targets, execs = self.index._stmt_targets(mod, stmt)
        self.exec_todo.extend(execs)
        for t, node in targets:
            if t[0] == "module":
                self.use_whole(t[1])
                continue
            _, m, n, rest = t
            if n in self.index.module(m).keyed:
                self.uses.append(((m, n), node, rest))
            self.todo.append((m, n))

    def execute(self, m):
        """Module ``m`` runs at import: its parents, imports and import-time effects count."""
        if m in self.executed or self.index.pkg.file(m) is None:
            return
        self.executed.add(m)
        info = self.index.module(m)
        self.exec_todo.extend(_parents(m))
        self.exec_todo.extend(info.executes)
        self.exec_todo.extend(info.stars)
        if info.effects:
            self.units.add((m, EFFECTS))
            for stmt in info.effects:
                self.add_stmt(m, stmt)
        for stmt in info.maybe_effects:
            if self.runs_package_code(m, stmt):
                self.todo.extend((m, n) for n in _bound_names(stmt))

    def visit(self, m, n):
        """Unit ``n`` of module ``m``: counted with what it refers to, or, a dispatch table the
        context narrows, by the selected entries only (and what building it calls)."""
        if (m, n) in self.units or (m, n) in self.narrowed:
            return
        info = self.index.module(m)
        self.exec_todo.append(m)
        key = info.keyed.get(n)
        if key is not None and key in self.context and (m, n) not in self.forced:
            self.narrowed[(m, n)] = set(self.context[key])
            # what building the table calls at import counts (the marker, constructors, ...)
            for stmt in info.units[n]:
                self.todo.extend(self.called_units(m, stmt))
            return
        self.units.add((m, n))
        for stmt in info.units[n]:
            self.add_stmt(m, stmt)

    def runs_package_code(self, mod: str, stmt: ast.stmt) -> bool:
        """Whether a module-level statement runs package code at import: a definition with a
        package decorator, or an assignment whose value calls a package function or class."""
        definition = isinstance(stmt, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef))
        tops = stmt.decorator_list if definition else [stmt.value] if stmt.value is not None else []
        for top in tops:
            for node in ast.walk(top):
                if definition:
                    if not isinstance(node, (ast.Name, ast.Attribute)):
                        continue
                    target = node
                elif isinstance(node, ast.Call):
                    target = node.func
                else:
                    continue
                chain, cur = [], target
                while isinstance(cur, ast.Attribute):
                    chain.append(cur.attr)
                    cur = cur.value
                if not isinstance(cur, ast.Name):
                    continue
                if self.index.resolve(mod, (cur.id, *reversed(chain)), {}):
                    return True
        return False

    def called_units(self, mod: str, stmt: ast.stmt) -> list:
        """The package units a statement calls (``f(...)``, ``mod.C(...)``), not those it only names."""
        out = []
        for node in ast.walk(stmt):
            if not isinstance(node, ast.Call):
                continue
            chain, cur = [], node.func
            while isinstance(cur, ast.Attribute):
                chain.append(cur.attr)
                cur = cur.value
            if isinstance(cur, ast.Name):
                out += [(t[1], t[2]) for t in self.index.resolve(mod, (cur.id, *reversed(chain)), {}) if t[0] == "unit"]
        return out

    def drain(self):
        """Execute and visit until nothing is queued."""
        while self.todo or self.exec_todo:
            while self.exec_todo:
                self.execute(self.exec_todo.pop())
            if not self.todo:
                break
            self.visit(*self.todo.pop())

    def select_entries(self) -> set | None:
        """Describe the selected entries of the narrowed tables and queue their package code as
        roots; the table whose entry cannot be described (``{table}``), else None."""
        for tab, keys in self.narrowed.items():
            keys |= _constant_keys(self.uses, tab)
            for k in sorted(keys):
                if (*tab, k) in self.described:
                    continue
                try:
                    text, refs = self.index.describe_entry(tab, k)
                except _Undescribable:
                    return {tab}
                self.described[(*tab, k)] = text
                for rm, rn in refs:
                    if rn == "*":
                        self.use_whole(rm)
                    else:
                        self.todo.append((rm, rn))
        return None

    def result(self) -> Closure:
        """The :class:`Closure` walked, its digest over the units' normalised text and the entries' descriptions."""
        index = self.index
        h = hashlib.sha256(SCHEME.encode() + b"\0")
        for m, n in sorted(self.units):
            h.update(f"{m}:{n}\0".encode())
            stmts = index.module(m).effects if n == EFFECTS else index.module(m).units[n]
            for s in stmts:
                h.update(index.dump(s).encode() + b"\0")
        for m, n, k in sorted(self.described):
            h.update(f"{m}:{n}[{k!r}]\0".encode() + self.described[(m, n, k)].encode() + b"\0")
        tables = {tab: tuple(sorted(keys)) for tab, keys in self.narrowed.items()}
        external = any(_refers_outside(json.loads(t), index.pkg) for t in self.described.values())
        return Closure(
            frozenset(self.units), tables, frozenset(self.whole), frozenset(self.executed), h.hexdigest()[:16], external
        )


def _lookup_key(node, rest):
    """The key of a use of a dispatch table that is a lookup (a constant or ``"?"``), or None
    for any other use. Uses inside a ``raise`` statement (an error message) count as lookups."""
    anc = node
    while anc is not None and not isinstance(anc, ast.stmt):
        anc = _parent(anc)
    if isinstance(anc, ast.Raise):
        return "?"
    parent = _parent(node)
    if not rest:
        if isinstance(parent, ast.Subscript) and parent.value is node:
            s = parent.slice
            return s.value if isinstance(s, ast.Constant) and isinstance(s.value, str) else "?"
        if isinstance(parent, ast.Compare) and node in parent.comparators:
            i = parent.comparators.index(node)
            if isinstance(parent.ops[i], (ast.In, ast.NotIn)):
                return "?"
        return None
    if tuple(rest) == ("get",) and isinstance(parent, ast.Call) and parent.func is node and parent.args:
        a = parent.args[0]
        return a.value if isinstance(a, ast.Constant) and isinstance(a.value, str) else "?"
    return None


def _describe(obj, refs: list, pkg: Package, depth: int = 0):
    """A JSON-able, deterministic description of a dispatch table's entry; the package functions,
    classes and modules it holds are appended to ``refs`` as units (``(module, "*")`` for a whole
    module). Raises :class:`_Undescribable` for anything else."""
    if depth > 20:
        raise _Undescribable(obj)
    d = partial(_describe, refs=refs, pkg=pkg, depth=depth + 1)
    if obj is None or isinstance(obj, (bool, int, str)):
        return [type(obj).__name__, obj]
    if isinstance(obj, float):
        return ["float", repr(obj)]
    if isinstance(obj, (tuple, list)):
        return [type(obj).__name__, [d(x) for x in obj]]
    if isinstance(obj, (set, frozenset)):
        return ["set", sorted((d(x) for x in obj), key=json.dumps)]
    if isinstance(obj, Mapping):
        return ["dict", sorted(([d(k), d(v)] for k, v in obj.items()), key=json.dumps)]
    if isinstance(obj, types.ModuleType):
        if pkg.file(obj.__name__) is not None:
            refs.append((obj.__name__, "*"))
        return ["module", obj.__name__]
    if isinstance(obj, types.MethodType):
        return ["method", d(obj.__func__), d(obj.__self__)]
    if isinstance(obj, partial):
        return ["partial", d(obj.func), d(obj.args), d(obj.keywords)]
    if isinstance(obj, (types.FunctionType, type)):
        return ["code", _code_ref(obj, refs, pkg)]
    if isinstance(obj, (types.BuiltinFunctionType,)):
        return ["builtin", getattr(obj, "__module__", None), obj.__qualname__]
    if is_dataclass(obj):
        return ["dataclass", _code_ref(type(obj), refs, pkg), [[f.name, d(getattr(obj, f.name))] for f in fields(obj)]]
    if isinstance(obj, Path):
        try:
            return ["path", Path(obj).resolve().relative_to(pkg.root).as_posix()]
        except ValueError:
            raise _Undescribable(obj) from None
    cls = type(obj)
    if pkg.file(cls.__module__) is not None and hasattr(obj, "__dict__"):
        return ["object", _code_ref(cls, refs, pkg), d(vars(obj))]
    raise _Undescribable(obj)


def _refers_outside(desc, pkg: Package) -> bool:
    """Whether a parsed :func:`_describe` result names code outside ``pkg`` (a builtin, or a
    function, class, dataclass or object of another module); errs towards True."""
    if not isinstance(desc, list):
        return False
    if len(desc) == 3 and desc[0] == "builtin":
        return True
    if len(desc) >= 2 and desc[0] in ("code", "dataclass", "object") and isinstance(desc[1], str):
        if pkg.file(desc[1].partition(":")[0]) is None:
            return True
    return any(_refers_outside(x, pkg) for x in desc)


def _code_ref(obj, refs: list, pkg: Package) -> str:
    mod, qual = getattr(obj, "__module__", None), obj.__qualname__
    if mod is not None and pkg.file(mod) is not None:
        top = qual.split(".")[0]
        if top.startswith("<"):  # a lambda or comprehension at module level: no unit of its own
            raise _Undescribable(obj)
        refs.append((mod, top))
    return f"{mod}:{qual}"


# ----------------------------------------------------------------------------------------------
# the hashes
# ----------------------------------------------------------------------------------------------

_INDEX = CodeIndex()
_HASHES: dict = {}


def index() -> CodeIndex:
    """The index of the installed package's files (parsed once per process)."""
    return _INDEX


@contextmanager
def using(other: CodeIndex):
    """Compute every hash of this module against ``other`` (another reading of the sources, e.g.
    with an edit applied) inside the ``with`` block."""
    global _INDEX, _HASHES
    saved = _INDEX, _HASHES
    _INDEX, _HASHES = other, {}
    try:
        yield other
    finally:
        _INDEX, _HASHES = saved


def _frozen(context: Mapping | None) -> tuple:
    return tuple(sorted((k, tuple(sorted({str(x) for x in v}))) for k, v in (context or {}).items()))


def code_hash(roots: Iterable[str], context: Mapping | None = None) -> str:
    """The code hash of ``roots`` under ``context`` (:meth:`CodeIndex.closure`), cached in the
    process and, for the installed package's own reading, looked up in the stored hashes of
    :data:`CACHE_ENV` first (:func:`save_code_hashes`; docs/pipeline.md#code-hash-store)."""
    key = (tuple(sorted(set(roots))), _frozen(context))
    if key not in _HASHES:
        stored = _stored().get(_key_text(key)) if _INDEX is _PACKAGE_INDEX else None
        if stored is not None:
            _HASHES[key] = stored
        else:
            closure = _INDEX.closure(key[0], dict(key[1]))
            _HASHES[key] = closure.digest
            if _INDEX is _PACKAGE_INDEX and not closure.external:
                _STORABLE.add(key)
    return _HASHES[key]


# ----------------------------------------------------------------------------------------------
# stored hashes: a job looks up the hash its Snakemake process computed for the same code
# ----------------------------------------------------------------------------------------------

CACHE_ENV = "RDABS_CODE_HASH_CACHE"
"""Environment variable naming a folder of stored code hashes (docs/pipeline.md#code-hash-store):
the workflow sets it to ``.snakemake/rdabs/code-hashes`` of its working directory, so that every job
it starts looks up the hash that the Snakemake process computed for the job's params instead of
parsing the package again. Unset (a Python session, ``python -m rdabs``): every hash is computed."""

_PACKAGE_INDEX = _INDEX
_STORABLE: set = set()  # keys of _HASHES computed here on the package's files, with no outside reference
_LOADED: dict = {}  # folder -> (package digest when this process first looked, the table stored for it)


def package_digest(package: Package = RDABS) -> str:
    """What every stored hash of ``package`` is valid for (docs/pipeline.md#code-hash-store): the
    SHA-256 of :data:`SCHEME`, the Python version (the syntax trees' text depends on it), the
    interpreter and the modification times of its site-packages folders (any install or removal
    changes them), and the path and bytes of every ``.py`` file of the package, in sorted order."""
    h = hashlib.sha256(f"{SCHEME}\0{sys.version}\0{os.path.realpath(sys.executable)}\0".encode())
    for key in ("purelib", "platlib"):
        folder = sysconfig.get_paths().get(key)
        try:
            h.update(f"{folder}:{os.stat(folder).st_mtime_ns}\0".encode())
        except (OSError, TypeError):
            h.update(f"{folder}:-\0".encode())
    for f in sorted(package.root.rglob("*.py")):
        h.update(f.relative_to(package.root).as_posix().encode() + b"\0" + f.read_bytes() + b"\0")
    return h.hexdigest()


def _key_text(key) -> str:
    return json.dumps([list(key[0]), [[k, list(v)] for k, v in key[1]]], separators=(",", ":"))


def _cache_folder() -> Path | None:
    folder = os.environ.get(CACHE_ENV)
    return Path(folder) if folder else None


def _read_table(folder: Path, digest: str) -> dict:
    """The hashes stored in ``<folder>/<digest>.json`` (empty if none, unreadable or of another digest)."""
    try:
        table = json.loads((folder / f"{digest}.json").read_text())
    except (OSError, ValueError):
        return {}
    hashes = table.get("hashes") if isinstance(table, dict) and table.get("package") == digest else None
    return hashes if isinstance(hashes, dict) else {}


def _loaded(folder: Path) -> tuple[str, dict]:
    """``(digest, table)`` of ``folder`` for this process: the package digest taken the first time it
    looks (before the hashes it computes are parsed) and the table then stored for it."""
    if folder not in _LOADED:
        digest = package_digest()
        _LOADED[folder] = (digest, _read_table(folder, digest))
    return _LOADED[folder]


def _stored() -> dict:
    """The stored table for the package's files (empty if none, unreadable or not enabled)."""
    folder = _cache_folder()
    return {} if folder is None else _loaded(folder)[1]


def save_code_hashes(folder=None) -> Path | None:
    """Store every hash this process computed on the installed package's files whose closure refers
    to nothing outside the package (:attr:`Closure.external`), merged with those already stored for
    the same :func:`package_digest`, in ``<folder>/<digest>.json`` (written to a temporary file and
    renamed; stored tables of other digests are removed). The digest is the one this process took
    when it first looked in ``folder``, before it parsed a module, so a package file edited while it
    ran leaves the jobs computing their own hashes. ``folder`` defaults to :data:`CACHE_ENV`;
    returns the file written, or None (no folder, nothing to store, or a folder that cannot be
    written: then a note goes to stderr and nothing else changes)."""
    folder = Path(folder) if folder is not None else _cache_folder()
    if folder is None or not _STORABLE or _INDEX is not _PACKAGE_INDEX:
        return None
    digest = _loaded(folder)[0]
    path = folder / f"{digest}.json"
    hashes = {**_read_table(folder, digest), **{_key_text(k): _HASHES[k] for k in _STORABLE if k in _HASHES}}
    tmp = folder / f".{digest}.{os.getpid()}.tmp"
    try:
        folder.mkdir(parents=True, exist_ok=True)
        tmp.write_text(json.dumps({"package": digest, "scheme": SCHEME, "hashes": hashes}, sort_keys=True, indent=0))
        os.replace(tmp, path)
        for other in folder.glob("*.json"):
            if other != path:
                other.unlink(missing_ok=True)
    except OSError as e:  # a folder that cannot be written: every job computes its hash, as without one
        with suppress(OSError):
            tmp.unlink(missing_ok=True)
        sys.stderr.write(f"note: the code hashes could not be stored in {folder} ({e}); every job computes its own\n")
        return None
    return path


def _stage(stage: str):
    from rdabs.stage_table import stage as registered

    return registered(stage)


def runner_function(stage: str, script: str) -> str:
    """The runner function a workflow script of ``stage`` calls: the one of the stage's
    ``functions`` named like the script, else ``run`` (``PipelineStage.functions``)."""
    st = _stage(stage)
    if script in st.functions:
        return script
    if "run" in st.functions:
        return "run"
    raise KeyError(f"stage {stage!r} has no runner function for script {script!r}; functions: {list(st.functions)}")


def stage_roots(stage: str, function: str = "run") -> tuple[str, ...]:
    """The roots of a job of ``stage`` calling runner ``function``: the function and the entry points."""
    return (f"{_stage(stage).runner}:{function}", *ENTRY_POINTS)


def stage_context(stage: str, params: Mapping | None) -> dict:
    """The dispatch context a job of ``stage`` takes from its params (``PipelineStage.context``:
    context key -> param key; only string values select)."""
    out = {}
    for key, param in _stage(stage).context.items():
        v = (params or {}).get(param)
        if isinstance(v, str):
            out[key] = [v]
    return out


def source_hash(stage: str, params: Mapping | None = None, *, function: str = "run", context=None) -> str:
    """The code hash of a job of ``stage`` (what its artifact records as ``source_hash`` and its
    recipe includes): :func:`code_hash` of :func:`stage_roots` under the context from ``params``
    (:func:`stage_context`) and ``context`` (the plan's, e.g. the domain kinds an aggregate covers)."""
    ctx = {**stage_context(stage, params), **(context or {})}
    return code_hash(stage_roots(stage, function), ctx)


__all__ = [
    "CACHE_ENV",
    "ENTRY_POINTS",
    "EFFECTS",
    "PACKAGE",
    "PACKAGE_DIR",
    "Package",
    "RDABS",
    "SCHEME",
    "Closure",
    "CodeIndex",
    "all_modules",
    "code_hash",
    "index",
    "keyed_by",
    "module_file",
    "module_name",
    "package_digest",
    "runner_function",
    "save_code_hashes",
    "source_hash",
    "stage_context",
    "stage_roots",
    "using",
]
