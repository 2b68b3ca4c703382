"""Incremental metric iterations (each pair's transport basis kept between iterations) give the
metric of full re-solves; the thread count changes no byte; the stage takes it from Snakemake."""

import functools
import hashlib
import json
import types

import numpy as np
import pytest
from choice_layout import compute_metric_dense
from metric_reference import random_stochastic, sysadmin

from rdabs.metric.wasserstein import PairSolver

PAPER = dict(ground_cost="same_action", wasserstein="exact_ot", iteration="rho", tol=1e-6, max_iter=40)
EXACT = dict(ground_cost="hausdorff", wasserstein="exact_ot", iteration="rho", tol=1e-9, max_iter=100_000)


def _random_sparse_mdp(S, A, succ, seed):
    """Successor states uniform without replacement, probabilities Dirichlet(1), rewards U[0, 1]."""
    rng = np.random.default_rng(seed)
    P = np.zeros((S, A, S))
    for s in range(S):
        for a in range(A):
            P[s, a, rng.choice(S, size=succ, replace=False)] = rng.dirichlet(np.ones(succ))
    return P, rng.random((S, A))


def _cases():
    for N in (3, 4, 5):
        P, R, g = sysadmin(N)
        yield f"sysadmin{N}-paper", P, R, g, PAPER
        yield f"sysadmin{N}-exact", P, R, g, EXACT
    P, R = random_stochastic(6, 3, seed=7)
    yield "dense6-exact", P, R, 0.9, EXACT
    yield "dense6-paper", P, R, 0.9, PAPER
    P, R = _random_sparse_mdp(12, 3, 3, seed=8)
    yield "sparse12-exact", P, R, 0.95, EXACT


CASES = list(_cases())


@pytest.fixture
def from_scratch(monkeypatch):
    """Every PairSolver.solve discards the stored bases first (the plain, non-incremental method)."""
    monkeypatch.setattr(PairSolver, "solve", functools.partialmethod(PairSolver.solve, warm=False))


