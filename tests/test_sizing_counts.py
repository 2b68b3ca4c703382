"""Counts that size a job are bounded before any job starts, from the size guard: the planning budget
(the trace's rows), the iteration caps whose histories a job keeps, the ladder point counts, the sweep
sizes; a PRISM model is refused before stormpy explores it when its program allows more states than
the exploration may hold, and after the exploration (stormpy's counts) before the dense arrays; a
source file is refused by its size before it is read."""

import copy
import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from rdabs import sizing
from rdabs.config import ConfigError, preflight, validate_config
from rdabs.domains import from_prism
from rdabs.rd.ladder import MAX_RUNGS

ROOT = Path(__file__).resolve().parents[1]
PRISM_COUNTER = """mdp
const int N = {n};
module m
  x : [0..N] init 0;
  [go] x < N -> 0.5 : (x'=x+1) + 0.5 : (x'=x);
  [stay] true -> 1 : (x'=x);
endmodule
rewards "r"
  true : 1;
endrewards
"""


@pytest.fixture(scope="module")
def cfg():
    return yaml.safe_load((ROOT / "config.yaml").read_text())


def _refused(cfg, edit, pattern):
    bad = copy.deepcopy(cfg)
    edit(bad)
    t0 = time.perf_counter()
    with pytest.raises(ConfigError, match=pattern):
        preflight(validate_config(bad))
    assert time.perf_counter() - t0 < 30


def _taxi(c):
    return c["defaults"]["domains"]["taxi"]


@pytest.mark.parametrize(
    "edit, pattern",
    [
        # the base trace of budget 1e12 was at sweep 6.7 million after 60 s and 2.6 GB, still growing
        (lambda c: _taxi(c)["plan"].update(budget=1e12), r"domains\.taxi\.plan\.budget: 1000000000000\.0 is greater"),
        (lambda c: c["defaults"]["rd"]["auto_ladder"].update(fixed_points=10**12), r"fixed_points: 10+ is greater"),
        (lambda c: _taxi(c)["metric"].update(max_iter=10**15), r"taxi\.metric\.max_iter: 10+ is greater"),
        (lambda c: _taxi(c)["rd"].update(max_outer=10**15), r"taxi\.rd\.max_outer: 10+ is greater"),
        (lambda c: c.update(sysadmin_n=[2, 10**9]), r"sysadmin_n\[1\]: 1000000000 is greater than the maximum of 14"),
        (lambda c: c.update(limits={"max_job_memory_mb": 10**9}), r"max_job_memory_mb: 1000000000 is greater"),
    ],
)
def test_schema_maxima_of_the_counts_that_size_a_job(cfg, edit, pattern):
    _refused(cfg, edit, pattern)


def test_the_maxima_come_from_the_size_guard_at_the_largest_limit():
    m = sizing.count_maxima()
    # the metric's one-pair job holds numba's compiled kernels
    room = sizing.MAX_LIMIT_MB * sizing.MB - (sizing.BASE_MB + sizing.COMPILE_MB["metric"]) * sizing.MB
    # one pair: a budget one larger than the maximum would hold more trace rows than the largest limit allows
    assert sizing.estimate_mb("plan", 1, 1, counts={"trace_rows": m["budget"] + 2}) <= sizing.MAX_LIMIT_MB
    assert sizing.estimate_mb("plan", 1, 1, counts={"trace_rows": m["budget"] + 3}) > sizing.MAX_LIMIT_MB
    assert m["metric_iterations"] == pytest.approx(room / sizing.HISTORY_BYTES, rel=1e-9)
    assert sizing.estimate_mb("metric", 1, 1, counts={"metric_iterations": m["metric_iterations"] + 1}) > (
        sizing.MAX_LIMIT_MB
    )


def test_a_budget_too_large_for_the_domain_is_refused_by_the_preflight(cfg):
    """Within the schema's maximum, the trace rows of the domain's own n decide."""
    _refused(
        cfg,
        lambda c: _taxi(c)["plan"].update(budget=10**7),
        r"domain 'taxi' is too large.*30,060,000,002 trace rows \(30\.8 TB\); its plan stage",
    )
    ok = copy.deepcopy(cfg)
    preflight(validate_config(ok))  # the default budgets fit the default limit


def test_trace_rows_bound():
    assert sizing.trace_rows_bound(100, 1024) == 102402
    assert sizing.trace_rows_bound(0.5, 3) == 4
    with pytest.raises(ValueError):
        sizing.trace_rows_bound(1, 0)


