"""End to end on the quick config, in a private copy of the repository: artifacts, a no-op rerun,
artifact-level reproduction (verify / show), and incremental reruns asserting the exact job set."""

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


def smk(repo, *args, check=True, timeout=1800):
    cmd = ["snakemake", "--cores", "2", *args, "--configfile", "config.yaml", "config.quick.yaml"]
    p = subprocess.run(cmd, cwd=repo, env=env_for(repo), capture_output=True, text=True, timeout=timeout)
    if check and p.returncode != 0:
        raise AssertionError(f"snakemake {args} failed:\n{p.stdout[-5000:]}\n{p.stderr[-5000:]}")
    return p


def planned_jobs(repo, *args) -> set[tuple[str, str]]:
    """(rule, first output) of every job a dry run would execute (rule `all` excluded)."""
    out = smk(repo, "-n", *args).stdout
    jobs = set()
    for m in re.finditer(r"^(?:local)?rule (\w+):\n(?:    .*\n)*?    output: ([^\n,]+)", out, re.M):
        if m.group(1) != "all":
            jobs.add((m.group(1), m.group(2).strip()))
    return jobs


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    repo = copy_repo(tmp_path_factory.mktemp("repo"))
    smk(repo)
    return repo


def test_quick_run_writes_every_artifact(quick):
    sys.path.insert(0, str(quick / "src"))
    from rdabs.store import read_artifact

    res = quick / "results"
    for v in ("paper", "exact"):
        for d in ("doorkey", "sysadmin_n2", "sysadmin_n3"):
            for stage, rel in (
                ("mdp", "mdp.h5"),
                ("metric", "metric.h5"),
                ("baselines", "baselines.h5"),
                ("plan", "plan/base.h5"),
                ("plan", "plan/adaptive.h5"),
            ):
                read_artifact(res / v / d / rel, stage)
            assert list((res / v / d / "rd" / "fixed").glob("beta=*.h5"))
        for t in (
            "table1.csv",
            "table1.md",
            "sysadmin_scaling.csv",
            "sysadmin_frontier.csv",
            "table2_factor_probes.csv",
            "table2.md",
            "certificate_summary.csv",
        ):
            assert (res / v / "tables" / t).stat().st_size > 0
        for f in ("figure1.pdf", "figure1.png", "figure2.pdf", "figure2.png"):
            assert (res / v / "figures" / f).stat().st_size > 1000
    assert "Table 1" in (res / "comparison.md").read_text()
    doorkey = read_artifact(res / "paper" / "doorkey" / "plan" / "base.h5", "plan")
    assert round(float(doorkey.attrs["optimal_return"]), 6) == 0.773640
    assert (quick / "logs" / "paper" / "doorkey" / "metric.log").read_text().count("iteration") >= 1


def test_noop_run_does_nothing(quick):
    p = smk(quick)
    assert "Nothing to be done" in p.stdout + p.stderr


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
    assert jobs == {
        ("mdp", "results/paper/sysadmin_n2/mdp.h5"),
        ("metric", "results/paper/sysadmin_n2/metric.h5"),
        ("rd", "results/paper/sysadmin_n2/rd/fixed/beta=2.h5"),
    }


def _edit_yaml(path, fn):
    cfg = yaml.safe_load(open(path))
    fn(cfg)
    yaml.safe_dump(cfg, open(path, "w"))


def _downstream_of_sysadmin_tables(variants=("paper", "exact")):
    out = set()
    for v in variants:
        out |= {
            ("sysadmin_scaling", f"results/{v}/tables/sysadmin_scaling.csv"),
            ("table2", f"results/{v}/tables/table2_factor_probes.csv"),
            ("figure2", f"results/{v}/figures/figure2.pdf"),
            ("certificate_summary", f"results/{v}/tables/certificate_summary.csv"),
        }
    return out | {("comparison", "results/comparison.md")}


def test_changing_one_beta_reruns_only_that_fit_and_its_readers(quick):
    cfg = quick / "config.quick.yaml"
    original = cfg.read_text()
    try:
        _edit_yaml(cfg, lambda c: c["defaults"]["domains"]["sysadmin"]["rd"].update(adaptive_betas=[0, 1, 2, 3.5, 4]))
        jobs = planned_jobs(quick)
    finally:
        cfg.write_text(original)
    expected = set()
    for v in ("paper", "exact"):
        for N in (2, 3):
            expected |= {
                ("rd", f"results/{v}/sysadmin_n{N}/rd/adaptive/beta=3.5.h5"),
                ("plan_adaptive", f"results/{v}/sysadmin_n{N}/plan/adaptive.h5"),
            }
    assert jobs == expected | _downstream_of_sysadmin_tables()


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
    assert doms == {"sysadmin_n2", "sysadmin_n3"}
    assert ("mdp", "results/paper/sysadmin_n2/mdp.h5") in jobs and (
        "metric",
        "results/exact/sysadmin_n3/metric.h5",
    ) in jobs
    assert not any("doorkey" in o or "table1" in o or "figure1" in o for _, o in jobs)


def test_changing_package_source_reruns_only_stages_using_it(quick):
    target = quick / "src" / "rdabs" / "analysis" / "baselines.py"
    original = target.read_text()
    try:
        target.write_text(original + "\n\ndef _unused_helper():\n    return None\n")
        jobs = planned_jobs(quick)
    finally:
        target.write_text(original)
    rules = {r for r, _ in jobs}
    # baselines.py is used by the baselines stage only; Table 1 reads the baselines artifacts
    assert rules == {"baselines", "table1", "comparison"}, rules
    assert {o for r, o in jobs if r == "baselines"} == {
        f"results/{v}/{d}/baselines.h5" for v in ("paper", "exact") for d in ("doorkey", "sysadmin_n2", "sysadmin_n3")
    }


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
