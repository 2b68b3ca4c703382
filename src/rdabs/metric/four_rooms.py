"""Structured exact Wasserstein for "uniform reset + sparse" transitions (Four Rooms, docs/method.md#four-rooms-w).

Each next-state law is decomposed as ``P_x = w_x U + R_x`` with ``U`` uniform on the ``S`` states,
``w_x = S * min_s P_x(s)`` and ``R_x`` the non-negative remainder (a sub-probability of mass
``1 - w_x``). The decomposition is exact and computed from ``P`` itself
(:func:`uniform_sparse_structure`); the fast path applies whenever every ``R_x`` has at most two
atoms. In Four Rooms ``w_x = p_x = r(x)`` (the goal-reset probability) and ``R_x`` is the move/slip
part (docs/method.md#four-rooms, structured form).

Exact ``W_rho`` for a pseudometric ``rho`` (shared mass cancels, docs/method.md#four-rooms-w):

* ``w_x = w_y``: ``W = W(R_x, R_y)`` - a transport between supports of at most two points each,
  solved in closed form (the ``2 x 2`` case is linear in the mass ``x_11`` sent from ``s_1`` to
  ``t_1`` on ``[max(0, s_1 - t_2), min(s_1, t_1)]``);
* ``w_x > w_y`` (swap otherwise): ``W = W((w_x - w_y) U + R_x, R_y)``. With one target point
  ``y*``: ``W = (w_x - w_y) m(y*) + sum_k R_x(k) rho(k, y*)``, ``m(y) = (1/S) sum_k rho(k, y)``.
  With two target points ``t_1 < t_2`` (masses ``q_1, q_2``): fractional-knapsack fill - sort
  the source atoms by ``rho(k, t_1) - rho(k, t_2)`` ascending and send the first ``q_1`` of mass
  to ``t_1``, the rest to ``t_2`` (exact for two targets).

**[published-numbers choice]** ``defect=True`` reproduces the published Four Rooms formula
(docs/method.md#four-rooms-w-published): in the mixed case the non-reset source mass is multiplied by
``(1 - w_x)`` a second time (single target: ``(w_x - w_y) m(y*) + (1 - w_x)^2 rho(r_x, y*)``; two
targets: source total ``w_x + (1 - w_x)^2 < 1``, ``t_1`` (the lower state index) is filled to
``q_1`` and the deficit falls on ``t_2``). Equal-``w`` cases are unaffected.
"""

from __future__ import annotations

import numpy as np
from numba import njit

STRUCT_ATOL = 1e-14
MAX_ATOMS = 2


def uniform_sparse_structure(rows, max_atoms: int = MAX_ATOMS, atol: float = STRUCT_ATOL):
    """Decompose distinct rows ``(D, S)`` as ``w U + R`` with ``R`` on at most ``max_atoms`` points.

    Returns ``(w (D,), npts (D,) int64, pts (D, max_atoms) int64, mass (D, max_atoms))`` with points
    sorted by state index, or ``None`` if some row does not have the structure (reconstruction
    error above ``atol`` or more than ``max_atoms`` atoms).
    """
    rows = np.asarray(rows, dtype=np.float64)
    D, S = rows.shape
    mn = rows.min(axis=1)
    resid = rows - mn[:, None]
    support = resid > atol
    cnt = support.sum(axis=1)
    if np.any(cnt > max_atoms):
        return None
    w = mn * S
    npts = cnt.astype(np.int64)
    pts = np.zeros((D, max_atoms), np.int64)
    mass = np.zeros((D, max_atoms))
    for i in np.flatnonzero(cnt):
        sp = np.flatnonzero(support[i])
        pts[i, : len(sp)] = sp
        mass[i, : len(sp)] = resid[i, sp]
    # reconstruction check
    recon = np.repeat(mn[:, None], S, axis=1)
    for k in range(max_atoms):
        sel = npts > k
        recon[np.flatnonzero(sel), pts[sel, k]] += mass[sel, k]
    if np.max(np.abs(recon - rows)) > atol * 10:
        return None
    return w, npts, pts, mass


