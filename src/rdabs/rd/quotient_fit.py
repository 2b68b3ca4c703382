"""The flat fit on a bisimulation quotient, lifted to the full problem (docs/method.md#flat-ba-quotient).

:func:`rdabs.rd.fit_flat_weighted` runs the flat Blahut-Arimoto loop on the quotient's ``n_q``
pairs (weights ``choice_weights / n``) with grouped codes; this module

* :func:`lift_weighted_fit` - prunes it per original code and lifts it to the :class:`FlatFit` that
  :func:`rdabs.rd.fit_flat` returns on the full ``D = D_q[choice_class][:, choice_class]``;
* :func:`quotient_warm_start` - :func:`rdabs.rd.warm_start_init` of a lifted fit, on the quotient;
* :func:`lifted_distortion` - ``epsilon`` of a lifted encoder from ``D_q`` (no ``n x n`` array).
"""

from __future__ import annotations

import numpy as np

from rdabs import checks
from rdabs.rd.flat import FlatFit, WeightedFit, check_choice_class, representative_pairs
from rdabs.rd.validation import check_distortion

__all__ = ["lift_weighted_fit", "lifted_distortion", "quotient_warm_start"]


def _kept_codes(fit: WeightedFit, q_code):
    """Original codes kept by docs/method.md#pruning: ``q(z) > threshold`` per original code, else the
    lowest-index original code of the largest ``q(z)``."""
    keep_q = q_code > fit.prune_threshold
    kept = np.flatnonzero(keep_q[fit.code_class])
    if kept.size == 0:
        top = q_code == q_code.max()
        kept = np.flatnonzero(top[fit.code_class])[:1]
    return kept.astype(np.int64)


def lift_weighted_fit(fit: WeightedFit, D_q, *, full_encoder: bool = True) -> FlatFit:
    """The full problem's :class:`FlatFit` of a quotient fit (docs/method.md#flat-ba-quotient, #pruning).

    ``D_q`` (n_q, n_q) the quotient distortion the fit used. The pruned encoder (n, K_active) has a
    column for every kept original code (copies of their quotient code's column); rows with no kept
    mass go to the nearest kept representative (the first in code order among equals), as in
    :func:`rdabs.rd.prune`. ``full_encoder=False`` leaves ``encoder_full`` empty ``(n, 0)`` (it is
    ``n x K``; ``fit.encoder_q`` is the same information on the quotient).
    """
    D_q = check_distortion(D_q, "D_q")
    cc = fit.choice_class
    n, n_q = cc.shape[0], D_q.shape[0]
    if fit.encoder_q.shape[0] != n_q:
        raise ValueError(f"D_q has {n_q} rows but the fit has {fit.encoder_q.shape[0]} quotient pairs")
    mu = np.bincount(cc, minlength=n_q) / n
    kept = _kept_codes(fit, mu @ fit.encoder_q)
    decoder = fit.decoder_full[kept]
    enc_q = fit.encoder_q[:, fit.code_class[kept]]
    rs = enc_q.sum(axis=1)
    bad = ~(rs > 0)
    if bad.any():  # quotient rows, identical for every original pair of the class
        rows = np.flatnonzero(bad)
        j = np.argmin(D_q[np.ix_(rows, cc[decoder])], axis=1)
        enc_q[rows] = 0.0
        enc_q[rows, j] = 1.0
        rs = enc_q.sum(axis=1)
    encoder = enc_q[cc] / rs[cc][:, None]
    marginal = encoder.sum(axis=0) / n
    nu_full = fit.encoder_q[cc][:, fit.code_class] if full_encoder else np.zeros((n, 0))
    return FlatFit(
        encoder=encoder,
        decoder=decoder,
        marginal=marginal,
        encoder_full=nu_full,
        decoder_full=fit.decoder_full,
        outer_iterations=fit.outer_iterations,
        inner_iterations=fit.inner_iterations,
        converged=fit.converged,
        objective=fit.objective.copy(),
        beta=fit.beta,
        objective_initial=fit.objective_initial,
        inner_per_outer=fit.inner_per_outer.copy(),
        kept=kept,
    )


def quotient_warm_start(encoder_q, decoder_full, code_class, choice_class, D_q, eps: float = 1e-3):
    """:func:`rdabs.rd.warm_start_init` of the lifted previous fit, computed on the quotient.

    ``encoder_q`` (n_q, K_q) one original code's encoder per quotient code, ``decoder_full`` (K,)
    pairs, ``code_class`` (K,), ``choice_class`` (n,), ``D_q`` (n_q, n_q). The duplicates (codes
    whose pair appeared at an earlier code) are placed in code order at the farthest pair,
    ``argmax_x cover(x)`` with the lowest index, which is the representative of the lowest
    quotient pair with the largest cover (docs/method.md#flat-ba-quotient). The new quotient codes
    are the original codes with equal (old quotient code, class of the new pair), in order of first
    occurrence. Returns ``(code_class (K,), code_pairs (K,), init_encoder (n_q, K_q'))`` for
    :func:`rdabs.rd.fit_flat_weighted`.
    """
    D_q = check_distortion(D_q, "D_q")
    n_q = D_q.shape[0]
    cc = check_choice_class(choice_class, n_q)
    nu = checks.array("encoder_q", encoder_q, ndim=2, nonnegative=True)
    code_class = np.asarray(checks.index_array("code_class", code_class, nu.shape[1], kind="quotient code"), np.int64)
    K = code_class.shape[0]
    g = np.asarray(checks.index_array("decoder_full", decoder_full, cc.shape[0], shape=(K,), kind="pair index"))
    g = g.astype(np.int64).copy()
    eps = checks.real("eps", eps, minimum=0.0, maximum=1.0)
    rep = representative_pairs(cc)
    _, first = np.unique(g, return_index=True)
    is_first = np.zeros(K, dtype=bool)
    is_first[first] = True
    cover = D_q[:, np.unique(cc[g])].min(axis=1)
    dups = np.flatnonzero(~is_first)
    for i, z in enumerate(dups):
        if cover.max() <= 0.0:
            g[dups[i:]] = 0
            break
        j = int(np.argmax(cover))
        g[z] = rep[j]
        np.minimum(cover, D_q[:, j], out=cover)
    keys = code_class * n_q + cc[g]
    _, first, inverse = np.unique(keys, return_index=True, return_inverse=True)
    order = np.argsort(first, kind="stable")
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size)
    new_class = rank[inverse].astype(np.int64)
    w = np.bincount(new_class)
    new_nu = nu[:, code_class[first[order]]]
    new_nu = (1.0 - eps) * new_nu + eps / K
    new_nu /= (new_nu @ w)[:, None]
    return new_class, g, new_nu


def lifted_distortion(encoder, decoder, D_q, choice_class) -> float:
    """``epsilon = sum_x mu(x) sum_z nu(z|x) D[x, g(z)]`` (mu uniform) with ``D = D_q`` lifted by
    ``choice_class`` (docs/method.md#information): the same numbers as
    :func:`rdabs.rd.mean_distortion` on the full ``D``, without forming it."""
    D_q = check_distortion(D_q, "D_q")
    cc = check_choice_class(choice_class, D_q.shape[0])
    nu = checks.array("encoder", encoder, shape=(cc.shape[0], None), nonnegative=True)
    g = checks.index_array("decoder", decoder, cc.shape[0], shape=(nu.shape[1],), kind="choice index")
    return float(np.sum(nu * D_q[np.ix_(cc, cc[g])]) / nu.shape[0])
