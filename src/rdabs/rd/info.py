"""Information and compression diagnostics of a flat abstraction (paper App. G; docs/method.md#information).

All quantities are in **bits**, with the reference measure ``mu`` uniform on the n choices (the
enabled state-action pairs, :mod:`rdabs.conventions`; ``x = s * |A| + a`` and ``n = |S||A|`` in the
full layout), so ``mu_S(s) = k_s / n``. The inputs are a (pruned) encoder ``nu`` (n, K), a decoder
``g`` (K,) of choice indices and the layout (``row_groups``: the choices of each state).

* Raw code rate I(X;Z) = sum_{x,z} mu(x) nu(z|x) log2(nu(z|x) / q(z)), with nu and q floored at 1e-15
  inside the logarithm and the result floored at 0.
* Joint-code split I(S;Z) + I(A;Z|S) (exact chain rule of I(X;Z); no paper number uses it).
* Decoder-projected split (Table 1, Figure 2, Table 2): each code is labelled by its representative
  g(z) = (ubar, abar), ubar the state of the choice g(z) and abar its action label, and with
  p(x, ubar, abar) = mu(x) sum_{z: g(z) = (ubar, abar)} nu(z|x):
      I(S,A; Sbar)        = sum p(x,ubar) log2[p(x,ubar) / (mu(x) p(ubar))]
      I(S,A; Abar | Sbar) = sum p(x,ubar,abar) log2[p(x,ubar,abar) p(ubar) / (p(x,ubar) p(ubar,abar))]
  (zero-mass terms skipped, each floored at 0). Their sum is I(X; (Sbar, Abar)) <= I(X; Z).
* Effective sizes 2^I and fractions: state 2^I(S,A;Sbar)/|S|, action 2^I(S,A;Abar|Sbar)/(n/|S|)
  (the mean number of choices per state; |A| in the full layout), total 2^(sum)/n = state * action,
  raw 2^I(X;Z)/n.
* Distortion epsilon = sum_x mu(x) sum_z nu(z|x) D[x, g(z)] (the mu-average decoder distortion).
"""

from __future__ import annotations

import numpy as np

from rdabs import checks
from rdabs import conventions as cv
from rdabs.rd.entropy import plogp_bits
from rdabs.rd.quotient_fit import lifted_distortion

LOG_FLOOR = 1e-15


def _check(encoder, decoder=None, row_groups=None, D=None, *, stochastic=True):
    """Validated ``(nu (n, K) float64, g (K,) int64 or None, D (n, n) or None)``.

    ``encoder``: finite, non-negative, non-empty, rows summing to 1 within
    :data:`rdabs.checks.ROW_SUM_ATOL` (``stochastic=False``: finite and non-negative only);
    ``decoder``: integer choice indices in ``[0, n)``, one per code; ``row_groups``: ``(S+1,)``
    integers from 0 to ``n``, every state owning a choice; ``D``: finite, non-negative ``(n, n)``.
    ``ValueError`` naming the argument otherwise.
    """
    if stochastic:
        nu = checks.stochastic_rows("encoder", encoder)
    else:
        nu = checks.array("encoder", encoder, ndim=2, nonnegative=True, allow_empty=False)
    n, K = nu.shape
    g = None
    if decoder is not None:
        g = checks.index_array("decoder", decoder, n, shape=(K,), kind="choice index")
    if row_groups is not None:
        rg = np.asarray(row_groups)
        if rg.ndim != 1 or rg.size < 2 or not np.issubdtype(rg.dtype, np.integer):
            raise ValueError(f"row_groups must be a 1-D integer array of length S + 1 >= 2, got shape {rg.shape}")
        if int(rg[0]) != 0 or int(rg[-1]) != n or (np.diff(rg) < 1).any():
            raise ValueError(
                f"row_groups must run from 0 to n = {n} encoder rows with every state owning a choice, "
                f"got {int(rg[0])}..{int(rg[-1])}"
            )
    if D is not None:
        D = checks.array("D", D, shape=(n, n), nonnegative=True)
    return nu, g, D


def merge_duplicate_codes(encoder, decoder):
    """Merge codes that share a representative (docs/method.md#choice-duplicates).

    The columns of codes with the same g(z) are added; the merged codes are ordered by the first
    occurrence of their representative. ``encoder`` (n, K) finite and non-negative (any column
    subset of an encoder), ``decoder`` (K,) pair indices. Returns ``(encoder (n, K'), decoder (K',))``.
    """
    nu, g, _ = _check(encoder, decoder, stochastic=False)
    return _merge_duplicate_codes(nu, g)


def _merge_duplicate_codes(nu, g):
    reps, first, inverse = np.unique(g, return_index=True, return_inverse=True)
    if reps.size == g.size:
        return nu.copy(), g.copy()
    order = np.argsort(first, kind="stable")  # classes in order of first occurrence
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size)
    lab = rank[inverse]
    perm = np.argsort(lab, kind="stable")
    starts = np.searchsorted(lab[perm], np.arange(order.size))
    merged = np.add.reduceat(nu[:, perm], starts, axis=1)
    return merged, reps[order].astype(np.int64)


