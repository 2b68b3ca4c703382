"""The flat fit on a bisimulation quotient, lifted (docs/method.md#flat-ba-quotient): equal to fit_flat on the full D.

The reference is :func:`rdabs.rd.fit_flat` on the full ``D = D_q[choice_class][:, choice_class]``
(``n x n``, one code per pair); the fit under test runs on ``n_q`` pairs and grouped codes and is
lifted. Encoder, marginal and objective agree to 1e-12, the decoder, the kept codes and the
iteration counts exactly.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from planted_models import planted_dense

from rdabs.conventions import full_layout
from rdabs.quotient import from_dense, quotient
from rdabs.rd import (
    check_choice_class,
    fit_flat,
    fit_flat_weighted,
    information_diagnostics,
    lift_weighted_fit,
    lifted_distortion,
    mean_distortion,
    quotient_warm_start,
    warm_start_init,
)

TOL = 1e-12
LIMITS = dict(max_outer=30, max_inner=60)


def planted_mdp_metric(seed, S0=5, A=2, max_copies=3, gamma=0.9):
    """A random MDP with bisimilar copies of its states (shuffled), its quotient and the metric of the
    quotient (``rdabs.metric.compute_metric``). Returns ``(D_q, choice_class, n_states)``."""
    from rdabs.metric import compute_metric

    P, R = planted_dense(seed, S0, A, max_copies)
    S = P.shape[0]
    q = quotient(*from_dense(P, R))
    lay = q.layout
    res = compute_metric(
        lay.P, lay.R, gamma, row_groups=lay.row_groups, choice_action=lay.choice_action, tol=1e-12, max_iter=100000
    )
    return np.asarray(res.d), np.asarray(q.choice_class), S


def random_classes(n_q, n, seed):
    """``choice_class`` (n,) with every quotient pair used and representatives increasing."""
    rng = np.random.default_rng(seed)
    lab = np.concatenate([np.arange(n_q), rng.integers(0, n_q, n - n_q)])
    lab = lab[rng.permutation(n)]
    _, first, inv = np.unique(lab, return_index=True, return_inverse=True)
    rank = np.empty(n_q, dtype=np.int64)
    rank[np.argsort(first)] = np.arange(n_q)
    return rank[inv]


def distortion_problem(seed, n_q=10, n=25):
    """A non-metric quotient distortion (positive diagonal: some codes lose all posterior mass and are
    never re-decoded at large beta) and random classes."""
    rng = np.random.default_rng(100 + seed)
    return 3.0 * rng.random((n_q, n_q)), random_classes(n_q, n, seed)


def lifted_D(D_q, cc):
    return D_q[np.ix_(cc, cc)]


def assert_same_fit(lifted, full):
    assert lifted.n_active == full.n_active
    np.testing.assert_array_equal(lifted.kept, full.kept)
    np.testing.assert_array_equal(lifted.decoder, full.decoder)
    np.testing.assert_array_equal(lifted.decoder_full, full.decoder_full)
    assert (lifted.outer_iterations, lifted.inner_iterations, lifted.converged) == (
        full.outer_iterations,
        full.inner_iterations,
        full.converged,
    )
    np.testing.assert_array_equal(lifted.inner_per_outer, full.inner_per_outer)
    np.testing.assert_allclose(lifted.encoder, full.encoder, rtol=0, atol=TOL)
    np.testing.assert_allclose(lifted.marginal, full.marginal, rtol=0, atol=TOL)
    np.testing.assert_allclose(lifted.objective, full.objective, rtol=TOL, atol=TOL)
    np.testing.assert_allclose(lifted.objective_initial, full.objective_initial, rtol=TOL, atol=TOL)
    if lifted.encoder_full.shape[1]:
        np.testing.assert_allclose(lifted.encoder_full, full.encoder_full, rtol=0, atol=TOL)


def both_cold(D_q, cc, beta, **kw):
    full = fit_flat(lifted_D(D_q, cc), beta, **LIMITS, **kw)
    wfit = fit_flat_weighted(D_q, beta, choice_class=cc, **LIMITS, **kw)
    return wfit, lift_weighted_fit(wfit, D_q), full


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("beta", [0.0, 2.0, 20.0, 400.0])
def test_cold_fit_on_the_quotient_of_a_planted_mdp_lifts_to_the_full_fit(seed, beta):
    D_q, cc, S = planted_mdp_metric(seed)
    assert cc.size > D_q.shape[0]  # copies were planted
    _, lifted, full = both_cold(D_q, cc, beta)
    assert_same_fit(lifted, full)


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_pruning_acts_per_original_code(seed):
    D_q, cc = distortion_problem(seed)
    wfit, lifted, full = both_cold(D_q, cc, 50.0, prune_threshold=0.05)
    assert_same_fit(lifted, full)
    assert 1 < full.n_active < cc.size  # pruning removed codes
    # a quotient code whose summed marginal exceeds the threshold but one original code's does not
    mu = np.bincount(cc) / cc.size
    q_code = mu @ wfit.encoder_q
    assert ((q_code * wfit.code_weights > 0.05) & (q_code <= 0.05)).any()


@pytest.mark.parametrize("seed", [0, 2, 4, 5])
def test_argmax_fallback_and_rows_without_kept_mass(seed):
    D_q, cc = distortion_problem(seed)
    wfit, lifted, full = both_cold(D_q, cc, 400.0, prune_threshold=1.5)
    assert full.n_active == 1  # no code exceeds the threshold: the argmax code
    assert (full.encoder_full[:, full.kept].sum(axis=1) <= 0).any()  # rows sent to the nearest kept code
    assert_same_fit(lifted, full)


@pytest.mark.parametrize("seed", [0, 2, 4])
@pytest.mark.parametrize("beta", [400.0, 3000.0])
def test_codes_never_re_decoded_keep_their_own_pair(seed, beta):
    D_q, cc = distortion_problem(seed)
    wfit, lifted, full = both_cold(D_q, cc, beta, prune_threshold=0.01)
    never = ~wfit.redecoded[wfit.code_class]
    assert never.any()
    own = np.arange(cc.size)[never]
    assert (own != wfit.representatives[cc[own]]).any()  # some are not their class's representative
    np.testing.assert_array_equal(full.decoder_full[never], own)
    assert_same_fit(lifted, full)
    # their tiny posteriors (the marginal floor of one original code) agree entry by entry, relatively
    lf, ff = lifted.encoder_full, full.encoder_full
    normal = np.maximum(lf, ff) > 1e-290
    assert (normal & (ff < 1e-100)).any()
    np.testing.assert_allclose(lf[normal], ff[normal], rtol=1e-9, atol=0)


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
@pytest.mark.parametrize("beta", [1.0, 5.0])
def test_inner_stop_is_per_original_code_with_large_classes(seed, beta):
    """Three classes of about 20 pairs: the summed marginal of a class changes about 20 times as
    much as one code's, so a stop on the summed change would run more inner steps."""
    rng = np.random.default_rng(seed)
    cc = random_classes(3, 60, seed)
    pts = rng.random((3, 2))
    D_q = np.sqrt(((pts[:, None] - pts[None]) ** 2).sum(-1))
    full = fit_flat(lifted_D(D_q, cc), beta, max_outer=30, max_inner=2000)
    wfit = fit_flat_weighted(D_q, beta, choice_class=cc, max_outer=30, max_inner=2000)
    assert full.inner_per_outer.max() < 2000  # the tolerance stops the inner loop, not the cap
    assert_same_fit(lift_weighted_fit(wfit, D_q), full)


