"""Code hashes (rdabs.provenance): the closure rule on a small package written here, whose closures
are worked out by hand, and on the real package (every workflow script's calls are a job's roots;
comments and docstrings never count). The rerun cases on the default config and the traced calls of
the quick config's jobs are in tests/test_provenance_jobs.py."""

from __future__ import annotations

import ast
import sys
import textwrap
from pathlib import Path

import pytest
from source_edits import edit_comments_and_docstrings, one_statement_more

from rdabs.provenance import (
    EFFECTS,
    ENTRY_POINTS,
    CodeIndex,
    Package,
    all_modules,
    code_hash,
    module_file,
    module_name,
    runner_function,
    source_hash,
    stage_context,
    stage_roots,
)
from rdabs.stages.registry import STAGES

ROOT = Path(__file__).resolve().parents[1]

TOY = {
    "__init__.py": '''
        """A package."""
        from toypkg.b import helper as helper
    ''',
    "a.py": '''
        """Module docstring."""

        from __future__ import annotations

        import toypkg.d as d
        from toypkg import b
        from toypkg.b import used
        from toypkg.c import KEYED, TABLE


        def root():
            """Function docstring."""
            return used() + b.other() + TABLE["x"]() + d.D().m()  # a comment


        def lookup(k):
            return KEYED[k]()


        def iterate():
            return list(KEYED)


        def in_error(k):
            if k not in KEYED:
                raise KeyError(f"unknown {k}: {sorted(KEYED)}")
            return KEYED.get(k)()


        def constant():
            return KEYED["two"]()


        def module_as_value(name):
            return getattr(b, name)


        def annotated(x: b.Unused) -> b.Unused2:
            y: b.Unused = x
            return y


        def local_import():
            from toypkg import e

            return e.f()


        def via_package():
            import toypkg

            return toypkg.helper()


        def unrelated():
            return b.unused_fn()
    ''',
    "b.py": """
        def used():
            return _private()


        def _private():
            return 1


        def other():
            return 2


        def unused_fn():
            return 3


        def helper():
            return 4


        class Unused:
            pass


        class Unused2:
            pass


        x = 1
    """,
    "c.py": '''
        from rdabs.provenance import keyed_by


        def f1():
            return 1


        def f2():
            return 2


        def g():
            return 3


        TABLE = {"x": f1, "y": f2}
        """A plain table: every value counts."""

        KEYED = keyed_by("k", {"one": f1, "two": g, "three": lambda: 4})
    ''',
    "d.py": """
        class Base:
            def m(self):
                return base_helper()


        def base_helper():
            return 5


        class D(Base):
            pass
    """,
    "e.py": """
        import toypkg.side


        def f():
            return 1
    """,
    "side.py": """
        REGISTRY = []
        REGISTRY.append(_made())


        def _made():
            return 6


        def untouched():
            return 7
    """,
}


@pytest.fixture
def toy(tmp_path, monkeypatch):
    """The package above, importable (dispatch tables are described from the imported module)."""
    pkg = tmp_path / "toypkg"
    pkg.mkdir()
    for name, text in TOY.items():
        (pkg / name).write_text(textwrap.dedent(text).lstrip())
    monkeypatch.syspath_prepend(str(tmp_path))
    yield Package("toypkg", pkg)
    for m in [m for m in sys.modules if m == "toypkg" or m.startswith("toypkg.")]:
        del sys.modules[m]


def closure(pkg, root, context=None, read=None):
    return CodeIndex(read=read, package=pkg).closure([f"toypkg.a:{root}"], context)


def names(c) -> set[str]:
    return {f"{m.removeprefix('toypkg.')}.{n}" for m, n in c.units}


def test_function_level_references_through_imports_classes_and_tables(toy):
    c = closure(toy, "root")
    assert names(c) == {
        "a.root",
        "b.used",
        "b._private",  # used by a used function
        "b.other",  # through the module alias b
        "c.TABLE",  # a plain table with every value in it
        "c.f1",
        "c.f2",
        "d.D",  # `import toypkg.d as d`; a class counts whole, with its bases
        "d.Base",
        "d.base_helper",
    }
    assert not c.whole and not c.tables
    assert {"toypkg", "toypkg.a", "toypkg.b", "toypkg.c", "toypkg.d"} <= c.executed