@pytest.mark.parametrize("name,P,R,gamma,params", CASES, ids=[c[0] for c in CASES])
def test_incremental_equals_full_resolve(name, P, R, gamma, params, request):
    inc = compute_metric_dense(P, R, gamma, **params)
    request.getfixturevalue("from_scratch")
    full = compute_metric_dense(P, R, gamma, **params)
    scale = max(1.0, float(full.d.max()))
    np.testing.assert_allclose(inc.d, full.d, rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(inc.rho, full.rho, rtol=0, atol=1e-12 * scale)
    assert inc.iterations == full.iterations and inc.info["solver"] == full.info["solver"]
    np.testing.assert_allclose(inc.changes, full.changes, rtol=0, atol=1e-12 * scale)
    # the incremental run solves each pair cold exactly once; the full one on every call
    h_inc, h_full = inc.info["transport"], full.info["transport"]
    assert inc.info["transport_cold_solves"] == int(np.count_nonzero(_simplex_pairs(P, R, params)))
    assert sum(h["cold"] for h in h_full) == sum(h["simplex"] for h in h_full)
    if inc.info["solver"] == "policy_iteration":
        assert inc.info["certified"] and h_inc[-1]["pivoted"] == 0  # the last round: every plan optimal
    json.dumps(inc.info)


def _simplex_pairs(P, R, params):
    """The orbit pairs whose reduced problem has >= 2 atoms on each side (the simplex solves)."""
    from rdabs.conventions import full_layout
    from rdabs.metric.fixed_point import _select_backend

    S, A, _ = P.shape
    rg, ca = full_layout(S, A)
    be = _select_backend(
        P.reshape(S * A, S), R.reshape(-1), rg, ca, params["wasserstein"], params["ground_cost"], "auto", None
    )
    return be.solver._lp


@pytest.mark.parametrize("name,P,R,gamma,params", CASES[1::2], ids=[c[0] for c in CASES[1::2]])
def test_thread_count_changes_no_byte(name, P, R, gamma, params):
    one = compute_metric_dense(P, R, gamma, threads=1, **params)
    two = compute_metric_dense(P, R, gamma, threads=2, **params)
    for key in ("d", "rho", "rho_ground", "changes"):
        assert getattr(one, key).tobytes() == getattr(two, key).tobytes(), key
    info1 = {k: v for k, v in one.info.items() if k != "seconds"}
    info2 = {k: v for k, v in two.info.items() if k != "seconds"}
    assert info1 == info2


def test_threads_argument_is_checked():
    P, R, g = sysadmin(2)
    for bad in (0, -1, 1.5, True):
        with pytest.raises(ValueError, match="threads"):
            compute_metric_dense(P, R, g, threads=bad, **PAPER)


# ----------------------------------------------------------------------------------------------
# the metric stage: thread count from Snakemake, never in the artifact
# ----------------------------------------------------------------------------------------------


def _mdp_artifact(tmp_path):
    from rdabs.stages import mdp as mdp_stage

    root = tmp_path / "results"
    path = root / "paper" / "sysadmin_n4" / "mdp.h5"
    params = {"kind": "sysadmin", "build": {"n": 4, "gamma": 0.95}}
    mdp_stage.run(
        {}, {"h5": str(path)}, params, variant="paper", domain="sysadmin_n4", log=lambda m: None, results_root=str(root)
    )
    return root, path


@pytest.mark.parametrize("params", [PAPER, EXACT], ids=["paper", "exact"])
def test_metric_stage_bytes_do_not_depend_on_threads(tmp_path, params):
    from rdabs.stages import metric as metric_stage

    root, mdp_path = _mdp_artifact(tmp_path)
    digests = []
    for threads in (1, 2):
        out = root / "paper" / "sysadmin_n4" / f"metric_t{threads}.h5"
        metric_stage.run(
            {"mdp": str(mdp_path)},
            {"h5": str(out)},
            dict(params, certify=False),
            variant="paper",
            domain="sysadmin_n4",
            log=lambda m: None,
            results_root=str(root),
            artifact_id="paper/sysadmin_n4/metric.h5",
            threads=threads,
        )
        digests.append(hashlib.sha256(out.read_bytes()).hexdigest())
    assert digests[0] == digests[1]


class _Named(dict):
    def __init__(self, items=(), **kw):
        super().__init__(items, **kw)
        self._list = list(self.values())

    def __len__(self):
        return len(self._list)

    def __getitem__(self, key):
        return self._list[key] if isinstance(key, int) else super().__getitem__(key)


def test_run_from_snakemake_passes_the_job_threads(tmp_path, monkeypatch):
    from rdabs.stages import run_from_snakemake

    seen = {}
    mod = types.ModuleType("fake_threaded_stage")
    mod.run = lambda inputs, outputs, params, *, variant, domain, log, results_root, threads=1: seen.update(
        threads=threads, params=params
    )
    plain = types.ModuleType("fake_plain_stage")
    plain.run = lambda inputs, outputs, params, *, variant, domain, log, results_root: seen.update(plain=True)
    smk = types.SimpleNamespace(
        input=_Named(mdp="in.h5"),
        output=_Named(h5="out.h5"),
        params=_Named(p={"tol": 1e-6}, root="results"),
        log=_Named(),
        wildcards=_Named(variant="paper", domain="taxi"),
        threads=3,
    )
    run_from_snakemake(smk, mod.run)
    assert seen["threads"] == 3 and "threads" not in seen["params"]
    run_from_snakemake(smk, plain.run)  # runners without `threads` still work
    assert seen["plain"]


def test_orbit_pairs_without_symmetry_are_the_row_major_pairs():
    from rdabs.metric.fixed_point import _orbit_pairs, _pair_positions

    D = 9
    I, J = np.triu_indices(D, 1)
    rows = np.random.default_rng(1).dirichlet(np.ones(4), size=D)
    ps = PairSolver.all_pairs(rows)
    assert ps.m == len(I) and ps.row_major and ps.pi.size == 0  # no pair list is held
    pi, pj = ps.pair_rows(np.arange(ps.m))
    np.testing.assert_array_equal(pi, I)
    np.testing.assert_array_equal(pj, J)
    codes = np.sort(np.random.default_rng(0).choice(I * D + J, size=12, replace=False))
    pos = _pair_positions(codes, D, None, ps)
    np.testing.assert_array_equal(pos, np.searchsorted(I * D + J, codes))
    # the identity map as a symmetry group: the same pairs, now as an explicit list
    rp, rq, inv = _orbit_pairs(D, [np.arange(D)])
    np.testing.assert_array_equal(inv, np.arange(len(I)))
    listed = PairSolver(rows, rp, rq)
    np.testing.assert_array_equal(pos, _pair_positions(codes, D, [np.arange(D)], listed))
    # the two solvers hold the same supports (the row-major walk against the list)
    for a, b in zip(ps.store, listed.store):
        np.testing.assert_array_equal(a, b)
