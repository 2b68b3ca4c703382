"""Symmetry reduction, policy iteration and every fast path give the plain method's metric."""

import numpy as np
import pytest
from choice_layout import choices, compute_metric_dense
from metric_reference import (
    pair_metric_ref,
    random_deterministic,
    random_stochastic,
    random_uniform_sparse,
    sysadmin,
    w1_linprog,
)

from rdabs.conventions import full_layout
from rdabs.metric.fixed_point import _select_backend
from rdabs.metric.ground import mismatch_distance
from rdabs.metric.symmetry import find_symmetries, is_automorphism, ring_dihedral_candidates

GROUND = ["same_action", "matching", "hausdorff"]


@pytest.mark.parametrize("N", [3, 4])
@pytest.mark.parametrize("ground_cost", GROUND)
def test_sysadmin_symmetry_and_policy_iteration_equal_plain(N, ground_cost):
    P, R, g = sysadmin(N)
    tol = 1e-10
    plain = compute_metric_dense(
        P,
        R,
        g,
        ground_cost=ground_cost,
        tol=tol,
        max_iter=100_000,
        wasserstein="exact_ot",
        symmetry="none",
        solver="picard",
    )
    assert plain.info["symmetry_group_size"] == 1
    bound = 2 * g / (1 - g) * tol  # both within gamma/(1-gamma)*tol of the fixed point
    for sym, solver in (("auto", "picard"), ("none", "policy_iteration"), ("auto", "policy_iteration")):
        res = compute_metric_dense(
            P,
            R,
            g,
            ground_cost=ground_cost,
            tol=tol,
            max_iter=100_000,
            wasserstein="exact_ot",
            symmetry=sym,
            solver=solver,
        )
        if sym == "auto":
            assert res.info["symmetry_group_size"] == 2 * N
            assert res.info["orbit_pairs"] < res.info["distribution_pairs"]
        if solver == "policy_iteration":
            assert res.info["certified"] and res.final_change < 1e-12
        np.testing.assert_allclose(res.rho, plain.rho, atol=bound, rtol=0)
        np.testing.assert_allclose(res.d, plain.d, atol=bound, rtol=0)


@pytest.mark.parametrize("N", [3, 4])
def test_sysadmin_truncated_iterates_equal_with_and_without_symmetry(N):
    P, R, g = sysadmin(N)
    a = compute_metric_dense(P, R, g, ground_cost="same_action", tol=1e-6, max_iter=40, symmetry="auto")
    b = compute_metric_dense(P, R, g, ground_cost="same_action", tol=1e-6, max_iter=40, symmetry="none")
    assert a.info["solver"] == "picard" and a.iterations == 40
    np.testing.assert_allclose(a.d, b.d, atol=1e-12, rtol=0)
    np.testing.assert_allclose(a.changes, b.changes, atol=1e-12, rtol=0)


def _flat(P, R):
    S, A, _ = P.shape
    rg, ca = full_layout(S, A)
    return P.reshape(S * A, S), R.reshape(-1), rg, ca


def test_symmetry_is_verified_not_assumed():
    P, R, g = sysadmin(4)
    assert len(find_symmetries(*_flat(P, R), "auto")) == 8
    # break the ring symmetry: machine 0 recovers a little faster
    P2 = P.copy()
    P2[0, 0] = 0.5 * P2[0, 0] + 0.5 * P2[1, 0]
    group = find_symmetries(*_flat(P2, R), "auto")
    assert 1 <= len(group) < 8
    for sigma, tau in group:
        Pf, Rf, rg, ca = _flat(P2, R)
        assert is_automorphism(Pf, Rf, sigma, tau, rg, ca)
    res = compute_metric_dense(P2, R, g, ground_cost="hausdorff", tol=1e-10, max_iter=100_000, symmetry="auto")
    ref = compute_metric_dense(P2, R, g, ground_cost="hausdorff", tol=1e-10, max_iter=100_000, symmetry="none")
    np.testing.assert_allclose(res.d, ref.d, atol=1e-9, rtol=0)
    # a reward that breaks the symmetry is also detected
    R2 = R.copy()
    R2[3, 0] += 0.01
    assert len(find_symmetries(*_flat(P, R2), "auto")) < 8
    # an explicit non-automorphism is rejected
    cands = ring_dihedral_candidates(*R.shape)
    bad = [g_ for g_ in cands if not is_automorphism(*_flat(P2, R)[:2], *g_, *_flat(P2, R)[2:])]
    with pytest.raises(ValueError, match="not an automorphism"):
        find_symmetries(*_flat(P2, R), bad[:1])
    # with one action disabled somewhere the layout is not full: no ring candidates are proposed
    enabled = np.ones(R.shape, dtype=bool)
    enabled[5, 2] = False
    Pc, Rc, rg, ca = choices(P, R, enabled)
    assert len(find_symmetries(Pc.toarray(), Rc, rg, ca, "auto")) == 1