def test_a_dispatch_table_counts_the_entries_the_context_selects(toy):
    assert names(closure(toy, "lookup", {"k": ["one"]})) == {"a.lookup", "c.f1"}
    assert closure(toy, "lookup", {"k": ["one"]}).tables == {("toypkg.c", "KEYED"): ("one",)}
    # without the key in the context, or for another key, the table counts whole / that entry
    assert names(closure(toy, "lookup")) == {"a.lookup", "c.KEYED", "c.f1", "c.g"}
    assert names(closure(toy, "lookup", {"k": ["two"]})) == {"a.lookup", "c.g"}
    # a lambda has no unit of its own: the table counts whole
    assert names(closure(toy, "lookup", {"k": ["three"]})) == {"a.lookup", "c.KEYED", "c.f1", "c.g"}
    # a key the table does not have is an error, not a silent miss
    with pytest.raises(KeyError, match="no entry 'nope'"):
        closure(toy, "lookup", {"k": ["nope"]})


def test_a_dispatch_table_used_otherwise_than_by_lookup_counts_whole(toy):
    assert names(closure(toy, "iterate", {"k": ["one"]})) == {"a.iterate", "c.KEYED", "c.f1", "c.g"}
    # membership, .get and an error message in a raise are lookups
    assert names(closure(toy, "in_error", {"k": ["one"]})) == {"a.in_error", "c.f1"}
    # a constant key is added to the selection
    c = closure(toy, "constant", {"k": ["one"]})
    assert names(c) == {"a.constant", "c.f1", "c.g"} and c.tables == {("toypkg.c", "KEYED"): ("one", "two")}


def test_a_module_used_as_a_value_counts_whole(toy):
    c = closure(toy, "module_as_value")
    assert c.whole == {"toypkg.b"}
    assert {"b.used", "b.unused_fn", "b.Unused", "b.x"} <= names(c)


def test_annotations_use_nothing(toy):
    assert names(closure(toy, "annotated")) == {"a.annotated"}


def test_imports_inside_a_function_and_import_time_effects(toy):
    c = closure(toy, "local_import")
    # e imports side, whose top level appends to REGISTRY: that statement and what it uses count
    assert names(c) == {"a.local_import", "e.f", f"side.{EFFECTS}", "side.REGISTRY", "side._made"}
    # a re-export in a package __init__ is followed to its definition
    assert names(closure(toy, "via_package")) == {"a.via_package", "b.helper"}


def test_comments_docstrings_and_blank_lines_never_count(toy):
    for root in ("root", "lookup", "local_import"):
        base = closure(toy, root, {"k": ["one"]}).digest
        edited = closure(toy, root, {"k": ["one"]}, read=lambda p: edit_comments_and_docstrings(p.read_text()))
        assert edited.digest == base, root


def test_a_change_counts_exactly_where_it_is_used(toy):
    def with_change(file, name):
        target = toy.root / file
        return lambda p: one_statement_more(p.read_text(), name) if p == target else p.read_text()

    base = closure(toy, "root").digest
    assert closure(toy, "root", read=with_change("b.py", "_private")).digest != base
    assert closure(toy, "root", read=with_change("d.py", "base_helper")).digest != base
    assert closure(toy, "root", read=with_change("b.py", "unused_fn")).digest == base
    assert closure(toy, "root", read=with_change("c.py", "g")).digest == base
    one = closure(toy, "lookup", {"k": ["one"]}).digest
    assert closure(toy, "lookup", {"k": ["one"]}, read=with_change("c.py", "g")).digest == one
    assert closure(toy, "lookup", {"k": ["one"]}, read=with_change("c.py", "f1")).digest != one


def test_a_dispatch_entry_counts_with_its_data(toy, monkeypatch):
    """The selected entry's value enters the hash (described from the imported table)."""
    base = closure(toy, "lookup", {"k": ["one"]}).digest
    import toypkg.c

    monkeypatch.setitem(toypkg.c.KEYED, "one", toypkg.c.f2)
    assert closure(toy, "lookup", {"k": ["one"]}).digest != base


# ----------------------------------------------------------------------------------------------
# the real package
# ----------------------------------------------------------------------------------------------


def test_every_module_is_found_and_parsed():
    mods = all_modules()
    assert "rdabs.provenance" in mods and "rdabs.domains.registry" in mods
    for m in mods:
        assert module_name(module_file(m)) == m
        CodeIndex().module(m)


