"""Exact Wasserstein-1 distances between next-state distributions (paper App. C, docs/method.md#ground-costs, docs/method.md#exact-ot).

``W_rho(p, q) = min_{zeta in Pi(p, q)} sum_{s,u} rho(s, u) zeta(s, u)`` for a ground cost ``rho``
on states, ``p, q`` of shape ``(S,)``. Every solve here is exact: closed forms for one-atom sides,
otherwise the network simplex of POT (``ot.lp.emd_c``, an exact LP method; never Sinkhorn).

Kantorovich-Rubinstein reduction. When ``rho`` is a pseudometric, ``W_rho`` depends only on
``p - q``: ``W_rho(p, q) = W_rho((p - q)_+, (q - p)_+)`` (mass common to both stays in place at zero
cost). The reduced problem has disjoint supports and is much smaller (about 64 x 64 instead of
128 x 128 at SysAdmin N = 7). The reduced value is also a monotone, ``gamma``-contractive
function of ``rho`` (it is linear in ``rho`` for a fixed plan), so a fixed-point iteration that
uses it everywhere has the same unique fixed point as one with the unreduced ``W`` (the Picard
iterates from ``rho = 0`` are pseudometrics, on which both agree); policy iteration over the
reduced plans is therefore exact as well. ``reduce=False`` solves the plain problem on
``supp(p) x supp(q)`` (needed for a ground cost that is not a pseudometric).

Distributions are deduplicated first (:func:`dedupe_distributions`): pairs with the same
next-state law share every ``W``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

try:  # the exact network simplex of POT, called without the Python wrapper overhead
    from ot.lp.emd_wrap import emd_c as _emd_c
except Exception:  # pragma: no cover - fallback through the public API
    _emd_c = None
import ot

MASS_EPS = 1e-15  # |p_i - q_i| <= MASS_EPS is treated as equal mass (docs/method.md#exact-ot)
MERGE_ATOL = 1e-14  # distributions are merged only if they agree entrywise to this
_NUM_ITER_MAX = 10_000_000


class TransportError(RuntimeError):
    """The network simplex did not report an optimal solution."""


def dedupe_distributions(P, decimals: int = 12):
    """Distinct next-state distributions of ``P`` (S, A, S).

    Returns ``rows`` (D, S), the first occurrence of each distinct row, and ``idx`` (S, A) int64 with
    ``P[s, a] ~= rows[idx[s, a]]``. Rows are grouped after rounding to ``decimals`` places and a row
    joins its group only if it agrees with the group's first row to ``MERGE_ATOL`` in every entry, so
    merging changes any ``W`` by at most ``S * MERGE_ATOL * max(rho)``.
    """
    P = np.asarray(P, dtype=np.float64)
    S, A, S2 = P.shape
    flat = P.reshape(S * A, S2)
    key = np.round(flat, decimals) + 0.0  # + 0.0 normalises -0.0
    _, first, inv = np.unique(key, axis=0, return_index=True, return_inverse=True)
    inv = np.asarray(inv, dtype=np.int64).ravel()
    rows = flat[first]
    # merge only rows that agree to MERGE_ATOL (tiny entries can round together while differing)
    bad = np.flatnonzero(np.max(np.abs(flat - rows[inv]), axis=1) > MERGE_ATOL)
    if len(bad):
        inv[bad] = len(rows) + np.arange(len(bad))
        rows = np.concatenate([rows, flat[bad]])
    return np.ascontiguousarray(rows), inv.reshape(S, A)


def _emd(a, b, C, alpha0=None, beta0=None):
    """Exact OT (network simplex); returns ``(G, cost, alpha, beta)``."""
    if _emd_c is not None:
        G, cost, u, v, rc = _emd_c(a, b, C, _NUM_ITER_MAX, 1, alpha0, beta0)
        if rc != 1:
            raise TransportError(
                f"network simplex returned result code {rc} (1 = optimal) on a {C.shape[0]}x{C.shape[1]} problem"
            )
        return G, cost, u, v
    G, log = ot.emd(a, b, C, numItermax=_NUM_ITER_MAX, log=True)  # pragma: no cover
    if log.get("warning"):
        raise TransportError(f"ot.emd: {log['warning']}")
    return G, float(log["cost"]), log["u"], log["v"]


def _marginals(p, q, reduce: bool):
    if reduce:
        diff = p - q
        src = np.flatnonzero(diff > MASS_EPS)
        snk = np.flatnonzero(diff < -MASS_EPS)
        a = diff[src]
        b = -diff[snk]
    else:
        src = np.flatnonzero(p > MASS_EPS)
        snk = np.flatnonzero(q > MASS_EPS)
        a = p[src]
        b = q[snk]
    if len(src) and len(snk):
        b = b * (a.sum() / b.sum())  # exact balance for the solver (changes W by ~1e-16 relative)
    return src, np.ascontiguousarray(a), snk, np.ascontiguousarray(b)


def _solve_marginals(src, a, snk, b, rho, want_plan, warm=None):
    """Exact W for given marginals. Returns ``(value, plan, duals)``; plan = (ps, pt, pm) or None."""
    if len(src) == 0 or len(snk) == 0:
        e = np.empty(0, np.int64)
        return 0.0, ((e, e, np.empty(0)) if want_plan else None), None
    if len(src) == 1:
        c = rho[src[0], snk]
        val = float(b @ c)
        plan = (np.full(len(snk), src[0], np.int64), snk.astype(np.int64), b.copy()) if want_plan else None
        return val, plan, None
    if len(snk) == 1:
        c = rho[src, snk[0]]
        val = float(a @ c)
        plan = (src.astype(np.int64), np.full(len(src), snk[0], np.int64), a.copy()) if want_plan else None
        return val, plan, None
    C = np.ascontiguousarray(rho[np.ix_(src, snk)])
    if warm is not None:
        G, cost, u, v = _emd(a, b, C, warm[0], warm[1])
    else:
        G, cost, u, v = _emd(a, b, C)
    plan = None
    if want_plan:
        k, l = np.nonzero(G)
        plan = (src[k].astype(np.int64), snk[l].astype(np.int64), G[k, l].copy())
    return float(cost), plan, (u, v)


def w1(p, q, rho, *, reduce: bool | None = None) -> float:
    """Exact ``W_rho(p, q)`` for one pair of distributions on states.

    ``p, q``: (S,) probability vectors; ``rho``: (S, S) non-negative cost. ``reduce=None`` uses the
    Kantorovich-Rubinstein reduction iff ``rho`` is a pseudometric (checked).
    """
    p = np.asarray(p, dtype=np.float64)
    q = np.asarray(q, dtype=np.float64)
    rho = np.ascontiguousarray(rho, dtype=np.float64)
    if reduce is None:
        reduce = is_pseudometric(rho)
    if np.max(np.abs(p - q), initial=0.0) <= MASS_EPS:
        return 0.0
    src, a, snk, b = _marginals(p, q, reduce)
    return _solve_marginals(src, a, snk, b, rho, False)[0]


@njit(cache=True)
def _is_pseudometric(rho, atol):
    S = rho.shape[0]
    for i in range(S):
        if abs(rho[i, i]) > atol:
            return False
        for j in range(S):
            if rho[i, j] < -atol or abs(rho[i, j] - rho[j, i]) > atol:
                return False
    for k in range(S):
        for i in range(S):
            rik = rho[i, k]
            for j in range(S):
                if rho[i, j] > rik + rho[k, j] + atol:
                    return False
    return True


def is_pseudometric(rho, atol: float = 1e-12) -> bool:
    """Zero diagonal, symmetric, non-negative and the triangle inequality (all up to ``atol``)."""
    rho = np.ascontiguousarray(rho, dtype=np.float64)
    if rho.ndim != 2 or rho.shape[0] != rho.shape[1]:
        return False
    return bool(_is_pseudometric(rho, float(atol) * max(1.0, float(np.max(np.abs(rho), initial=0.0)))))


class PairSolver:
    """Batch exact ``W_rho(rows[i_k], rows[j_k])`` for a fixed list of distribution pairs.

    The reduced marginals are computed once; :meth:`solve` re-solves them for a new ``rho``
    (optionally warm-started from the previous dual potentials - measured slower on SysAdmin, so
    off by default) and can return the optimal plans,
    which :func:`plan_values` evaluates for another ``rho`` (policy iteration over couplings).
    """

    def __init__(self, rows, pi, pj, *, reduce: bool = True):
        rows = np.asarray(rows, dtype=np.float64)
        self.pi = np.asarray(pi, dtype=np.int64)
        self.pj = np.asarray(pj, dtype=np.int64)
        self.m = len(self.pi)
        self.marg = [_marginals(rows[i], rows[j], reduce) for i, j in zip(self.pi, self.pj)]
        self.duals: list = [None] * self.m
        self.n_lp = 0  # network-simplex solves performed
        self.sizes = np.array([(len(s), len(t)) for s, _, t, _ in self.marg], dtype=np.int64).reshape(-1, 2)

    def solve(self, rho, want_plans: bool = False, subset=None, warm: bool = False):
        """Exact values (m,) [and plans, a list of (ps, pt, pm)] at ``rho``; ``subset`` limits the solves."""
        rho = np.ascontiguousarray(rho, dtype=np.float64)
        ks = range(self.m) if subset is None else subset
        vals = np.zeros(self.m if subset is None else len(subset))
        plans = [] if want_plans else None
        for out_k, k in enumerate(ks):
            src, a, snk, b = self.marg[k]
            v, plan, duals = _solve_marginals(src, a, snk, b, rho, want_plans, self.duals[k] if warm else None)
            if duals is not None:
                self.n_lp += 1
                if warm:
                    self.duals[k] = duals
            vals[out_k] = v
            if want_plans:
                plans.append(plan)
        return (vals, plans) if want_plans else vals


def plans_to_csr(plans):
    """List of per-pair plans ``(ps, pt, pm)`` -> CSR arrays ``(offsets, ps, pt, pm)``."""
    lens = np.array([len(p[2]) for p in plans], dtype=np.int64)
    offsets = np.zeros(len(plans) + 1, np.int64)
    np.cumsum(lens, out=offsets[1:])
    if len(plans) == 0:
        e = np.empty(0, np.int64)
        return offsets, e, e, np.empty(0)
    ps = np.concatenate([p[0] for p in plans]).astype(np.int64)
    pt = np.concatenate([p[1] for p in plans]).astype(np.int64)
    pm = np.concatenate([p[2] for p in plans]).astype(np.float64)
    return offsets, ps, pt, pm


@njit(cache=True)
def plan_values(offsets, ps, pt, pm, rho):
    """``<zeta_k, rho> = sum_e pm[e] * rho[ps[e], pt[e]]`` for each plan ``k`` of a CSR plan set."""
    m = len(offsets) - 1
    out = np.empty(m)
    for k in range(m):
        v = 0.0
        for e in range(offsets[k], offsets[k + 1]):
            v += pm[e] * rho[ps[e], pt[e]]
        out[k] = v
    return out
