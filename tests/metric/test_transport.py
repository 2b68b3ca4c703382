"""The compiled network simplex (rdabs.metric.transport) against POT's ot.emd2 and scipy's linprog,
its primal/dual certificates, warm re-solves, the strongly-feasible-tree invariant, and the batch
PairSolver (warm == cold, plan values, thread count)."""

import numpy as np
import ot
import pytest
import scipy.sparse as sp
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog

from rdabs.conventions import full_layout
from rdabs.metric.ground import compact_actions, hausdorff_selection_rows, update_hausdorff_compact
from rdabs.metric.transport import RC_RTOL, TransportSolution, hausdorff_plans_rows, solve_dense
from rdabs.metric.wasserstein import PairSolver, max_plan_value, w1

# ----------------------------------------------------------------------------------------------
# problem generators
# ----------------------------------------------------------------------------------------------

MASS_KINDS = ("random", "equal", "few_levels", "with_tiny")
COST_KINDS = ("random", "integer", "zero_ties", "metric")


def _masses(rng, n, kind):
    if kind == "random":
        x = rng.random(n) + 1e-3
    elif kind == "equal":  # assignment-like: every partial sum ties somewhere (degenerate)
        x = np.ones(n)
    elif kind == "few_levels":
        x = rng.integers(1, 4, n).astype(float)
    else:  # a few masses near the merge threshold of the metric
        x = rng.random(n) + 1e-3
        x[rng.random(n) < 0.3] = 1e-12
    return x / x.sum()


def _costs(rng, m, k, kind):
    if kind == "random":
        return rng.random((m, k))
    if kind == "integer":
        return rng.integers(0, 5, (m, k)).astype(float)
    if kind == "zero_ties":
        return np.where(rng.random((m, k)) < 0.6, 0.0, rng.integers(1, 3, (m, k)).astype(float))
    X = rng.random((m + k, 2))  # L1 distances between random points: a metric cost
    return np.abs(X[:m, None, :] - X[None, m:, :]).sum(-1)


problems = st.builds(
    lambda seed, m, k, mk, ck: (np.random.default_rng(seed), m, k, mk, ck),
    st.integers(0, 2**32 - 1),
    st.integers(1, 40),
    st.integers(1, 40),
    st.sampled_from(MASS_KINDS),
    st.sampled_from(COST_KINDS),
)


def _draw(p):
    rng, m, k, mk, ck = p
    return _masses(rng, m, mk), _masses(rng, k, mk), _costs(rng, m, k, ck), rng


def _tol(a, C, ref):
    """1e-12 relative, plus the value's floating-point conditioning: flows come from sums and
    differences of masses, each exact to ~1e-16 * sum(a), so any two exact solvers can differ by
    about (m + k) * 1e-16 * sum(a) * max|C| in absolute terms."""
    m, k = C.shape
    return 1e-12 * abs(ref) + (m + k) * 1e-15 * a.sum() * max(np.abs(C).max(), 1e-300)


def _linprog(a, b, C):
    m, k = C.shape
    A_eq = np.zeros((m + k, m * k))
    for i in range(m):
        A_eq[i, i * k : (i + 1) * k] = 1.0
    for j in range(k):
        A_eq[m + j, j::k] = 1.0
    res = linprog(C.ravel(), A_eq=A_eq, b_eq=np.r_[a, b], bounds=(0, None), method="highs")
    assert res.status == 0, res.message
    return float(res.fun)


def _check_certificates(sol: TransportSolution, a, b, C):
    """Primal feasibility, spanning tree, dual feasibility, complementary slackness, zero gap."""
    m, k = C.shape
    b = b * (a.sum() / b.sum())
    assert len(sol.flow) == m + k - 1 and np.all(sol.flow >= 0)
    # the arcs form a spanning tree of the m + k nodes (connected with m + k - 1 edges)
    parent = list(range(m + k))

    def find(x):
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    for i, j in zip(sol.src, sol.snk):
        ri, rj = find(int(i)), find(m + int(j))
        assert ri != rj, "basis arcs contain a cycle"
        parent[ri] = rj
    x = sol.plan()
    scale = max(np.abs(C).max(), 1e-300)
    # rounding of the flows: a tree's flows are sums of at most m + k masses and each pivot adds or
    # subtracts its step once, each rounding by at most eps times the total mass
    mass_atol = (m + k + sol.pivots) * np.finfo(float).eps * max(float(a.sum()), 1.0)
    np.testing.assert_allclose(x.sum(1), a, rtol=0, atol=mass_atol)
    np.testing.assert_allclose(x.sum(0), b, rtol=0, atol=mass_atol)
    rc = C - sol.u[:, None] - sol.v[None, :]
    assert rc.min() >= -(RC_RTOL + 1e-14) * scale  # dual feasible up to the stated tolerance
    assert np.all(np.abs(rc[sol.src, sol.snk]) <= 1e-13 * scale)  # tree arcs are tight
    assert sol.v[-1] == 0.0
    assert abs(float(x.ravel() @ C.ravel()) - sol.value) <= 1e-13 * scale
    dual = float(a @ sol.u + b @ sol.v)
    assert abs(dual - sol.value) <= 1e-12 * scale * max(a.sum(), 1.0)