def _script_calls(path: Path) -> set[str]:
    """``module:function`` of every package function a workflow script imports."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("rdabs"):
            out |= {f"{node.module}:{a.name}" for a in node.names}
    return out


RUNNER_STAGE = {st.runner: name for name, st in STAGES.items()}


@pytest.mark.parametrize("script", sorted(p.stem for p in (ROOT / "workflow" / "scripts").glob("*.py")))
def test_every_workflow_script_calls_only_the_roots_of_its_jobs(script):
    """The roots a job's code hash starts from are what its script calls: the stage's runner function
    (:func:`rdabs.provenance.runner_function`) and the entry points."""
    calls = _script_calls(ROOT / "workflow" / "scripts" / f"{script}.py")
    runners = {c for c in calls if c.split(":")[0] in RUNNER_STAGE}
    assert len(runners) == 1, calls
    runner = runners.pop()
    stage = RUNNER_STAGE[runner.split(":")[0]]
    assert runner_function(stage, script) == runner.split(":")[1]
    assert calls - {runner} <= set(ENTRY_POINTS)
    assert set(stage_roots(stage, runner_function(stage, script))) == {runner, *ENTRY_POINTS}


def test_an_mdp_job_counts_its_own_kind_and_a_metric_job_its_own_wasserstein_path():
    from rdabs.provenance import index

    taxi = index().closure(stage_roots("mdp"), stage_context("mdp", {"kind": "taxi"}))
    mods = {m for m, _ in taxi.units}
    assert "rdabs.domains.taxi" in mods
    assert not mods & {"rdabs.domains.doorkey", "rdabs.domains.from_prism", "rdabs.domains.sysadmin"}
    det = index().closure(stage_roots("metric"), stage_context("metric", {"wasserstein": "deterministic"}))
    ot = index().closure(stage_roots("metric"), stage_context("metric", {"wasserstein": "exact_ot"}))
    assert "rdabs.metric.transport" in {m for m, _ in ot.units}
    assert not {"rdabs.metric.transport", "rdabs.metric.four_rooms"} & {m for m, _ in det.units}
    for st in ("metric", "rd", "plan", "baselines"):  # no stage after the MDP reaches a builder
        c = index().closure(stage_roots(st), {})
        assert not any(m.startswith("rdabs.domains.") for m, _ in c.units), st


def test_source_hash_is_the_code_hash_of_the_stage_roots_under_the_params_context():
    params = {"kind": "taxi", "build": {"gamma": 0.95}}
    assert source_hash("mdp", params) == code_hash(stage_roots("mdp"), {"domain_kind": ["taxi"]})
    assert source_hash("mdp", params) != source_hash("mdp", {"kind": "doorkey"})
    assert source_hash("rd", {"beta": 1.0}) == source_hash("rd", {"beta": 2.0}) == code_hash(stage_roots("rd"))


def test_unknown_stage_and_root_are_named():
    with pytest.raises(KeyError, match="unknown stage 'nope'"):
        source_hash("nope")
    with pytest.raises(KeyError, match="defines no 'nope'"):
        code_hash(["rdabs.stages.mdp:nope"])
    with pytest.raises(ModuleNotFoundError, match="numpy"):
        CodeIndex().module("numpy")


# ----------------------------------------------------------------------------------------------
# stored hashes (docs/pipeline.md#code-hash-store)
# ----------------------------------------------------------------------------------------------


@pytest.fixture
def store(tmp_path, monkeypatch):
    """A fresh process's view of the stored hashes: empty caches and the store folder in the environment."""
    import rdabs.provenance as prov

    folder = tmp_path / "code-hashes"
    monkeypatch.setenv(prov.CACHE_ENV, str(folder))
    _fresh_process(prov, monkeypatch)
    return folder


def _fresh_process(prov, monkeypatch):
    """Forget what this process computed and read (as a job started after the Snakemake process)."""
    monkeypatch.setattr(prov, "_HASHES", {})
    monkeypatch.setattr(prov, "_LOADED", {})
    monkeypatch.setattr(prov, "_STORABLE", set())