@pytest.mark.parametrize("seed", [0, 1])
@pytest.mark.parametrize("ground_cost", GROUND)
def test_deterministic_fast_path_equals_exact_ot(seed, ground_cost):
    P, R = random_deterministic(7, 3, seed)
    fast = compute_metric_dense(
        P, R, 0.9, ground_cost=ground_cost, tol=1e-10, max_iter=100_000, wasserstein="deterministic"
    )
    assert fast.info["w_path"] == "deterministic"
    for iteration in ("rho", "joint"):
        gen = compute_metric_dense(
            P,
            R,
            0.9,
            ground_cost=ground_cost,
            tol=1e-10,
            max_iter=100_000,
            wasserstein="exact_ot",
            iteration=iteration,
            solver="picard",
        )
        np.testing.assert_allclose(fast.d, gen.d, atol=1e-8, rtol=0)
        np.testing.assert_allclose(fast.rho, gen.rho, atol=1e-8, rtol=0)
    # identical Picard trajectories
    gen = compute_metric_dense(
        P, R, 0.9, ground_cost=ground_cost, tol=1e-10, max_iter=100_000, wasserstein="exact_ot", solver="picard"
    )
    assert gen.iterations == fast.iterations
    np.testing.assert_allclose(gen.changes, fast.changes, atol=1e-10, rtol=0)


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("ground_cost", GROUND)
def test_structured_fast_path_equals_exact_ot(seed, ground_cost):
    P, R = random_uniform_sparse(6, 2, seed, weights=(0.0, 0.2, 0.5, 0.9))
    fast = compute_metric_dense(
        P,
        R,
        0.9,
        ground_cost=ground_cost,
        tol=1e-10,
        max_iter=100_000,
        wasserstein="four_rooms_exact",
        iteration="joint",
    )
    assert fast.info["w_path"] == "four_rooms_exact"
    gen = compute_metric_dense(
        P, R, 0.9, ground_cost=ground_cost, tol=1e-10, max_iter=100_000, wasserstein="exact_ot", iteration="joint"
    )
    assert gen.iterations == fast.iterations
    np.testing.assert_allclose(fast.d, gen.d, atol=1e-9, rtol=0)
    np.testing.assert_allclose(fast.rho, gen.rho, atol=1e-9, rtol=0)
    auto = compute_metric_dense(P, R, 0.9, ground_cost=ground_cost, tol=1e-10, max_iter=100_000)
    assert auto.info["w_path"] == "four_rooms_exact"


def test_joint_and_rho_iterations_share_the_fixed_point():
    P, R, g = sysadmin(3)
    a = compute_metric_dense(P, R, g, ground_cost="matching", tol=1e-10, max_iter=100_000, iteration="joint")
    b = compute_metric_dense(P, R, g, ground_cost="matching", tol=1e-10, max_iter=100_000, iteration="rho")
    np.testing.assert_allclose(a.d, b.d, atol=1e-8, rtol=0)


def _four_rooms():
    domains = pytest.importorskip("rdabs.domains")
    return domains.build("four_rooms")


