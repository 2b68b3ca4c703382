"""Structured solver (Algorithm 1): monotone descent, exact objective, limits."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from rd_helpers import random_metric

from rdabs.rd import fit_structured, structured_objective

SETTINGS = settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
LN2 = np.log(2.0)


def brute_force_objective(nu_S, nu_A, g, D, S, A, beta, lam):
    """L from the 4-D joint p(s, a, sbar, abar) = mu nu_S nu_A, written out directly (nats)."""
    n = S * A
    Sb, Ab = g.shape
    p = np.zeros((S, A, Sb, Ab))
    for s in range(S):
        for a in range(A):
            p[s, a] = nu_S[s][:, None] * nu_A[s * A + a][None, :] / n
    pi = p.sum(axis=(0, 1, 3))
    # I(Sbar; S)
    p_s_sb = p.sum(axis=(1, 3))
    i_s = sum(
        p_s_sb[s, u] * np.log(p_s_sb[s, u] / (pi[u] / S)) for s in range(S) for u in range(Sb) if p_s_sb[s, u] > 0
    )
    # I(Abar; S,A | Sbar) = sum p log [ p(x, sbar, abar) p(sbar) / (p(x, sbar) p(sbar, abar)) ]
    p_x_sb = p.sum(axis=3)
    p_sb_ab = p.sum(axis=(0, 1))
    i_a = 0.0
    for s in range(S):
        for a in range(A):
            for u in range(Sb):
                for b in range(Ab):
                    v = p[s, a, u, b]
                    if v > 0:
                        i_a += v * np.log(v * pi[u] / (p_x_sb[s, a, u] * p_sb_ab[u, b]))
    dist = sum(
        p[s, a, u, b] * D[s * A + a, g[u, b]] for s in range(S) for a in range(A) for u in range(Sb) for b in range(Ab)
    )
    return i_s, i_a, dist, i_s + lam * i_a + beta * dist


problems = st.tuples(
    st.integers(2, 7),  # S
    st.integers(1, 3),  # A
    st.integers(1, 4),  # Sb
    st.integers(1, 3),  # Ab
    st.integers(0, 1000),  # seed
    st.floats(0.0, 20.0),  # beta
    st.sampled_from([0.0, 0.3, 1.0, 4.0]),  # lam
    st.sampled_from(["shared_state", "free"]),
)


@given(problems)
@SETTINGS
def test_objective_monotone_and_exact(prob):
    S, A, Sb, Ab, seed, beta, lam, mode = prob
    D = random_metric(S * A, dim=2, seed=seed)
    fit = fit_structured(
        D,
        S,
        A,
        beta,
        lam,
        n_abstract_states=Sb,
        n_abstract_actions=Ab,
        max_iter=40,
        tol=0.0,
        seed=seed,
        decoder_slices=mode,
    )
    obj = fit.objective
    assert np.all(np.diff(obj) <= 1e-9 * max(1.0, abs(obj[0])))
    i_s, i_a, dist, L = brute_force_objective(fit.nu_S, fit.nu_A, fit.decoder, D, S, A, beta, lam)
    assert obj[-1] == pytest.approx(L, abs=1e-9)
    assert fit.state_rate_bits == pytest.approx(max(0, i_s) / LN2, abs=1e-9)
    assert fit.action_rate_bits == pytest.approx(max(0, i_a) / LN2, abs=1e-9)
    assert fit.distortion == pytest.approx(dist, abs=1e-12)
    ev = structured_objective(fit.nu_S, fit.nu_A, fit.decoder, D, S, A, beta, lam)
    assert ev["objective"] == pytest.approx(L, abs=1e-9)
    np.testing.assert_allclose(fit.nu_S.sum(axis=1), 1.0)
    np.testing.assert_allclose(fit.nu_A.sum(axis=1), 1.0)
    if mode == "shared_state":  # every block's representatives share one concrete state
        assert np.all((fit.decoder // A) == (fit.decoder[:, :1] // A))


def test_large_lambda_kills_action_rate():
    S, A = 10, 3
    D = random_metric(S * A, dim=2, seed=4)
    kw = dict(n_abstract_states=4, n_abstract_actions=3, max_iter=300, tol=1e-12, seed=1)
    small = fit_structured(D, S, A, 8.0, 0.2, **kw)
    large = fit_structured(D, S, A, 8.0, 1e4, **kw)
    assert small.action_rate_bits > 0.1
    assert large.action_rate_bits < 1e-3


def test_lax_variant_has_deterministic_action_encoder():
    S, A = 8, 3
    D = random_metric(S * A, dim=2, seed=9)
    fit = fit_structured(D, S, A, 5.0, 0.0, n_abstract_states=3, n_abstract_actions=3, max_iter=100, seed=0)
    assert set(np.unique(fit.nu_A)) <= {0.0, 1.0}
    assert np.all(np.diff(fit.objective) <= 1e-9)


def test_large_beta_small_distortion_and_determinism():
    S, A = 6, 2
    D = random_metric(S * A, dim=2, seed=2)
    kw = dict(n_abstract_states=S, n_abstract_actions=A, max_iter=200, tol=1e-12, seed=3)
    a = fit_structured(D, S, A, 500.0, 1.0, **kw)
    b = fit_structured(D, S, A, 500.0, 1.0, **kw)
    assert a.nu_S.tobytes() == b.nu_S.tobytes() and a.decoder.tobytes() == b.decoder.tobytes()
    zero_beta = fit_structured(D, S, A, 0.0, 1.0, **kw)
    assert a.distortion < zero_beta.distortion
    assert zero_beta.state_rate_bits < 1e-6 and zero_beta.action_rate_bits < 1e-6


def test_init_and_validation():
    S, A = 3, 2
    D = random_metric(6, seed=0)
    nu_S = np.full((S, 2), 0.5)
    nu_A = np.full((6, 2), 0.5)
    g = np.array([[0, 1], [4, 5]])
    fit = fit_structured(D, S, A, 1.0, 1.0, n_abstract_states=2, n_abstract_actions=2, max_iter=5, init=(nu_S, nu_A, g))
    assert fit.objective.shape[0] >= 2
    with pytest.raises(ValueError, match=r"init nu_S must have shape \(3, 3\)"):
        fit_structured(D, S, A, 1.0, 1.0, n_abstract_states=3, n_abstract_actions=2, init=(nu_S, nu_A, g))
    with pytest.raises(ValueError, match="lam"):
        fit_structured(D, S, A, 1.0, -1.0, n_abstract_states=2, n_abstract_actions=2)
    with pytest.raises(ValueError, match="n_states"):
        fit_structured(D, 4, A, 1.0, 1.0, n_abstract_states=2, n_abstract_actions=2)
    with pytest.raises(ValueError, match="decoder_slices"):
        fit_structured(D, S, A, 1.0, 1.0, n_abstract_states=2, n_abstract_actions=2, decoder_slices="x")
