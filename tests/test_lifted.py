"""A quotient matrix read as its lift (rdabs.lifted.LiftedMatrix) gives every number the
formed lift gives: the certificate's excesses and abstraction terms, the homomorphism components, the
planning traces (docs/method.md#class-level-readers). The formed lift ``M_q[np.ix_(c, c)]`` and the
all-pairs computations on it are the independent reference; the comparisons are exact (``==``)."""

from __future__ import annotations

import importlib

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from rdabs.analysis.baselines import homomorphism_components
from rdabs.lifted import LiftedMatrix
from rdabs.plan import CertificateInputs, Rung, adaptive_trace, base_trace, fixed_trace, value_iteration
from rdabs.quotient import quotient
from tests.planted_models import planted_dense

cert = importlib.import_module(
    "rdabs.plan.certificate"
)  # the module (rdabs.plan.certificate is also a function's name)
evaluation = importlib.import_module("rdabs.plan.evaluation")


def _lifted(rng, m, n, *, symmetric, zero_diagonal=True):
    labels = np.concatenate([np.arange(m), rng.integers(0, m, n - m)])
    rng.shuffle(labels)
    A = rng.random((m, m))
    if symmetric:
        A = (A + A.T) / 2
    if zero_diagonal:
        np.fill_diagonal(A, 0.0)
    return LiftedMatrix(A, labels)


@settings(max_examples=150, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 7), st.integers(0, 12), st.booleans(), st.booleans())
def test_excesses_and_abstraction_terms_equal_the_formed_lift(seed, m, extra, symmetric, coarse):
    rng = np.random.default_rng(seed)
    n = m + extra
    L = _lifted(rng, m, n, symmetric=symmetric)
    F = L.toarray()
    b = rng.normal(size=n)
    if coarse:  # many exact ties between values
        b = np.round(b, 1)
    assert cert.bellman_excess(b, L) == cert.bellman_excess(b, F)
    assert cert.lipschitz_excess(b, L) == cert.lipschitz_excess(b, F)
    reps = rng.choice(n, rng.integers(1, n + 1), replace=False)
    nu = rng.random((n, reps.size))
    nu[rng.random(nu.shape) < 0.3] = 0.0
    nu[np.arange(n), rng.integers(0, reps.size, n)] += 0.1
    nu /= nu.sum(axis=1, keepdims=True)
    assert cert.pair_abstraction_error(nu, reps, L) == cert.pair_abstraction_error(nu, reps, F)
    M = sp.csr_matrix(nu)  # the sparse path (its own summation order)
    assert cert.pair_abstraction_error(M, reps, L) == cert.pair_abstraction_error(M, reps, F)
    assert cert.hausdorff_abstraction_error(nu, reps, L) == cert.hausdorff_abstraction_error(nu, reps, F)


def test_the_compiled_class_pass_equals_the_formed_lift(monkeypatch):
    """Above NUMPY_MAX_PAIRS classes the excess is one compiled pass (both triangles of an asymmetric
    M_q, one of a symmetric one); forced here on small sizes."""
    monkeypatch.setattr(cert, "NUMPY_MAX_PAIRS", 2)
    rng = np.random.default_rng(5)
    for symmetric in (True, False):
        for _ in range(20):
            L = _lifted(rng, 9, 30, symmetric=symmetric)
            b = rng.normal(size=30)
            assert cert.bellman_excess(b, L) == cert._blocked_excess(b, L.toarray())


@pytest.mark.parametrize("rel_tol", [1e-8, 0.25])
def test_homomorphism_components_equal_the_formed_lift(rel_tol):
    rng = np.random.default_rng(11)
    for trial in range(200):
        L = _lifted(rng, int(rng.integers(1, 8)), int(rng.integers(8, 20)), symmetric=bool(trial % 2),
                    zero_diagonal=trial % 3 != 0)  # fmt: skip
        if trial % 4 == 0:
            L.quotient[L.quotient < 0.6] = 0.0
        labels, count = homomorphism_components(L, rel_tol)
        ref_labels, ref_count = homomorphism_components(L.toarray(), rel_tol)
        assert count == ref_count and np.array_equal(labels, ref_labels)


def test_a_class_without_a_self_link_or_neighbour_falls_apart():
    """Two members of a class at distance 1 from everything (its own entry too): two components."""
    L = LiftedMatrix(np.array([[0.0, 1.0], [1.0, 1.0]]), [0, 1, 1, 0])
    labels, count = homomorphism_components(L)
    assert count == 3 and labels.tolist() == [0, 1, 2, 0]