def test_four_rooms_structured_table_equals_network_simplex_and_linprog():
    """The exact structured W on the real Four Rooms MDP, at a random metric rho, equals exact OT."""
    m = _four_rooms()
    S = m.n_states
    Pd = m.dense_P()
    be = _select_backend(Pd, m.R, m.row_groups, m.choice_action, "four_rooms_exact", "hausdorff", "none", None)
    rng = np.random.default_rng(5)
    X = rng.random((S, 3))
    rho = np.abs(X[:, None, :] - X[None, :, :]).sum(-1)  # an L1 metric
    T = be.table(rho)
    Pf = Pd
    idx = be.idx.ravel()
    r = m.R
    # cover every (reset weight, support size) combination
    groups = {}
    for x in range(len(r)):
        key = (round(r[x], 3), int((Pf[x] - Pf[x].min() > 1e-14).sum()))
        groups.setdefault(key, []).append(x)
    keys = sorted(groups)
    from rdabs.metric.wasserstein import w1

    n_lp = 0
    for ka in keys:
        for kb in keys:
            for _ in range(3):
                x = groups[ka][rng.integers(len(groups[ka]))]
                y = groups[kb][rng.integers(len(groups[kb]))]
                ref = w1(Pf[x], Pf[y], rho, reduce=True)
                assert T[idx[x], idx[y]] == pytest.approx(ref, abs=1e-12)
                if n_lp < 6:
                    assert ref == pytest.approx(w1_linprog(Pf[x], Pf[y], rho), abs=1e-7)
                    n_lp += 1
    # published defect: equal-reset-weight cases are exact; the mixed ones differ
    pub = _select_backend(
        Pd, m.R, m.row_groups, m.choice_action, "four_rooms_published", "hausdorff", "none", None
    ).table(rho)
    w = np.round(r, 3)
    n_diff = 0
    for x, y in rng.integers(0, len(r), size=(2000, 2)):
        a, b = T[idx[x], idx[y]], pub[idx[x], idx[y]]
        if w[x] == w[y]:
            assert a == pytest.approx(b, abs=1e-13)
        else:
            n_diff += abs(a - b) > 1e-6
    assert n_diff > 0


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("ground_cost", GROUND)
def test_deterministic_exactness_certificate(seed, ground_cost):
    """From a loose Picard tolerance, the certified fixed point equals a 1e-14 Picard run to 1e-12."""
    P, R = random_deterministic(8, 3, seed + 10)
    ref = compute_metric_dense(P, R, 0.95, ground_cost=ground_cost, tol=1e-14, max_iter=100_000)
    res = compute_metric_dense(P, R, 0.95, ground_cost=ground_cost, tol=1e-5, max_iter=100_000, certify=True)
    assert res.info["certified"] and res.final_change <= 1e-12 and res.converged
    assert res.iterations < ref.iterations
    np.testing.assert_allclose(res.rho, ref.rho, atol=1e-12, rtol=0)
    np.testing.assert_allclose(res.d, ref.d, atol=1e-12, rtol=0)
    # without certify the last iterate is returned (paper semantics)
    plain = compute_metric_dense(P, R, 0.95, ground_cost=ground_cost, tol=1e-5, max_iter=100_000)
    assert "certified" not in plain.info and plain.final_change == plain.changes[-1]
    assert np.max(np.abs(plain.rho - ref.rho)) > 1e-9


@pytest.mark.parametrize("iteration", ["rho", "joint"])
def test_rho_ground_is_the_metric_inside_d(iteration):
    """d = |dr| + gamma W_{rho_ground} exactly (the joint iteration builds d before its last rho update),
    so rho_ground, not rho, defines the value class for which d is Bellman-compatible."""

    P, R = random_stochastic(5, 2, 3)
    res = compute_metric_dense(
        P,
        R,
        0.9,
        ground_cost="matching",
        tol=1e-3,
        max_iter=8,
        wasserstein="exact_ot",
        iteration=iteration,
        solver="picard",
    )
    np.testing.assert_allclose(res.d, pair_metric_ref(P, R, 0.9, res.rho_ground), atol=1e-9, rtol=0)
    if iteration == "rho":
        assert res.rho_ground is res.rho
    else:
        assert np.max(np.abs(res.rho_ground - res.rho)) > 1e-6  # truncated: the last update still moved rho


def _policy_iteration_model(name, size, seed):
    """``(P, R, gamma)``: SysAdmin with ``size`` machines, or a random stochastic MDP of ``size``
    states, 3 actions and half its entries zero (``gamma`` 0.95)."""
    if name == "sysadmin":
        return sysadmin(size)
    P, R = random_stochastic(size, 3, seed, sparsity=0.5)
    return P, R, 0.95


