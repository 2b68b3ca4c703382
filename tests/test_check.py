"""`python -m rdabs check` (rdabs.check) on a small tree written by the stage runners themselves from
the plan (SysAdmin N = 2: MDP, metric, one fit), with each kind of fault planted by hand."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest
from runner_tree import DOMAIN, make, quick_config

from rdabs.check import fix, location_problems, main, scan
from rdabs.pipeline import Plan
from rdabs.store import read_artifact, write_artifact

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def tree(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    plan = Plan(quick_config())
    arts = plan.artifacts("paper", DOMAIN)
    made = [arts[("mdp", ())], arts[("quotient", ())], arts[("metric", ())]]
    made.append(plan.artifact("paper", "rd", DOMAIN, family="fixed", beta=0))
    for a in made:
        make(plan, a)
    exact_metric = plan.artifact("exact", "metric", DOMAIN)
    make(plan, exact_metric)
    for name in ("mdp", "quotient"):  # exact's MDP and quotient are paper's
        link = Path(plan.artifact("exact", name, DOMAIN).path)
        link.parent.mkdir(parents=True, exist_ok=True)
        os.symlink(f"../../paper/sysadmin_n2/{name}.h5", link)
    return plan


def test_a_tree_the_runners_wrote_is_clean(tree):
    assert scan("results", tree) == []
    out = []
    assert main("results", [ROOT / "config.yaml", ROOT / "config.quick.yaml"], False, out=out.append) == 0
    assert out == [
        "results: every artifact is where it belongs, intact and current "
        "(0 corrupt, 0 misplaced, 0 modified, 0 stale, 0 orphaned, 0 foreign)"
    ]
    # under another config (the default ladders and iteration caps) the same tree is out of date
    out.clear()
    assert main("results", [ROOT / "config.yaml"], False, out=out.append) == 1
    assert "results/paper/sysadmin_n2/rd/fixed/beta=0.h5: recipe" in "\n".join(out)


def _kinds(plan):
    return {(f.kind, f.path) for f in scan("results", plan)}


def test_each_fault_is_reported_once_and_fix_removes_exactly_those(tree):
    r = Path("results")
    fit = r / "paper/sysadmin_n2/rd/fixed/beta=0.h5"
    # misplaced: exact's metric over paper's (recorded id and variant differ)
    shutil.copy(r / "exact/sysadmin_n2/metric.h5", r / "paper/sysadmin_n2/metric.h5")
    # corrupt: a flipped byte in the middle of the fit
    raw = bytearray(fit.read_bytes())
    raw[len(raw) // 2] ^= 0xFF
    fit.write_bytes(bytes(raw))
    # orphaned: a fit no ladder has, and a temporary file
    shutil.copy(r / "exact/sysadmin_n2/metric.h5", r / "paper/sysadmin_n2/rd/fixed/beta=1.5.h5")
    (r / "paper/sysadmin_n2/.mdp.h5.tmp77").write_bytes(b"x")
    # an alias replaced by a file
    link = r / "exact/sysadmin_n2/mdp.h5"
    link.unlink()
    shutil.copy(r / "paper/sysadmin_n2/mdp.h5", link)
    found = _kinds(tree)
    assert found == {
        ("misplaced", "results/paper/sysadmin_n2/metric.h5"),
        ("corrupt", "results/paper/sysadmin_n2/rd/fixed/beta=0.h5"),
        ("orphaned", "results/paper/sysadmin_n2/rd/fixed/beta=1.5.h5"),
        ("orphaned", "results/paper/sysadmin_n2/.mdp.h5.tmp77"),
        ("misplaced", "results/exact/sysadmin_n2/mdp.h5"),
    }
    findings = scan("results", tree)
    assert fix(findings) == 5
    left = sorted(p.relative_to(r).as_posix() for p in r.rglob("*") if p.is_file() or p.is_symlink())
    assert left == [
        "exact/sysadmin_n2/metric.h5",
        "exact/sysadmin_n2/quotient.h5",
        "paper/sysadmin_n2/mdp.h5",
        "paper/sysadmin_n2/quotient.h5",
    ]


def _rewrite(path: Path, **datasets):
    """Rewrite the artifact at ``path`` with some datasets replaced, keeping its id, recipe and every
    attribute, and a content hash recomputed for the new bytes (what a tamperer can do: it is unkeyed)."""
    art = read_artifact(path)
    a = art.attrs
    skip = {"stage", "variant", "domain", "artifact_id", "schema_version", "params_json", "params_hash"}
    skip |= {"package_version", "source_hash", "recipe", "inputs_json", "content_sha256"}
    before = {k: a[k] for k in ("inputs_json",)}
    root = Path("results")
    inputs = {
        role: ([str(root / x["artifact"]) for x in rec] if isinstance(rec, list) else str(root / rec["artifact"]))
        for role, rec in art.inputs.items()
    }
    write_artifact(
        path,
        stage=a["stage"],
        variant=a["variant"],
        domain=a["domain"],
        params=art.params,
        datasets={**art.datasets, **datasets},
        attrs={k: v for k, v in a.items() if k not in skip},
        inputs=inputs,
        source_hash=a["source_hash"],
        results_root=root,
        recipe=a["recipe"],
    )
    after = read_artifact(path)
    assert after.attrs["inputs_json"] == before["inputs_json"] and after.recipe == a["recipe"]


def test_modified_and_outdated(tree):
    r = Path("results")
    # the MDP's bytes change (same id and recipe): it was modified; its readers are stale
    mdp = read_artifact(r / "paper/sysadmin_n2/mdp.h5")
    _rewrite(r / "paper/sysadmin_n2/mdp.h5", R=mdp["R"] + 1e-3)
    found = _kinds(tree)
    assert found == {
        ("modified", "results/paper/sysadmin_n2/mdp.h5"),
        ("stale", "results/paper/sysadmin_n2/quotient.h5"),
        ("stale", "results/paper/sysadmin_n2/metric.h5"),
        ("stale", "results/paper/sysadmin_n2/rd/fixed/beta=0.h5"),
        ("stale", "results/exact/sysadmin_n2/metric.h5"),
    }
    # a config change: every artifact it reaches has another recipe than the one recorded
    cfg = quick_config()
    cfg["defaults"]["domains"]["sysadmin"]["rd"]["max_outer"] = 31
    changed = {(k, p) for k, p in _kinds(Plan(cfg)) if k == "misplaced"}
    assert changed == {("misplaced", "results/paper/sysadmin_n2/rd/fixed/beta=0.h5")}


def test_location_problems_name_what_contradicts_the_path(tree):
    r = Path("results")
    fit = r / "paper/sysadmin_n2/rd/fixed/beta=0.h5"
    wrong = r / "paper/sysadmin_n2/rd/fixed/beta=2.h5"
    shutil.copy(fit, wrong)
    problems = location_problems(wrong, read_artifact(wrong).attrs, r)
    assert problems == [
        "records id paper/sysadmin_n2/rd/fixed/beta=0.h5 but sits at paper/sysadmin_n2/rd/fixed/beta=2.h5",
        "records beta = 0.0, the path says beta=2",
    ]
    assert location_problems(fit, read_artifact(fit).attrs, r) == []
    # through an alias the owner's file is checked where it really is
    link = r / "exact/sysadmin_n2/mdp.h5"
    assert location_problems(link, read_artifact(link).attrs, r) == []


def test_a_tampered_artifact_is_reported_and_rebuilt_then_its_readers_from_it(tree):
    """The metric's d multiplied by 3 and its content hash recomputed: the metric itself is what is
    reported (its readers recorded another sha256 for it while its recipe is the same); --fix removes
    it and its readers, and rebuilding them gives the untampered bytes."""
    r = Path("results")
    metric = r / "paper/sysadmin_n2/metric.h5"
    fit = r / "paper/sysadmin_n2/rd/fixed/beta=0.h5"
    clean = {p: p.read_bytes() for p in (metric, fit)}
    _rewrite(metric, d=read_artifact(metric)["d"] * 3)
    findings = scan("results", tree)
    assert {(f.kind, f.path) for f in findings} == {
        ("modified", str(metric)),
        ("stale", str(fit)),
    }
    assert "recipe is the same: changed outside the pipeline" in findings[0].reason
    assert fix(findings) == 2 and not metric.exists() and not fit.exists()
    for a in (tree.artifact("paper", "metric", DOMAIN), tree.artifact("paper", "rd", DOMAIN, family="fixed", beta=0)):
        make(tree, a)
    assert {p: p.read_bytes() for p in (metric, fit)} == clean
    assert scan("results", tree) == []


def test_a_dangling_alias_is_reported_and_removed(tree):
    r = Path("results")
    (r / "exact/sysadmin_n2/mdp.h5").unlink()
    os.symlink("../../paper/sysadmin_n2/nothing.h5", r / "exact/sysadmin_n2/mdp.h5")
    assert _kinds(tree) == {("misplaced", "results/exact/sysadmin_n2/mdp.h5")}
    os.unlink(r / "exact/sysadmin_n2/mdp.h5")
    os.symlink("../../paper/sysadmin_n2/mdp.h5", r / "exact/sysadmin_n2/mdp.h5")
    (r / "paper/sysadmin_n2/mdp.h5").rename(r / "elsewhere.h5")  # the owner's file is gone: the alias dangles
    found = scan("results", tree)
    assert ("misplaced", "results/exact/sysadmin_n2/mdp.h5") in {(f.kind, f.path) for f in found}
    assert any("dangling alias" in f.reason for f in found)


def test_only_what_is_provably_of_this_tree_is_removed(tree):
    """A file without rdabs provenance, or an artifact of another tree, at a path no job writes is
    listed as foreign and left alone; an artifact of this tree nobody writes any more is removed."""
    r = Path("results")
    other = r / "paper/sysadmin_n2/rd/fixed/beta=7.h5"
    shutil.copy(r / "paper/sysadmin_n2/rd/fixed/beta=0.h5", other)  # a copy of this tree's fit: orphaned
    import h5py

    with h5py.File(r / "paper/sysadmin_n2/rd/fixed/beta=8.h5", "w") as f:  # no provenance: foreign
        f["x"] = [1.0]
    (r / "paper/notes").mkdir()
    (r / "paper/notes/mdp.h5").write_bytes(b"not hdf5")  # an artifact path, unreadable: foreign
    (r / "paper/sysadmin_n2/data.h5").write_bytes(b"x")  # not an artifact path: foreign
    found = {(f.kind, f.path) for f in scan("results", tree)}
    assert found == {
        ("orphaned", str(other)),
        ("foreign", "results/paper/sysadmin_n2/rd/fixed/beta=8.h5"),
        ("foreign", "results/paper/notes/mdp.h5"),
        ("foreign", "results/paper/sysadmin_n2/data.h5"),
    }
    out = []
    assert main("results", [ROOT / "config.yaml", ROOT / "config.quick.yaml"], True, out=out.append) == 0
    assert f"removed   {other}" in out and not other.exists()
    assert all(Path(p).exists() for k, p in found if k == "foreign")
    out.clear()
    assert main("results", [ROOT / "config.yaml", ROOT / "config.quick.yaml"], False, out=out.append) == 0
    assert out[-1].endswith("(3 foreign files left alone)")


def test_temporary_files_of_killed_writes_are_removed_and_running_ones_kept(tree):
    r = Path("results")
    dead = 2**22 + 12345  # above the default pid_max: no such process
    stale = r / f"paper/sysadmin_n2/.metric.h5.tmp{dead}"
    live = r / f"paper/sysadmin_n2/.metric.h5.tmp{os.getpid()}"
    other = r / "paper/sysadmin_n2/.notes.txt.tmp1"
    for p in (stale, live, other):
        p.write_bytes(b"partial")
    found = {(f.kind, f.path): f.reason for f in scan("results", tree)}
    assert set(found) == {("orphaned", str(stale)), ("foreign", str(live))}
    assert "interrupted write of metric.h5" in found[("orphaned", str(stale))]
    assert "write in progress" in found[("foreign", str(live))]
    # the next write of the artifact removes what a killed write of it left
    live.unlink()
    make(tree, tree.artifact("paper", "metric", DOMAIN))
    assert not stale.exists() and other.exists()


def _planted_faults(r: Path, n: int):
    for k in range(n):
        shutil.copy(r / "paper/sysadmin_n2/rd/fixed/beta=0.h5", r / f"paper/sysadmin_n2/rd/fixed/beta={k + 10}.h5")


def test_fix_asks_before_removing_more_than_a_few_files(tree):
    from rdabs.check import CONFIRM_ABOVE

    r = Path("results")
    files = [ROOT / "config.yaml", ROOT / "config.quick.yaml"]
    _planted_faults(r, CONFIRM_ABOVE + 1)
    count = len(list(r.rglob("*.h5")))
    out = []
    assert main("results", files, True, out=out.append) == 1  # not a terminal, no --yes: nothing removed
    assert "nothing removed: more than 10 files (11) are removed only after a confirmation" in out[-1]
    assert len(list(r.rglob("*.h5"))) == count
    asked = []
    assert main("results", files, True, out=out.append, ask=lambda q: asked.append(q) or "n") == 1
    assert asked == ["remove these 11 files? [y/N] "] and len(list(r.rglob("*.h5"))) == count
    out.clear()
    assert main("results", files, True, out=out.append, ask=lambda q: "y") == 0
    assert len([line for line in out if line.startswith("removed   ")]) == 11
    _planted_faults(r, CONFIRM_ABOVE + 1)
    assert main("results", files, True, out=out.append, yes=True) == 0
    assert len(list(r.rglob("*.h5"))) == count - 11
    # a few files are removed without asking
    _planted_faults(r, CONFIRM_ABOVE)
    assert main("results", files, True, out=out.append) == 0


def test_a_read_only_tree_gives_a_named_error_not_a_traceback(tree, monkeypatch):
    r = Path("results")
    _planted_faults(r, 2)

    def refuse(self, missing_ok=False):
        raise PermissionError(13, "Permission denied", str(self))

    monkeypatch.setattr(Path, "unlink", refuse)
    out = []
    assert main("results", [ROOT / "config.yaml", ROOT / "config.quick.yaml"], True, out=out.append) == 1
    assert "error     results/paper/sysadmin_n2/rd/fixed/beta=10.h5: cannot remove it: Permission denied" in out
    assert "2 could not be removed (is the tree read-only?" in out[-1]


@pytest.mark.skipif(os.geteuid() == 0, reason="root ignores permissions")
def test_a_really_read_only_tree(tree):
    r = Path("results")
    _planted_faults(r, 1)
    d = r / "paper/sysadmin_n2/rd/fixed"
    d.chmod(0o555)
    try:
        out = []
        assert main("results", [ROOT / "config.yaml", ROOT / "config.quick.yaml"], True, out=out.append) == 1
        assert any("cannot remove it" in line for line in out)
    finally:
        d.chmod(0o755)


def test_a_folder_that_is_not_a_results_tree_is_refused_and_nothing_removed(tree, tmp_path):
    """`check . --fix` from the repository root removed every artifact and a user's input model."""
    files = [ROOT / "config.yaml", ROOT / "config.quick.yaml"]
    (tmp_path / "mdps").mkdir()
    shutil.copy("results/paper/sysadmin_n2/mdp.h5", tmp_path / "mdps/my_model.h5")
    (tmp_path / "README.md").write_text("my project")
    (tmp_path / "config.yaml").write_text("variants: [paper]")
    before = sorted(p for p in tmp_path.rglob("*"))
    out = []
    assert main(".", files, True, out=out.append, yes=True) == 2
    assert out == [
        "error: . is not a results tree: its top level holds README.md, config.yaml, which the workflow never writes "
        "there (a results tree holds only results/<variant>/..., subsets/, investigations/ and the comparison files); "
        "the results folder here is results; nothing was checked or removed"
    ]
    # a domain folder, a variant folder, a folder of unrelated .h5 files
    out.clear()
    assert main("results/paper/sysadmin_n2", files, True, out=out.append, yes=True) == 2
    assert "holds mdp.h5, metric.h5" in out[0] and "it lies inside the results tree results, give that folder" in out[0]
    out.clear()
    (tmp_path / "results/paper/tables").mkdir()
    assert main("results/paper", files, True, out=out.append, yes=True) == 2
    assert "holds tables/" in out[0] and "inside the results tree results" in out[0]
    out.clear()
    assert main("mdps", files, True, out=out.append, yes=True) == 2 and "holds my_model.h5" in out[0]
    assert sorted(p for p in tmp_path.rglob("*")) == before + [tmp_path / "results/paper/tables"]