def _strongly_feasible(sol: TransportSolution, m, k):
    """Every zero-flow tree arc points towards the root (the last sink), i.e. the tree is strongly
    feasible: from any node a positive amount can be sent to the root along the tree."""
    N = m + k
    adj = [[] for _ in range(N)]
    for e, (i, j) in enumerate(zip(sol.src, sol.snk)):
        adj[int(i)].append((m + int(j), e))
        adj[m + int(j)].append((int(i), e))
    parent_arc = [-1] * N
    seen = [False] * N
    stack = [N - 1]
    seen[N - 1] = True
    while stack:
        v = stack.pop()
        for w, e in adj[v]:
            if not seen[w]:
                seen[w] = True
                parent_arc[w] = e
                stack.append(w)
    for w in range(N - 1):
        e = parent_arc[w]
        if sol.flow[e] == 0.0 and w >= m:  # a zero-flow arc source -> w points away from the root
            return False
    return True


# ----------------------------------------------------------------------------------------------
# cold solves
# ----------------------------------------------------------------------------------------------


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(problems)
def test_cold_solve_equals_pot_and_is_certified(p):
    a, b, C, _ = _draw(p)
    sol = solve_dense(a, b, C)
    ref = ot.emd2(a, b * (a.sum() / b.sum()), C, numItermax=10**8)
    assert abs(sol.value - ref) <= _tol(a, C, ref)
    _check_certificates(sol, a, b, C)
    assert _strongly_feasible(sol, *C.shape)
    assert np.isnan(sol.value_before)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(problems)
def test_cold_solve_equals_linprog(p):
    a, b, C, _ = _draw(p)
    sol = solve_dense(a, b, C)
    ref = _linprog(a, b * (a.sum() / b.sum()), C)
    # HiGHS stops at its own feasibility/optimality tolerances (~1e-9 absolute)
    assert abs(sol.value - ref) <= 1e-12 * abs(ref) + 1e-9 * np.abs(C).max()


def test_degenerate_assignment_terminates():
    """Square problems with equal masses and massive zero-cost ties: every basis is highly
    degenerate; the strongly feasible trees must still terminate at the optimum."""
    rng = np.random.default_rng(3)
    for n in (2, 5, 17, 40):
        a = np.full(n, 1.0 / n)
        for C in (np.zeros((n, n)), rng.integers(0, 2, (n, n)).astype(float), np.ones((n, n)) - np.eye(n)):
            sol = solve_dense(a, a, C)
            assert sol.value == pytest.approx(ot.emd2(a, a, C), abs=1e-15)
            _check_certificates(sol, a, a, C)
            assert _strongly_feasible(sol, n, n)


def test_one_atom_sides_are_closed_forms():
    rng = np.random.default_rng(4)
    b = rng.random(7)
    b /= b.sum()
    c = rng.random((1, 7))
    sol = solve_dense([1.0], b, c)
    assert sol.value == pytest.approx(float(b @ c[0]), rel=1e-15) and sol.pivots == 0
    sol = solve_dense(b, [1.0], c.T)
    assert sol.value == pytest.approx(float(b @ c[0]), rel=1e-15) and sol.pivots == 0
    assert solve_dense([1.0], [1.0], [[2.5]]).value == 2.5


# ----------------------------------------------------------------------------------------------
# warm re-solves
# ----------------------------------------------------------------------------------------------


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(problems, st.sampled_from(["perturb", "replace", "same", "scale"]))
def test_warm_resolve_equals_cold(p, change):
    a, b, C, rng = _draw(p)
    first = solve_dense(a, b, C)
    if change == "perturb":
        C2 = C + 0.05 * rng.random(C.shape) * (np.abs(C).max() + 1.0)
    elif change == "replace":
        C2 = _costs(rng, *C.shape, p[4])
    elif change == "scale":
        C2 = 3.0 * C
    else:
        C2 = C.copy()
    warm = solve_dense(a, b, C2, basis=first.basis)
    cold = solve_dense(a, b, C2)
    assert abs(warm.value - cold.value) <= _tol(a, C2, cold.value)
    assert warm.value_before == pytest.approx(float(first.plan().ravel() @ C2.ravel()), rel=1e-12, abs=1e-15)
    assert warm.value <= warm.value_before + 1e-13 * max(np.abs(C2).max(), 1e-300)
    _check_certificates(warm, a, b, C2)
    assert _strongly_feasible(warm, *C.shape)
    if change in ("same", "scale"):  # the basis stays optimal: no pivot, value of the stored plan
        assert warm.pivots == 0
        assert warm.value == warm.value_before