def raw_rate_bits(encoder) -> float:
    """I(X;Z) in bits with mu uniform, nu and q floored at 1e-15 in the log, result floored at 0.

    ``encoder`` (n, K): rows are conditional laws nu(.|x) (finite, >= 0, sum 1 within
    :data:`rdabs.checks.ROW_SUM_ATOL`), n >= 1, K >= 1."""
    nu, _, _ = _check(encoder)
    return _raw_rate_bits(nu)


def _raw_rate_bits(nu) -> float:
    n = nu.shape[0]
    q = nu.sum(axis=0) / n
    lr = np.maximum(nu, LOG_FLOOR)  # one (n, K) temporary, transformed in place
    np.log2(lr, out=lr)
    lr -= np.log2(np.maximum(q, LOG_FLOOR))[None, :]
    lr *= nu
    return max(0.0, float(np.sum(lr)) / n)


def joint_split_bits(encoder, row_groups) -> tuple[float, float]:
    """Joint-code split (I(S;Z), I(A;Z|S)) in bits (exact chain rule of I(X;Z), mu uniform on choices).

    I(S;Z) = sum p(s,z) log2[p(s,z) / (p(s) q(z))] and I(A;Z|S) = sum p(x,z) log2[p(x,z) p(s) /
    (p(s,z) mu(x))] with p(s) = k_s / n, evaluated as sums of p log p terms; each floored at 0.
    """
    nu, _, _ = _check(encoder, None, row_groups)
    return _joint_split_bits(nu, np.asarray(row_groups, dtype=np.int64))


def _joint_split_bits(nu, rg):
    n, K = nu.shape
    S = rg.size - 1
    p_xz = nu / n
    p_sz = cv.state_sum(p_xz, rg)
    q = p_xz.sum(axis=0)
    if cv.uniform_width(rg):
        h_s = np.log2(S)  # p(s) = 1/S
    else:
        p_s = cv.choice_counts(rg) / n
        h_s = -float(np.sum(p_s * np.log2(p_s)))
    h_x = np.log2(n)  # mu(x) = 1/n
    i_s = plogp_bits(p_sz) - plogp_bits(q) + h_s
    i_a = plogp_bits(p_xz) - plogp_bits(p_sz) + h_x - h_s
    return max(0.0, i_s), max(0.0, i_a)


def projected_joint(encoder, decoder, row_groups, choice_action, n_actions: int) -> np.ndarray:
    """Decoder-projected joint law p(x, ubar, abar) = mu(x) sum_{z: g(z)=(ubar,abar)} nu(z|x).

    Returns a dense (n, |S|, |A|) array (x the choice; ubar, abar the state and the action label of
    the representative choice, docs/method.md#information; ``n_actions`` the number of labels). It
    sums to 1.
    """
    nu, g, _ = _check(encoder, decoder, row_groups)
    n = nu.shape[0]
    rg = np.asarray(row_groups, dtype=np.int64)
    S, A = rg.size - 1, int(n_actions)
    merged, reps = _merge_duplicate_codes(nu, g)
    out = np.zeros((n, S * A))
    out[:, cv.pair_index(rg, choice_action, A)[reps]] = merged / n
    return out.reshape(n, S, A)


def projected_split_bits(encoder, decoder, row_groups) -> tuple[float, float]:
    """Decoder-projected split (I(S,A;Sbar), I(S,A;Abar|Sbar)) in bits (docs/method.md#information).

    With r = (ubar, abar) the distinct representatives and p(x, r) the merged code law:
    I(S,A;Sbar) = sum p(x,u) log2 p(x,u) - sum p(u) log2 p(u) + log2 n and
    I(S,A;Abar|Sbar) = sum p(x,r) log2 p(x,r) - sum p(x,u) log2 p(x,u) + sum p(u) log2 p(u)
    - sum p(r) log2 p(r) (the sums of docs/method.md#information, zero-mass terms skipped); each floored at 0.
    """
    nu, g, _ = _check(encoder, decoder, row_groups)
    return _projected_split_bits(nu, g, np.asarray(row_groups, dtype=np.int64))


def _projected_split_bits(nu, g, rg):
    n = nu.shape[0]
    if np.unique(g).size == g.size:  # no duplicates: the merged law is nu itself (no copy)
        p, reps = nu / n, g
    else:
        p, reps = _merge_duplicate_codes(nu, g)
        p /= n  # p(x, r) over distinct representatives r = (ubar, abar), in the merged law's buffer
    ubar = cv.choice_state(rg)[reps]
    order = np.argsort(ubar, kind="stable")
    us = ubar[order]
    starts = np.flatnonzero(np.r_[True, us[1:] != us[:-1]])
    p_r = p.sum(axis=0)
    h_xr = plogp_bits(p)
    if not (order == np.arange(order.size)).all():
        p = p[:, order]  # the law p(x, r) is no longer needed in code order
    p_xu = np.add.reduceat(p, starts, axis=1)  # p(x, ubar) (sums in column order, whatever the layout)
    del p
    p_u = p_xu.sum(axis=0)
    h_xu, h_u, h_r = (plogp_bits(a) for a in (p_xu, p_u, p_r))
    i_state = h_xu - h_u + np.log2(n)
    i_action = h_xr - h_xu + h_u - h_r
    return max(0.0, i_state), max(0.0, i_action)