@pytest.mark.parametrize(
    "case",
    [("sysadmin", 4, 0), ("stochastic", 12, 0), ("stochastic", 12, 1), ("stochastic", 20, 2)],
    ids=lambda c: f"{c[0]}-{c[1]}-{c[2]}",
)
@pytest.mark.parametrize("ground_cost", GROUND)
def test_modified_evaluation_reaches_the_fixed_point_of_exact_evaluation(case, ground_cost, monkeypatch):
    """Rounds whose plans changed evaluate only to EVAL_RELATIVE * residual; the certifying round to
    eval_tol. The result is the fixed point that evaluating every round to eval_tol (classic policy
    iteration, EVAL_RELATIVE = 0) reaches: both within residual / (1 - gamma) of it."""
    import rdabs.metric.fixed_point as fp

    P, R, g = _policy_iteration_model(*case)
    kw = dict(ground_cost=ground_cost, tol=1e-9, max_iter=100_000, wasserstein="exact_ot", solver="policy_iteration")
    modified = compute_metric_dense(P, R, g, **kw)
    monkeypatch.setattr(fp, "EVAL_RELATIVE", 0.0)
    classic = compute_metric_dense(P, R, g, **kw)
    for res in (modified, classic):
        assert res.info["certified"] and res.final_change < 1e-12
        tols = res.info["evaluation_tols"]
        assert len(tols) == len(res.info["evaluation_sweeps"]) == res.iterations - 1
        assert tols[-1] == res.info["evaluation_tol"]  # the certificate follows a tight evaluation
    assert set(classic.info["evaluation_tols"]) == {classic.info["evaluation_tol"]}
    assert max(modified.info["evaluation_tols"]) > 1e3 * modified.info["evaluation_tol"]  # loose rounds happened
    assert sum(modified.info["evaluation_sweeps"]) < sum(classic.info["evaluation_sweeps"])
    bound = (modified.final_change + classic.final_change) / (1 - g)
    np.testing.assert_allclose(modified.rho, classic.rho, atol=bound, rtol=0)
    np.testing.assert_allclose(modified.d, classic.d, atol=bound, rtol=0)
    picard = compute_metric_dense(P, R, g, **{**kw, "tol": 1e-12, "solver": "picard"})
    np.testing.assert_allclose(modified.d, picard.d, atol=bound + 2 * g / (1 - g) * 1e-12, rtol=0)


@pytest.mark.parametrize(
    "case,params",
    [
        (("stochastic", 20, 2), dict(ground_cost="hausdorff", tol=1e-9, max_iter=100_000)),
        (("stochastic", 12, 1), dict(ground_cost="same_action", tol=1e-6, max_iter=40)),
        (("sysadmin", 3, 0), dict(ground_cost="hausdorff", tol=1e-9, max_iter=100_000)),
    ],
    ids=["stochastic-exact", "stochastic-picard", "sysadmin3-exact"],
)
def test_pricing_skip_changes_no_byte_of_the_metric(case, params, monkeypatch):
    """Skipping the pricing of provably optimal trees (docs/method.md#pricing-skip) gives the metric
    of pricing every warm pair, bit for bit, through policy iteration and through Picard updates."""
    import rdabs.metric.wasserstein as wmod

    P, R, g = _policy_iteration_model(*case)
    kw = dict(wasserstein="exact_ot", **params)
    monkeypatch.setattr(wmod, "SKIP_PRICING", False)
    plain = compute_metric_dense(P, R, g, **kw)
    monkeypatch.setattr(wmod, "SKIP_PRICING", True)
    keyed = compute_metric_dense(P, R, g, **kw)
    for key in ("d", "rho", "changes"):
        assert getattr(plain, key).tobytes() == getattr(keyed, key).tobytes(), key
    assert sum(h["skipped"] for h in plain.info["transport"]) == 0
    if case[0] == "stochastic":
        assert sum(h["skipped"] for h in keyed.info["transport"]) > 0


