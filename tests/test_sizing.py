"""The size guard: memory estimates against measured peaks, the refusal message, in-job checks."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rdabs import sizing
from rdabs.domains import from_file
from rdabs.sizing import SizeError

ROOT = Path(__file__).resolve().parents[1]

# One stage runner in a fresh process; prints its peak resident memory (kB) after the run.
CHILD = r"""
import json, resource, sys
stage, root = sys.argv[1], sys.argv[2]
import importlib
globals()[stage] = importlib.import_module(f"rdabs.stages.{stage}")  # only the stage's own imports, as in its job
log = lambda m: None
base = f"{root}/v/d"
inp = {"mdp": f"{base}/mdp.h5", "metric": f"{base}/metric.h5"}
if stage == "metric":
    metric.run({"mdp": inp["mdp"]}, {"h5": inp["metric"]}, {"ground_cost": "hausdorff", "wasserstein": "auto",
               "iteration": "rho", "tol": 1e-6, "max_iter": 60, "certify": False}, variant="v", domain="d", log=log, results_root=root)
elif stage == "rd":
    rd.run(inp, {"h5": f"{base}/rd/fixed/beta=1.h5"}, {"family": "fixed", "beta": 1.0, "max_outer": 30, "max_inner": 50,
           "tol": 1e-6, "prune_threshold": 1e-4, "q_floor": 1e-15, "tie_rtol": 1e-9, "outer_stop": "decoder",
           "objective_eps": 1e-6, "warm_start": False, "store_full_encoder": False}, variant="v", domain="d", log=log, results_root=root)
elif stage == "plan":
    plan.run({**inp, "fits": [f"{base}/rd/fixed/beta=1.h5"]}, {"h5": f"{base}/plan/adaptive.h5"}, {"kind": "adaptive",
             "budget": 10, "residual": "grounded", "switch_error": "mu_average", "value_iteration_tol": 1e-12,
             "value_iteration_max_iter": 20000, "merge_duplicates": False, "betas": [1.0]}, variant="v", domain="d", log=log, results_root=root)
elif stage == "baselines":
    baselines.run(inp, {"h5": f"{base}/baselines.h5"}, {"bisimulation_decimals": 9, "homomorphism_rel_tol": 1e-8},
                  variant="v", domain="d", log=log, results_root=root)