CHILD_TRACE = r"""
import json, sys
from rdabs.domains import sysadmin
from rdabs.plan import base_trace, value_iteration
m = sysadmin.build(n=2, gamma=0.95)
V, Q = value_iteration(m.P, m.R, m.gamma, row_groups=m.row_groups)
base_trace(m.P, m.R, m.gamma, 50, row_groups=m.row_groups, V_star=V, Q_star=Q)  # compile and warm up
def rss():
    return int([l for l in open("/proc/self/status") if l.startswith("VmRSS:")][0].split()[1]) * 1024
def hwm():
    return int([l for l in open("/proc/self/status") if l.startswith("VmHWM:")][0].split()[1]) * 1024
before = rss()
B = int(sys.argv[1])
tr = base_trace(m.P, m.R, m.gamma, B, row_groups=m.row_groups, V_star=V, Q_star=Q)
print(json.dumps({"rows": len(tr["sweep"]), "bytes": hwm() - before}))
"""


@pytest.mark.slow
def test_the_trace_row_bytes_bound_the_measured_memory_per_row():
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    out = subprocess.run([sys.executable, "-c", CHILD_TRACE, "40000"], capture_output=True, text=True, env=env)
    got = json.loads(out.stdout.strip().splitlines()[-1])
    per_row = got["bytes"] / got["rows"]
    assert got["rows"] == 40001
    assert per_row <= sizing.TRACE_ROW_BYTES <= 2.5 * per_row, per_row


CHILD_EXPLORE = r"""
import sys
from rdabs.domains import from_prism
from_prism.build({"path": sys.argv[1]}, name="counter", gamma=0.95)
print("built")
"""


def test_a_prism_model_too_large_to_explore_is_stopped_at_the_limit(tmp_path):
    """A counter to 2e8 (2e8 states) reached 2.6 GB in its mdp job before any refusal: its exploration
    runs under the memory watchdog, which stops the process at the limit with the named error."""
    model = tmp_path / "counter.nm"
    model.write_text(PRISM_COUNTER.format(n=200_000_000))
    assert from_prism.state_bound({"path": str(model)}) == 200_000_001
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", **{sizing.LIMIT_ENV: "900"})
    out = subprocess.run(
        [sys.executable, "-c", CHILD_EXPLORE, str(model)], capture_output=True, text=True, env=env, timeout=600
    )
    assert out.returncode == sizing.EXIT_TOO_LARGE, (out.returncode, out.stderr[-2000:])
    assert "built" not in out.stdout
    assert re.search(
        r"SizeError: domain 'counter' is too large to explore \(its variables' ranges allow up to 200,000,001 "
        r"states\): stormpy's exploration held [\d.]+ [MG]B and was stopped at limits\.max_job_memory_mb = 900 MB",
        out.stderr,
    ), out.stderr[-2000:]


def test_a_loose_state_bound_refuses_nothing(tmp_path):
    """csma2-2's variables allow 1.3e8 states; it reaches about a thousand, and is built (under the
    watchdog, which never fires)."""
    pytest.importorskip("stormpy")
    path = from_prism.resolve_path("stormpy-examples:csma2-2.nm")
    text = from_prism.label_unlabelled_commands(path.read_text())
    model = tmp_path / "csma.nm"
    model.write_text(text)
    bound = from_prism.state_bound({"path": str(model)})
    assert sizing.exploration_estimate_mb(bound) > sizing.limit_mb()
    m = from_prism.build({"path": str(model)}, name="csma", gamma=0.9)
    assert m.n_states < 10_000 < bound


def test_the_watchdog_stops_only_above_its_limit():
    """In a child: a block that adds less than its share of the limit (the limit less BASE_MB) finishes;
    one that adds more ends the process with EXIT_TOO_LARGE and the message."""
    child = r"""
import sys, time
import numpy as np
from rdabs import sizing
held = [np.ones(10_000_000) for _ in range(8)]  # 640 MB held before: not the block's
with sizing.MemoryWatchdog(sizing.BASE_MB + 400, lambda rss: f"held {rss:.0f}"):  # 400 MB to add
    a = np.ones(10_000_000); time.sleep(0.3)  # 80 MB: below
print("below ok", flush=True)
with sizing.MemoryWatchdog(sizing.BASE_MB + 400, lambda rss: f"held {rss:.0f}"):
    b = [np.ones(10_000_000) for _ in range(12)]; time.sleep(1.0)  # 960 MB: above
print("above finished", flush=True)
"""
    out = subprocess.run([sys.executable, "-c", child], capture_output=True, text=True, timeout=300)
    assert "below ok" in out.stdout and "above finished" not in out.stdout
    assert out.returncode == sizing.EXIT_TOO_LARGE and re.search(r"SizeError: held \d+", out.stderr), out.stderr