@pytest.mark.parametrize("seed", range(3))
def test_laws_in_choice_order_renumbers_the_laws_and_keeps_the_metric(seed):
    """The renumbering keeps every choice's law (``rows'[idx'] == rows[idx]``) and numbers the laws by
    their first choice; the metric of the MDP with its states relabelled (so that the laws come out
    of the dedupe, and are renumbered, in another order) is the relabelled metric, to 1e-12."""
    from rdabs.metric.fixed_point import laws_in_choice_order

    rng = np.random.default_rng(seed)
    D, S, n = 9, 5, 20
    rows = rng.dirichlet(np.ones(S), size=D)
    idx = rng.integers(0, D, size=n)
    rows2, idx2 = laws_in_choice_order(rows, idx)
    np.testing.assert_array_equal(rows2[idx2], rows[idx])
    used = np.unique(idx).size
    firsts = [int(np.flatnonzero(idx2 == k)[0]) for k in range(used)]
    assert firsts == sorted(firsts) and set(idx2.tolist()) == set(range(used))
    P, R = random_stochastic(6, 3, seed, sparsity=0.5)
    kw = dict(ground_cost="hausdorff", tol=1e-12, max_iter=100_000, wasserstein="exact_ot")
    a = compute_metric_dense(P, R, 0.9, **kw)
    perm = rng.permutation(6)  # relabel the states: the laws come out of the dedupe in another order
    Pp = P[perm][:, :, perm]
    b = compute_metric_dense(Pp, R[perm], 0.9, **kw)
    order = (perm[:, None] * 3 + np.arange(3)[None, :]).ravel()
    np.testing.assert_allclose(b.d, a.d[np.ix_(order, order)], atol=1e-12, rtol=0)


def test_frozen_selection_sweeps_reach_the_fixed_point_of_full_sweeps(monkeypatch):
    """Frozen-selection sweeps (docs/method.md#frozen-selections) change the path, not the result:
    on random MDPs (hausdorff, every law pair its own orbit) the metric with them equals the one
    without (FROZEN_SWEEPS = 0) to within the two residual bounds, with fewer full sweeps; they ran,
    and some of their batches were restarted (the safeguard was exercised); two threads give the
    same bytes."""
    import rdabs.metric.fixed_point as fp

    kw = dict(ground_cost="hausdorff", tol=1e-9, max_iter=100_000, wasserstein="exact_ot", solver="policy_iteration")
    restarts = 0
    for seed, size in ((0, 12), (1, 12), (2, 20), (3, 30)):
        P, R, g = _policy_iteration_model("stochastic", size, seed)
        monkeypatch.setattr(fp, "FROZEN_SWEEPS", 50)
        frozen = compute_metric_dense(P, R, g, **kw)
        monkeypatch.setattr(fp, "FROZEN_SWEEPS", 0)
        full = compute_metric_dense(P, R, g, **kw)
        for res in (frozen, full):
            assert res.info["certified"] and res.final_change < 1e-12
        assert sum(full.info["frozen_sweeps"]) == 0 and sum(frozen.info["frozen_sweeps"]) > 0
        assert sum(frozen.info["evaluation_sweeps"]) < sum(full.info["evaluation_sweeps"])
        restarts += sum(frozen.info["frozen_restarts"])
        bound = (frozen.final_change + full.final_change) / (1 - g)
        np.testing.assert_allclose(frozen.rho, full.rho, atol=bound, rtol=0)
        np.testing.assert_allclose(frozen.d, full.d, atol=bound, rtol=0)
    assert restarts > 0
    monkeypatch.setattr(fp, "FROZEN_SWEEPS", 50)
    two = compute_metric_dense(P, R, g, threads=2, **kw)  # the frozen path on two threads: the same bytes
    assert two.d.tobytes() == frozen.d.tobytes() and two.rho.tobytes() == frozen.rho.tobytes()
    assert two.info["frozen_sweeps"] == frozen.info["frozen_sweeps"]


def test_full_sweeps_from_the_plan_store_change_no_byte_of_the_metric(monkeypatch):
    """When no law is an option of two states, the full sweeps of the frozen path read the plan store
    directly instead of a (D, D) table (docs/method.md#frozen-selections): the metric, its ground
    metric and every count are the bytes of the table path, on one and on two threads."""
    import rdabs.metric.fixed_point as fp

    kw = dict(ground_cost="hausdorff", tol=1e-9, max_iter=100_000, wasserstein="exact_ot", solver="policy_iteration")
    made = []
    init = fp.FrozenSweeps.__init__

    def record(self, *args, table=False):
        init(self, *args)
        made.append(self.fused)
        self.fused = self.fused and not table

    for seed, size in ((0, 12), (2, 20)):
        P, R, g = _policy_iteration_model("stochastic", size, seed)
        out = {}
        for table, threads in ((False, 1), (True, 1), (False, 2)):
            monkeypatch.setattr(fp.FrozenSweeps, "__init__", lambda self, *a, t=table: record(self, *a, table=t))
            out[table, threads] = compute_metric_dense(P, R, g, threads=threads, **kw)
        ref = out[True, 1]
        assert sum(ref.info["frozen_sweeps"]) > 0
        for res in (out[False, 1], out[False, 2]):
            assert res.d.tobytes() == ref.d.tobytes() and res.rho.tobytes() == ref.rho.tobytes()
            for key in ("evaluation_sweeps", "frozen_sweeps", "frozen_restarts", "improved_plans"):
                assert res.info[key] == ref.info[key]
    assert made and all(made)  # every law of these models belongs to one state: the store path ran