def test_warm_start_from_an_optimal_basis_takes_no_pivot():
    rng = np.random.default_rng(5)
    a, b = _masses(rng, 30, "random"), _masses(rng, 25, "random")
    C = _costs(rng, 30, 25, "metric")
    sol = solve_dense(a, b, C)
    again = solve_dense(a, b, C, basis=sol.basis)
    assert again.pivots == 0 and again.value == sol.value
    np.testing.assert_array_equal(again.flow, sol.flow)


# ----------------------------------------------------------------------------------------------
# bad input
# ----------------------------------------------------------------------------------------------


def test_bad_input_is_named():
    with pytest.raises(ValueError, match="equal totals"):
        solve_dense([0.5, 0.5], [0.3, 0.3], np.zeros((2, 2)))
    with pytest.raises(ValueError, match="shape"):
        solve_dense([0.5, 0.5], [1.0], np.zeros((2, 2)))
    with pytest.raises(ValueError, match="non-negative"):
        solve_dense([1.5, -0.5], [1.0], np.zeros((2, 1)))
    with pytest.raises(ValueError, match="finite"):
        solve_dense([1.0], [1.0], [[np.nan]])
    sol = solve_dense([0.5, 0.5], [0.5, 0.5], np.eye(2))
    with pytest.raises(ValueError, match="marginals"):
        solve_dense([0.9, 0.1], [0.5, 0.5], np.eye(2), basis=sol.basis)
    with pytest.raises(ValueError, match="m \\+ k - 1"):
        solve_dense([0.5, 0.5], [0.5, 0.5], np.eye(2), basis=(sol.src[:2], sol.snk[:2], sol.flow[:2]))


# ----------------------------------------------------------------------------------------------
# batches of distribution pairs
# ----------------------------------------------------------------------------------------------


def _rows_and_metric(seed, D=12, S=9, sparsity=0.4):
    rng = np.random.default_rng(seed)
    rows = rng.dirichlet(np.ones(S), size=D)
    rows[rng.random((D, S)) < sparsity] = 0.0
    rows[:, 0] += 1e-3
    rows /= rows.sum(1, keepdims=True)
    rows[1] = rows[0]  # an identical pair: zero mass after the reduction
    X = rng.random((S, 2))
    rho = np.abs(X[:, None, :] - X[None, :, :]).sum(-1)
    return rows, rho, rng