# VmHWM is the peak of this process's own memory map; ru_maxrss would include the RSS of the parent
# at fork time (Linux keeps it across execve), e.g. that of a long pytest run
hwm = [l for l in open("/proc/self/status") if l.startswith("VmHWM:")]
print(json.dumps(int(hwm[0].split()[1]) if hwm else resource.getrusage(resource.RUSAGE_SELF).ru_maxrss))
"""


def _write_mdp(root, S, A, k):
    from rdabs.stages.mdp import run

    m = from_file.random_sparse_mdp(S, A, n_successors=k, seed=3)
    path = from_file.write_mdp_file(Path(root) / "m.npz", m, layout="triplets")
    run({}, {"h5": f"{root}/v/d/mdp.h5"}, {"kind": "file", "spec": {"path": str(path)}, "gamma": 0.95},
        variant="v", domain="d", log=lambda m: None, results_root=root)  # fmt: skip


@pytest.mark.slow
@pytest.mark.parametrize("S, k", [(600, 1), (150, 3)])
def test_estimates_bound_the_measured_peaks(tmp_path, S, k):
    """Peak RSS of each stage in a fresh process, on a random MDP with n = 4 S pairs and ``k``
    successors per pair (one: the metric's deterministic path; three: exact transport): never above
    the estimate its job's guard makes (its transport problems counted, the plan's fits' codes and
    trace rows), and the estimate at most 2.5 times the peak."""
    from rdabs.stages.plan import job_counts
    from rdabs.store import load_mdp

    A = 4
    _write_mdp(tmp_path, S, A, k)
    mdp = load_mdp(tmp_path / "v" / "d" / "mdp.h5")
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    for stage in ("metric", "rd", "plan", "baselines"):
        out = subprocess.run(
            [sys.executable, "-c", CHILD, stage, str(tmp_path)], capture_output=True, text=True, env=env
        )
        assert out.returncode == 0, out.stderr[-2000:]
        peak_mb = json.loads(out.stdout.strip().splitlines()[-1]) * 1024 / sizing.MB
        kw = {}
        if stage == "metric":
            kw["ot_laws"] = sizing.transport_counts(mdp.P, mdp.R, mdp.row_groups, mdp.choice_action, "auto") or 0
            assert (kw["ot_laws"] != 0) == (k > 1)
        if stage == "plan":
            fits = [str(tmp_path / "v" / "d" / "rd" / "fixed" / "beta=1.h5")]
            codes, rows = job_counts({"fits": fits}, {"kind": "adaptive", "budget": 10}, S * A)
            kw.update(rungs=1, codes=codes, counts={"trace_rows": rows})
        est = sizing.estimate_mb(stage, S, S * A, mdp.n_transitions, **kw)
        assert peak_mb <= est <= 2.5 * peak_mb, (stage, peak_mb, est)


GUARD_TABLE = ROOT / "bench" / "results" / "guard.json"
GUARDED = ("metric", "rd", "plan_fixed", "plan_adaptive", "baselines")


def _table_rows():
    res = json.loads(GUARD_TABLE.read_text())
    rows = list(res["default"]["rows"]) + list(res["random"]) + list(res["sysadmin_n8"])
    rows += [r for label, part in res.get("plan", {}).items() if label != "before" for r in part]
    return [r for r in rows if r["stage"] in GUARDED]


def _row_estimate_mb(row):
    stage = "plan" if row["stage"].startswith("plan") else row["stage"]
    ot = 0
    if stage == "metric" and row.get("ot_laws"):
        ot = sizing.Transport(row["ot_laws"], row["ot_support_sum"], row.get("ot_orbit_pairs"))
    return sizing.estimate_mb(
        stage, row["S"], row["n"], row["m"], ot_laws=ot, rungs=row.get("rungs", 0), codes=row.get("codes"),
        counts=row.get("counts"),
    )  # fmt: skip


def test_the_committed_table_is_within_twice_the_peaks():
    """bench/results/guard.json (bench/bench_guard.py): on every measured job of the default domains,
    the random sparse MDPs and SysAdmin N = 8, today's estimate from the row's recorded sizes and
    counts is at least the peak and at most twice it."""
    rows = _table_rows()
    assert len(rows) >= 60 and {r["stage"] for r in rows} == set(GUARDED)
    assert any(r.get("ot_orbit_pairs") for r in rows)  # the symmetry-reduced exact transport is among them
    bad = []
    for r in rows:
        est = _row_estimate_mb(r)
        if not r["peak_mb"] <= est <= 2 * r["peak_mb"]:
            bad.append((r["model"], r.get("job", r["stage"]), r["peak_mb"], round(est, 1)))
    assert not bad, bad


def test_the_model_counts_the_quadratic_arrays():
    S, n, m = 100, 500, 1200
    base = sizing.BASE_MB * sizing.MB
    sparse = sizing.TRANSITION_BYTES * m + sizing.CHOICE_BYTES * n + sizing.STATE_BYTES * S
    assert sizing.estimate_bytes("rd", S, n, m) == base + 8 * 8 * n * n
    assert sizing.estimate_bytes("mdp", S, n, m) == base + sparse + sizing.BUILD_STATE_BYTES * S  # no n x n term
    # 10 laws: 45 pairs; supports bounded by min(m, 10 S) = 1000, so a pair's by min(S, 2 * 1000 / 10) = 100 states
    compile_ = sizing.COMPILE_MB["metric"] * sizing.MB
    ot = (16 + 8) * 45 + 45 * (40 + 8 + 12 * 100)  # table and orbit per law pair; offsets, indices, supports per pair
    assert (
        sizing.estimate_bytes("metric", S, n, m, ot_laws=10) == base + compile_ + 8 * (3 * n * n + n * S) + sparse + ot
    )
    # with 5 orbit pairs of laws of 3 states each: the construction of the orbits (64 bytes per law pair) dominates
    t = sizing.Transport(10, 30, 5)
    assert sizing.transport_bytes(t, S) == max(64 * 45, 24 * 45 + 5 * (48 + 12 * 6)) == 2880
    assert sizing.transport_bytes(sizing.Transport(1, 3), S) == 0
    # a plan of up to 1024 pairs does not load numba; each encoder held twice (as read and compiled),
    # of an adaptive ladder two rungs at once
    plan = base + 8 * (n * n + n * S) + sparse
    assert sizing.estimate_bytes("plan", S, n, m, rungs=4) == plan + 2 * 8 * 2 * n * n
    assert sizing.estimate_bytes("plan", S, n, m, rungs=1) == plan + 2 * 8 * n * n
    assert sizing.estimate_bytes("plan", S, n, m, rungs=4, codes=700) == plan + 2 * 8 * 700 * n  # the fits' K
    assert sizing.estimate_bytes("plan", S, n, m) == plan + 2 * 8 * n * n  # a fixed-beta trace before its fit
    assert sizing.estimate_bytes("plan", S, n, m, codes=0) == plan  # the base trace
    big = sizing.PLAN_COMPILED_PAIRS + 1
    assert sizing.estimate_bytes("plan", S, big, m) - sizing.estimate_bytes("plan", S, big - 1, m) > 150 * sizing.MB
    assert sizing.estimate_bytes("baselines", S, n, m) == base + 8 * 2 * n * n + sparse
    assert sizing.estimate_bytes("rd", S, n, m, ot_laws=10, rungs=4, codes=9) == sizing.estimate_bytes("rd", S, n, m)
    # unknown transitions are bounded by n S
    assert sizing.estimate_bytes("mdp", S, n) == sizing.estimate_bytes("mdp", S, n, n * S)
    with pytest.raises(ValueError, match="unknown stage 'fit'"):
        sizing.estimate_bytes("fit", S, n)
    with pytest.raises(ValueError, match="n_choices = 50 is below n_states = 100"):
        sizing.estimate_bytes("rd", S, 50)


def test_the_mdp_stage_grows_with_transitions_not_with_states_squared():
    """A chain of 10^6 states with 3 transitions per state: the mdp stage stays small; its n x n
    stages are what the guard refuses."""
    S = 10**6
    assert sizing.estimate_mb("mdp", S, S, 3 * S) < 4000  # a dense (S, A, S) array alone would be 8 TB
    assert sizing.estimate_mb("mdp", S, S, 6 * S) - sizing.estimate_mb("mdp", S, S, 3 * S) == pytest.approx(
        3 * S * sizing.TRANSITION_BYTES / sizing.MB
    )
    assert sizing.largest(S, S, 3 * S)[0] == "rd"


@settings(max_examples=50, deadline=None)
@given(st.integers(1, 5000), st.integers(1, 30), st.sampled_from(sizing.STAGES))
def test_job_mem_mb_covers_the_estimate_with_headroom(S, A, stage):
    mb = sizing.job_mem_mb(stage, S, S * A)
    est = sizing.estimate_mb(stage, S, S * A)
    assert mb % 100 == 0 and mb >= sizing.MEM_MB_FACTOR * est > mb - 100
    assert sizing.job_mem_mb(stage, S + 1, (S + 1) * A) >= mb


def test_refusal_names_domain_n_stage_and_estimate():
    msg = sizing.problem("sysadmin_n12", 4096, 53248, None, 16000)
    assert msg.startswith(
        "domain 'sysadmin_n12' is too large: |S| = 4096, n = 53248 choices (state-action pairs), at most "
        "218103808 transitions; its rd stage"
    )
    assert "the n x n pair metric d alone is 22.7 GB" in msg and "limits.max_job_memory_mb = 16000 MB" in msg
    assert sizing.problem("taxi", 501, 3006, 3006, 16000) is None
    assert "12 transitions;" in sizing.problem("x", 4, 5000, 12, 1000)
    with pytest.raises(SizeError, match="domain 'x' is too large for this job"):
        sizing.check_domain("x", 2000, 20000, None, 1000, where=" for this job")


def test_ot_laws_counts_distinct_rows():
    import scipy.sparse as sp

    m = from_file.random_sparse_mdp(12, 3, n_successors=3, seed=0)
    P = m.dense_P()
    P[5 * 3 + 1] = P[2 * 3 + 0]  # one repeated law
    distinct = {tuple(np.round(r, 12)) for r in P}
    assert sizing.ot_laws(sp.csr_array(P), "exact_ot") == len(distinct) == 35
    assert sizing.ot_laws(P, "auto") == 35  # a dense block counts the same
    assert sizing.ot_laws(P, "deterministic") == 0
    det = np.zeros((36, 12))
    det[np.arange(36), (np.arange(36) // 3 + np.arange(36) % 3) % 12] = 1.0
    assert sizing.ot_laws(sp.csr_array(det), "auto") == 0 and sizing.ot_laws(det, "exact_ot") == 12
    assert sizing.ot_laws_bound(60, "auto") == 60 and sizing.ot_laws_bound(60, "four_rooms_exact") == 0


def test_a_job_refuses_before_writing(tmp_path, monkeypatch):
    """The in-job guard reads the limit the workflow hands over and stops before the artifact exists
    (the mdp job sizes the stages on the model, rdabs.sizing.MODEL_STAGES: about 152 MB for both models)."""
    from rdabs.stages.mdp import run

    monkeypatch.setenv(sizing.LIMIT_ENV, "151")
    out = tmp_path / "v" / "d" / "mdp.h5"
    params = {"kind": "gymnasium", "spec": {"id": "Taxi-v4"}, "gamma": 0.95}
    with pytest.raises(
        SizeError,
        match=r"domain 'd' is too large for this job: \|S\| = 501, n = 3006 choices \(state-action pairs\), 3006 transitions",
    ):
        run({}, {"h5": str(out)}, params, variant="v", domain="d", log=lambda m: None, results_root=str(tmp_path))
    assert not out.exists()
    # a PRISM model: refused from stormpy's counts, before it is converted
    from rdabs.domains import from_prism

    monkeypatch.setattr(from_prism, "_float", lambda v: (_ for _ in ()).throw(AssertionError("converted")))
    spec = {"path": "stormpy-examples:csma2-2.nm"}
    with pytest.raises(SizeError, match=r"\|S\| = 1038, n = 1054 choices .*, 1282 transitions"):
        run({}, {"h5": str(out)}, {"kind": "prism", "spec": spec, "gamma": 0.9}, variant="v", domain="d",
            log=lambda m: None, results_root=str(tmp_path))  # fmt: skip
    assert not out.exists()
    monkeypatch.setenv(sizing.LIMIT_ENV, "lots")
    with pytest.raises(SizeError, match="RDABS_MAX_JOB_MEMORY_MB='lots' is not a number"):
        sizing.limit_mb()
    monkeypatch.delenv(sizing.LIMIT_ENV)
    assert sizing.limit_mb() == sizing.DEFAULT_LIMIT_MB


@pytest.mark.parametrize("N", [3, 4, 5])
def test_transport_counts_are_the_metrics_own(N):
    """The guard's count of laws and orbit pairs (Burnside's lemma on the verified group) equals what
    the metric's transport builds (its orbit codes and their unique values), and its bookkeeping
    bound covers the pair solver's storage."""
    from rdabs.domains import sysadmin
    from rdabs.metric.fixed_point import OTBackend
    from rdabs.metric.wasserstein import dedupe_distributions

    m = sysadmin.build(N)
    t = sizing.transport_counts(m.P, m.R, m.row_groups, m.choice_action, "exact_ot")
    rows, idx = dedupe_distributions(m.P)
    backend = OTBackend(m.P, m.R, rows, idx, "same_action", "auto", m.row_groups, m.choice_action)
    assert backend.group_size == 2 * N
    assert t.laws == backend.info["distinct_distributions"] and t.orbit_pairs == backend.info["orbit_pairs"]
    assert t.support_sum == int(np.count_nonzero(rows))
    solver = backend.solver
    per_pair = solver.nbytes + 8 * solver.m  # the stored supports and bases with the pairs' values
    assert per_pair <= t.orbit_pairs * (sizing.OT_ORBIT_PAIR_BYTES + 12 * min(m.n_states, 2 * t.support_sum / t.laws))
    # without the symmetry every law pair is its own orbit
    t1 = sizing.transport_counts(m.P, m.R, m.row_groups, m.choice_action, "exact_ot", symmetry="none")
    assert t1 == sizing.Transport(t.laws, t.support_sum, None)
    assert sizing.transport_counts(m.P, m.R, m.row_groups, m.choice_action, "deterministic") is None


