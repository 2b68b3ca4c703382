"""Faults: a job killed with SIGKILL leaves no artifact and is redone; a corrupt artifact is
detected on read with a message naming it (and by `python -m rdabs show`)."""

import os
import re
import signal
import subprocess
import sys
import time

import pytest
from test_pipeline import copy_repo, env_for, smk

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
    assert (repo / "results/exact/four_rooms/mdp.h5").exists()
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
    log = (repo / "logs/paper/sysadmin_n2/rd/fixed/beta=2.log").read_text()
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