@pytest.mark.parametrize("seed", [0, 1])
def test_warm_ladder_on_the_quotient_lifts_to_the_full_warm_ladder(seed):
    """A warm ladder (docs/method.md#warm-vs-cold): every rung from the previous one, both ways."""
    D_q, cc, _ = planted_mdp_metric(seed)
    D = lifted_D(D_q, cc)
    full = wfit = None
    for beta in (0.0, 5.0, 30.0, 200.0):
        if full is None:
            full = fit_flat(D, beta, **LIMITS)
            wfit = fit_flat_weighted(D_q, beta, choice_class=cc, **LIMITS)
        else:
            full = fit_flat(D, beta, init=warm_start_init(full.encoder_full, full.decoder_full, D), **LIMITS)
            code_class, code_pairs, nu0 = quotient_warm_start(
                wfit.encoder_q, wfit.decoder_full, wfit.code_class, cc, D_q
            )
            wfit = fit_flat_weighted(
                D_q, beta, choice_class=cc, code_class=code_class, code_pairs=code_pairs, init_encoder=nu0, **LIMITS
            )
        assert_same_fit(lift_weighted_fit(wfit, D_q), full)


def test_warm_start_splits_a_group_whose_codes_share_a_pair():
    D_q, cc, _ = planted_mdp_metric(0)
    wfit = fit_flat_weighted(D_q, 0.0, choice_class=cc, **LIMITS)  # every code at the global medoid
    code_class, code_pairs, nu0 = quotient_warm_start(wfit.encoder_q, wfit.decoder_full, wfit.code_class, cc, D_q)
    assert code_class.max() + 1 > wfit.code_class.max() + 1
    D = lifted_D(D_q, cc)
    nu_ref, g_ref = warm_start_init(lift_weighted_fit(wfit, D_q).encoder_full, wfit.decoder_full, D)
    np.testing.assert_array_equal(code_pairs, g_ref)
    np.testing.assert_allclose(nu0[cc][:, code_class], nu_ref, rtol=0, atol=TOL)


