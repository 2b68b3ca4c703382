"""End to end on the quick config, in a private copy of the repository: artifacts, a no-op rerun,
artifact-level reproduction (verify / show), incremental reruns asserting the exact job set, reruns
that follow content (a fresh copy, a byte-identical rebuild), shared artifacts and subset ids."""

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.workflow


def copy_repo(dest: Path) -> Path:
    for name in ("Snakefile", "config.yaml", "config.quick.yaml", "pyproject.toml"):
        shutil.copy(ROOT / name, dest / name)
    for name in ("workflow", "profiles", "src"):
        shutil.copytree(ROOT / name, dest / name, ignore=shutil.ignore_patterns("__pycache__", "*.egg-info"))
    return dest


def env_for(repo: Path) -> dict:
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", PYTHONPATH=str(repo / "src"))
    env.pop("SNAKEMAKE_PROFILE", None)
    return env


def smk(repo, *args, check=True, timeout=1800, env=None):
    """Snakemake in ``repo`` on the quick config (unless ``args`` name the config files)."""
    configs = [] if "--configfile" in args else ["--configfile", "config.yaml", "config.quick.yaml"]
    cmd = ["snakemake", "--cores", "2", *args, *configs]
    p = subprocess.run(cmd, cwd=repo, env=env or env_for(repo), capture_output=True, text=True, timeout=timeout)
    if check and p.returncode != 0:
        raise AssertionError(f"snakemake {args} failed:\n{p.stdout[-5000:]}\n{p.stderr[-5000:]}")
    return p


def rule_family(rule: str) -> str:
    """Generated rules are named <stage>__<variant>__<domain>...: rd__paper__sysadmin_n2__fixed__0 -> rd."""
    return rule.split("__")[0]


def dry_run_jobs(text: str) -> list[tuple[str, list[str]]]:
    """(rule, outputs) of every job in a dry run's output (rule `all` excluded)."""
    jobs = []
    for m in re.finditer(r"^(?:local)?rule (\w+):\n((?:    .*\n)*)", text, re.M):
        out = re.search(r"^    output: (.*)$", m.group(2), re.M)
        if m.group(1) != "all":
            # an output flagged update() is printed as "<path> (update)"
            jobs.append((m.group(1), [o.split(" (")[0] for o in out.group(1).split(", ")] if out else []))
    return jobs


def planned_jobs(repo, *args, full_names=False) -> set[tuple[str, str]]:
    """(rule family, first output) of every job a dry run would execute (rule `all` excluded)."""
    out = smk(repo, "-n", *args).stdout
    return {(r if full_names else rule_family(r), outs[0]) for r, outs in dry_run_jobs(out)}


QUICK_SUB = "subsets/domains=doorkey+sysadmin_n2-3/"  # the quick config's domains (all aggregates)
TOY_SUB = "subsets/domains=doorkey/"  # Table 1 and Figure 1 of the quick config
SYS_SUB = "subsets/domains=sysadmin_n2-3/"  # the SysAdmin tables and Figure 2 of the quick config


def test_quick_run_writes_every_artifact(quick):
    sys.path.insert(0, str(quick / "src"))
    from rdabs.store import read_artifact

    res = quick / "results"
    for v in ("paper", "exact"):
        for d in ("doorkey", "sysadmin_n2", "sysadmin_n3"):
            for stage, rel in (
                ("mdp", "mdp.h5"),
                ("quotient", "quotient.h5"),
                ("metric", "metric.h5"),
                ("baselines", "baselines.h5"),
                ("plan", "plan/base.h5"),
                ("plan", "plan/adaptive.h5"),
            ):
                read_artifact(res / v / d / rel, stage)
            assert list((res / v / d / "rd" / "fixed").glob("beta=*.h5"))
        tables = res / v / "tables"
        for t in ("table1.csv", "table1.md"):
            assert (tables / TOY_SUB / t).stat().st_size > 0
        for t in ("sysadmin_scaling.csv", "sysadmin_frontier.csv", "table2_factor_probes.csv", "table2.md"):
            assert (tables / SYS_SUB / t).stat().st_size > 0
        assert (tables / QUICK_SUB / "certificate_summary.csv").stat().st_size > 0
        assert not list(tables.glob("*.csv")), "a subset run wrote the paths of the full tables"
        for sub, f in (
            (TOY_SUB, "figure1.pdf"),
            (TOY_SUB, "figure1.png"),
            (SYS_SUB, "figure2.pdf"),
            (SYS_SUB, "figure2.png"),
        ):
            assert (res / v / "figures" / sub / f).stat().st_size > 1000
    assert "Table 1" in (res / QUICK_SUB / "comparison.md").read_text()
    # exact shares paper's MDPs and their quotients: one file, and a relative symlink at exact's id
    for d in ("doorkey", "sysadmin_n2", "sysadmin_n3"):
        for name in ("mdp.h5", "quotient.h5"):
            link = res / "exact" / d / name
            assert link.is_symlink() and os.readlink(link) == f"../../paper/{d}/{name}"
        assert not (res / "exact" / d / "metric.h5").is_symlink()
    doorkey = read_artifact(res / "paper" / "doorkey" / "plan" / "base.h5", "plan")
    assert round(float(doorkey.attrs["optimal_return"]), 6) == 0.773640
    assert (quick / "logs" / "paper" / "doorkey" / "metric.log").read_text().count("iteration") >= 1


