"""Faults: a job killed with SIGKILL leaves no artifact and is redone; a corrupt artifact is
detected on read with a message naming it (and by `python -m rdabs show`); an artifact copied to
the wrong place is refused by its readers, by `verify` and by `check`; and after every kind of fault
at once, `check --fix` and a rerun restore a tree identical to a clean run."""

import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from test_quick_run import copy_repo, copy_results, env_for, smk

pytestmark = pytest.mark.workflow

TARGET = "results/paper/sysadmin_n2/rd/fixed/beta=2.h5"
SLOW = "results/exact/four_rooms/metric.h5"  # a job that runs for many seconds (hundreds of iterations)
SLOW_LOG = "logs/exact/four_rooms/metric.log"


def _start(repo, *args):
    cmd = ["snakemake", "--cores", "2", *args]
    out = open(repo / "snakemake.out", "w")  # a file, not a pipe: an unread pipe would block snakemake
    return subprocess.Popen(
        cmd, cwd=repo, env=env_for(repo), stdout=out, stderr=subprocess.STDOUT, text=True, start_new_session=True
    )


def _wait_for_job_pid(proc, repo, log_rel, timeout=240):
    log = repo / log_rel
    t0 = time.time()
    while time.time() - t0 < timeout:
        if proc.poll() is not None:
            raise AssertionError(f"snakemake exited early:\n{(repo / 'snakemake.out').read_text()[-3000:]}")
        if log.exists():
            m = re.search(r"stage \w+ started \(pid (\d+)\)", log.read_text())
            if m and "iteration" in log.read_text():
                return int(m.group(1))
        time.sleep(0.2)
    raise AssertionError(f"job never started: {log}")


@pytest.mark.parametrize("victim", ["job", "whole_run"])
def test_sigkill_mid_run_leaves_no_artifact_and_next_run_redoes_it(tmp_path, victim):
    repo = copy_repo(tmp_path)
    proc = _start(repo, SLOW)
    pid = _wait_for_job_pid(proc, repo, SLOW_LOG)
    if victim == "job":
        os.kill(pid, signal.SIGKILL)
    else:
        os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(timeout=120)
    assert proc.returncode != 0
    assert not (repo / SLOW).exists(), "a killed job left an artifact at its final path"
    # the input computed before the kill is intact; the next run redoes the killed job and nothing before it
    assert (repo / "results/paper/four_rooms/mdp.h5").exists()  # exact's MDP is paper's (same recipe)
    if victim == "whole_run":  # a killed Snakemake leaves its lock: the documented recovery is --unlock
        subprocess.run(["snakemake", "--unlock"], cwd=repo, env=env_for(repo), capture_output=True, check=True)
    p = subprocess.run(
        ["snakemake", "--cores", "2", SLOW], cwd=repo, env=env_for(repo), capture_output=True, text=True, timeout=900
    )
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    ran = p.stdout + p.stderr
    assert "rule metric:" in ran and "rule mdp:" not in ran
    sys.path.insert(0, str(repo / "src"))
    from rdabs.store import read_artifact

    read_artifact(repo / SLOW, "metric")