@pytest.mark.parametrize("case", [("sysadmin", 4, 0), ("stochastic", 12, 0), ("stochastic", 12, 1)])
@pytest.mark.parametrize("ground_cost", GROUND)
def test_policy_iteration_rounds_decrease_to_the_fixed_point_and_contract(case, ground_cost):
    """From the upper bound every round keeps rho* <= rho, decreases rho, and contracts at least like
    a Picard update: ||rho_k - rho*|| <= gamma^k ||rho_0 - rho*|| (docs/method.md#policy-iteration).
    ``max_iter = k`` stops after the evaluation of round k - 1, so it returns rho_k."""
    P, R, g = _policy_iteration_model(*case)
    kw = dict(ground_cost=ground_cost, tol=1e-9, wasserstein="exact_ot", solver="policy_iteration")
    final = compute_metric_dense(P, R, g, max_iter=100_000, **kw)
    assert final.info["certified"]
    star = final.rho
    slack = 1e-11 + final.final_change / (1 - g)  # rho* is known to within the residual bound
    prev = np.full_like(star, mismatch_distance(R, g))
    np.fill_diagonal(prev, 0.0)
    err0 = float(np.max(np.abs(prev - star)))
    for k in range(1, final.iterations):
        rho_k = compute_metric_dense(P, R, g, max_iter=k, **kw).rho
        assert np.all(rho_k >= star - slack)
        assert np.all(rho_k <= prev + 1e-12)
        assert np.max(np.abs(rho_k - star)) <= g**k * err0 + slack
        prev = rho_k


def test_policy_iteration_holds_no_array_per_law_pair_beyond_the_plan_store_and_the_values(monkeypatch):
    """Bounded transport bookkeeping (docs/performance.md#metric-memory): without a symmetry
    reduction the exact metric's peak of traced (NumPy) memory is at most the solver's store
    (:attr:`PairSolver.nbytes`, supports and plans) plus one float64 value per law pair, ``d`` and
    arrays of the state pairs' size; no pair list, no values-before array, no (D, D) table and no
    per-pair transient of the construction. With 8 actions the law pairs (about 115,000) outnumber
    the state pairs 32 to 1, so any such array (8 bytes per law pair and up) breaks the bound."""
    import tracemalloc

    import rdabs.metric.wasserstein as wmod
    from rdabs.domains.from_file import random_sparse_mdp
    from rdabs.metric import compute_metric

    monkeypatch.setattr(wmod, "SOLVE_BLOCK", 4096)  # the blocks' scratch far below the pairs' arrays
    m = random_sparse_mdp(60, 8, n_successors=3, seed=3)
    kw = dict(ground_cost="hausdorff", wasserstein="exact_ot", iteration="rho", tol=1e-9, max_iter=100_000)
    store = {}
    real_init = wmod.PairSolver.__init__

    def init(self, *a, **k):
        real_init(self, *a, **k)
        store["bytes"], store["pairs"], store["listed"] = self.nbytes, self.m, self.pi.size

    monkeypatch.setattr(wmod.PairSolver, "__init__", init)
    compute_metric(m.P, m.R, m.gamma, row_groups=m.row_groups, choice_action=m.choice_action, **kw)  # compile
    tracemalloc.start()
    try:
        res = compute_metric(m.P, m.R, m.gamma, row_groups=m.row_groups, choice_action=m.choice_action, **kw)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    S, M = 60, store["pairs"]
    assert res.info["certified"] and store["listed"] == 0 and M > 30 * S * S
    bound = store["bytes"] + 8 * M + res.d.nbytes + 256 * S * S + 2**20
    assert peak <= bound, (peak, bound, M)