def test_burnside_counts_the_orbits_of_pairs():
    """Against a brute-force enumeration of the orbits of unordered pairs under a cyclic group."""
    import itertools

    L = 7
    rot = np.roll(np.arange(L), 1)
    flip = np.array([0, 2, 1, 3, 4, 6, 5])  # an involution
    for gens in ([rot], [flip]):
        group = {tuple(range(L))}
        while True:  # the closure of the generators
            new = {tuple(np.asarray(g)[np.asarray(h)]) for g in group for h in gens} | group
            if new == group:
                break
            group = new
        maps = np.array(sorted(group))
        orbits = {min(tuple(sorted((g[i], g[j]))) for g in maps) for i, j in itertools.combinations(range(L), 2)}
        assert sizing.burnside_orbit_pairs(maps, L) == len(orbits)


def test_the_quotient_guard_names_both_sizes():
    q = sizing.QuotientSize(
        n_states=300, n_choices=2400, n_transitions=9000, n_original_states=4096, n_original_choices=53248
    )
    msg = sizing.quotient_problem("sysadmin_n12", "rd", q, 300)
    assert msg.startswith(
        "domain 'sysadmin_n12' is too large: its bisimulation quotient has |S_q| = 300 of |S| = 4096 states and "
        "n_q = 2400 of n = 53248 choices (state-action pairs), 9000 transitions; its rd stage on the quotient needs "
        "an estimated 521 MB"
    )
    assert "n_q x n_q pair metric d alone is 46 MB" in msg and "limits.max_job_memory_mb = 300 MB" in msg
    # the estimate is that of the quotient's sizes, not the original's (plus the loaded model's allowance)
    est = sizing.estimate_mb("rd", 300, 2400, 9000)
    per_m, per_n, per_S = sizing.LOADED_MODEL_BYTES
    est += (per_m * 53248 + per_n * 53248 + per_S * 4096) / sizing.MB
    assert sizing.quotient_problem("x", "rd", q, est) is None
    assert sizing.quotient_problem("x", "rd", q, est - 1) is not None
    assert sizing.problem("x", 4096, 53248, None, est) is not None  # the pre-run bound on the full sizes refuses
    with pytest.raises(SizeError, match="its metric stage on the quotient"):
        sizing.check_quotient("x", "metric", q, 300, ot_laws=sizing.Transport(2000, 6000, None))
    with pytest.raises(ValueError, match="quotient of 'x' is larger than its model"):
        sizing.quotient_problem("x", "rd", q._replace(n_original_choices=100), 300)
    size = sizing.quotient_size({"n_states": 3, "n_choices": 5, "n_original_states": 4, "n_original_choices": 8}, 7)
    assert size == sizing.QuotientSize(3, 5, 7, 4, 8)
    with pytest.raises(ValueError, match=r"lacks the attributes \['n_original_choices'\]"):
        sizing.quotient_size({"n_states": 3, "n_choices": 5, "n_original_states": 4}, 7)


