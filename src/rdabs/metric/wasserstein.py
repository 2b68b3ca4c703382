"""Exact Wasserstein-1 distances between next-state distributions (paper App. C, docs/method.md#ground-costs, docs/method.md#exact-ot).

``W_rho(p, q) = min_{zeta in Pi(p, q)} sum_{s,u} rho(s, u) zeta(s, u)`` for a ground cost ``rho``
on states, ``p, q`` of shape ``(S,)``. Every solve here is exact: closed forms for one-atom sides,
otherwise the compiled primal network simplex of :mod:`rdabs.metric.transport` (an exact LP method;
never entropic).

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

from concurrent.futures import ThreadPoolExecutor

import numpy as np
from numba import njit

from rdabs import checks
from rdabs.metric.transport import (
    RC_RTOL,
    TransportError,
    pair_supports,
    plan_rows_fill,
    plan_table_rows,
    plan_values_pairs,
    solve_pairs,
    status_text,
)

MASS_EPS = 1e-15  # |p_i - q_i| <= MASS_EPS is treated as equal mass (docs/method.md#exact-ot)
MERGE_ATOL = 1e-14  # distributions are merged only if they agree entrywise to this
# keep pricing-skip keys in new PairSolvers (docs/method.md#pricing-skip); False: price every warm pair
SKIP_PRICING = True
SOLVE_BLOCK = 1 << 20  # pairs per block of PairSolver.solve (progress and scratch memory; no effect on values)


def dedupe_distributions(P, decimals: int = 12):
    """Distinct next-state distributions of the choices: the rows of ``P``, the dense ``(n, S)``
    block of the choice-by-state matrix (a sparse matrix is densified).

    Returns ``rows`` (D, S), the first occurrence of each distinct row, and ``idx`` (n,) int64 with
    ``P[x] ~= rows[idx[x]]``. Rows are grouped after rounding to ``decimals`` places and a row
    joins its group only if it agrees with the group's first row to ``MERGE_ATOL`` in every entry, so
    merging changes any ``W`` by at most ``S * MERGE_ATOL * max(rho)``. ``P`` must be finite,
    non-negative, with every row summing to 1 within the MDP tolerance 1e-12, and ``decimals`` an
    integer >= 0 (``ValueError`` naming the argument otherwise).
    """
    import scipy.sparse as sp

    from rdabs.conventions import STOCHASTIC_ATOL

    flat = P.toarray() if sp.issparse(P) else P
    flat = checks.stochastic_rows(
        "dedupe_distributions: P (the (n, S) choice-by-state matrix)", flat, ndim=2, atol=STOCHASTIC_ATOL
    )
    decimals = checks.count("dedupe_distributions: decimals", decimals, minimum=0)
    key = np.round(flat, decimals) + 0.0  # + 0.0 normalises -0.0
    _, first, inv = np.unique(key, axis=0, return_index=True, return_inverse=True)
    inv = np.asarray(inv, dtype=np.int64).ravel()
    rows = flat[first]
    # merge only rows that agree to MERGE_ATOL (tiny entries can round together while differing)
    bad = np.flatnonzero(np.max(np.abs(flat - rows[inv]), axis=1) > MERGE_ATOL)
    if len(bad):
        inv[bad] = len(rows) + np.arange(len(bad))
        rows = np.concatenate([rows, flat[bad]])
    return np.ascontiguousarray(rows), inv


def w1(p, q, rho, *, reduce: bool | None = None) -> float:
    """Exact ``W_rho(p, q)`` for one pair of distributions on states.

    ``p, q``: (S,) probability vectors; ``rho``: (S, S) non-negative cost. ``reduce=None`` uses the
    Kantorovich-Rubinstein reduction iff ``rho`` is a pseudometric (checked).
    """
    p = checks.probability_vector("w1: p", p)
    q = checks.probability_vector("w1: q", q, size=p.size)
    rho = np.ascontiguousarray(checks.array("w1: rho", rho, shape=(p.size, p.size), nonnegative=True))
    if reduce is None:
        reduce = is_pseudometric(rho)
    if reduce and np.max(np.abs(p - q), initial=0.0) <= MASS_EPS:
        return 0.0  # W_rho(p, p) = 0 needs rho(s, s) = 0: only for a pseudometric
    return float(PairSolver(np.stack([p, q]), [0], [1], reduce=reduce).solve(rho)[0])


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
    """Zero diagonal, symmetric, non-negative and the triangle inequality (all up to ``atol``
    relative to ``max(1, max |rho|)``). A matrix that is not square is not one (False); a NaN or
    infinite entry, or an ``atol`` that is not a finite number >= 0, is a ``ValueError`` naming it
    (every comparison with NaN is false, so an all-NaN matrix would pass every test)."""
    rho = checks.array("is_pseudometric: rho", rho)
    atol = checks.real("is_pseudometric: atol", atol, minimum=0.0)
    if rho.ndim != 2 or rho.shape[0] != rho.shape[1]:
        return False
    return bool(_is_pseudometric(rho, float(atol) * max(1.0, float(np.max(np.abs(rho), initial=0.0)))))


class ThreadChunks:
    """Run a ``nogil`` kernel over fixed contiguous chunks of ``0..n-1`` on ``threads`` threads.

    Each chunk writes only its own part of the outputs and every item is computed by the same
    deterministic sequence of operations whichever thread runs it, so results are identical for any
    thread count. ``threads=1`` runs in the calling thread (no pool)."""

    def __init__(self, threads: int = 1):
        self.threads = check_threads(threads)
        self._pool = None

    def bounds(self, n, weights=None):
        """Chunk boundaries (several chunks per thread, for load balance); ``weights`` (n,) balances
        the chunks by total weight instead of by count."""
        n_chunks = 1 if self.threads == 1 else max(1, min(n, 16 * self.threads))
        if weights is None or n_chunks == 1:
            return np.linspace(0, n, n_chunks + 1).astype(np.int64)
        cum = np.concatenate([[0.0], np.cumsum(np.asarray(weights, dtype=np.float64))])
        cuts = np.searchsorted(cum, np.linspace(0.0, cum[-1], n_chunks + 1)[1:-1])
        return np.unique(np.concatenate([[0], cuts, [n]])).astype(np.int64)

    def run(self, fn, bounds, make_args):
        """``fn(*make_args(lo, hi))`` for every chunk ``[lo, hi)``."""
        pairs = list(zip(bounds[:-1], bounds[1:]))
        if self.threads == 1 or len(pairs) < 2:
            for lo, hi in pairs:
                fn(*make_args(int(lo), int(hi)))
            return
        if self._pool is None:
            self._pool = ThreadPoolExecutor(max_workers=self.threads)
        futs = [self._pool.submit(fn, *make_args(int(lo), int(hi))) for lo, hi in pairs]
        for f in futs:
            f.result()

    def close(self):
        if self._pool is not None:
            self._pool.shutdown()
            self._pool = None

    def __del__(self):
        pool = getattr(self, "_pool", None)
        if pool is not None:
            pool.shutdown(wait=False)


class PairSolver:
    """Batch exact ``W_rho(rows[pi[q]], rows[pj[q]])`` for a fixed list of distribution pairs, with
    each pair's optimal basis kept between calls (incremental metric iterations).

    ``rows`` (D, S) distributions, ``pi``, ``pj`` (M,) row indices, ``reduce`` the
    Kantorovich-Rubinstein reduction (module docstring), ``threads`` the number of threads the
    independent per-pair solves of a call are spread over (the results do not depend on it: each
    pair is solved by the same deterministic sequence of operations whichever thread runs it).

    Storage (CSR over pairs): ``sup_off`` (M+1,), ``sup_idx`` the source then sink states of each
    pair's reduced problem (int16 when the states fit, else int32), ``nsrc`` (M,); the basis of pair
    ``q`` (a spanning tree of its ``m + k`` support nodes, sources first, rooted at the last sink) is
    stored at ``arc_off[q]:arc_off[q+1]`` as one entry per non-root node: its parent ``par`` (a
    support-local node index, int16 or int32) and the flow on the arc to it, ``flow`` (float64). A pair's first
    solve is cold (crash + simplex); later solves re-price the stored tree under the new ``rho`` and
    pivot only if it is no longer optimal (:mod:`rdabs.metric.transport`). The stored plans are the
    couplings of policy iteration (:meth:`plan_values`).

    Memory (:attr:`nbytes`): 2 bytes per support state and 10 bytes per tree arc (int16 parent,
    float64 flow) when the indices fit in int16 (4 and 12 bytes otherwise), plus 25 bytes per pair
    (two offsets, the int32 source count, the basis flag, the float32 pricing-skip key), and 8 bytes
    of int32 row indices (docs/performance.md#metric-scale).
    SysAdmin N = 8: 101,333 orbit pairs with supports of about 127 + 125 states, 294 MiB; N = 9:
    438,799 pairs with supports of about 255 + 252 states (222 million tree arcs), about 2.5 GiB.
    """

    def __init__(self, rows, pi, pj, *, reduce: bool = True, threads: int = 1):
        self.rows = np.ascontiguousarray(rows, dtype=np.float64)
        pi, pj = np.asarray(pi), np.asarray(pj)
        if self.rows.ndim != 2 or pi.shape != pj.shape or pi.ndim != 1:
            raise ValueError("PairSolver needs rows (D, S) and index arrays pi, pj of equal shape (M,)")
        if len(pi) and (min(pi.min(), pj.min()) < 0 or max(pi.max(), pj.max()) >= len(self.rows)):
            raise ValueError(f"pair indices must lie in 0..{len(self.rows) - 1}")
        ix = np.int32 if len(self.rows) <= np.iinfo(np.int32).max else np.int64  # row indices
        self.pi = np.ascontiguousarray(pi, dtype=ix)
        self.pj = np.ascontiguousarray(pj, dtype=ix)
        self.pool = ThreadChunks(threads)
        self.threads = self.pool.threads
        self.reduce = bool(reduce)
        self.m = len(self.pi)
        nsrc, self.sup_off, self.sup_idx = pair_supports(
            self.rows, self.pi, self.pj, reduce=self.reduce, mass_eps=MASS_EPS
        )
        nsnk = np.diff(self.sup_off) - nsrc
        self.nsrc = nsrc.astype(np.int32)  # at most S sources
        narc = np.where((nsrc > 0) & (nsnk > 0), nsrc + nsnk - 1, 0)
        self.arc_off = np.zeros(self.m + 1, np.int64)
        np.cumsum(narc, out=self.arc_off[1:])
        del narc
        big = max(int(nsrc.max(initial=0)), int(nsnk.max(initial=0)))
        dt = np.int16 if big <= np.iinfo(np.int16).max // 2 else np.int32
        n_arcs = int(self.arc_off[-1])
        self.par = np.zeros(n_arcs, dtype=dt)
        self.flow = np.zeros(n_arcs)
        self.has_basis = np.zeros(self.m, dtype=np.bool_)
        # pricing skip (docs/method.md#pricing-skip): a key per pair and the drift of rho so far
        self.key = np.full(self.m if SKIP_PRICING else 0, -np.inf, dtype=np.float32)
        self.drift = 0.0
        self._rho_last = None  # a copy of the rho of the last solve (the drift is measured from it)
        self.mmax = int(nsrc.max(initial=0))
        self.kmax = int(nsnk.max(initial=0))
        self._lp = (nsrc >= 2) & (nsnk >= 2)  # pairs that need the simplex (no closed form)
        del nsrc, nsnk
        self.n_lp = 0  # simplex solves performed (cold or warm; closed forms not counted)
        self.last: dict = {}

    @property
    def sizes(self) -> np.ndarray:
        """``(M, 2)`` sources and sinks of each pair's problem (computed on demand)."""
        return np.stack([self.nsrc.astype(np.int64), np.diff(self.sup_off) - self.nsrc], axis=1).reshape(-1, 2)

    # -- storage ------------------------------------------------------------------------------
    @property
    def store(self) -> tuple:
        """The supports and the stored trees, ``(sup_off, sup_idx, nsrc, arc_off, par, flow)``."""
        return self.sup_off, self.sup_idx, self.nsrc, self.arc_off, self.par, self.flow

    @property
    def nbytes(self) -> int:
        """Bytes held for the supports and the stored bases."""
        arrs = (*self.store, self.has_basis, self.key)
        return int(sum(a.nbytes for a in arrs))

    # -- threads ------------------------------------------------------------------------------
    def _run(self, fn, n, make_args):
        self.pool.run(fn, self.pool.bounds(n), make_args)

    def close(self):
        self.pool.close()

    # -- solves -------------------------------------------------------------------------------
    def _subset(self, subset):
        if subset is None:
            return np.arange(self.m, dtype=np.int64)
        ks = np.ascontiguousarray(subset, dtype=np.int64)
        if ks.ndim != 1 or (len(ks) and (ks.min() < 0 or ks.max() >= self.m)):
            raise ValueError(f"subset must be a 1-d array of pair indices in 0..{self.m - 1}")
        return ks

    def solve(self, rho, subset=None, *, warm: bool = True, return_before: bool = False, progress=None):
        """Exact values (len(subset),) at ``rho`` (S, S), warm from each pair's stored basis.

        ``warm=False`` discards the stored bases of the subset first and solves from scratch (the
        result equals the warm one up to rounding; used as the reference in tests).
        ``return_before=True`` also returns the value at ``rho`` of each pair's stored basis before
        the call (NaN for a pair without one). ``self.last`` records the call's deterministic
        counts: ``pairs``, ``simplex`` (pairs with at least two atoms on each side), ``cold`` (solves
        without a stored basis), ``pivoted`` (pairs that needed at least one pivot), ``pivots`` and
        ``skipped`` (warm pairs whose pricing was skipped, docs/method.md#pricing-skip).
        The pairs are solved in blocks of ``SOLVE_BLOCK`` (each pair's solve is independent of the
        others, so the values do not depend on the blocks); ``progress(done, total)`` is called after
        each block.
        """
        rho = np.ascontiguousarray(rho, dtype=np.float64)
        S = self.rows.shape[1]
        if rho.shape != (S, S):
            raise ValueError(f"rho must have shape {(S, S)}, got {rho.shape}")
        ks_all = None if subset is None else self._subset(subset)
        if self._rho_last is not None:
            self.drift += float(np.max(np.abs(rho - self._rho_last), initial=0.0))
        self._rho_last = rho.copy()
        n = self.m if ks_all is None else len(ks_all)
        vals = np.empty(n)
        before = np.empty(n) if return_before else None
        counts = np.zeros(5, np.int64)  # simplex, cold, pivoted, pivots, skipped
        for lo in range(0, n, SOLVE_BLOCK):
            hi = min(n, lo + SOLVE_BLOCK)
            ks = np.arange(lo, hi, dtype=np.int64) if ks_all is None else ks_all[lo:hi]
            bb = _solve_block(self, rho, ks, warm, return_before, vals[lo:hi], counts)
            if return_before:
                before[lo:hi] = bb
            if progress is not None:
                progress(hi, n)
        self.n_lp += int(counts[0])
        self.last = {
            "pairs": int(n),
            "simplex": int(counts[0]),
            "cold": int(counts[1]),
            "pivoted": int(counts[2]),
            "pivots": int(counts[3]),
            "skipped": int(counts[4]),
        }
        return (vals, before) if return_before else vals

    def plan_values(self, rho, subset=None):
        """``<zeta_q, rho>`` (len(subset),) for the stored plan ``zeta_q`` of each pair (no solve)."""
        rho = np.ascontiguousarray(rho, dtype=np.float64)
        ks = self._subset(subset)
        if len(ks) and not bool(np.all(self.has_basis[ks])):
            raise ValueError("plan_values needs every pair of the subset to have been solved once")
        out = np.empty(len(ks))
        self._run(plan_values_pairs, len(ks), lambda lo, hi: (ks[lo:hi], *self.store, rho, out[lo:hi]))
        return out

    def plan_rows(self, ks, upper=False, previous=None):
        """The stored plans of the pairs ``ks`` (``-1``: no pair, an empty row) as a sparse
        ``(len(ks), S * S)`` matrix ``Z`` in CSR arrays ``(ptr, col, val)``: ``(Z rho.ravel())[t] =
        <zeta_{ks[t]}, rho>`` for a symmetric ``rho``, summed in the order of :meth:`plan_values` (the
        same bits). ``upper=True`` points every arc into the upper triangle (``i <= j``), so that ``Z``
        reads only that half of ``rho``. ``col`` is int32 when ``S * S`` fits, else int64; 12 or 16
        bytes per tree arc. ``previous = (ks0, ptr, col, val)``, what an earlier call returned with the
        same ``upper`` and plans (no solve since): rows whose pair is unchanged are copied from it."""
        ks = np.ascontiguousarray(ks, dtype=np.int64)
        if ks.ndim != 1 or (len(ks) and (ks.min() < -1 or ks.max() >= self.m)):
            raise ValueError(f"plan_rows needs a 1-d array of pair indices in -1..{self.m - 1}")
        if not bool(np.all(self.has_basis[ks[ks >= 0]])):
            raise ValueError("plan_rows needs every pair it reads to have been solved once")
        S = self.rows.shape[1]
        cdt = np.int32 if S * S <= np.iinfo(np.int32).max else np.int64
        if previous is None or len(previous[0]) != len(ks):
            previous = (np.empty(0, np.int64), np.zeros(1, np.int64), np.empty(0, cdt), np.empty(0))
        ptr = np.zeros(len(ks) + 1, np.int64)
        np.cumsum(np.where(ks >= 0, self.arc_off[ks + 1] - self.arc_off[np.maximum(ks, 0)], 0), out=ptr[1:])
        col, val = np.empty(int(ptr[-1]), cdt), np.empty(int(ptr[-1]))
        plan_rows_fill(ks, *self.store, S, bool(upper), ptr, col, val, tuple(previous))
        return ptr, col, val

    def plan_table(self, rho, D):
        """The ``(D, D)`` symmetric table of the stored plans' values at ``rho`` (zero diagonal) when
        the pairs are all ``i < j`` of ``D`` laws in row-major order: :meth:`plan_values` written
        straight into the table, with no per-pair array."""
        rho = np.ascontiguousarray(rho, dtype=np.float64)
        if self.m != D * (D - 1) // 2 or not bool(np.all(self.has_basis)):
            raise ValueError("plan_table needs the row-major pairs of D laws, every one solved once")
        T = np.empty((D, D))
        bounds = self.pool.bounds(D, weights=np.arange(D - 1, -1, -1))
        arrs = (*self.store, rho, T)
        self.pool.run(plan_table_rows, bounds, lambda lo, hi: (D, lo, hi, *arrs))
        return T


def _solve_block(ps, rho, ks, warm, return_before, vals, counts):
    """:meth:`PairSolver.solve` of the pairs ``ks`` of ``ps`` (a :class:`PairSolver`) into ``vals``;
    adds their counts to ``counts``; returns the values before."""
    n = len(ks)
    before = np.empty(n)
    if not warm:
        if return_before:
            had = ps.has_basis[ks]
            prev = np.full(n, np.nan)
            if np.any(had):
                prev[had] = ps.plan_values(rho, ks[had])
        ps.has_basis[ks] = False
    piv = np.zeros(n, np.int64)
    status = np.zeros(n, np.int64)
    lp = ps._lp[ks]
    counts[1] += int(np.count_nonzero(~ps.has_basis[ks] & lp))

    def args(lo, hi):
        return (
            ks[lo:hi],
            ps.rows,
            ps.pi,
            ps.pj,
            ps.reduce,
            ps.sup_off,
            ps.sup_idx,
            ps.nsrc,
            ps.arc_off,
            ps.par,
            ps.flow,
            ps.has_basis,
            rho,
            RC_RTOL,
            ps.mmax,
            ps.kmax,
            ps.key,
            ps.drift,
            vals[lo:hi],
            before[lo:hi],
            piv[lo:hi],
            status[lo:hi],
        )

    ps._run(solve_pairs, n, args)
    bad = np.flatnonzero(status)
    if len(bad):
        q = int(ks[bad[0]])
        m_q, k_q = int(ps.nsrc[q]), int(ps.sup_off[q + 1] - ps.sup_off[q] - ps.nsrc[q])
        raise TransportError(
            f"network simplex failed on pair {q} (rows {int(ps.pi[q])}, {int(ps.pj[q])}; "
            f"{m_q}x{k_q} reduced problem): {status_text(status[bad[0]])}"
        )
    counts[0] += int(np.count_nonzero(lp))
    counts[2] += int(np.count_nonzero(piv > 0))
    counts[3] += int(piv[piv > 0].sum())
    counts[4] += int(np.count_nonzero(piv < 0))  # -1: the pricing was skipped
    return prev if (not warm and return_before) else before


def check_threads(threads) -> int:
    if isinstance(threads, bool) or not isinstance(threads, int | np.integer) or threads < 1:
        raise ValueError(f"threads must be an integer >= 1, got {threads!r}")
    return int(threads)