@njit(cache=True)
def _update_orders(rho, sink_t1, sink_t2, keys, order, rank, prefix, fresh):
    """Sorted keys ``rho(k, t1) - rho(k, t2)`` per two-point target, re-sorted incrementally.

    ``order`` holds the previous permutation; an insertion sort from it costs ``O(S + inversions)``,
    which is small once the iteration settles; it falls back to a full sort when too many moves
    are needed (or on the first call, ``fresh``).
    """
    S = rho.shape[0]
    tmp = np.empty(S)
    for q in range(len(sink_t1)):
        t1 = sink_t1[q]
        t2 = sink_t2[q]
        for k in range(S):
            tmp[k] = rho[k, t1] - rho[k, t2]
        ok = False
        if not fresh:
            ok = True
            moves = 0
            lim = 8 * S
            for r in range(1, S):
                k = order[q, r]
                kv = tmp[k]
                r2 = r - 1
                while r2 >= 0 and tmp[order[q, r2]] > kv:
                    order[q, r2 + 1] = order[q, r2]
                    r2 -= 1
                    moves += 1
                order[q, r2 + 1] = k
                if moves > lim:
                    ok = False
                    break
        if not ok:
            order[q] = np.argsort(tmp)
        acc = 0.0
        for r in range(S):
            k = order[q, r]
            keys[q, r] = tmp[k]
            rank[q, k] = r
            prefix[q, r] = acc
            acc += tmp[k]
        prefix[q, S] = acc


@njit(cache=True)
def _fill_two_targets(q1, u, ne, er, em, keys_q, prefix_q, S):
    """min sum_k f_k key_k over 0 <= f_k <= src_k, sum f_k = q1 (fractional knapsack, sorted keys).

    Source: mass ``u`` on every rank plus extra mass ``em[e]`` at rank ``er[e]`` (``ne <= 2``, sorted).
    If the source has less than ``q1`` in total, everything is taken.
    """
    rem = q1
    fill = 0.0
    r0 = 0
    for e in range(ne + 1):
        stop = er[e] if e < ne else S  # uniform atoms on ranks [r0, stop)
        nposs = stop - r0
        if u > 0.0 and u * nposs >= rem:
            nf = int(rem / u)
            if nf > nposs:
                nf = nposs
            part = rem - u * nf
            if part < 0.0:
                nf -= 1
                part += u
            fill += u * (prefix_q[r0 + nf] - prefix_q[r0])
            if part > 0.0:
                fill += part * keys_q[r0 + nf]
            return fill
        fill += u * (prefix_q[stop] - prefix_q[r0])
        rem -= u * nposs
        if e == ne:
            return fill
        amt = u + em[e]
        if amt >= rem:
            return fill + rem * keys_q[stop]
        fill += amt * keys_q[stop]
        rem -= amt
        r0 = stop + 1
    return fill


@njit(cache=True)
def _structured_table(w, npts, pts, mass, block_end, sink_id, rho, defect, keys, rank, prefix):
    """W table over rows sorted by ``w`` ascending (equal-``w`` rows contiguous, ``block_end[i]`` is
    one past the last row with the same ``w`` as row ``i``)."""
    D = len(w)
    S = rho.shape[0]
    mvec = _uniform_column_means(rho)
    er = np.empty(2, np.int64)
    em = np.empty(2)
    T = np.zeros((D, D))
    for i in range(D):
        n1 = npts[i]
        p0 = pts[i, 0]
        p1 = pts[i, 1]
        s1 = mass[i, 0]
        s2 = mass[i, 1]
        r0 = rho[p0]
        r1 = rho[p1]
        # equal reset weight: exact transport between the remainders (<= 2 atoms each, equal mass)
        for j in range(i + 1, block_end[i]):
            n2 = npts[j]
            q0 = pts[j, 0]
            q1 = pts[j, 1]
            m0 = mass[j, 0]
            m1 = mass[j, 1]
            if n1 == 0 or n2 == 0:
                v = 0.0
            elif n1 == 1:
                v = m0 * r0[q0]
                if n2 == 2:
                    v += m1 * r0[q1]
            elif n2 == 1:
                v = s1 * r0[q0] + s2 * r1[q0]
            else:
                # 2 x 2: cost linear in x11 in [max(0, s1 - t2), min(s1, t1)], slope c11-c12-c21+c22
                c11 = r0[q0]
                c12 = r0[q1]
                c21 = r1[q0]
                c22 = r1[q1]
                lo = s1 - m1
                if lo < 0.0:
                    lo = 0.0
                hi = s1 if s1 < m0 else m0
                sl = c11 - c12 - c21 + c22
                x = sl * lo
                y = sl * hi
                v = c12 * s1 + c21 * m0 + c22 * (m1 - s1) + (x if x < y else y)
            T[i, j] = v
        # mixed: w_j > w_i; source (w_j - w_i) U + f R_j, target R_i
        b = w[i]
        for j in range(block_end[i], D):
            a = w[j]
            f = 1.0 - a if defect else 1.0
            if n1 == 0:
                v = 0.0
            elif n1 == 1:
                v = (a - b) * mvec[p0]
                for e in range(npts[j]):
                    v += f * mass[j, e] * r0[pts[j, e]]
            else:
                q = sink_id[i]
                v = (a - b) * mvec[p1]
                ne = npts[j]
                for e in range(ne):
                    v += f * mass[j, e] * r1[pts[j, e]]
                    er[e] = rank[q, pts[j, e]]
                    em[e] = f * mass[j, e]
                if ne == 2 and er[1] < er[0]:
                    er[0], er[1] = er[1], er[0]
                    em[0], em[1] = em[1], em[0]
                v += _fill_two_targets(s1, (a - b) / S, ne, er, em, keys[q], prefix[q], S)
            T[i, j] = v
    _mirror_upper(T)
    return T


