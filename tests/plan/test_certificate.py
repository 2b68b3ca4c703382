"""Theorem 1 certificate (paper Def. 4, Theorem 1, App. A) on small SysAdmin (N = 3) and a random MDP,
with the pair metric from an independent same-action Ferns iteration with exact OT (conftest)."""

from __future__ import annotations

import importlib

import numpy as np
import pytest
from conftest import (
    ferns_metric,
    flat,
    hausdorff_reference,
    metric_case,
    random_mdp,
    rg,
    soft_rung_arrays,
    sysadmin3,
)
from hypothesis import given, settings
from hypothesis import strategies as st

from rdabs.plan import (
    CertificateInputs,
    Rung,
    adaptive_trace,
    base_trace,
    certificate,
    fixed_trace,
    flat_state_projection,
    value_iteration,
)


def reference_certificate(P, R, gamma, enc, dec, Qbar, V_star, D_H, rho, d):
    """Loop transcription of both certificates for the flat code (rdabs.plan.certificate docstring)."""
    S, A, _ = P.shape
    n, K = enc.shape
    U = sorted({int(g) // A for g in dec})
    nu_S = np.zeros((S, len(U)))
    for s in range(S):
        for a in range(A):
            for z in range(K):
                nu_S[s, U.index(int(dec[z]) // A)] += enc[s * A + a, z] / A
    Qg = enc @ Qbar
    Vbar = np.array([max(Qg[u * A + a] for a in range(A)) for u in U])
    W = nu_S @ Vbar

    def backup(V):  # (B V)(x), x = s * A + a
        return np.array(
            [R[s, a] + gamma * sum(P[s, a, t] * V[t] for t in range(S)) for s in range(S) for a in range(A)]
        )

    BW = backup(W)
    TW = BW.reshape(S, A).max(axis=1)
    learning = max(abs(TW[u] - Vbar[j]) for j, u in enumerate(U))  # Tdag = L T Gamma, L = read-out
    delta_H = max(sum(nu_S[s, j] * D_H[s, u] for j, u in enumerate(U)) for s in range(S))
    true = np.max(np.abs(W - V_star))
    lip = max(abs(W[s] - W[t]) - rho[s, t] for s in range(S) for t in range(S))
    bellman = max(abs(BW[x] - BW[y]) - d[x, y] for x in range(n) for y in range(n))
    # pair level: Q_gr, F Q_gr = B V_gr, Q_next = nu (F Q_gr)[g]
    Vg = Qg.reshape(S, A).max(axis=1)
    FQ = backup(Vg)
    Q_next = enc @ FQ[dec]
    Q_star = backup(V_star)
    pair_learning = np.max(np.abs(Q_next - Qg))
    pair_abs = max(sum(enc[x, z] * d[x, dec[z]] for z in range(K)) for x in range(n))
    pair_excess = max(abs(FQ[x] - FQ[dec[z]]) - d[x, dec[z]] for x in range(n) for z in range(K) if enc[x, z] > 0)
    return dict(
        learning_term=learning,
        abstraction_term=delta_H,
        bound=(learning + delta_H) / (1 - gamma),
        true_error=true,
        lipschitz_excess=lip,
        bellman_excess=bellman,
        trivial_cap=np.max(np.abs(W)) + np.max(np.abs(V_star)),
        pair_learning_term=pair_learning,
        pair_abstraction_term=pair_abs,
        pair_bound=(pair_learning + pair_abs) / (1 - gamma),
        pair_bellman_excess=pair_excess,
        pair_trivial_cap=np.max(np.abs(Qg)) + np.max(np.abs(Q_star)),
        _BW_norm=np.max(np.abs(BW)),
        _W_norm=np.max(np.abs(W)),
    )


def _stages(d, betas, Ks, dup=0):
    return [Rung(b, *soft_rung_arrays(d, K, b, duplicate=dup)) for b, K in zip(betas, Ks)]


@pytest.mark.parametrize("case", ["sysadmin3", "random"])
def test_theorem1_bound_holds_at_every_checkpoint(case):
    P, R, gamma, d, rho, D_H = metric_case(case)
    n = d.shape[0]
    V, Q = value_iteration(*flat(P, R), gamma, row_groups=rg(P))
    ci = CertificateInputs(D_H=D_H, rho=rho, d=d)
    traces = {"base": base_trace(*flat(P, R), gamma, 40, V_star=V, Q_star=Q, certificate_inputs=ci, row_groups=rg(P))}
    for b in (0.5, 2.0, 8.0):
        for K in (2, n // 4, n // 2):
            traces[f"fixed b={b} K={K}"] = fixed_trace(
                *flat(P, R),
                gamma,
                Rung(b, *soft_rung_arrays(d, K, b, duplicate=1)),
                20,
                row_groups=rg(P),
                V_star=V,
                Q_star=Q,
                certificate_inputs=ci,
            )
    ladder = _stages(d, [0.5, 1.0, 2.0, 4.0, 8.0], [2, 3, n // 4, n // 3, n // 2], dup=1)
    for res in ("grounded", "abstract"):
        for sw in ("mu_average", "worst_case"):
            traces[f"adaptive {res} {sw}"] = adaptive_trace(
                *flat(P, R),
                gamma,
                ladder,
                20,
                row_groups=rg(P),
                V_star=V,
                Q_star=Q,
                residual=res,
                switch_error=sw,
                certificate_inputs=ci,
            )
    for name, tr in traces.items():
        hyp, ok = tr["hypothesis_holds"], tr["bound_holds"]
        assert set(np.unique(hyp)) <= {0.0, 1.0} and not np.isnan(tr["bound"]).any(), name
        # Theorem 1: where the hypothesis holds the bound must hold (a failure is a bug or a finding)
        bad = (hyp == 1) & ~(tr["true_error"] <= tr["bound"] + 1e-9 * max(1.0, np.abs(V).max()))
        assert not bad.any(), (name, np.flatnonzero(bad)[:5])
        assert np.array_equal(ok[hyp == 1], np.ones(int(hyp.sum()))), name
        assert hyp.mean() > 0.5, (name, hyp.mean())  # the check is not vacuous on a converged metric
        assert np.all(tr["abstraction_term"] >= 0) and np.all(tr["learning_term"] >= 0)
        # the pair-level certificate bounds q_error wherever its hypothesis holds
        phyp = tr["pair_hypothesis_holds"] == 1
        pbad = phyp & ~(tr["q_error"] <= tr["pair_bound"] + 1e-9 * max(1.0, np.abs(Q).max()))
        assert not pbad.any(), (name, np.flatnonzero(pbad)[:5])
        assert np.all(tr["pair_bound_holds"][phyp] == 1), name
        assert phyp.mean() > 0.5, (name, phyp.mean())
    assert np.all(traces["base"]["abstraction_term"] == 0)
    assert np.all(traces["base"]["pair_abstraction_term"] == 0)
    assert np.all(traces["base"]["pair_hypothesis_holds"] == 1)
    # base: Tdag = T, so the learning term is the grounded residual ||V_{k+1} - V_k||
    assert np.allclose(traces["base"]["learning_term"], traces["base"]["residual"], rtol=0, atol=1e-12)


@pytest.mark.parametrize("case", ["sysadmin3", "random"])
@pytest.mark.parametrize("sparse", [False, True])
def test_trace_certificate_matches_loop_reference(case, sparse):
    P, R, gamma, d, rho, D_H = metric_case(case)
    S, A, _ = P.shape
    V, Q = value_iteration(*flat(P, R), gamma, row_groups=rg(P))
    ci = CertificateInputs(D_H=D_H, rho=rho, d=d)
    enc, dec, eps = soft_rung_arrays(d, 7, 2.0, duplicate=2)
    if sparse:  # a kernel with a partial support (the sparse support path of the pair hypothesis)
        enc = np.where(enc < 0.1, 0.0, enc)
        enc /= enc.sum(axis=1, keepdims=True)
        assert 0 < np.count_nonzero(enc) < enc.size
    tr = fixed_trace(
        *flat(P, R), gamma, Rung(2.0, enc, dec, eps), 3, V_star=V, Q_star=Q, certificate_inputs=ci, row_groups=rg(P)
    )
    # replay Qbar_k naively and compare the rows
    qbar = np.zeros(enc.shape[1])
    for k in range(len(tr["sweep"])):
        ref = reference_certificate(P, R, gamma, enc, dec, qbar, V, D_H, rho, d)
        for key, val in ref.items():
            if key.startswith("_"):
                continue
            assert tr[key][k] == pytest.approx(val, abs=1e-10), (k, key)
        direct = certificate(*flat(P, R), gamma, enc, dec, qbar, V_star=V, certificate_inputs=ci, row_groups=rg(P))
        for key, val in ref.items():
            if key.startswith("_"):
                continue
            assert direct[key] == pytest.approx(val, abs=1e-10), (k, key)
        assert tr["hypothesis_holds"][k] == float(ref["bellman_excess"] <= 1e-9 * max(1.0, ref["_BW_norm"]))
        assert tr["bound_informative"][k] == float(ref["bound"] < ref["trivial_cap"])
        assert tr["pair_bound_informative"][k] == float(ref["pair_bound"] < ref["pair_trivial_cap"])
        Qg = enc @ qbar
        Vg = Qg.reshape(S, A).max(1)
        qbar = (R.reshape(-1) + gamma * P.reshape(S * A, S) @ Vg)[dec]


def test_deterministic_abstraction_error_is_sup_hausdorff_to_representative():
    """Def. 4 remark: for deterministic abstractions Delta_H = sup_s D_H(s, g_S(f_S(s)))."""
    P, R, gamma, d, rho, D_H = metric_case("sysadmin3")
    S, A, _ = P.shape
    f_S = np.array([0, 1, 1, 2, 1, 2, 2, 3])  # by number of machines up
    g_S = np.array([0, 1, 3, 7])
    enc = np.zeros((S * A, 4 * A))
    dec = np.zeros(4 * A, dtype=np.int64)
    for s in range(S):
        for a in range(A):
            enc[s * A + a, f_S[s] * A + a] = 1.0
    for c in range(4):
        for a in range(A):
            dec[c * A + a] = g_S[c] * A + a
    rep_states, nu_S = flat_state_projection(enc, dec, rg(P))
    assert rep_states.tolist() == g_S.tolist()
    assert np.array_equal(nu_S, np.eye(4)[f_S])
    V, _ = value_iteration(*flat(P, R), gamma, row_groups=rg(P))
    cert = certificate(
        *flat(P, R),
        gamma,
        enc,
        dec,
        np.zeros(4 * A),
        row_groups=rg(P),
        V_star=V,
        certificate_inputs={"D_H": D_H, "rho": rho, "d": d},
    )
    assert cert["abstraction_term"] == pytest.approx(max(D_H[s, g_S[f_S[s]]] for s in range(S)), abs=1e-14)
    # Qbar = 0: Gamma Vbar = 0, learning term = max_u max_a r(u, a)
    assert cert["learning_term"] == pytest.approx(R[g_S].max(axis=1).max(), abs=1e-14)
    assert cert["hypothesis_holds"] == 1.0


def test_hypothesis_failure_is_reported_not_hidden():
    """With a truncated (3-iteration) Ferns metric, d is not the fixed point: the Lipschitz proxy and
    the hypothesis itself (Bellman compatibility of d for Gamma Vbar) can disagree. Both columns must
    equal independent loop tests at every checkpoint, and the proxy must differ from the hypothesis
    somewhere (it is not the hypothesis)."""
    P, R, gamma = sysadmin3()
    S, A, _ = P.shape
    d, rho = ferns_metric(P, R, gamma, tol=0.0, max_iter=3)
    D_H = hausdorff_reference(d, S, A)
    V, Q = value_iteration(*flat(P, R), gamma, row_groups=rg(P))
    enc, dec, eps = soft_rung_arrays(d, 8, 8.0)
    tr = fixed_trace(
        *flat(P, R),
        gamma,
        Rung(8.0, enc, dec, eps),
        10,
        row_groups=rg(P),
        V_star=V,
        Q_star=Q,
        certificate_inputs=CertificateInputs(D_H=D_H, rho=rho, d=d),
    )
    hyp, lip = tr["hypothesis_holds"], tr["lipschitz_holds"]
    assert hyp[0] == 1.0  # Qbar = 0: B W = r, and |r(x) - r(y)| <= d(x, y)
    qbar = np.zeros(enc.shape[1])
    for k in range(len(hyp)):
        ref = reference_certificate(P, R, gamma, enc, dec, qbar, V, D_H, rho, d)
        assert hyp[k] == float(ref["bellman_excess"] <= 1e-9 * max(1.0, ref["_BW_norm"])), k
        assert lip[k] == float(ref["lipschitz_excess"] <= 1e-9 * max(1.0, ref["_W_norm"])), k
        Vg = (enc @ qbar).reshape(S, A).max(1)
        qbar = (R.reshape(-1) + gamma * P.reshape(S * A, S) @ Vg)[dec]
    assert (lip == 0).sum() > len(lip) // 2
    assert (hyp != lip).any()
    # V* itself is not 1-Lipschitz w.r.t. the truncated rho
    assert np.max(np.abs(V[:, None] - V[None, :]) - rho) > 0.1


def test_certificate_inputs_validation():
    P, R, gamma = sysadmin3()
    V, Q = value_iteration(*flat(P, R), gamma, row_groups=rg(P))
    enc = np.full((32, 1), 1.0)
    with pytest.raises(ValueError, match="rho"):
        certificate(
            *flat(P, R),
            gamma,
            enc,
            np.array([0]),
            np.zeros(1),
            row_groups=rg(P),
            V_star=V,
            certificate_inputs={"D_H": np.zeros((8, 8)), "rho": -np.ones((8, 8)), "d": np.zeros((32, 32))},
        )
    with pytest.raises(ValueError, match="certificate_inputs"):
        certificate(
            *flat(P, R), gamma, enc, np.array([0]), np.zeros(1), V_star=V, certificate_inputs=[1, 2], row_groups=rg(P)
        )


def tv_distortion(P, R, gamma, C):
    """``d(x, y) = |r(x) - r(y)| + gamma C sum_s' |P(s'|x) - P(s'|y)|``: Bellman-compatible for every
    ``||W||_inf <= C`` (paper App. C, bounded L-infinity classes), so the hypothesis of both
    certificates holds for any iterate bounded by C."""
    S, A, _ = P.shape
    P2, r = P.reshape(S * A, S), R.reshape(-1)
    return np.abs(r[:, None] - r[None, :]) + gamma * C * np.abs(P2[:, None, :] - P2[None, :, :]).sum(axis=2)


@settings(max_examples=25, deadline=None)
@given(
    S=st.integers(2, 5),
    A=st.integers(1, 3),
    K=st.integers(1, 6),
    beta=st.floats(0.0, 5.0),
    seed=st.integers(0, 2**16),
)
def test_both_certificates_never_violated_under_a_compatible_distortion(S, A, K, beta, seed):
    """With a distortion that is Bellman-compatible for every value bounded by C = max|r| / (1 - gamma)
    (every iterate from Q = 0 is), both hypotheses hold at every checkpoint and neither bound is ever
    violated: ||Gamma Vbar - V*|| <= bound and ||Q_gr - Q*|| <= pair_bound (Theorem 1 and its pair
    form, docs/method.md#pair-certificate)."""
    P, R, gamma = random_mdp(S, A, seed, sparsity=0.3, gamma=0.85)
    n = S * A
    C = np.abs(R).max() / (1 - gamma) + 1e-9
    d = tv_distortion(P, R, gamma, C)
    D_H = hausdorff_reference(d, S, A)
    rng = np.random.default_rng(seed)
    K = min(K, n)
    dec = rng.choice(n, size=K, replace=False)
    enc = np.exp(-beta * d[:, dec]) * rng.random((n, K))
    enc = np.maximum(enc, 1e-300)
    enc /= enc.sum(axis=1, keepdims=True)
    V, Q = value_iteration(*flat(P, R), gamma, row_groups=rg(P))
    ci = CertificateInputs(D_H=D_H, rho=np.zeros((S, S)), d=d)
    tr = fixed_trace(
        *flat(P, R), gamma, Rung(beta, enc, dec, 0.1), 6, V_star=V, Q_star=Q, certificate_inputs=ci, row_groups=rg(P)
    )
    for key in ("hypothesis_holds", "pair_hypothesis_holds", "bound_holds", "pair_bound_holds"):
        assert np.all(tr[key] == 1.0), (key, tr[key])
    scale = 1e-9 * max(1.0, np.abs(Q).max())
    assert np.all(tr["true_error"] <= tr["bound"] + scale)
    assert np.all(tr["q_error"] <= tr["pair_bound"] + scale)
    assert np.all(tr["value_error"] <= tr["pair_bound"] + scale)


def test_bellman_excess_matches_brute_force_and_uses_the_triangle_only_when_symmetric(monkeypatch):
    from rdabs.plan import bellman_excess

    rng = np.random.default_rng(3)
    b = rng.normal(size=9)
    d = np.abs(rng.normal(size=(9, 9)))
    brute = max(abs(b[x] - b[y]) - d[x, y] for x in range(9) for y in range(9))
    assert bellman_excess(b, d) == pytest.approx(brute, abs=0)
    sym = np.minimum(d, d.T)
    brute_sym = max(abs(b[x] - b[y]) - sym[x, y] for x in range(9) for y in range(9))
    assert bellman_excess(b, sym) == pytest.approx(brute_sym, abs=0)
    assert bellman_excess(b, sym, symmetric=True) == bellman_excess(b, sym, symmetric=False)
    # the numpy path (small n) and the compiled path (large n) give the same number bit for bit
    cm = importlib.import_module("rdabs.plan.certificate")

    rng = np.random.default_rng(4)
    b2, d2 = rng.normal(size=300) * 5, np.abs(rng.normal(size=(300, 300)))
    d2s = np.minimum(d2, d2.T)
    small = [bellman_excess(b2, d2), bellman_excess(b2, d2s)]
    monkeypatch.setattr(cm, "NUMPY_MAX_PAIRS", 0)
    assert [bellman_excess(b2, d2), bellman_excess(b2, d2s)] == small
    assert bellman_excess(b, d) == pytest.approx(brute, abs=0)
    with pytest.raises(ValueError, match="not finite"):
        bellman_excess(np.array([np.nan, 0.0]), np.zeros((2, 2)))
    with pytest.raises(ValueError, match="shape|must be"):
        bellman_excess(b, d[:3])


def test_bound_holds_allows_rounding_at_a_tight_bound():
    """One absorbing state with reward 0.3, gamma = 0.2, the iterate Q = 0 of the identity abstraction:
    the bound ||T 0 - 0|| / (1 - gamma) = r / (1 - gamma) is tight, true_error = ||0 - V*|| with
    V* = r / (1 - gamma) exactly. Rounded, the bound fl(0.3 / fl(0.8)) = 0.37499999999999994 is one
    unit below V*, the correctly rounded 0.375 of the exact quotient: without the float tolerance the
    certificate would report a violation of a bound that holds with equality."""
    from fractions import Fraction

    r, gamma = 0.3, 0.2
    v_star = float(Fraction(r) / (1 - Fraction(gamma)))  # independent: exact rational arithmetic
    assert v_star == 0.375
    P, R, rg = np.ones((1, 1)), np.array([r]), np.array([0, 1])  # one state, one choice
    zero = np.zeros((1, 1))
    inputs = CertificateInputs(D_H=zero, rho=zero, d=zero)
    out = certificate(
        P,
        R,
        gamma,
        np.ones((1, 1)),
        [0],
        np.zeros(1),
        row_groups=rg,
        V_star=np.array([v_star]),
        certificate_inputs=inputs,
    )
    assert out["true_error"] == 0.375 and out["bound"] == 0.37499999999999994  # the rounding really happens
    assert out["bound_holds"] == 1.0
    # the pair-level bound is tight the same way: ||Q_next - 0|| / (1 - gamma) against ||0 - Q*||
    assert out["pair_bound"] < np.abs(r + gamma * v_star)
    assert out["pair_bound_holds"] == 1.0
    # a real violation (V* one percent above) is still reported
    far = certificate(
        P,
        R,
        gamma,
        np.ones((1, 1)),
        [0],
        np.zeros(1),
        row_groups=rg,
        V_star=np.array([0.375 * 1.01]),
        certificate_inputs=inputs,
    )
    assert far["bound_holds"] == 0.0


@pytest.mark.parametrize("case", ["sysadmin3", "random"])
def test_pair_support_read_by_blocks_equals_the_kept_copy(case, monkeypatch):
    """Above rdabs.plan.certificate.SUPPORT_COPY_MAX_BYTES a rung keeps no d[:, reps] copy and the
    test reads d by blocks of rows at each checkpoint: the same values, so the same trace, bit for bit
    (the kept copy is the path test_trace_certificate_matches_loop_reference checks against a loop)."""
    cm = importlib.import_module("rdabs.plan.certificate")
    P, R, gamma, d, rho, D_H = metric_case(case)
    V, Q = value_iteration(*flat(P, R), gamma, row_groups=rg(P))
    ci = CertificateInputs(D_H=D_H, rho=rho, d=d)
    enc, dec, eps = soft_rung_arrays(d, 7, 2.0, duplicate=2)
    assert np.all(enc > 0)  # the dense support

    def trace():
        return fixed_trace(
            *flat(P, R), gamma, Rung(2.0, enc, dec, eps), 3, V_star=V, Q_star=Q, certificate_inputs=ci, row_groups=rg(P)
        )

    kept = trace()
    monkeypatch.setattr(cm, "SUPPORT_COPY_MAX_BYTES", 0)
    blocks = trace()
    assert set(kept) == set(blocks)
    for key in kept:
        assert np.array_equal(np.asarray(kept[key]), np.asarray(blocks[key]), equal_nan=True), key
    assert np.any(np.asarray(kept["pair_hypothesis_holds"]) >= 0)


# -- the pruned all-pairs test over a trace's checkpoints (docs/method.md#certificate-pruning) --------


def _tracker_case(n, seed, symmetric):
    """Random points in the plane: ``d`` their distances (scaled entry by entry when not symmetric),
    law groups, and a vector ``0.8 x`` of their first coordinate (0.8-Lipschitz for ``d``)."""
    rng = np.random.default_rng(seed)
    groups = rng.integers(0, n // 3, size=n)
    pts = rng.normal(size=(n, 2)) * 3.0
    d = np.sqrt(((pts[:, None, :] - pts[None, :, :]) ** 2).sum(-1))
    if not symmetric:
        d = d * rng.uniform(0.9, 1.1, size=(n, n))
    np.fill_diagonal(d, 0.0)
    return rng, d, groups, 0.8 * pts[:, 0]


@pytest.mark.parametrize("n, symmetric", [(40, True), (40, False), (1100, True), (1100, False)])
def test_tracker_gives_the_all_pairs_maximum_bit_for_bit_and_skips_rows(n, symmetric):
    """Against the one-pass test (itself tested against a brute force above) on a sequence that settles
    towards a Lipschitz vector and jumps away from it every 20 calls, on both paths (numpy below
    NUMPY_MAX_PAIRS, compiled above): the same float at every call, and most rows skipped."""
    cm = importlib.import_module("rdabs.plan.certificate")
    rng, d, groups, target = _tracker_case(n, 7, symmetric)
    tracker = cm.BellmanExcessTracker(d, symmetric, groups)
    b = target + rng.normal(size=n)
    seen = []
    for t in range(60):
        if t % 20 == 10:
            b = b + rng.normal(size=n)  # a jump: violations appear
        b = target + 0.5 * (b - target)
        got = tracker(b)
        assert got == cm.bellman_excess(b, d, symmetric=symmetric), t
        seen.append(got)
    assert tracker.calls == 60
    assert tracker.rows_evaluated < 0.5 * 60 * n  # pruning happened (every row at most once per call)
    assert max(seen) > 0.0 and min(seen) == 0.0  # violated and satisfied calls (the test is not vacuous)


def test_tracker_catches_a_violation_reached_by_small_drifts():
    """A pair of different laws with slack 0.05 at the first call; 1e-3 steps move it past its distance
    over many calls in which its row is skipped: the tracker must report the excess when it appears."""
    cm = importlib.import_module("rdabs.plan.certificate")
    n = 30
    d = np.full((n, n), 10.0)
    np.fill_diagonal(d, 0.0)
    d[3, 17] = d[17, 3] = 1.0
    groups = np.arange(n)
    b = np.zeros(n)
    b[17] = 0.95  # |b3 - b17| - d = -0.05
    tracker = cm.BellmanExcessTracker(d, True, groups)
    values = []
    for _ in range(120):
        b = b.copy()
        b[17] += 1e-3
        b[(_ % (n - 1)) + (_ % (n - 1) >= 17)] += 1e-4  # other rows drift too
        got = tracker(b)
        assert got == cm.bellman_excess(b, d, symmetric=True)
        values.append(got)
    assert values[0] == 0.0 and values[-1] > 0.06  # 0.95 + 0.12 - 1.0 at the end
    assert tracker.rows_evaluated < 120 * n / 2


def test_tracker_drops_groups_with_too_many_same_law_pairs_and_stays_exact():
    cm = importlib.import_module("rdabs.plan.certificate")
    rng, d, _, _ = _tracker_case(200, 2, True)
    groups = np.zeros(200, dtype=np.int64)  # one law for 195 choices: 37,830 ordered pairs > 64 per row
    groups[:5] = np.arange(1, 6)
    tracker = cm.BellmanExcessTracker(d, True, groups)
    assert tracker.pi.size == 0 and np.array_equal(tracker.groups, np.arange(200))
    for _ in range(5):
        b = rng.normal(size=200)
        assert tracker(b) == cm.bellman_excess(b, d, symmetric=True)
    kept = cm.BellmanExcessTracker(d, True, np.repeat(np.arange(50), 4))  # 12 pairs per group of 4: kept
    assert kept.pi.size == 50 * 12
    with pytest.raises(ValueError, match="groups must have shape"):
        cm.BellmanExcessTracker(d, True, np.zeros(3))


def test_same_law_groups_are_the_classes_of_identical_rows_dense_and_sparse():
    import scipy.sparse as sp

    cm = importlib.import_module("rdabs.plan.certificate")
    rng = np.random.default_rng(5)
    base = rng.dirichlet(np.ones(6), size=7) * (rng.random((7, 6)) < 0.5)
    base[:, 0] += 1.0 - base.sum(axis=1)
    P = base[rng.integers(0, 7, size=40)]
    P[11, :] = P[12, :] + np.array([1e-17, 0, 0, 0, 0, -1e-17]) * 0  # still identical
    P[13, 0] = np.nextafter(P[13, 0], 2.0)  # one ulp apart: a different law
    brute = [[bool(np.array_equal(P[x], P[y])) for y in range(40)] for x in range(40)]
    for M in (P, sp.csr_matrix(P)):
        lab = cm.same_law_groups(M)
        assert lab.shape == (40,) and lab.dtype == np.int64
        assert [[bool(lab[x] == lab[y]) for y in range(40)] for x in range(40)] == brute
