"""policy_return of the default run's Taxi and SysAdmin N = 4 traces (both variants) equals an
independent evaluation from the definitions (tests/independent_evaluation.py) at every row.

Reads ``results/`` of the repository (CI runs the default pipeline before the tests). Where those
results are missing, the quick config is run in a private folder and its traces are checked instead,
so the test never passes without checking something.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests"))

from independent_evaluation import check_traces, plan_paths  # noqa: E402

DEFAULT_TRACES = [(v, d) for v in ("paper", "exact") for d in ("taxi", "sysadmin_n4")]


def _quick_results(tmp: Path) -> Path:
    for name in ("Snakefile", "config.yaml", "config.quick.yaml", "pyproject.toml"):
        shutil.copy(ROOT / name, tmp / name)
    for name in ("workflow", "profiles", "src"):
        shutil.copytree(ROOT / name, tmp / name, ignore=shutil.ignore_patterns("__pycache__", "*.egg-info"))
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", PYTHONPATH=str(tmp / "src"))
    env.pop("SNAKEMAKE_PROFILE", None)
    cmd = ["snakemake", "--cores", "2", "--configfile", "config.yaml", "config.quick.yaml"]
    p = subprocess.run(cmd, cwd=tmp, env=env, capture_output=True, text=True, timeout=1800)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    return tmp / "results"


def test_default_run_traces_match_an_independent_evaluation(tmp_path):
    res = ROOT / "results"
    targets = [(v, d) for v, d in DEFAULT_TRACES if (res / v / d / "plan" / "adaptive.h5").exists()]
    if len(targets) < len(DEFAULT_TRACES):
        # no (complete) default run here: check the quick config's traces instead of passing silently
        res = _quick_results(tmp_path)
        targets = [(v, d) for v in ("paper", "exact") for d in ("doorkey", "sysadmin_n2", "sysadmin_n3")]
    rows = sum(check_traces(plan_paths(res, v, d), res) for v, d in targets)
    assert rows > 1000