@njit(cache=True)
def _uniform_column_means(rho):
    """``mvec[y] = (1/S) sum_k rho[k, y]`` (S,): the transport cost of the uniform reset mass to ``y`` (docs/method.md#four-rooms-w)."""
    S = rho.shape[0]
    mvec = np.zeros(S)
    for k in range(S):
        for y in range(S):
            mvec[y] += rho[k, y]
    mvec /= S
    return mvec


@njit(cache=True)
def _mirror_upper(T):
    """``T[j, i] = T[i, j]`` for ``i < j`` (D, D): the symmetric W table from its upper triangle (docs/method.md#four-rooms-w)."""
    D = T.shape[0]
    # mirror the upper triangle (blocked transpose keeps this cache friendly)
    B = 64
    for i0 in range(0, D, B):
        for j0 in range(i0, D, B):
            for i in range(i0, min(i0 + B, D)):
                for j in range(max(j0, i + 1), min(j0 + B, D)):
                    T[j, i] = T[i, j]


class StructuredW:
    """Exact (or published-defect) ``W_rho`` table over the distinct rows of a uniform+sparse MDP.

    Rows are internally re-ordered by reset weight; ``remap[old_row] -> position`` in the table
    returned by :meth:`table` (so a pair with row id ``i`` reads ``T[remap[i], remap[j]]``).
    """

    def __init__(self, structure, S: int, defect: bool = False, weq_tol: float = 1e-14):
        w, npts, pts, mass = (np.asarray(a) for a in structure)
        D = len(w)
        # sort by (w, npts, first point) with equal-w groups merged within weq_tol
        wq = np.round(w / max(weq_tol, 1e-300)) if weq_tol > 0 else w
        perm = np.lexsort((pts[:, 0], npts, wq))
        self.remap = np.empty(D, np.int64)
        self.remap[perm] = np.arange(D)
        self.w = np.ascontiguousarray(w[perm])
        self.npts = np.ascontiguousarray(npts[perm])
        self.pts = np.ascontiguousarray(pts[perm])
        self.mass = np.ascontiguousarray(mass[perm])
        grp = np.concatenate([[0], np.cumsum(np.abs(np.diff(self.w)) > weq_tol)])
        ends = np.searchsorted(grp, grp, side="right")
        self.block_end = ends.astype(np.int64)
        self.S = S
        self.defect = bool(defect)
        # two-point targets that occur in a mixed pair (a row with larger w exists)
        need = (self.npts == 2) & (self.block_end < D)
        pairs = np.stack([self.pts[:, 0], self.pts[:, 1]], axis=1)
        uniq, inv = np.unique(pairs[need], axis=0, return_inverse=True)
        self.sink_id = np.full(D, -1, np.int64)
        self.sink_id[np.flatnonzero(need)] = np.asarray(inv).ravel()
        self.sink_t1 = np.ascontiguousarray(uniq[:, 0]).astype(np.int64) if len(uniq) else np.empty(0, np.int64)
        self.sink_t2 = np.ascontiguousarray(uniq[:, 1]).astype(np.int64) if len(uniq) else np.empty(0, np.int64)
        Q = len(self.sink_t1)
        self._order = np.zeros((Q, S), np.int64)
        self._keys = np.zeros((Q, S))
        self._rank = np.zeros((Q, S), np.int64)
        self._prefix = np.zeros((Q, S + 1))
        self._fresh = True

    def table(self, rho):
        """``(D, D)`` table ``T[remap[i], remap[j]] = W_rho(rows[i], rows[j])`` (zero diagonal)."""
        rho = np.ascontiguousarray(rho, dtype=np.float64)
        if len(self.sink_t1):
            _update_orders(
                rho, self.sink_t1, self.sink_t2, self._keys, self._order, self._rank, self._prefix, self._fresh
            )
            self._fresh = False
        return _structured_table(
            self.w,
            self.npts,
            self.pts,
            self.mass,
            self.block_end,
            self.sink_id,
            rho,
            self.defect,
            self._keys,
            self._rank,
            self._prefix,
        )