def mean_distortion(encoder, decoder, D) -> float:
    """epsilon(nu, g) = sum_x mu(x) sum_z nu(z|x) D[x, g(z)] with mu uniform.

    ``encoder`` (n, K) conditional laws, ``decoder`` (K,) choice indices, ``D`` (n, n) finite and
    non-negative."""
    nu, g, D = _check(encoder, decoder, D=D)
    return _mean_distortion(nu, g, D)


def _mean_distortion(nu, g, D) -> float:
    c = np.empty(nu.shape)  # one (n, K) temporary, in C order like the product nu * D[:, g]
    np.take(D, g, axis=1, out=c, mode="clip")  # g is validated; no second temporary
    c *= nu
    return float(np.sum(c) / nu.shape[0])


def information_diagnostics(encoder, decoder, D, row_groups, *, choice_class=None) -> dict:
    """Every information/compression diagnostic of one (pruned) abstraction, in bits (docs/method.md#information).

    Keys: ``rate_bits`` (raw I(X;Z)), ``state_bits_joint``, ``action_bits_joint`` (I(S;Z),
    I(A;Z|S)), ``state_bits_projected``, ``action_bits_projected`` (I(S,A;Sbar),
    I(S,A;Abar|Sbar)), ``projected_bits`` (their sum),     ``effective_size_raw`` /
    ``effective_size_projected`` / ``effective_states`` / ``effective_actions`` (2^bits),
    ``state_fraction`` (2^state/|S|), ``action_fraction`` (2^action/(n/|S|), the mean number of
    choices per state), ``total_fraction`` (2^projected/n), ``raw_fraction`` (2^raw/n),
    ``distortion`` (mu-average), ``n_active`` (K), ``n_distinct_representatives``. ``row_groups``:
    the choices of each state. With ``choice_class`` (n,), ``D`` is the quotient distortion
    ``(n_q, n_q)`` and ``D[x, y] = D[choice_class[x], choice_class[y]]`` (docs/method.md#flat-ba-quotient).
    """
    if choice_class is None:
        nu, g, D = _check(encoder, decoder, row_groups, D)
        distortion = _mean_distortion(nu, g, D)
    else:
        nu, g, _ = _check(encoder, decoder, row_groups)
        distortion = lifted_distortion(nu, g, D, choice_class)
    n = nu.shape[0]
    rg = np.asarray(row_groups, dtype=np.int64)
    S = rg.size - 1
    rate = _raw_rate_bits(nu)
    s_joint, a_joint = _joint_split_bits(nu, rg)
    s_proj, a_proj = _projected_split_bits(nu, g, rg)
    proj = s_proj + a_proj
    return {
        "rate_bits": rate,
        "state_bits_joint": s_joint,
        "action_bits_joint": a_joint,
        "state_bits_projected": s_proj,
        "action_bits_projected": a_proj,
        "projected_bits": proj,
        "effective_size_raw": 2.0**rate,
        "effective_size_projected": 2.0**proj,
        "effective_states": 2.0**s_proj,
        "effective_actions": 2.0**a_proj,
        "state_fraction": 2.0**s_proj / S,
        "action_fraction": 2.0**a_proj / (n / S),
        "total_fraction": 2.0**proj / n,
        "raw_fraction": 2.0**rate / n,
        "distortion": distortion,
        "n_active": int(nu.shape[1]),
        "n_distinct_representatives": int(np.unique(g).size),
    }


def medoid_tie_range(encoder, D, rtol: float = 1e-9) -> dict:
    """Tied medoid candidates of every code and the two extreme tie-breaks (docs/method.md#medoid-ties).

    For each code z the candidates are the pairs y with sum_x w_z(x) D[x, y] within relative
    ``rtol`` of the minimum, w_z(x) ∝ nu(z|x) (mu uniform). Exactly tied candidates have identical
    columns of D, so the fit, the distortion and the total projected information do not depend on
    which one is the representative, but the state/action split does. Pass the *unpruned* columns of
    the kept codes (``fit.encoder_full[:, fit.kept]``) to reproduce the solver's medoid step exactly.

    Returns ``{"lowest": (K,), "highest": (K,), "n_candidates": (K,)}`` (int64 arrays).
    """
    nu, _, D = _check(encoder, D=D, stochastic=False)
    rtol = checks.real("rtol", rtol, minimum=0.0)
    mass = nu.sum(axis=0)
    W = nu / np.where(mass > 0, mass, 1.0)[None, :]
    cost = W.T @ D  # (K, n)
    mn = cost.min(axis=1, keepdims=True)
    cand = cost <= mn + rtol * np.abs(mn)
    n = D.shape[0]
    lowest = np.argmax(cand, axis=1)
    highest = n - 1 - np.argmax(cand[:, ::-1], axis=1)
    return {
        "lowest": lowest.astype(np.int64),
        "highest": highest.astype(np.int64),
        "n_candidates": cand.sum(axis=1).astype(np.int64),
    }
