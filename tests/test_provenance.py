"""Code hashes: each stage's hash covers exactly the import closure of its runner.

The closure is computed from the source with `ast` (rdabs.provenance); here it is checked against
an independent reading of the compiled bytecode (`modulefinder`, which follows imports inside
functions too), and every module is "touched" in turn to check that exactly the stages reaching
it change their hash.
"""

from modulefinder import ModuleFinder

import pytest

from rdabs.provenance import PACKAGE_DIR, hash_files, import_closure, module_file, source_hash, stage_modules
from rdabs.stages.registry import STAGES

SRC = PACKAGE_DIR.parent


def all_modules() -> list[str]:
    out = []
    for f in sorted(PACKAGE_DIR.rglob("*.py")):
        rel = f.relative_to(SRC).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out.append(".".join(parts))
    return out


class _Finder(ModuleFinder):
    """modulefinder, except that a relative import is not skipped because an absolute import of the
    same name failed before (``from .io import ...`` in rdabs.figures after a module's ``import io``:
    with only the package on the path, the standard library's ``io`` is "bad", and modulefinder's
    ``_safe_import_hook`` skips every later import named ``io``)."""

    def _safe_import_hook(self, name, caller, fromlist, level=-1):
        if level > 0 and name in self.badmodules:
            bad = self.badmodules.pop(name)
            try:
                super()._safe_import_hook(name, caller, fromlist, level)
            finally:
                self.badmodules.setdefault(name, {}).update(bad)
            return
        super()._safe_import_hook(name, caller, fromlist, level)


def bytecode_closure(module: str) -> set[str]:
    """Package modules reachable from ``module`` according to modulefinder (bytecode scan)."""
    mf = _Finder(path=[str(SRC)])  # only the package is searchable: third-party imports are skipped
    mf.import_hook(module, fromlist=["*"])
    return {m for m in mf.modules if m == "rdabs" or m.startswith("rdabs.")}


@pytest.mark.parametrize("stage", list(STAGES))
def test_closure_equals_an_independent_bytecode_scan(stage):
    assert set(stage_modules(stage)) == bytecode_closure(STAGES[stage].runner)


def test_every_module_file_is_found_and_the_closure_contains_its_packages():
    mods = all_modules()
    assert all(module_file(m) is not None for m in mods)
    c = import_closure("rdabs.stages.metric")
    assert {"rdabs", "rdabs.stages", "rdabs.metric", "rdabs.metric.wasserstein"} <= set(c)


def test_touching_a_module_changes_exactly_the_stages_that_reach_it():
    reach = {s: bytecode_closure(STAGES[s].runner) for s in STAGES}
    base = {s: source_hash(s) for s in STAGES}
    for mod in all_modules():
        touched = module_file(mod)
        changed = set()
        for s in STAGES:
            files = [module_file(m) for m in stage_modules(s)]
            h = hash_files(files, read=lambda p, t=touched: p.read_bytes() + (b"#" if p == t else b""))
            if h != base[s]:
                changed.add(s)
        expected = {s for s in STAGES if mod in reach[s]}
        assert changed == expected, mod


def test_lazy_imports_inside_functions_count(tmp_path):
    # rdabs.domains.build imports the builders inside the function body
    assert "rdabs.domains.taxi" in import_closure("rdabs.stages.mdp")


def test_unknown_stage_and_module_are_named():
    with pytest.raises(KeyError, match="unknown stage 'nope'"):
        source_hash("nope")
    with pytest.raises(ModuleNotFoundError, match="numpy"):
        import_closure("numpy")