def test_trivial_quotient_is_the_flat_fit():
    D_q, _ = distortion_problem(1, n_q=12, n=12)
    D_q = D_q + D_q.T
    np.fill_diagonal(D_q, 0.0)
    _, lifted, full = both_cold(D_q, np.arange(12), 7.0)
    assert_same_fit(lifted, full)


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 10_000),
    n_q=st.integers(1, 8),
    extra=st.integers(0, 12),
    beta=st.sampled_from([0.0, 0.5, 3.0, 30.0, 700.0]),
    metric=st.booleans(),
    threshold=st.sampled_from([1e-4, 0.03, 2.0]),
)
def test_lifted_fit_equals_full_fit_property(seed, n_q, extra, beta, metric, threshold):
    rng = np.random.default_rng(seed)
    cc = random_classes(n_q, n_q + extra, seed)
    if metric:
        pts = rng.random((n_q, 2))
        D_q = np.sqrt(((pts[:, None] - pts[None]) ** 2).sum(-1))
    else:
        D_q = rng.random((n_q, n_q))
    _, lifted, full = both_cold(D_q, cc, beta, prune_threshold=threshold)
    assert_same_fit(lifted, full)


def test_diagnostics_from_the_quotient_distortion_are_the_full_ones():
    D_q, cc, S = planted_mdp_metric(2)
    _, lifted, full = both_cold(D_q, cc, 20.0)
    D = lifted_D(D_q, cc)
    assert lifted_distortion(lifted.encoder, lifted.decoder, D_q, cc) == mean_distortion(
        lifted.encoder, lifted.decoder, D
    )
    rg = full_layout(S, 2)[0]
    a = information_diagnostics(lifted.encoder, lifted.decoder, D_q, rg, choice_class=cc)
    b = information_diagnostics(lifted.encoder, lifted.decoder, D, rg)
    assert a == b


def test_choice_class_must_have_increasing_representatives_and_no_empty_class():
    with pytest.raises(ValueError, match="increase"):
        check_choice_class(np.array([1, 0, 1]), 2)
    with pytest.raises(ValueError, match="no member"):
        check_choice_class(np.array([0, 0, 2]), 3)
    D_q = np.ones((2, 2))
    with pytest.raises(ValueError, match="one quotient pair"):
        fit_flat_weighted(
            D_q,
            1.0,
            choice_class=np.array([0, 1, 1]),
            code_class=np.array([0, 0]),
            code_pairs=np.array([0, 1]),
            init_encoder=np.full((2, 1), 0.5),
            **LIMITS,
        )
    with pytest.raises(ValueError, match="together"):
        fit_flat_weighted(D_q, 1.0, choice_class=np.array([0, 1]), code_class=np.array([0, 1]), **LIMITS)