@pytest.mark.parametrize("reduce", [True, False])
def test_pair_solver_equals_pot_and_warm_equals_cold(reduce):
    rows, rho, rng = _rows_and_metric(0)
    D = len(rows)
    pi, pj = np.triu_indices(D, 1)
    ps = PairSolver(rows, pi, pj, reduce=reduce)
    ref = np.array([ot.emd2(rows[i], rows[j], rho) for i, j in zip(pi, pj)])
    v1 = ps.solve(rho)
    np.testing.assert_allclose(v1, ref, rtol=1e-12, atol=1e-15)
    assert ps.last["cold"] == int(np.count_nonzero(ps._lp))
    # a new metric: warm re-solve == cold solve == POT
    Y = rng.random((rows.shape[1], 3))
    rho2 = np.abs(Y[:, None, :] - Y[None, :, :]).sum(-1)
    v2, before = ps.solve(rho2, return_before=True)
    assert ps.last["cold"] == 0
    cold = PairSolver(rows, pi, pj, reduce=reduce).solve(rho2)
    ref2 = np.array([ot.emd2(rows[i], rows[j], rho2) for i, j in zip(pi, pj)])
    np.testing.assert_allclose(v2, cold, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(v2, ref2, rtol=1e-12, atol=1e-15)
    assert np.all(v2 <= before + 1e-13)  # the new plans are at least as good as the old ones at rho2
    # the stored plans are the optimal couplings: their values at rho2 are the solve's, bit for bit
    np.testing.assert_array_equal(ps.plan_values(rho2), v2)
    # an unchanged metric needs no pivot and gives the same bits
    v3 = ps.solve(rho2)
    assert ps.last["pivots"] == 0 and ps.last["pivoted"] == 0
    np.testing.assert_array_equal(v3, v2)
    # from-scratch mode: same values, the old plans' values reported as `before`
    old = ps.plan_values(rho)
    v4, b4 = ps.solve(rho, warm=False, return_before=True)
    assert ps.last["cold"] == int(np.count_nonzero(ps._lp))
    np.testing.assert_allclose(v4, v1, rtol=1e-12, atol=1e-15)
    np.testing.assert_array_equal(b4, old)


def test_w1_matches_linprog_on_overlapping_supports():
    rows, rho, _ = _rows_and_metric(1)
    for i, j in ((2, 3), (4, 9), (0, 1)):
        expect = _linprog_w(rows[i], rows[j], rho)
        assert w1(rows[i], rows[j], rho) == pytest.approx(expect, abs=1e-9)
        assert w1(rows[i], rows[j], rho, reduce=False) == pytest.approx(expect, abs=1e-9)


def _linprog_w(p, q, rho):
    si, ti = np.flatnonzero(p > 0), np.flatnonzero(q > 0)
    return _linprog(p[si], q[ti], rho[np.ix_(si, ti)])


def test_pair_solver_threads_give_identical_bytes():
    rows, rho, rng = _rows_and_metric(2, D=40, S=14, sparsity=0.2)
    pi, pj = np.triu_indices(len(rows), 1)
    metrics = [rho]
    for _ in range(3):
        X = rng.random((rows.shape[1], 2))
        metrics.append(np.abs(X[:, None, :] - X[None, :, :]).sum(-1))
    out = []
    for threads in (1, 2, 3):
        ps = PairSolver(rows, pi, pj, threads=threads)
        vals = []
        for r in metrics:
            vals.append(ps.solve(r))
            vals.append(ps.plan_values(rho))
        out.append((np.concatenate(vals).tobytes(), ps.par.tobytes(), ps.flow.tobytes()))
        ps.close()
    assert out[0] == out[1] == out[2]


def test_pair_solver_bad_input():
    rows, rho, _ = _rows_and_metric(0)
    with pytest.raises(ValueError, match="threads"):
        PairSolver(rows, [0], [2], threads=0)
    with pytest.raises(ValueError, match="pair indices"):
        PairSolver(rows, [0], [len(rows)])
    ps = PairSolver(rows, [0], [2])
    with pytest.raises(ValueError, match="rho must have shape"):
        ps.solve(rho[:3, :3])
    with pytest.raises(ValueError, match="solved once"):
        ps.plan_values(rho)


# ----------------------------------------------------------------------------------------------
# supports from the laws' nonzero entries, blocked solves
# ----------------------------------------------------------------------------------------------


def _supports_by_scan(rows, pi, pj, reduce, eps):
    """Reference: every state scanned, sources then sinks in increasing order."""
    nsrc, parts = [], []
    for i, j in zip(pi, pj):
        p, r = rows[i], rows[j]
        if reduce:
            src, snk = np.flatnonzero(p - r > eps), np.flatnonzero(p - r < -eps)
        else:
            src, snk = np.flatnonzero(p > eps), np.flatnonzero(r > eps)
        nsrc.append(len(src))
        parts.append(np.concatenate([src, snk]))
    off = np.concatenate([[0], np.cumsum([len(x) for x in parts])])
    return np.array(nsrc), off, np.concatenate(parts)


@pytest.mark.parametrize("reduce", [True, False])
@pytest.mark.parametrize("seed", range(4))
def test_pair_supports_equal_a_scan_of_all_states(reduce, seed):
    from rdabs.metric.transport import pair_supports

    rng = np.random.default_rng(seed)
    D, S = 12, 17
    rows = np.where(rng.random((D, S)) < 0.3, rng.random((D, S)), 0.0)
    rows[:, 0] += 1e-3
    rows[rng.random((D, S)) < 0.05] = 1e-16  # below the mass threshold
    rows /= rows.sum(1, keepdims=True)
    rows[1] = rows[0]  # equal laws: empty reduced supports
    rows[2, 3] += 1e-16  # a difference at the threshold
    pi, pj = np.triu_indices(D, 1)
    for ix in (np.int64, np.int32):
        nsrc, off, idx = pair_supports(rows, pi.astype(ix), pj.astype(ix), reduce=reduce, mass_eps=1e-15)
        ref = _supports_by_scan(rows, pi, pj, reduce, 1e-15)
        np.testing.assert_array_equal(nsrc, ref[0])
        np.testing.assert_array_equal(off, ref[1])
        np.testing.assert_array_equal(idx, ref[2])


def test_pair_solver_blocks_give_identical_values(monkeypatch):
    import rdabs.metric.wasserstein as wmod

    rows, rho, rng = _rows_and_metric(2, D=30, S=14, sparsity=0.2)
    pi, pj = np.triu_indices(len(rows), 1)
    X = rng.random((rows.shape[1], 2))
    rho2 = np.abs(X[:, None, :] - X[None, :, :]).sum(-1)
    sub = np.arange(0, len(pi), 3)

    def run():
        ps = PairSolver(rows, pi, pj)
        seen = []
        a = ps.solve(rho, progress=lambda done, total: seen.append((done, total)))
        b, before = ps.solve(rho2, subset=sub, return_before=True)
        c, cb = ps.solve(rho2, warm=False, return_before=True)
        return [x.tobytes() for x in (a, b, before, c, cb, ps.par, ps.flow)], ps.last, seen

    whole, last_whole, seen_whole = run()
    monkeypatch.setattr(wmod, "SOLVE_BLOCK", 7)
    blocks, last_blocks, seen_blocks = run()
    assert whole == blocks and last_whole == last_blocks
    assert seen_whole == [(len(pi), len(pi))]
    assert seen_blocks[-1] == (len(pi), len(pi)) and len(seen_blocks) == -(-len(pi) // 7)
    # blocks bounded by cells: the mean problem's sources x sinks decide the pairs per block
    monkeypatch.setattr(wmod, "SOLVE_BLOCK", 1 << 20)
    src, snk = PairSolver(rows, pi, pj).mean_sizes()
    monkeypatch.setattr(wmod, "SOLVE_BLOCK_CELLS", int(5.5 * src * snk))
    cells, last_cells, seen_cells = run()
    assert cells == whole and last_cells == last_whole
    assert len(seen_cells) == -(-len(pi) // 5) and seen_cells[0] == (5, len(pi))


@pytest.mark.parametrize("seed", range(3))
def test_all_pairs_solver_and_counted_improvements_equal_the_listed_solver(seed, monkeypatch):
    """:meth:`PairSolver.all_pairs` (no pair list; the kernels find a pair's laws from its
    row-major position) gives the bytes of a solver given ``numpy.triu_indices``: supports, values,
    trees, one-atom sides included, cold and warm, with blocks smaller than the pairs; ``solve(out=,
    improved_thr=)`` counts ``value < before - thr`` as the values before would, writes into
    ``out``, and :func:`max_plan_value` is the bits of the largest value before; after
    :meth:`PairSolver.release` a solve is refused."""
    import rdabs.metric.wasserstein as wmod

    monkeypatch.setattr(wmod, "SOLVE_BLOCK", 13)
    rows, rho, rng = _rows_and_metric(seed, D=23, S=11, sparsity=0.2)
    rows[0] = 0.0
    rows[0, 3] = 1.0  # a point mass: one-atom sides
    pi, pj = np.triu_indices(len(rows), 1)
    listed, implicit = PairSolver(rows, pi, pj), PairSolver.all_pairs(rows)
    assert implicit.pi.size == 0 and implicit.nbytes < listed.nbytes
    for a, b in zip(listed.store, implicit.store):
        assert a.tobytes() == b.tobytes()
    assert listed.solve(rho).tobytes() == implicit.solve(rho).tobytes()
    assert np.any(listed.nsrc == 1)
    for warm in (True, False):  # each at a new rho, where the plans stored so far are not optimal
        X = rng.random((rows.shape[1], 2))
        rho2 = np.abs(X[:, None, :] - X[None, :, :]).sum(-1)
        ref, before = listed.solve(rho2, warm=warm, return_before=True)
        top = max_plan_value(implicit, rho2)
        assert top == np.max(before)
        gap = before - ref
        thr = float(np.median(gap[gap > 0]))  # some pairs improve by more, some by less
        out = np.full(implicit.m, np.nan)
        got = implicit.solve(rho2, warm=warm, out=out, improved_thr=thr)
        assert got is out and out.tobytes() == ref.tobytes()
        n_imp = int(np.count_nonzero(ref < before - thr))
        assert implicit.last["improved"] == n_imp and 0 < n_imp < int(np.count_nonzero(ref < before))
        assert listed.par.tobytes() == implicit.par.tobytes() and listed.flow.tobytes() == implicit.flow.tobytes()
    sub = np.arange(1, implicit.m, 4)
    assert max_plan_value(implicit, rho, sub) == np.max(implicit.plan_values(rho, sub))
    with pytest.raises(ValueError, match="out must be"):
        implicit.solve(rho, out=np.empty(3))
    implicit.release()
    with pytest.raises(ValueError, match="released"):
        implicit.solve(rho)
    # an empty list of pairs is no pairs, not every pair
    empty = PairSolver(rows, np.zeros(0, int), np.zeros(0, int))
    assert empty.m == 0 and not empty.row_major and len(empty.nsrc) == 0 and len(empty.arc_off) == 1
    assert empty.solve(rho).shape == (0,)


def test_plan_table_equals_the_plan_values_filled_in():
    rows, rho, rng = _rows_and_metric(3, D=25, S=12, sparsity=0.25)
    D = len(rows)
    pi, pj = np.triu_indices(D, 1)
    for threads in (1, 2):
        ps = PairSolver(rows, pi, pj, threads=threads)
        with pytest.raises(ValueError, match="solved once"):
            ps.plan_table(rho, D)
        ps.solve(rho)
        X = rng.random((rows.shape[1], 2))
        rho2 = np.abs(X[:, None, :] - X[None, :, :]).sum(-1)
        T = ps.plan_table(rho2, D)
        ref = np.zeros((D, D))
        ref[pi, pj] = ref[pj, pi] = ps.plan_values(rho2)
        np.testing.assert_array_equal(T, ref)
        with pytest.raises(ValueError, match="row-major pairs"):
            ps.plan_table(rho2, D + 1)
        ps.close()


def test_plan_rows_are_the_stored_plans_as_a_sparse_matrix():
    """``Z rho.ravel()`` over the CSR rows of :meth:`PairSolver.plan_rows` equals
    :meth:`PairSolver.plan_values` on any rho; -1 is an empty row; the rows are plans
    (nonnegative flows with the mass of the pair's reduced problem, all on support pairs)."""
    rows, rho, rng = _rows_and_metric(4, D=20, S=10, sparsity=0.3)
    D, S = len(rows), rows.shape[1]
    pi, pj = np.triu_indices(D, 1)
    ps = PairSolver(rows, pi, pj)
    ks = np.concatenate([rng.permutation(len(pi))[:60], [-1, 0, -1]])
    with pytest.raises(ValueError, match="solved once"):
        ps.plan_rows(ks)
    ps.solve(rho)
    ptr, col, val = ps.plan_rows(ks)
    assert ptr.shape == (len(ks) + 1,) and ptr[0] == 0 and np.all(np.diff(ptr) >= 0)
    assert col.dtype == np.int32 and np.all(val >= 0)
    assert ptr[-2] == ptr[-1] and ptr[-4] == ptr[-3]  # the -1 rows are empty
    Z = sp.csr_matrix((val, col.astype(np.int64), ptr), shape=(len(ks), S * S))
    for _ in range(3):
        X = rng.random((S, 3))
        rho2 = np.abs(X[:, None, :] - X[None, :, :]).sum(-1)
        rf = rho2.ravel()
        ref = np.zeros(len(ks))
        ref[ks >= 0] = ps.plan_values(rho2, ks[ks >= 0])
        np.testing.assert_allclose(Z @ rf, ref, rtol=1e-14, atol=1e-15)
        np.testing.assert_array_equal((Z @ rf)[ks < 0], 0.0)
    lhs = rows[pi[ks[ks >= 0]]] - np.minimum(rows[pi[ks[ks >= 0]]], rows[pj[ks[ks >= 0]]])
    src_mass = np.asarray(Z[np.flatnonzero(ks >= 0)].sum(1)).ravel()
    np.testing.assert_allclose(src_mass, lhs.sum(1), atol=1e-12)  # the reduced problem's mass
    up_ptr, up_col, up_val = ps.plan_rows(ks, upper=True)
    np.testing.assert_array_equal(up_ptr, ptr)
    np.testing.assert_array_equal(up_val, val)
    assert np.all(up_col // S <= up_col % S)  # every arc in the upper triangle or on the diagonal
    np.testing.assert_array_equal(np.sort(np.stack([col // S, col % S]), axis=0), np.stack([up_col // S, up_col % S]))
    for bad in ([len(pi)], [-2], [[0]]):
        with pytest.raises(ValueError, match="plan_rows"):
            ps.plan_rows(np.array(bad))
    # rows copied from an earlier call for the same plans: the arrays of a call without it
    ks2 = ks.copy()
    ks2[::3] = rng.permutation(len(pi))[: len(ks2[::3])]
    ks2[5] = -1
    fresh = ps.plan_rows(ks2, upper=True)
    for prev in ((ks, up_ptr, up_col, up_val), (ks[:-1], up_ptr[:-1], up_col, up_val)):  # reused; wrong length: ignored
        again = ps.plan_rows(ks2, upper=True, previous=prev)
        for x, y in zip(again, fresh):
            assert x.dtype == y.dtype and x.tobytes() == y.tobytes()


@pytest.mark.parametrize("seed", range(3))
def test_pricing_skip_gives_the_values_and_trees_of_pricing_every_pair(seed, monkeypatch):
    """A pair whose pricing is skipped (docs/method.md#pricing-skip) returns what pricing it would: the
    same value and value-before bits and the same stored tree as a solver without keys, over a
    sequence of small and large changes of rho; skips happen after small changes, none right after
    a cold solve, and every returned value is the LP optimum (POT)."""
    import rdabs.metric.wasserstein as wmod

    rows, rho, rng = _rows_and_metric(seed, D=30, S=10, sparsity=0.5)
    pi, pj = np.triu_indices(len(rows), 1)
    monkeypatch.setattr(wmod, "SKIP_PRICING", False)
    plain = PairSolver(rows, pi, pj)
    monkeypatch.setattr(wmod, "SKIP_PRICING", True)
    keyed = PairSolver(rows, pi, pj)
    assert plain.key.size == 0 and keyed.key.shape == (len(pi),)
    skipped = []
    for step in range(8):
        v0, b0 = plain.solve(rho, return_before=True)
        v1, b1 = keyed.solve(rho, return_before=True)
        assert v0.tobytes() == v1.tobytes() and np.array_equal(b0, b1, equal_nan=True)
        assert plain.par.tobytes() == keyed.par.tobytes() and plain.flow.tobytes() == keyed.flow.tobytes()
        assert plain.last["skipped"] == 0 and keyed.last["pivots"] == plain.last["pivots"]
        skipped.append(keyed.last["skipped"])
        if step % 3 == 0:
            for q in rng.choice(len(pi), size=5, replace=False):
                ref = ot.emd2(rows[pi[q]], rows[pj[q]], rho)
                assert v1[q] == pytest.approx(ref, abs=1e-12)
        X = rng.random((rows.shape[1], 2))
        size = 0.5 if step % 4 == 3 else 1e-4  # mostly small moves, now and then a large one
        rho = rho + size * np.abs(X[:, None, :] - X[None, :, :]).sum(-1)
    assert skipped[0] == 0 and max(skipped) > 0


@pytest.mark.parametrize("seed", range(3))
def test_trivial_pairs_are_decided_without_the_simplex_and_equal_the_lp(seed):
    """docs/method.md#trivial-pairs: equal laws (W = 0) and pairs with one atom on either side of the
    (reduced) problem (W = sum_j b_j rho(s, t_j)) take no simplex solve and equal the LP on the
    unreduced laws."""
    rng = np.random.default_rng(seed)
    S = 10
    X = rng.random((S, 2))
    rho = np.abs(X[:, None, :] - X[None, :, :]).sum(-1)
    laws = []
    for _ in range(6):  # point masses
        p = np.zeros(S)
        p[rng.integers(S)] = 1.0
        laws.append(p)
    for _ in range(6):  # a law and the same law with mass moved onto one of its states (one sink after reduction)
        p = rng.dirichlet(np.ones(S)) * (rng.random(S) < 0.6)
        p[rng.integers(S)] += 0.1
        p /= p.sum()
        q = 0.5 * p
        q[rng.integers(S)] += 0.5
        laws += [p, q]
    laws.append(laws[-1].copy())  # an equal pair
    rows = np.array(laws)
    pi, pj = np.triu_indices(len(rows), 1)
    for reduce in (True, False):
        ps = PairSolver(rows, pi, pj, reduce=reduce)
        sizes = ps.sizes
        one = (sizes.min(1) <= 1) if reduce else (sizes.min(1) == 1)
        assert one.sum() >= 20 and not np.any(ps._lp[one])
        vals = ps.solve(rho, subset=np.flatnonzero(one))
        assert ps.last["simplex"] == 0 and ps.last["pivots"] == 0
        for t, q in enumerate(np.flatnonzero(one)):
            assert vals[t] == pytest.approx(_linprog_w(rows[pi[q]], rows[pj[q]], rho), rel=1e-12, abs=1e-14)
        if reduce:  # the equal pair (the last one) has no mass left to move
            assert one[-1] and tuple(sizes[-1]) == (0, 0) and vals[-1] == 0.0


@pytest.mark.parametrize("mass_kind", MASS_KINDS)
def test_staircase_is_the_crash_when_every_cost_is_equal(mass_kind):
    """docs/method.md#constant-cost-crash: with a constant cost matrix the staircase builds the tree
    the least-cost crash builds (parents and flows bit for bit), on the
    quantized masses the pair solver uses, ties between partial sums included ("equal")."""
    from rdabs.metric.transport import WS_FLOATS, WS_INTS, _crash_tree, _quantize, _staircase_tree

    rng = np.random.default_rng(11)
    for _ in range(300):
        m, k = int(rng.integers(2, 13)), int(rng.integers(2, 13))
        a, b = _masses(rng, m, mass_kind), _masses(rng, k, mass_kind)
        _quantize(a, b, m, k)
        N = m + k
        C = np.full(m * k, float(rng.choice([0.0, 1.0, 20.0, 1.0 / 3.0])))
        out = []
        for staircase in (False, True):
            ws_i = np.full(WS_INTS * N + 1, -7, np.int64)
            ws_f = np.full(WS_FLOATS * N, np.nan)
            if staircase:
                _staircase_tree(m, k, a, b, ws_i[:N], ws_f[N : 2 * N])
            else:
                assert _crash_tree(C, m, k, a, b, ws_i, ws_f)
            out.append((ws_i[:N].copy(), ws_f[N : 2 * N].copy()))  # parents, flows (root: -1, 0)
        np.testing.assert_array_equal(out[1][0], out[0][0])
        assert out[1][1].tobytes() == out[0][1].tobytes()


def test_cold_solve_at_a_constant_cost_is_optimal_with_no_pivot():
    """A cold solve where every cost of a reduced problem is the same (the metric's first round, at
    the upper bound off the diagonal) moves all the reduced mass at that cost: ``W = M * TV(p, q)``,
    equal to POT, with no pivot; later warm solves from those trees equal cold ones at the new costs."""
    rng = np.random.default_rng(3)
    S, M = 12, 20.0
    rows = rng.dirichlet(np.ones(S), size=9) * (rng.random((9, S)) < 0.7)
    rows[:, 0] += 0.05
    rows /= rows.sum(1, keepdims=True)
    pi, pj = np.triu_indices(len(rows), 1)
    rho0 = np.full((S, S), M)
    np.fill_diagonal(rho0, 0.0)
    ps = PairSolver(rows, pi, pj, reduce=True)
    v0 = ps.solve(rho0)
    assert ps.last["pivots"] == 0 and ps.last["cold"] > 0
    tv = 0.5 * np.abs(rows[pi] - rows[pj]).sum(1)
    np.testing.assert_allclose(v0, M * tv, rtol=1e-13, atol=1e-14)
    X = rng.random((S, 2))
    rho = np.abs(X[:, None, :] - X[None, :, :]).sum(-1)
    warm = ps.solve(rho)
    cold = PairSolver(rows, pi, pj, reduce=True).solve(rho)
    np.testing.assert_allclose(warm, cold, rtol=1e-12, atol=1e-14)
    for q in range(0, len(pi), 7):
        assert warm[q] == pytest.approx(ot.emd2(rows[pi[q]], rows[pj[q]], rho), abs=1e-12)


@pytest.mark.parametrize("seed", range(3))
def test_hausdorff_update_from_the_plan_store_is_the_update_on_the_plan_table(seed):
    """:func:`hausdorff_plans_rows` (the full sweep of docs/method.md#frozen-selections without the
    (D, D) table) equals :func:`update_hausdorff_compact` on :meth:`PairSolver.plan_table` bit for bit,
    both triangles, and its selections are those of :func:`hausdorff_selection_rows` on that table
    (row-major law pair, -1 for equal laws; the reward term), for any split of the rows; with laws
    shared between states, equal laws in two states and integer rewards (ties)."""
    rng = np.random.default_rng(seed)
    S, A, D, g = 9, 3, 11, 0.9
    rows = rng.dirichlet(np.ones(S), size=D) * (rng.random((D, S)) < 0.5)
    rows[:, rng.integers(S)] += 0.1
    rows /= rows.sum(1, keepdims=True)
    idx = rng.integers(0, D, size=(S, A))
    R = rng.integers(0, 3, size=(S, A)).astype(float)
    cnt, oidx, orew = compact_actions(idx.ravel(), R.ravel(), full_layout(S, A)[0])
    X = rng.integers(0, 4, size=(S, 2)).astype(float)
    rho = np.abs(X[:, None] - X[None]).sum(-1)
    pi, pj = np.triu_indices(D, 1)
    ps = PairSolver(rows, pi, pj)
    ps.solve(rho)
    rho2 = rho + rng.random((S, S))  # plans optimal at rho, evaluated at another (symmetric) rho
    rho2 = np.minimum(rho2, rho2.T)
    np.fill_diagonal(rho2, 0.0)
    T = ps.plan_table(rho2, D)
    ref = update_hausdorff_compact(T, cnt, oidx, orew, g)
    n = S * (S - 1) // 2
    si, sj, sc = np.empty(n, np.int64), np.empty(n, np.int64), np.empty(n)
    hausdorff_selection_rows(T, cnt, oidx, orew, g, 0, S, si, sj, sc)
    i, j = np.minimum(si, sj), np.maximum(si, sj)
    ks_ref = np.where(i == j, -1, i * D - (i * (i + 1)) // 2 + j - i - 1)
    assert np.any(ks_ref == -1)  # some selected option pair has equal laws
    store = (ps.sup_off, ps.sup_idx, ps.nsrc, ps.arc_off, ps.par, ps.flow)
    out, ks, c = np.full((S, S), np.nan), np.full(n, -7, np.int64), np.full(n, np.nan)
    for lo, hi in ((0, 4), (4, 5), (5, S)):
        hausdorff_plans_rows(rho2, cnt, oidx, orew, g, D, store, lo, hi, out, ks, c)
    assert out.tobytes() == ref.tobytes()
    np.testing.assert_array_equal(ks, ks_ref)
    assert c.tobytes() == sc.tobytes()