def test_lifted_matrix_refuses_empty_classes_and_bad_labels():
    with pytest.raises(ValueError, match="class 1 of 2 has no member"):
        LiftedMatrix(np.zeros((2, 2)), [0, 0])
    with pytest.raises(ValueError, match="labels must lie in 0..1"):
        LiftedMatrix(np.zeros((2, 2)), [0, 2])
    with pytest.raises(ValueError, match="must be square"):
        LiftedMatrix(np.zeros((2, 3)), [0, 1])
    with pytest.raises(ValueError, match=r"certificate_inputs\.d\[0, 0\] \(on the quotient\) is negative"):
        cert.as_certificate_inputs(
            {"D_H": np.zeros((2, 2)), "rho": np.zeros((2, 2)), "d": LiftedMatrix(-np.ones((2, 2)), [0, 1, 1, 0])}, 2, 4
        )


def _planted_planning(seed):
    """A planted MDP, its quotient, class-level matrices (random, zero diagonal) and a rung whose
    encoder rows are equal within a class (as a lifted fit's are)."""
    P3, R2 = planted_dense(seed, S0=4, A=2, max_copies=3)
    S, A = R2.shape
    P = sp.csr_matrix(P3.reshape(S * A, S))
    R = R2.reshape(-1)
    rg = np.arange(0, S * A + 1, A, dtype=np.int64)
    q = quotient(rg, np.tile(np.arange(A), S), P, R)
    rng = np.random.default_rng(seed)
    d_q = rng.random((q.n_choices, q.n_choices)) * 5
    d_q = (d_q + d_q.T) / 2
    np.fill_diagonal(d_q, 0.0)
    H_q = rng.random((q.n_states, q.n_states)) * 5
    np.fill_diagonal(H_q, 0.0)
    rho_q = (H_q + H_q.T) / 2
    lazy = CertificateInputs(
        D_H=LiftedMatrix(H_q, q.state_class),
        rho=LiftedMatrix(rho_q, q.state_class),
        d=LiftedMatrix(d_q, q.choice_class),
    )
    formed = CertificateInputs(D_H=lazy.D_H.toarray(), rho=lazy.rho.toarray(), d=lazy.d.toarray())
    K = 3
    enc_q = rng.dirichlet(np.ones(K), size=q.n_choices)
    dec = rng.choice(S * A, K, replace=False)
    rung = Rung(beta=1.0, encoder=enc_q[q.choice_class], decoder=dec, error=0.1)
    return P, R, rg, lazy, formed, rung


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_planning_traces_with_a_lifted_metric_equal_those_with_the_formed_lift(seed):
    P, R, rg, lazy, formed, rung = _planted_planning(seed)
    gamma = 0.9
    V, Q = value_iteration(P, R, gamma, row_groups=rg)
    common = dict(row_groups=rg, V_star=V, Q_star=Q)
    rung2 = Rung(beta=2.0, encoder=rung.encoder, decoder=rung.decoder[:2], error=0.05)
    rung2.encoder = np.concatenate([rung.encoder[:, :1], rung.encoder[:, 1:].sum(1, keepdims=True)], axis=1)
    runs = {
        "base": lambda ci: base_trace(P, R, gamma, 20, certificate_inputs=ci, **common),
        "fixed": lambda ci: fixed_trace(P, R, gamma, rung, 20, certificate_inputs=ci, **common),
        "adaptive": lambda ci: adaptive_trace(P, R, gamma, [rung, rung2], 20, certificate_inputs=ci, **common),
    }
    for kind, run in runs.items():
        a, b = run(lazy), run(formed)
        assert sorted(a) == sorted(b)
        for col in a:
            assert np.array_equal(a[col], b[col], equal_nan=True), (kind, col)
        assert a.events == b.events


def test_sparse_policy_solve_equals_the_dense_one(monkeypatch):
    """Above DENSE_SOLVE_MAX_STATES a policy's system is factored sparse (SuperLU); on the same
    systems it agrees with the dense LAPACK solve to 1e-12 relative."""
    rng = np.random.default_rng(3)
    for S in (5, 40, 300):
        rows = np.repeat(np.arange(S), 3)
        cols = rng.integers(0, S, rows.size)
        P = sp.csr_matrix((rng.random(rows.size), (rows, cols)), shape=(S, S))
        P = sp.diags(1.0 / np.asarray(P.sum(axis=1)).ravel()) @ P
        r = rng.normal(size=S)
        dense = evaluation.solve_policy(sp.csr_matrix(P), r, 0.95)
        monkeypatch.setattr(evaluation, "DENSE_SOLVE_MAX_STATES", 0)
        sparse = evaluation.solve_policy(sp.csr_matrix(P), r, 0.95)
        monkeypatch.undo()
        assert np.max(np.abs(sparse - dense)) <= 1e-12 * np.max(np.abs(dense))
        v_ref = np.linalg.lstsq(np.eye(S) - 0.95 * P.toarray(), r, rcond=None)[0]
        assert np.allclose(sparse, v_ref, rtol=1e-10, atol=1e-12)