def test_the_large_model_jobs_stay_below_their_estimates():
    """bench/results/large_model.json (bench/bench_large_model.py): the 111,294-state chain with a
    quotient of 109 classes (155 transitions). Each job's estimate on the sizes it checks (the mdp and
    quotient jobs the model's, the metric job the quotient's, the plan and baselines jobs the model's
    with the metric at quotient level; the fixed-beta plans of one code and budget 5: 556,472 trace
    rows) is at least its measured peak, and at most 2.6 times it (the baselines job's estimate, 440 MB,
    is 2.5x its sampled peaks of 173-177 MB in the committed runs). The trace rows (1 kB each, an upper
    bound) are most of a plan job's estimate."""
    res = json.loads((ROOT / "bench" / "results" / "large_model.json").read_text())
    S = n = 111_294
    m, S_q, m_q = 261_444, 109, 155
    peaks = {k: v["peak_rss_mb"] for k, v in res["median"]["stages"].items()}
    rows = sizing.trace_rows_bound(5, n, 1)
    est = {
        "mdp": sizing.estimate_mb("mdp", S, n, m),
        "quotient": sizing.estimate_mb("quotient", S, n, m),
        "metric": sizing.quotient_estimate_mb("metric", sizing.QuotientSize(S_q, S_q, m_q, S, n), ot_laws=S_q),
        "plan_fixed": sizing.estimate_mb("plan", S, n, m, codes=1, counts={"trace_rows": rows}, metric_size=(S_q, S_q)),
        "baselines": sizing.estimate_mb("baselines", S, n, m, metric_size=(S_q, S_q)),
    }
    for stage, mb in est.items():
        assert peaks[stage] <= mb <= 2.6 * peaks[stage], (stage, peaks[stage], mb)
    # the model's own n x n terms would be 99 GB: the plan job is sized on the quotient's metric
    assert sizing.estimate_mb("plan", S, n, m, codes=1, counts={"trace_rows": rows}) > 90_000
