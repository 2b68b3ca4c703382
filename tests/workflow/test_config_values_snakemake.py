"""Every bad config value of ``tests/config_value_cases.py`` stops ``snakemake`` before any job starts,
with the message naming the key, and leaves the artifacts of an earlier run untouched (a changed
parameter would otherwise make Snakemake delete the good artifact before the failing job)."""

import hashlib
import importlib.util
import os
import re
import resource
import subprocess
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[2]
_spec = importlib.util.spec_from_file_location("config_value_cases", ROOT / "tests" / "config_value_cases.py")
cases = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(cases)

pytestmark = pytest.mark.workflow


def _cap_memory():  # a regression to the old hang must not exhaust the machine's memory
    resource.setrlimit(resource.RLIMIT_AS, (6 << 30, 6 << 30))


def _snakemake(workdir: Path, *args, timeout: float = 120.0) -> subprocess.CompletedProcess:
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    cmd = ["snakemake", "-s", str(ROOT / "Snakefile"), "-d", str(workdir), "--cores", "2", *args]
    return subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=timeout, preexec_fn=_cap_memory)


def _write_bad_config(workdir: Path, mutate) -> None:
    cfg = yaml.safe_load(open(ROOT / "config.yaml"))
    mutate(cfg)
    with open(workdir / "config.yaml", "w") as fh:
        yaml.safe_dump(
            cfg, fh, sort_keys=False
        )  # variant order decides the owners; NaN and infinities are written as .nan / .inf


def test_every_bad_value_stops_snakemake_dry_run(tmp_path):
    def run(case):
        name, mutate, message = case
        wd = tmp_path / name
        wd.mkdir()
        _write_bad_config(wd, mutate)
        proc = _snakemake(wd, "-n")
        out = proc.stdout + proc.stderr
        problems = []
        if proc.returncode == 0:
            problems.append("snakemake -n succeeded")
        if not re.search(message, out):
            problems.append(f"message {message!r} not in the output:\n{out[-1500:]}")
        if "rule " in out or "Job stats" in out or (wd / "results").exists():
            problems.append(f"a job was planned or run:\n{out[-1500:]}")
        return name, problems

    with ThreadPoolExecutor(max_workers=2) as pool:
        results = list(pool.map(run, cases.BAD_VALUES))
    failed = {name: p for name, p in results if p}
    assert not failed, failed


def _digest(p: Path) -> tuple[str, int]:
    return hashlib.sha256(p.read_bytes()).hexdigest(), p.stat().st_mtime_ns


UNTOUCHED_CASES = [
    ("defaults.domains.four_rooms.mdp.slip", cases.NAN),
    ("defaults.domains.sysadmin.mdp.p_base", cases.NAN),
    ("defaults.domains.sysadmin.rd.fixed_betas", {"min": 0, "max": 1, "step": 1.0e-300}),
]


def test_bad_value_leaves_existing_artifacts_untouched(tmp_path):
    """Real (not dry) runs with a bad value of a parameter that the existing artifacts were made
    with: Snakemake would rerun them (deleting the outputs first) if validation let it through."""
    with open(tmp_path / "config.yaml", "w") as fh:
        yaml.safe_dump(yaml.safe_load(open(ROOT / "config.yaml")), fh, sort_keys=False)
    targets = ["results/paper/four_rooms/mdp.h5", "results/paper/sysadmin_n2/mdp.h5"]
    proc = _snakemake(tmp_path, *targets, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    before = {t: _digest(tmp_path / t) for t in targets}
    for i, (key, value) in enumerate(UNTOUCHED_CASES):
        _write_bad_config(tmp_path, cases._set(key, value))
        for args in (targets, []) if i == 0 else (targets,):  # the artifacts, then the default target
            proc = _snakemake(tmp_path, *args)
            assert proc.returncode != 0
            assert f"config key {key}" in proc.stderr or key.split(".", 1)[1] in proc.stderr, proc.stderr[-2000:]
            assert "rule " not in proc.stdout + proc.stderr
        assert {t: _digest(tmp_path / t) for t in targets} == before, key
    assert sorted(p.relative_to(tmp_path).as_posix() for p in (tmp_path / "results").rglob("*.h5")) == sorted(targets)