def test_stormpy_counts_are_checked_before_the_dense_arrays(tmp_path, monkeypatch):
    """400,001 states explore cheaply, but the mdp stage's arrays of n = 800,001 choices exceed a 1000 MB
    limit (about 1.26 GB: the stages that hold the model, rdabs.sizing.MODEL_STAGES): refused after
    stormpy's exploration, from its counts, before any dense array is made."""
    model = tmp_path / "counter.nm"
    model.write_text(PRISM_COUNTER.format(n=400000))
    monkeypatch.setenv(sizing.LIMIT_ENV, "1000")
    import numpy as np

    real_zeros = np.zeros
    shapes = []
    monkeypatch.setattr(np, "zeros", lambda shape, *a, **k: shapes.append(shape) or real_zeros(shape, *a, **k))
    with pytest.raises(
        ValueError,
        match=r"domain 'counter' is too large: \|S\| = 400001, n = 800001 choices \(state-action pairs\), "
        r"1200001 transitions; its mdp stage needs an estimated 1\.7 GB",
    ):
        from_prism.build({"path": str(model)}, name="counter", gamma=0.95)
    assert not [s for s in shapes if np.size(s) >= 2 and np.prod(s) >= 400001]  # no dense block


@pytest.mark.parametrize("suffix, source", [(".nm", "prism"), (".npz", "file")])
def test_a_source_file_is_refused_by_its_size_before_it_is_read(tmp_path, cfg, suffix, source):
    """A 20 GB .nm file reached 3.95 GB in the preflight's parse."""
    big = tmp_path / f"big{suffix}"
    with open(big, "wb") as fh:  # sparse: no disk space, nothing to read
        fh.truncate(20 * 10**9)
    own = copy.deepcopy(cfg)
    own["domains"] = ["big"]
    own["defaults"]["domains"]["big"] = {
        "source": source,
        "mdp": {"path": str(big)},
        "metric": {
            "ground_cost": "same_action",
            "wasserstein": "auto",
            "iteration": "rho",
            "tol": 1e-6,
            "max_iter": 100,
            "certify": False,
        },
        "rd": {"fixed_betas": [0, 1], "adaptive_betas": [0, 1], "max_outer": 10, "max_inner": 10},
        "plan": {"budget": 10},
    }
    if source == "prism":
        own["defaults"]["domains"]["big"]["gamma"] = 0.95
    t0 = time.perf_counter()
    with pytest.raises(ConfigError, match=r"source file '.*big\.(nm|npz)' is 20\.0 GB; reading it needs an estimated"):
        preflight(validate_config(own))
    assert time.perf_counter() - t0 < 10


def test_the_mdp_job_checks_a_source_file_size_before_reading_it(tmp_path, monkeypatch):
    from rdabs.stages.mdp import run

    model = tmp_path / "counter.nm"
    model.write_text("// a long comment\n" * 1000 + PRISM_COUNTER.format(n=3))  # 18 kB of text
    monkeypatch.setenv(sizing.LIMIT_ENV, "1")  # 128 bytes per byte of text: 2.3 MB to read it
    params = {"kind": "prism", "spec": {"path": str(model)}, "gamma": 0.95}
    with pytest.raises(sizing.SizeError, match=r"source file '.*counter\.nm' of domain 'c' is"):
        run({}, {"h5": str(tmp_path / "r/v/c/mdp.h5")}, params, variant="v", domain="c", log=lambda m: None,
            results_root=str(tmp_path / "r"))  # fmt: skip
    assert not (tmp_path / "r").exists()


def test_ladder_point_counts_are_those_of_any_ladder():
    assert MAX_RUNGS == 10_000
    schema_max = validate_config.__globals__["load_schema"]()["$defs"]["variant"]["properties"]["rd"]["properties"]
    auto = schema_max["auto_ladder"]["properties"]
    assert auto["fixed_points"]["maximum"] == auto["adaptive_points"]["maximum"] == MAX_RUNGS


def test_a_limit_at_or_below_the_base_leaves_the_watchdog_its_minimum():
    """At limits.max_job_memory_mb = 300 (the base itself) the block may still add WATCHDOG_MIN_MB:
    in a child, 40 MB finish and 400 MB end the process (an allowance of zero stopped a test run at
    stormpy's first allocation)."""
    assert sizing.MemoryWatchdog.allowance_mb(sizing.BASE_MB + 400) == 400
    assert sizing.MemoryWatchdog.allowance_mb(sizing.BASE_MB) == sizing.WATCHDOG_MIN_MB
    assert sizing.MemoryWatchdog.allowance_mb(1) == sizing.WATCHDOG_MIN_MB
    child = r"""
import time
import numpy as np
from rdabs import sizing
with sizing.MemoryWatchdog(sizing.BASE_MB, lambda rss: f"held {rss:.0f}"):
    a = np.ones(5_000_000); time.sleep(0.3)  # 40 MB: below the minimum
print("below ok", flush=True)
with sizing.MemoryWatchdog(sizing.BASE_MB, lambda rss: f"held {rss:.0f}"):
    b = [np.ones(10_000_000) for _ in range(5)]; time.sleep(1.0)  # 400 MB: above
print("above finished", flush=True)
"""
    out = subprocess.run([sys.executable, "-c", child], capture_output=True, text=True, timeout=300)
    assert "below ok" in out.stdout and "above finished" not in out.stdout
    assert out.returncode == sizing.EXIT_TOO_LARGE and re.search(r"SizeError: held \d+", out.stderr), out.stderr