def test_noop_run_does_nothing(quick):
    p = smk(quick)
    assert "Nothing to be done" in p.stdout + p.stderr


def test_the_jobs_record_the_hashes_the_snakemake_process_stored(quick):
    """docs/pipeline.md#code-hash-store: one stored table, named by the package digest of the files
    the jobs ran; every artifact's recorded hash is one of the hashes stored for the jobs' params."""
    import json

    sys.path.insert(0, str(quick / "src"))
    from rdabs.store import read_attrs

    tables = list((quick / ".snakemake" / "rdabs" / "code-hashes").glob("*.json"))
    assert len(tables) == 1, tables
    digest = subprocess.run(
        [sys.executable, "-c", "from rdabs.provenance import package_digest; print(package_digest())"],
        env=env_for(quick),
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()
    assert tables[0].name == f"{digest}.json"
    stored = json.loads(tables[0].read_text())["hashes"]
    recorded = {
        read_attrs(p, ["source_hash"])["source_hash"] for p in (quick / "results").rglob("*.h5") if not p.is_symlink()
    }
    assert len(recorded) >= 5 and recorded <= set(stored.values()), recorded - set(stored.values())


VERIFY_TARGETS = [
    "results/paper/sysadmin_n2/mdp.h5",
    "results/exact/sysadmin_n3/metric.h5",
    "results/paper/doorkey/metric.h5",
    "results/paper/sysadmin_n2/rd/fixed/beta=2.h5",
    "results/paper/doorkey/rd/adaptive/beta=7.h5",
    "results/paper/doorkey/plan/base.h5",
    "results/exact/sysadmin_n3/plan/fixed/beta=4.h5",
    "results/paper/sysadmin_n3/plan/adaptive.h5",
    "results/exact/doorkey/baselines.h5",
]


def test_show_and_verify_artifacts_of_every_stage(quick):
    """Recomputing from provenance gives the same bytes: no timing or other run-dependent value
    may enter an artifact."""
    env = env_for(quick)
    target = VERIFY_TARGETS[3]
    show = subprocess.run(
        [sys.executable, "-m", "rdabs", "show", target], cwd=quick, env=env, capture_output=True, text=True
    )
    assert show.returncode == 0 and "stage      rd" in show.stdout and "inputs" in show.stdout
    for target in VERIFY_TARGETS:
        ver = subprocess.run(
            [sys.executable, "-m", "rdabs", "verify", target], cwd=quick, env=env, capture_output=True, text=True
        )
        assert ver.returncode == 0, target + "\n" + ver.stdout + ver.stderr
        assert "MATCH" in ver.stdout


def test_verify_with_two_blas_threads(quick):
    """Two BLAS threads may change the last bits of a product; verify still reports a match (by
    bytes or within its float tolerance) and never a spurious DIFFER."""
    env = dict(env_for(quick), OPENBLAS_NUM_THREADS="2")
    for target in VERIFY_TARGETS[3:6] + ["results/paper/doorkey/rd/fixed/beta=8.h5"]:
        ver = subprocess.run(
            [sys.executable, "-m", "rdabs", "verify", target], cwd=quick, env=env, capture_output=True, text=True
        )
        assert ver.returncode == 0, target + "\n" + ver.stdout + ver.stderr
        assert re.search(r"^MATCH \((bytes|within 1e-10; max difference .*)\): ", ver.stdout, re.M), ver.stdout


def test_every_quick_trace_matches_an_independent_evaluation(quick):
    """Every row of every plan trace of the quick config: policy_return equals an independent greedy
    (the stated tie rule) + sparse solve on an independently grounded Q (tests/independent_evaluation.py)."""
    sys.path.insert(0, str(ROOT / "tests"))
    from independent_evaluation import check_traces, plan_paths

    res = quick / "results"
    rows = 0
    for v in ("paper", "exact"):
        for d in ("doorkey", "sysadmin_n2", "sysadmin_n3"):
            paths = plan_paths(res, v, d)
            assert len(paths) >= 3 and all(p.exists() for p in paths), paths
            rows += check_traces(paths, res)
    assert rows > 1000


def test_asking_for_one_artifact_builds_it_and_its_inputs_only(quick, tmp_path):
    repo = copy_repo(tmp_path)
    jobs = planned_jobs(repo, "results/paper/sysadmin_n2/rd/fixed/beta=2.h5")
    # the fit is made by its ladder's batch job (first output beta=0)
    assert jobs == {
        ("mdp", "results/paper/sysadmin_n2/mdp.h5"),
        ("quotient", "results/paper/sysadmin_n2/quotient.h5"),
        ("metric", "results/paper/sysadmin_n2/metric.h5"),
        ("rd", "results/paper/sysadmin_n2/rd/fixed/beta=0.h5"),
    }
    # a shared artifact of another variant: its owner's job and the alias
    jobs = planned_jobs(repo, "results/exact/sysadmin_n2/mdp.h5", full_names=True)
    assert jobs == {
        ("mdp", "results/paper/sysadmin_n2/mdp.h5"),
        ("alias__exact__sysadmin_n2__mdp__paper", "results/exact/sysadmin_n2/mdp.h5"),
    }


def _edit_yaml(path, fn):
    cfg = yaml.safe_load(open(path))
    fn(cfg)
    yaml.safe_dump(cfg, open(path, "w"), sort_keys=False)  # variant_overrides order decides the owners


def _downstream_of_sysadmin_tables(variants=("paper", "exact")):
    out = set()
    for v in variants:
        out |= {
            ("sysadmin_scaling", f"results/{v}/tables/{SYS_SUB}sysadmin_scaling.csv"),
            ("table2", f"results/{v}/tables/{SYS_SUB}table2_factor_probes.csv"),
            ("figure2", f"results/{v}/figures/{SYS_SUB}figure2.pdf"),
            ("certificate_summary", f"results/{v}/tables/{QUICK_SUB}certificate_summary.csv"),
        }
    return out | {("comparison", f"results/{QUICK_SUB}comparison.md")}


def _fits(repo):
    return {p.relative_to(repo).as_posix(): p.read_bytes() for p in (repo / "results").rglob("rd/*/beta=*.h5")}


def test_changing_one_beta_rebuilds_that_fit_and_reruns_only_its_readers(quick, tmp_path):
    repo = copy_results(quick, tmp_path)
    before = _fits(repo)
    _edit_yaml(
        repo / "config.quick.yaml",
        lambda c: c["defaults"]["domains"]["sysadmin"]["rd"].update(adaptive_betas=[0, 1, 2, 3.5, 4]),
    )
    jobs = planned_jobs(repo)
    expected = set()
    for v in ("paper", "exact"):
        for N in (2, 3):
            expected |= {
                # the ladder's batch (first output beta=1), which keeps beta=1 and fits beta=3.5
                ("rd", f"results/{v}/sysadmin_n{N}/rd/adaptive/beta=1.h5"),
                ("plan_adaptive", f"results/{v}/sysadmin_n{N}/plan/adaptive.h5"),
            }
    assert jobs == expected | _downstream_of_sysadmin_tables()
    smk(repo)
    after = _fits(repo)
    new = {f"results/{v}/sysadmin_n{N}/rd/adaptive/beta=3.5.h5" for v in ("paper", "exact") for N in (2, 3)}
    assert set(after) == set(before) | new  # beta=3 stays (an orphan for `check`), nothing else appears
    assert {k for k in before if after[k] != before[k]} == set()  # every other fit: bytes untouched
    assert "Nothing to be done" in smk(repo, "-n").stdout


def test_changing_a_domain_parameter_reruns_that_domain_only(quick):
    cfg = quick / "config.quick.yaml"
    original = cfg.read_text()
    try:
        _edit_yaml(cfg, lambda c: c["defaults"]["domains"]["sysadmin"].update(mdp={"p_reboot": 0.9}))
        jobs = planned_jobs(quick)
    finally:
        cfg.write_text(original)
    doms = {
        j[1].split("/")[2] for j in jobs if j[1].count("/") >= 3 and j[1].split("/")[2] not in ("tables", "figures")
    }
    doms.discard(QUICK_SUB.split("/")[1])  # the comparison
    assert doms == {"sysadmin_n2", "sysadmin_n3"}
    assert ("mdp", "results/paper/sysadmin_n2/mdp.h5") in jobs and (
        "metric",
        "results/exact/sysadmin_n3/metric.h5",
    ) in jobs
    assert not any(o.split("/")[2] == "doorkey" or "table1" in o or "figure1" in o for _, o in jobs)


def test_changing_package_code_reruns_only_the_jobs_using_it(quick):
    sys.path.insert(0, str(ROOT / "tests"))
    from source_edits import one_statement_more

    target = quick / "src" / "rdabs" / "analysis" / "baselines.py"
    original = target.read_text()
    try:
        target.write_text(original + "\n\ndef _unused_helper():\n    return None\n")
        assert planned_jobs(quick) == set()  # code no job calls counts for nothing
        target.write_text(one_statement_more(original, "state_bisimulation"))
        jobs = planned_jobs(quick)
    finally:
        target.write_text(original)
    rules = {r for r, _ in jobs}
    # state_bisimulation is called by the baselines stage only; Table 1 reads the baselines artifacts
    assert rules == {"baselines", "table1", "comparison"}, rules
    assert {o for r, o in jobs if r == "baselines"} == {
        f"results/{v}/{d}/baselines.h5" for v in ("paper", "exact") for d in ("doorkey", "sysadmin_n2", "sysadmin_n3")
    }


def copy_results(quick, dest: Path) -> Path:
    """A fresh copy of the repository with the quick run's results/ and .snakemake/ (as a restore)."""
    repo = copy_repo(dest)
    shutil.copytree(quick / "results", repo / "results", symlinks=True)
    shutil.copytree(
        quick / ".snakemake", repo / ".snakemake", symlinks=True, ignore=shutil.ignore_patterns("log", "locks")
    )
    return repo


def _scramble_mtimes(root: Path):
    """Give every file a new modification time, in an order unrelated to the DAG (newest last)."""
    files = sorted((p for p in root.rglob("*") if p.is_file() and not p.is_symlink()), key=lambda p: p.name[::-1])
    t = 2_000_000_000
    for i, p in enumerate(files):
        os.utime(p, (t + i, t + i))


def test_fresh_clone_with_copied_results_reruns_nothing(quick, tmp_path):
    """(a) Code newer than every result, results' mtimes in no particular order: nothing reruns,
    because an input newer than an output counts only if its recorded checksum differs."""
    repo = copy_results(quick, tmp_path)
    _scramble_mtimes(repo / "results")
    for p in (repo / "workflow").rglob("*"):
        if p.is_file():
            os.utime(p, (2_100_000_000, 2_100_000_000))
    assert "Nothing to be done" in smk(repo, "-n").stdout


def test_without_snakemake_metadata_only_mtimes_decide(quick, tmp_path):
    """Documented in docs/pipeline.md#restoring: without .snakemake/ a copy that keeps modification
    times reruns nothing and one that scrambles them reruns every job with a newer input; parameter
    changes go unnoticed by Snakemake, but `python -m rdabs check` finds them."""
    repo = copy_results(quick, tmp_path)
    shutil.rmtree(repo / ".snakemake")
    assert "Nothing to be done" in smk(repo, "-n").stdout  # copytree keeps modification times
    _edit_yaml(
        repo / "config.quick.yaml", lambda c: c["defaults"]["domains"]["sysadmin"].update(metric={"max_iter": 39})
    )
    assert "Nothing to be done" in smk(repo, "-n").stdout  # no recorded params: the change is not seen
    check = subprocess.run(
        [sys.executable, "-m", "rdabs", "check", "results", "--configfile", "config.yaml", "config.quick.yaml"],
        cwd=repo,
        env=env_for(repo),
        capture_output=True,
        text=True,
    )
    assert check.returncode == 1 and "results/paper/sysadmin_n2/metric.h5: recipe" in check.stdout
    _scramble_mtimes(repo / "results")
    assert len(planned_jobs(repo)) > 20


def test_byte_identical_forced_rebuild_reruns_nothing(quick, tmp_path):
    """(b) A forced rebuild of one MDP writes the same bytes: its readers see the recorded checksum."""
    repo = copy_results(quick, tmp_path)
    mdp = repo / "results/paper/sysadmin_n2/mdp.h5"
    before, mtime = mdp.read_bytes(), mdp.stat().st_mtime_ns
    p = smk(repo, "-f", "results/paper/sysadmin_n2/mdp.h5")
    assert "rule mdp:" in p.stdout + p.stderr and mdp.stat().st_mtime_ns > mtime and mdp.read_bytes() == before
    assert "Nothing to be done" in smk(repo, "-n").stdout


def test_changed_upstream_content_reruns_its_readers(quick, tmp_path):
    """(c) An input whose bytes changed (same id and recipe, another content) reruns exactly its readers."""
    repo = copy_results(quick, tmp_path)
    sys.path.insert(0, str(repo / "src"))
    from rdabs.store import PROVENANCE_ATTRS, read_artifact, write_artifact

    path = repo / "results/exact/sysadmin_n3/metric.h5"
    art = read_artifact(path)
    ds = dict(art.datasets)
    ds["changes"] = ds["changes"] + 1.0  # recorded convergence history, read by nothing numeric here
    a = art.attrs
    write_artifact(
        path,
        stage="metric",
        variant=a["variant"],
        domain=a["domain"],
        params=art.params,
        datasets=ds,
        attrs={k: a[k] for k in a if k not in PROVENANCE_ATTRS},
        inputs={"mdp": str(repo / "results/paper/sysadmin_n3/mdp.h5")},
        source_hash=a["source_hash"],
        results_root=repo / "results",
        recipe=a["recipe"],
    )
    jobs = planned_jobs(repo)
    readers = {
        ("rd", "results/exact/sysadmin_n3/rd/fixed/beta=0.h5"),
        ("rd", "results/exact/sysadmin_n3/rd/adaptive/beta=1.h5"),
        ("plan_base", "results/exact/sysadmin_n3/plan/base.h5"),
        ("plan_adaptive", "results/exact/sysadmin_n3/plan/adaptive.h5"),
        ("plan_fixed", "results/exact/sysadmin_n3/plan/fixed/beta=0.h5"),
        ("baselines", "results/exact/sysadmin_n3/baselines.h5"),
    }
    assert readers <= jobs
    assert all("/exact/" in o or "comparison" in o for _, o in jobs), jobs
    assert not any(o.split("/")[2] in ("doorkey", "sysadmin_n2") for _, o in jobs if "/subsets/" not in o), jobs


def test_variants_differing_in_a_later_stage_share_every_earlier_artifact(quick, tmp_path):
    """paper and ablate_selection differ only in the tables' selection rule: every HDF5 artifact is
    computed once (by paper's jobs); ablate_selection gets alias jobs and its own tables."""
    repo = copy_repo(tmp_path)
    text = smk(repo, "-n", "--config", "variants=[paper,ablate_selection]").stdout
    jobs = dry_run_jobs(text)
    outs = [o for r, os_ in jobs for o in os_ if o.endswith(".h5")]
    computed = [o for r, os_ in jobs if not r.startswith("alias__") for o in os_ if o.endswith(".h5")]
    assert len(computed) == len(set(computed)) and all(o.startswith("results/paper/") for o in computed)
    aliases = {o for r, os_ in jobs if r.startswith("alias__") for o in os_}
    assert {o.replace("results/ablate_selection/", "results/paper/", 1) for o in aliases} == set(computed)
    assert len(outs) == 2 * len(computed)
    sel = {rule_family(r) for r, os_ in jobs if any("/ablate_selection/" in o for o in os_)}
    assert sel == {"alias", "table1", "sysadmin_scaling", "table2", "figure1", "figure2", "certificate_summary"}


def test_changing_a_parameter_of_one_variant_reruns_only_its_jobs(quick):
    cfg = quick / "config.yaml"
    original = cfg.read_text()
    try:
        _edit_yaml(cfg, lambda c: c["variant_overrides"]["exact"]["domains"]["sysadmin"]["metric"].update(tol=1e-8))
        jobs = planned_jobs(quick)
    finally:
        cfg.write_text(original)
    metric = {("metric", f"results/exact/sysadmin_n{N}/metric.h5") for N in (2, 3)}
    per_n = {
        ("baselines", "baselines.h5"),
        ("plan_base", "plan/base.h5"),
        ("plan_adaptive", "plan/adaptive.h5"),
        ("rd", "rd/fixed/beta=0.h5"),
        ("rd", "rd/adaptive/beta=1.h5"),
        ("plan_fixed", "plan/fixed/beta=0.h5"),
    }
    expected = metric | {(r, f"results/exact/sysadmin_n{N}/{o}") for N in (2, 3) for r, o in per_n}
    assert jobs == expected | _downstream_of_sysadmin_tables(variants=("exact",))


def test_seven_variant_run_schedules_each_distinct_artifact_once(workdir, snakemake_run):
    """The default config with every defined variant (dry run): 5369 artifact ids, 3770 distinct
    artifacts (tests/test_pipeline.py derives them from the config by brute force), each the output
    of exactly one compute job; the other 1599 ids are aliases."""
    seven = (
        "variants=[paper,exact,ablate_ground_cost,ablate_convergence,ablate_four_rooms_w,ablate_selection,ablate_warm]"
    )
    text = snakemake_run(workdir, "-n", "--config", seven).stdout
    jobs = dry_run_jobs(text)
    computed = [o for r, os_ in jobs if not r.startswith("alias__") for o in os_ if o.endswith(".h5")]
    aliased = [o for r, os_ in jobs if r.startswith("alias__") for o in os_]
    assert len(computed) == len(set(computed)) == 3770
    assert len(aliased) == len(set(aliased)) == 1599 and not set(aliased) & set(computed)
    # 757 ids per variant; ablate_warm's warm adaptive rungs never reuse fixed fits: 66 + 4 more
    assert len(set(computed) | set(aliased)) == 5369 == 6 * 757 + 757 + 70


def test_subset_run_never_overwrites_aggregates_built_from_more(quick):
    jobs = planned_jobs(quick, "--config", "variants=[paper]", "domains=[sysadmin]", "sysadmin_n=[2]")
    outs = {o for _, o in jobs}
    sub = "subsets/domains=sysadmin_n2/"
    assert {
        f"results/paper/tables/{sub}sysadmin_scaling.csv",
        f"results/paper/figures/{sub}figure2.pdf",
        f"results/paper/tables/{sub}certificate_summary.csv",
    } <= outs
    assert not any(SYS_SUB in o or QUICK_SUB in o for o in outs)  # the quick run's tables are left alone
    # a run that rebuilds tables a comparison reads also rebuilds that comparison
    cfg = quick / "config.yaml"
    original = cfg.read_text()
    try:
        _edit_yaml(cfg, lambda c: c["variant_overrides"]["paper"].update(selection={"sysadmin_fraction": 0.98}))
        jobs = planned_jobs(quick, "--config", "variants=[paper]")
    finally:
        cfg.write_text(original)
    assert ("comparison", f"results/{QUICK_SUB}comparison.md") in jobs
    assert ("sysadmin_scaling", f"results/paper/tables/{SYS_SUB}sysadmin_scaling.csv") in jobs


def test_report_is_one_self_contained_page(quick):
    p = subprocess.run(
        ["snakemake", "--report", "report.html", "--configfile", "config.yaml", "config.quick.yaml"],
        cwd=quick,
        env=env_for(quick),
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert p.returncode == 0, p.stderr[-3000:]
    assert "ERROR/" not in p.stderr, p.stderr[-3000:]  # caption markup problems
    html = (quick / "report.html").read_text()
    for name in (
        "figure1.png",
        "figure2.png",
        "table1.md",
        "table2.md",
        "sysadmin_scaling.md",
        "comparison.md",
        "certificate_summary.csv",
    ):
        assert name in html, name
    assert "Table 1" in html and "Theorem 1 certificate" in html


def test_investigations_run_on_the_finished_run_and_are_deterministic(quick):
    names = ("certificate_failures", "table1_split_ties", "table1_warm_mode", "table2_readings")
    smk(quick, "investigations")
    out = quick / "results" / "investigations"
    first = {p.name: p.read_bytes() for p in sorted(out.glob("*.md"))}
    assert set(first) == {f"{n}.md" for n in names}
    for name, text in first.items():
        assert text.startswith(b"# ") and b"elapsed" not in text and b" s_" not in text, name
    assert (
        b"| doorkey" in first["table1_split_ties.md"]
        or b"doorkey**: no adaptive checkpoint" in first["table1_split_ties.md"]
    )
    smk(quick, "investigations", "--forcerun", *names)
    assert {p.name: p.read_bytes() for p in sorted(out.glob("*.md"))} == first