def test_a_job_looks_up_the_hash_the_snakemake_process_stored(store, monkeypatch):
    import rdabs.provenance as prov

    params = {"kind": "taxi"}
    computed = {st: source_hash(st, params) for st in ("mdp", "rd", "plan")}
    path = prov.save_code_hashes()
    assert path == store / f"{prov.package_digest()}.json" and path.is_file()
    _fresh_process(prov, monkeypatch)

    def no_parsing(*a, **k):
        raise AssertionError("a stored hash was computed again")

    monkeypatch.setattr(prov.CodeIndex, "closure", no_parsing)
    assert {st: source_hash(st, params) for st in ("mdp", "rd", "plan")} == computed
    with pytest.raises(AssertionError, match="computed again"):  # a key nobody stored is computed
        source_hash("mdp", {"kind": "doorkey"})


def test_a_store_for_other_package_files_or_a_damaged_one_is_not_used(store, monkeypatch):
    import rdabs.provenance as prov

    want = source_hash("rd")
    prov.save_code_hashes()
    path = next(store.glob("*.json"))
    _fresh_process(prov, monkeypatch)
    table = path.read_text().replace(want, "0" * 16)
    path.write_text(table)  # a wrong hash under the current digest is returned: the digest is what guards
    assert source_hash("rd") == "0" * 16
    for damaged in ("{not json", '{"package": "other", "hashes": {}}', "[]"):
        _fresh_process(prov, monkeypatch)
        path.write_text(damaged)
        assert source_hash("rd") == want
    _fresh_process(prov, monkeypatch)
    path.write_text(table)
    monkeypatch.setattr(prov, "package_digest", lambda package=prov.RDABS: "f" * 64)  # other package files
    assert source_hash("rd") == want


def test_the_package_digest_follows_every_byte_of_every_module(toy):
    from rdabs.provenance import package_digest

    before = package_digest(toy)
    assert package_digest(toy) == before
    f = toy.root / "e.py"
    text = f.read_text()
    f.write_text(text + "# a comment\n")  # no code hash changes, but the store is not trusted across it
    assert package_digest(toy) != before
    f.write_text(text)
    assert package_digest(toy) == before
    (toy.root / "new.py").write_text("X = 1\n")
    assert package_digest(toy) != before


def test_a_closure_whose_table_entry_names_outside_code_is_never_stored(toy, store, monkeypatch):
    import math

    import rdabs.provenance as prov

    assert not closure(toy, "lookup", {"k": ["one"]}).external
    import toypkg.c

    monkeypatch.setitem(toypkg.c.KEYED, "one", math.sqrt)
    assert closure(toy, "lookup", {"k": ["one"]}).external
    monkeypatch.setitem(toypkg.c.KEYED, "one", Path)
    assert closure(toy, "lookup", {"k": ["one"]}).external
    assert prov._refers_outside(["dict", [[["str", "code"], ["str", "builtin"]]]], toy) is False
    # the package's own jobs: their tables hold package code only, so every stage's hash is stored
    for st in ("mdp", "metric", "rd", "plan", "baselines"):
        source_hash(st, {"kind": "taxi", "wasserstein": "exact_ot"})
    assert prov._STORABLE and all(k in prov._HASHES for k in prov._STORABLE)
    assert len(prov._STORABLE) == 5


def test_a_folder_that_cannot_be_written_stores_nothing_and_fails_nothing(store, capsys):
    import rdabs.provenance as prov

    store.parent.mkdir(parents=True, exist_ok=True)
    store.write_text("a file where the folder should be")
    want = source_hash("rd")
    assert prov.save_code_hashes() is None
    assert "could not be stored" in capsys.readouterr().err
    assert source_hash("rd") == want and store.read_text() == "a file where the folder should be"


def test_the_hashes_are_stored_under_the_digest_taken_before_parsing(store, monkeypatch):
    """A package file edited while the Snakemake process runs (after its first look, before onstart):
    the hashes go under the digest of the files as they were first seen, so a job that sees the
    edited files finds none and computes its own."""
    import rdabs.provenance as prov

    first = prov.package_digest()
    source_hash("rd")
    monkeypatch.setattr(prov, "package_digest", lambda package=prov.RDABS: "e" * 64)  # the edit
    assert prov.save_code_hashes() == store / f"{first}.json"
    _fresh_process(prov, monkeypatch)
    assert prov._stored() == {}  # the edited files' digest has no table
