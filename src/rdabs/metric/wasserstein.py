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
from rdabs.metric.ground import row_major_rows_array
from rdabs.metric.transport import (
    RC_RTOL,
    TransportError,
    pair_supports,
    plan_rows_fill,
    plan_table_rows,
    plan_values_pairs,
    solve_pairs,
    status_text,
    tree_layout,
)

MASS_EPS = 1e-15  # |p_i - q_i| <= MASS_EPS is treated as equal mass (docs/method.md#exact-ot)
MERGE_ATOL = 1e-14  # distributions are merged only if they agree entrywise to this
# keep pricing-skip keys in new PairSolvers (docs/method.md#pricing-skip); False: price every warm pair
SKIP_PRICING = True
SOLVE_BLOCK = 1 << 20  # pairs per block of PairSolver.solve (progress and scratch memory; no effect on values)
# and at most about this many transport cells (sources x sinks, at the pairs' mean sizes) per block, so a
# model with large supports (SysAdmin N = 9: 255 x 252) still logs progress within a round
SOLVE_BLOCK_CELLS = 1 << 24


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

    ``rows`` (D, S) distributions, ``pi``, ``pj`` (M,) row indices (``None``: every pair ``i < j`` in
    row-major order, :meth:`all_pairs`, with no index arrays), ``reduce`` the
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
    float64 flow) when the indices fit in int16 (4 and 12 bytes otherwise), plus 26 bytes per pair
    (two offsets, the int32 source count, the basis and simplex flags, the float32 pricing-skip
    key) and, for a list of pairs, 8 bytes of int32 row indices (docs/performance.md#metric-memory).
    SysAdmin N = 8: 101,333 orbit pairs with supports of about 127 + 125 states, 294 MiB; N = 9:
    438,799 pairs with supports of about 255 + 252 states (222 million tree arcs), about 2.5 GiB.
    """

    def __init__(self, rows, pi, pj, *, reduce: bool = True, threads: int = 1):
        self.rows = np.ascontiguousarray(rows, dtype=np.float64)
        if self.rows.ndim != 2:
            raise ValueError("PairSolver needs rows (D, S) and index arrays pi, pj of equal shape (M,)")
        self.row_major = pi is None and pj is None  # the pairs are all i < j in row-major order
        self.pi, self.pj, self.m = _pair_list(len(self.rows), pi, pj)
        self.pool = ThreadChunks(threads)
        self.threads = self.pool.threads
        self.reduce = bool(reduce)
        pairs = (None, None) if self.row_major else (self.pi, self.pj)
        self.nsrc, self.sup_off, self.sup_idx = pair_supports(self.rows, *pairs, reduce=self.reduce, mass_eps=MASS_EPS)
        self.arc_off = np.empty(self.m + 1, np.int64)
        self._lp = np.empty(self.m, np.bool_)  # pairs that need the simplex (no closed form)
        self.mmax, self.kmax = (int(x) for x in tree_layout(self.sup_off, self.nsrc, self.arc_off, self._lp))
        dt = np.int16 if max(self.mmax, self.kmax) <= np.iinfo(np.int16).max // 2 else np.int32
        n_arcs = int(self.arc_off[-1])
        self.par = np.zeros(n_arcs, dtype=dt)
        self.flow = np.zeros(n_arcs)
        self.has_basis = np.zeros(self.m, dtype=np.bool_)
        # pricing skip (docs/method.md#pricing-skip): a key per pair and the drift of rho so far
        self.key = np.full(self.m if SKIP_PRICING else 0, -np.inf, dtype=np.float32)
        self.drift = 0.0
        self._rho_last = None  # a copy of the rho of the last solve (the drift is measured from it)
        self.n_lp = 0  # simplex solves performed (cold or warm; closed forms not counted)
        self.last: dict = {}

    @classmethod
    def all_pairs(cls, rows, *, reduce: bool = True, threads: int = 1):
        """The solver of every pair ``i < j`` of ``rows`` in row-major order (pair ``q`` is
        :func:`rdabs.metric.ground.row_major_rows` of ``q``), with no pair index arrays."""
        return cls(rows, None, None, reduce=reduce, threads=threads)

    def pair_rows(self, ks):
        """``(pi[ks], pj[ks])``: the two rows of each pair of ``ks`` (computed for :meth:`all_pairs`)."""
        ks = np.asarray(ks, dtype=np.int64)
        if self.row_major:
            return row_major_rows_array(ks, len(self.rows))
        return self.pi[ks].astype(np.int64), self.pj[ks].astype(np.int64)

    def mean_sizes(self) -> list:
        """The mean numbers of sources and sinks of the pairs' problems (no per-pair array)."""
        if self.m == 0:
            return [0.0, 0.0]
        src = int(np.sum(self.nsrc, dtype=np.int64))
        return [src / self.m, (int(self.sup_off[-1]) - src) / self.m]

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
        arrs = (*self.store, self.has_basis, self.key, self._lp, self.pi, self.pj)
        return int(sum(a.nbytes for a in arrs if a is not None))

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

    def solve(
        self,
        rho,
        subset=None,
        *,
        warm: bool = True,
        return_before: bool = False,
        progress=None,
        out=None,
        improved_thr=None,
    ):
        """Exact values (len(subset),) at ``rho`` (S, S), warm from each pair's stored basis.

        ``warm=False`` discards the subset's stored bases first and solves from scratch (equal to the
        warm result up to rounding; the tests' reference). ``return_before=True`` also returns each
        pair's stored basis' value at ``rho`` before the call (NaN for none). ``out`` (len(subset),)
        receives the values. ``improved_thr``: ``self.last["improved"]`` counts the pairs with
        ``value < before - improved_thr`` (policy iteration's improved plans), with no array of the
        values before. ``self.last`` has the call's deterministic counts: ``pairs``, ``simplex``
        (at least two atoms on each side), ``cold`` (no stored basis), ``pivoted`` (at least one
        pivot), ``pivots``, ``skipped`` (pricing skipped, docs/method.md#pricing-skip). The pairs
        are solved in blocks of ``SOLVE_BLOCK`` pairs, fewer when the mean problem has more than
        ``SOLVE_BLOCK_CELLS / SOLVE_BLOCK`` cells (independent solves: the values do not depend on the
        blocks); ``progress(done, total)`` is called after each block."""
        rho = self._check_rho(rho)
        ks_all = None if subset is None else self._subset(subset)
        if self._rho_last is not None:
            self.drift += float(np.max(np.abs(rho - self._rho_last), initial=0.0))
        self._rho_last = rho.copy()
        n = self.m if ks_all is None else len(ks_all)
        vals = np.empty(n) if out is None else out
        if vals.shape != (n,) or vals.dtype != np.float64:
            raise ValueError(f"out must be a float64 array of shape {(n,)}, got {vals.dtype} {vals.shape}")
        before = np.empty(n) if return_before else None
        counts = np.zeros(6, np.int64)  # simplex, cold, pivoted, pivots, skipped, improved
        src, snk = self.mean_sizes()
        block = int(min(SOLVE_BLOCK, max(1, SOLVE_BLOCK_CELLS // max(1.0, src * snk))))
        for lo in range(0, n, block):
            hi = min(n, lo + block)
            ks = np.arange(lo, hi, dtype=np.int64) if ks_all is None else ks_all[lo:hi]
            bb = _solve_block(self, rho, ks, warm, return_before or improved_thr is not None, vals[lo:hi], counts)
            if return_before:
                before[lo:hi] = bb
            if improved_thr is not None:
                counts[5] += int(np.count_nonzero(vals[lo:hi] < bb - improved_thr))
            if progress is not None:
                progress(hi, n)
        self.n_lp += int(counts[0])
        names = ("simplex", "cold", "pivoted", "pivots", "skipped")
        self.last = {"pairs": int(n), **{k: int(c) for k, c in zip(names, counts)}}
        if improved_thr is not None:
            self.last["improved"] = int(counts[5])
        return (vals, before) if return_before else vals

    def _check_rho(self, rho):
        rho = np.ascontiguousarray(rho, dtype=np.float64)
        S = self.rows.shape[1]
        if rho.shape != (S, S):
            raise ValueError(f"rho must have shape {(S, S)}, got {rho.shape}")
        if self.par is None:
            raise ValueError("this PairSolver's plans were released (PairSolver.release)")
        return rho

    def release(self):
        """Drop the supports and the stored plans (the solves' memory, :attr:`nbytes`) once no more
        solves are needed; any later solve raises ``ValueError``."""
        self.sup_off = self.sup_idx = self.nsrc = self.arc_off = self.par = self.flow = None
        self.has_basis = self.key = self._lp = None

    def plan_values(self, rho, subset=None):
        """``<zeta_q, rho>`` (len(subset),) for the stored plan ``zeta_q`` of each pair (no solve)."""
        rho = self._check_rho(rho)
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
        return stored_plan_rows(self, ks, upper, previous)

    def plan_table(self, rho, D):
        """The ``(D, D)`` symmetric table of the stored plans' values at ``rho`` (zero diagonal) when
        the pairs are all ``i < j`` of ``D`` laws in row-major order: :meth:`plan_values` written
        straight into the table, with no per-pair array."""
        return stored_plan_table(self, rho, D)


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
        (p_q,), (r_q,) = ps.pair_rows([q])
        raise TransportError(
            f"network simplex failed on pair {q} (rows {int(p_q)}, {int(r_q)}; "
            f"{m_q}x{k_q} reduced problem): {status_text(status[bad[0]])}"
        )
    counts[0] += int(np.count_nonzero(lp))
    counts[2] += int(np.count_nonzero(piv > 0))
    counts[3] += int(piv[piv > 0].sum())
    counts[4] += int(np.count_nonzero(piv < 0))  # -1: the pricing was skipped
    return prev if (not warm and return_before) else before


def _pair_list(D, pi, pj):
    """``(pi, pj, M)`` of :class:`PairSolver`: the checked row indices (int32 where the rows fit), or
    empty arrays and ``M = D (D - 1) / 2`` for ``pi = pj = None`` (every pair ``i < j``, row-major)."""
    ix = np.int32 if D <= np.iinfo(np.int32).max else np.int64
    if pi is None and pj is None:
        return np.empty(0, ix), np.empty(0, ix), D * (D - 1) // 2
    pi, pj = np.asarray(pi), np.asarray(pj)
    if pi.shape != pj.shape or pi.ndim != 1:
        raise ValueError("PairSolver needs rows (D, S) and index arrays pi, pj of equal shape (M,)")
    if len(pi) and (min(pi.min(), pj.min()) < 0 or max(pi.max(), pj.max()) >= D):
        raise ValueError(f"pair indices must lie in 0..{D - 1}")
    return np.ascontiguousarray(pi, dtype=ix), np.ascontiguousarray(pj, dtype=ix), len(pi)


def stored_plan_rows(ps, ks, upper=False, previous=None):
    """:meth:`PairSolver.plan_rows` of the solver ``ps``: the CSR arrays ``(ptr, col, val)``."""
    ks = np.ascontiguousarray(ks, dtype=np.int64)
    if ks.ndim != 1 or (len(ks) and (ks.min() < -1 or ks.max() >= ps.m)):
        raise ValueError(f"plan_rows needs a 1-d array of pair indices in -1..{ps.m - 1}")
    if not bool(np.all(ps.has_basis[ks[ks >= 0]])):
        raise ValueError("plan_rows needs every pair it reads to have been solved once")
    S = ps.rows.shape[1]
    cdt = np.int32 if S * S <= np.iinfo(np.int32).max else np.int64
    if previous is None or len(previous[0]) != len(ks):
        previous = (np.empty(0, np.int64), np.zeros(1, np.int64), np.empty(0, cdt), np.empty(0))
    ptr = np.zeros(len(ks) + 1, np.int64)
    np.cumsum(np.where(ks >= 0, ps.arc_off[ks + 1] - ps.arc_off[np.maximum(ks, 0)], 0), out=ptr[1:])
    col, val = np.empty(int(ptr[-1]), cdt), np.empty(int(ptr[-1]))
    plan_rows_fill(ks, *ps.store, S, bool(upper), ptr, col, val, tuple(previous))
    return ptr, col, val


def stored_plan_table(ps, rho, D):
    """:meth:`PairSolver.plan_table` of the solver ``ps``."""
    rho = ps._check_rho(rho)
    if ps.m != D * (D - 1) // 2 or not bool(np.all(ps.has_basis)):
        raise ValueError("plan_table needs the row-major pairs of D laws, every one solved once")
    T = np.empty((D, D))
    bounds = ps.pool.bounds(D, weights=np.arange(D - 1, -1, -1))
    arrs = (*ps.store, rho, T)
    ps.pool.run(plan_table_rows, bounds, lambda lo, hi: (D, lo, hi, *arrs))
    return T


def max_plan_value(ps, rho, subset=None):
    """``max_q <zeta_q, rho>`` over the stored plans of the pairs ``subset`` of the solver ``ps`` (all
    by default; 0.0 for none): the bits of the largest value :meth:`PairSolver.solve` reports as a
    pair's value before, evaluated in blocks of ``SOLVE_BLOCK`` (no array of the pairs' length)."""
    n = ps.m if subset is None else len(subset)
    best = 0.0
    for lo in range(0, n, SOLVE_BLOCK):
        hi = min(n, lo + SOLVE_BLOCK)
        ks = np.arange(lo, hi, dtype=np.int64) if subset is None else np.asarray(subset)[lo:hi]
        best = max(best, float(ps.plan_values(rho, ks).max(initial=0.0)))
    return best


def check_threads(threads) -> int:
    if isinstance(threads, bool) or not isinstance(threads, int | np.integer) or threads < 1:
        raise ValueError(f"threads must be an integer >= 1, got {threads!r}")
    return int(threads)