def test_corrupt_artifact_is_detected_with_its_name(tmp_path):
    repo = copy_repo(tmp_path)
    smk(repo, TARGET)
    metric = repo / "results/paper/sysadmin_n2/metric.h5"
    data = bytearray(metric.read_bytes())
    data[len(data) // 2 : len(data) // 2 + 64] = bytes(64)  # zero a block inside the file
    metric.write_bytes(bytes(data))
    p = smk(repo, TARGET, "--forcerun", TARGET, check=False)
    log = (repo / "logs/paper/sysadmin_n2/rd/fixed/batch-0.log").read_text()
    assert p.returncode != 0
    assert "metric.h5" in log and ("content hash mismatch" in log or "truncated or corrupt" in log), log
    show = subprocess.run(
        [sys.executable, "-m", "rdabs", "show", str(metric)],
        cwd=repo,
        env=env_for(repo),
        capture_output=True,
        text=True,
    )
    assert show.returncode == 2 and "metric.h5" in show.stderr


def rdabs_cli(repo, *args):
    return subprocess.run(
        [sys.executable, "-m", "rdabs", *args], cwd=repo, env=env_for(repo), capture_output=True, text=True
    )


CHECK = ("check", "results", "--configfile", "config.yaml", "config.quick.yaml")

# (what is copied, where to, the reader whose job then runs, that job's log)
MISPLACED = {
    "another_variant": (
        "results/exact/doorkey/rd/fixed/beta=8.h5",
        "results/paper/doorkey/rd/fixed/beta=8.h5",
        "results/paper/doorkey/plan/fixed/beta=8.h5",
        "logs/paper/doorkey/plan/fixed/beta=8.log",
    ),
    "another_beta": (
        "results/paper/sysadmin_n2/rd/fixed/beta=4.h5",
        "results/paper/sysadmin_n2/rd/fixed/beta=2.h5",
        "results/paper/sysadmin_n2/plan/fixed/beta=2.h5",
        "logs/paper/sysadmin_n2/plan/fixed/batch-0.log",
    ),
    "another_domain": (
        "results/paper/sysadmin_n3/rd/fixed/beta=0.h5",
        "results/paper/sysadmin_n2/rd/fixed/beta=0.h5",
        "results/paper/sysadmin_n2/plan/fixed/beta=0.h5",
        "logs/paper/sysadmin_n2/plan/fixed/batch-0.log",
    ),
}


@pytest.mark.parametrize("case", sorted(MISPLACED))
def test_a_misplaced_fit_is_refused_by_its_reader_verify_and_check(quick, tmp_path, case):
    src, dst, reader, log = MISPLACED[case]
    repo = copy_results(quick, tmp_path)
    shutil.copy(repo / src, repo / dst)
    p = smk(repo, reader, check=False)
    assert p.returncode != 0
    text = (repo / log).read_text()
    assert f"artifact {dst}: not the artifact this job expects" in text, text[-3000:]
    assert f"expected id {dst.removeprefix('results/')}" in text and f"found id {src.removeprefix('results/')}" in text
    assert "python -m rdabs check results --fix" in text
    ver = rdabs_cli(repo, "verify", dst)
    assert ver.returncode == 1 and "DIFFER" in ver.stdout and "misplaced" in ver.stdout, ver.stdout
    chk = rdabs_cli(repo, *CHECK)
    assert chk.returncode == 1 and f"misplaced {dst}: records id {src.removeprefix('results/')}" in chk.stdout, (
        chk.stdout
    )


def _zero_block(path: Path):
    data = bytearray(path.read_bytes())
    data[len(data) // 2 : len(data) // 2 + 64] = bytes(64)
    path.write_bytes(bytes(data))


def _tree(root: Path) -> dict[str, bytes]:
    return {
        p.relative_to(root).as_posix(): p.read_bytes()
        for p in root.rglob("*")
        if p.is_file() and p.suffix in (".h5", ".csv", ".md")
    }


@pytest.mark.slow
def test_every_fault_at_once_then_check_fix_and_rerun_restore_a_clean_tree(quick, tmp_path):
    """Copy, misplace, corrupt and truncate artifacts, replace an alias by a file, leave an orphan and
    a temporary file, kill a job mid-run, run a subset; `check --fix` and one rerun then give every
    file of a clean run byte for byte (tables included), and nothing else but the subset's own ids."""
    repo = copy_results(quick, tmp_path)
    res = repo / "results"
    for src, dst, _, _ in MISPLACED.values():
        shutil.copy(repo / src, repo / dst)
    _zero_block(res / "exact/sysadmin_n3/metric.h5")
    plan = res / "paper/doorkey/plan/base.h5"
    plan.write_bytes(plan.read_bytes()[:2000])  # truncated
    link = res / "exact/sysadmin_n2/mdp.h5"
    link.unlink()
    shutil.copy(res / "paper/sysadmin_n2/mdp.h5", link)  # a file where the alias belongs
    shutil.copy(res / "paper/sysadmin_n2/rd/fixed/beta=4.h5", res / "paper/sysadmin_n2/rd/fixed/beta=9.h5")
    (res / "paper/sysadmin_n3/.metric.h5.tmp4242").write_bytes(b"partial")

    # a run that hits the faults stops with an error naming the recovery command
    p = smk(repo, check=False)
    assert p.returncode != 0
    assert "python -m rdabs check results --fix" in "".join(f.read_text() for f in (repo / "logs").rglob("*.log"))
    # a job killed mid-run (a long metric outside the quick selection) leaves no file
    proc = _start(repo, SLOW)
    os.kill(_wait_for_job_pid(proc, repo, SLOW_LOG), signal.SIGKILL)
    proc.wait(timeout=120)
    assert proc.returncode != 0 and not (repo / SLOW).exists()
    # a subset run (its own aggregate ids)
    smk(repo, "--config", "variants=[exact]", "domains=[sysadmin]", "sysadmin_n=[2]", check=False)

    chk = rdabs_cli(repo, *CHECK)
    assert chk.returncode == 1
    for kind in ("corrupt", "misplaced", "orphaned"):
        assert f"\n{kind} " in "\n" + chk.stdout, chk.stdout
    fixed = rdabs_cli(repo, *CHECK, "--fix")
    assert fixed.returncode == 0 and "removed 8 files" in fixed.stdout, fixed.stdout
    smk(repo)
    assert rdabs_cli(repo, *CHECK).returncode == 0
    clean, now = _tree(quick / "results"), _tree(res)
    differ = sorted(k for k in clean if now.get(k) != clean[k])
    assert not differ, differ
    extra = sorted(set(now) - set(clean))
    assert all("subsets/domains=sysadmin_n2/" in k or k.startswith("paper/four_rooms/") for k in extra), extra
    assert os.readlink(link) == "../../paper/sysadmin_n2/mdp.h5"
    for target in (
        "results/paper/doorkey/plan/base.h5",
        "results/exact/sysadmin_n3/metric.h5",
        "results/paper/sysadmin_n2/rd/fixed/beta=2.h5",
        "results/exact/sysadmin_n2/mdp.h5",
    ):
        ver = rdabs_cli(repo, "verify", target)
        assert ver.returncode == 0 and "MATCH" in ver.stdout, ver.stdout + ver.stderr


def test_a_tampered_metric_is_what_check_reports_and_the_rebuild_restores_every_number(quick, tmp_path):
    """The metric's d multiplied by 3, its unkeyed content hash recomputed: `check` once reported its
    readers as stale, `--fix` removed them and Snakemake rebuilt them from the tampered metric (a
    scaling row moved from 0.419 to 1.258), after which `check` found everything intact. Now the metric
    is reported as modified, and `check --fix` with one run restores the clean run's files."""
    repo = copy_results(quick, tmp_path)
    sys.path.insert(0, str(repo / "src"))
    from rdabs.store import PROVENANCE_ATTRS, read_artifact, write_artifact

    res = repo / "results"
    path = res / "paper/sysadmin_n2/metric.h5"
    art = read_artifact(path)
    a = art.attrs
    write_artifact(
        path,
        stage="metric",
        variant=a["variant"],
        domain=a["domain"],
        params=art.params,
        datasets={**art.datasets, "d": art["d"] * 3},
        attrs={k: a[k] for k in a if k not in PROVENANCE_ATTRS},
        inputs={"mdp": str(res / "paper/sysadmin_n2/mdp.h5"), "quotient": str(res / "paper/sysadmin_n2/quotient.h5")},
        source_hash=a["source_hash"],
        results_root=res,
        recipe=a["recipe"],
    )
    chk = rdabs_cli(repo, *CHECK)
    assert chk.returncode == 1
    assert "modified  results/paper/sysadmin_n2/metric.h5: its bytes differ from the sha256" in chk.stdout, chk.stdout
    stale = [line for line in chk.stdout.splitlines() if line.startswith("stale")]
    assert stale and all("input metric paper/sysadmin_n2/metric.h5 was modified" in line for line in stale), stale
    assert "rd/fixed/beta=0.h5" in chk.stdout and "plan/base.h5" in chk.stdout
    assert rdabs_cli(repo, *CHECK, "--fix", "--yes").returncode == 0
    smk(repo)
    assert rdabs_cli(repo, *CHECK).returncode == 0
    clean, now = _tree(quick / "results"), _tree(res)
    assert sorted(k for k in clean if now.get(k) != clean[k]) == []
