"""Theorem 1 certificate (paper Def. 4, Theorem 1, App. A) on small SysAdmin (N = 3) and a random MDP,
with the pair metric from an independent same-action Ferns iteration with exact OT (conftest)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import ferns_metric, hausdorff_reference, metric_case, soft_rung_arrays, sysadmin3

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


def reference_certificate(P, R, gamma, enc, dec, Qbar, V_star, D_H, rho):
    """Loop transcription of the certificate for the flat code (rdabs.plan.certificate docstring)."""
    S, A, _ = P.shape
    K = enc.shape[1]
    U = sorted({int(g) // A for g in dec})
    nu_S = np.zeros((S, len(U)))
    for s in range(S):
        for a in range(A):
            for z in range(K):
                nu_S[s, U.index(int(dec[z]) // A)] += enc[s * A + a, z] / A
    Qg = enc @ Qbar
    Vbar = np.array([max(Qg[u * A + a] for a in range(A)) for u in U])
    W = nu_S @ Vbar
    TW = np.array([max(R[s, a] + gamma * sum(P[s, a, t] * W[t] for t in range(S)) for a in range(A)) for s in range(S)])
    learning = max(abs(TW[u] - Vbar[j]) for j, u in enumerate(U))  # Tdag = L T Gamma, L = read-out
    delta_H = max(sum(nu_S[s, j] * D_H[s, u] for j, u in enumerate(U)) for s in range(S))
    true = np.max(np.abs(W - V_star))
    excess = max(abs(W[s] - W[t]) - rho[s, t] for s in range(S) for t in range(S))
    return dict(
        learning_term=learning,
        abstraction_term=delta_H,
        bound=(learning + delta_H) / (1 - gamma),
        true_error=true,
        lipschitz_excess=excess,
    )


def _stages(d, betas, Ks, dup=0):
    return [Rung(b, *soft_rung_arrays(d, K, b, duplicate=dup)) for b, K in zip(betas, Ks)]


@pytest.mark.parametrize("case", ["sysadmin3", "random"])
def test_theorem1_bound_holds_at_every_checkpoint(case):
    P, R, gamma, d, rho, D_H = metric_case(case)
    n = d.shape[0]
    V, Q = value_iteration(P, R, gamma)
    ci = CertificateInputs(D_H=D_H, rho=rho)
    traces = {"base": base_trace(P, R, gamma, 40, V_star=V, Q_star=Q, certificate_inputs=ci)}
    for b in (0.5, 2.0, 8.0):
        for K in (2, n // 4, n // 2):
            traces[f"fixed b={b} K={K}"] = fixed_trace(
                P,
                R,
                gamma,
                Rung(b, *soft_rung_arrays(d, K, b, duplicate=1)),
                20,
                V_star=V,
                Q_star=Q,
                certificate_inputs=ci,
            )
    ladder = _stages(d, [0.5, 1.0, 2.0, 4.0, 8.0], [2, 3, n // 4, n // 3, n // 2], dup=1)
    for res in ("grounded", "abstract"):
        for sw in ("mu_average", "worst_case"):
            traces[f"adaptive {res} {sw}"] = adaptive_trace(
                P, R, gamma, ladder, 20, V_star=V, Q_star=Q, residual=res, switch_error=sw, certificate_inputs=ci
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
    assert np.all(traces["base"]["abstraction_term"] == 0)
    # base: Tdag = T, so the learning term is the grounded residual ||V_{k+1} - V_k||
    assert np.allclose(traces["base"]["learning_term"], traces["base"]["residual"], rtol=0, atol=1e-12)


@pytest.mark.parametrize("case", ["sysadmin3", "random"])
def test_trace_certificate_matches_loop_reference(case):
    P, R, gamma, d, rho, D_H = metric_case(case)
    S, A, _ = P.shape
    V, Q = value_iteration(P, R, gamma)
    ci = CertificateInputs(D_H=D_H, rho=rho)
    enc, dec, eps = soft_rung_arrays(d, 7, 2.0, duplicate=2)
    tr = fixed_trace(P, R, gamma, Rung(2.0, enc, dec, eps), 3, V_star=V, Q_star=Q, certificate_inputs=ci)
    # replay Qbar_k naively and compare the rows
    qbar = np.zeros(enc.shape[1])
    for k in range(len(tr["sweep"])):
        ref = reference_certificate(P, R, gamma, enc, dec, qbar, V, D_H, rho)
        for key, val in ref.items():
            assert tr[key][k] == pytest.approx(val, abs=1e-10), (k, key)
        direct = certificate(P, R, gamma, enc, dec, qbar, V_star=V, certificate_inputs=ci)
        for key, val in ref.items():
            assert direct[key] == pytest.approx(val, abs=1e-10), (k, key)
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
    rep_states, nu_S = flat_state_projection(enc, dec, A)
    assert rep_states.tolist() == g_S.tolist()
    assert np.array_equal(nu_S, np.eye(4)[f_S])
    V, _ = value_iteration(P, R, gamma)
    cert = certificate(P, R, gamma, enc, dec, np.zeros(4 * A), V_star=V, certificate_inputs={"D_H": D_H, "rho": rho})
    assert cert["abstraction_term"] == pytest.approx(max(D_H[s, g_S[f_S[s]]] for s in range(S)), abs=1e-14)
    # Qbar = 0: Gamma Vbar = 0, learning term = max_u max_a r(u, a)
    assert cert["learning_term"] == pytest.approx(R[g_S].max(axis=1).max(), abs=1e-14)
    assert cert["hypothesis_holds"] == 1.0


def test_hypothesis_failure_is_reported_not_hidden():
    """With a truncated (3-iteration) Ferns metric the value class is too small: Gamma Vbar leaves it
    at many checkpoints. The column must say so (checked against an independent Lipschitz test)."""
    P, R, gamma = sysadmin3()
    S, A, _ = P.shape
    d, rho = ferns_metric(P, R, gamma, tol=0.0, max_iter=3)
    D_H = hausdorff_reference(d, S, A)
    V, Q = value_iteration(P, R, gamma)
    enc, dec, eps = soft_rung_arrays(d, 8, 8.0)
    tr = fixed_trace(
        P,
        R,
        gamma,
        Rung(8.0, enc, dec, eps),
        10,
        V_star=V,
        Q_star=Q,
        certificate_inputs=CertificateInputs(D_H=D_H, rho=rho),
    )
    hyp = tr["hypothesis_holds"]
    assert (hyp == 0).sum() > len(hyp) // 2 and hyp[0] == 1.0  # Qbar = 0 is in every class
    qbar = np.zeros(enc.shape[1])
    for k in range(len(hyp)):
        ref = reference_certificate(P, R, gamma, enc, dec, qbar, V, D_H, rho)
        scale = 1e-9 * max(1.0, np.abs(enc @ qbar).max())
        assert hyp[k] == float(ref["lipschitz_excess"] <= scale), k
        Vg = (enc @ qbar).reshape(S, A).max(1)
        qbar = (R.reshape(-1) + gamma * P.reshape(S * A, S) @ Vg)[dec]
    # V* itself is not 1-Lipschitz w.r.t. the truncated rho
    assert np.max(np.abs(V[:, None] - V[None, :]) - rho) > 0.1


def test_certificate_inputs_validation():
    P, R, gamma = sysadmin3()
    V, Q = value_iteration(P, R, gamma)
    enc = np.full((32, 1), 1.0)
    with pytest.raises(ValueError, match="rho"):
        certificate(
            P,
            R,
            gamma,
            enc,
            np.array([0]),
            np.zeros(1),
            V_star=V,
            certificate_inputs={"D_H": np.zeros((8, 8)), "rho": -np.ones((8, 8))},
        )
    with pytest.raises(ValueError, match="certificate_inputs"):
        certificate(P, R, gamma, enc, np.array([0]), np.zeros(1), V_star=V, certificate_inputs=[1, 2])
