"""The compiled loops of the splitter-based refinement of :mod:`rdabs.quotient.refine`
(docs/method.md#quotient-algorithm), in their own module so that a job refining only small models
never imports numba (:data:`rdabs.quotient.refine.NUMPY_MAX_WORK`).

Compiled with numba (``cache=True``, ``nogil=True``), run in the calling thread. The refinement's
state is a set of int64 arrays shared with the caller; the counters ``ctr`` are indexed by the
constants below.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from rdabs.quotient.refine import MODE_ROUND

__all__ = ["C_TOP", "N_CBLOCKS", "N_CSPLIT", "N_SBLOCKS", "N_SSPLIT", "S_TOP", "WORK", "refine_blocks"]

# counters of the refinement state (one int64 array shared with the kernel)
N_CBLOCKS, N_SBLOCKS, C_TOP, S_TOP, N_CSPLIT, N_SSPLIT, WORK = range(7)


@njit(cache=True, nogil=True, inline="always")
def _new_group(prev, cur, mode, atol):
    """Whether sorted value ``cur`` starts a new group after ``prev`` (rounded keys differ / gap > atol)."""
    if mode == MODE_ROUND:
        return cur != prev
    return cur - prev > atol


@njit(cache=True, nogil=True, inline="always")
def _swap_into(elems, pos, x, slot):
    """Move element ``x`` of a refinable partition (``elems`` and its inverse ``pos``) to position
    ``slot``, swapping the element found there into ``x``'s old position."""
    p = pos[x]
    u = elems[slot]
    elems[slot] = x
    pos[x] = slot
    elems[p] = u
    pos[u] = p


# The refinement's arrays travel as tuples (numba passes them by reference, unpacked by index):
#   cpart = (c_elems, c_pos, c_blk, c_start, c_end, c_pending, c_stack): the choice partition
#   spart = (s_elems, s_pos, s_blk, s_start, s_end, s_pending, s_stack): the state partition
#   T = (T_ptr, T_row, T_val): the transposed P (the predecessors of each state)
#   cwork = (w, touched, order, cnt, boff, tb, vals, keys, scratch), swork = (s_cnt, s_bnd, s_tb): scratch


@njit(cache=True, nogil=True)
def _split_states(K, cs, cpart, spart, swork, ctr):
    """Split every state block into the states owning a choice of choice block ``K`` and the rest."""
    c_elems, c_start, c_end = cpart[0], cpart[3], cpart[4]
    s_elems, s_pos, s_blk, s_start, s_end, s_pending, s_stack = spart
    s_cnt, s_bnd, s_tb = swork
    nb = 0
    for i in range(c_start[K], c_end[K]):
        s = cs[c_elems[i]]
        B = s_blk[s]
        if s_cnt[B] == 0:
            s_tb[nb] = B
            nb += 1
            s_bnd[B] = s_end[B]
        s_cnt[B] += 1
        # move s to the marked tail of its block (a state owns at most one choice of K)
        b = s_bnd[B] - 1
        _swap_into(s_elems, s_pos, s, b)
        s_bnd[B] = b
    ctr[WORK] += c_end[K] - c_start[K]
    for j in range(nb):
        B = s_tb[j]
        m = s_cnt[B]
        s_cnt[B] = 0
        size = s_end[B] - s_start[B]
        if m == size:
            continue
        N = ctr[N_SBLOCKS]
        ctr[N_SBLOCKS] += 1
        s_start[N] = s_bnd[B]
        s_end[N] = s_end[B]
        s_end[B] = s_bnd[B]
        for i in range(s_start[N], s_end[N]):
            s_blk[s_elems[i]] = N
        ctr[WORK] += m
        if s_pending[B] or m <= size - m:
            push = N
        else:
            push = B
        s_pending[push] = True
        s_stack[ctr[S_TOP]] = push
        ctr[S_TOP] += 1


@njit(cache=True, nogil=True)
def _gather_mass(C, T, spart, w, touched, ctr):
    """``w[x] = P(C | x)`` for every choice ``x`` with a successor in state block ``C``, from the
    predecessors of ``C``'s states; returns the number ``t`` of such choices (listed in ``touched``)."""
    T_ptr, T_row, T_val = T
    s_elems, s_start, s_end = spart[0], spart[3], spart[4]
    t = 0
    edges = 0
    for i in range(s_start[C], s_end[C]):
        sp = s_elems[i]
        for e in range(T_ptr[sp], T_ptr[sp + 1]):
            x = T_row[e]
            if w[x] == 0.0:  # entries of P are > 0: a touched choice has w > 0
                touched[t] = x
                t += 1
            w[x] += T_val[e]
        edges += T_ptr[sp + 1] - T_ptr[sp]
    ctr[WORK] += edges + t
    return t


@njit(cache=True, nogil=True)
def _group_touched(t, touched, c_blk, cnt, boff, tb, order):
    """Group the ``t`` touched choices by choice block: block ``tb[j]``'s in ``order[boff[K] : boff[K] + cnt[K]]``;
    returns the number of touched blocks."""
    nb = 0
    for k in range(t):
        K = c_blk[touched[k]]
        if cnt[K] == 0:
            tb[nb] = K
            nb += 1
        cnt[K] += 1
    off = 0
    for j in range(nb):
        K = tb[j]
        boff[K] = off
        off += cnt[K]
        cnt[K] = 0
    for k in range(t):
        x = touched[k]
        K = c_blk[x]
        order[boff[K] + cnt[K]] = x
        cnt[K] += 1
    return nb


@njit(cache=True, nogil=True)
def _sorted_nonzero(a, m, order, w, vals, keys, scratch, mode, atol, scale):
    """Compact the ``m`` touched members ``order[a : a + m]`` to those with a nonzero mass (rounded /
    above ``atol``) and sort them by mass (values in ``vals[:nz]``); returns ``nz``."""
    nz = 0
    for k in range(m):
        x = order[a + k]
        v = w[x]
        if mode == MODE_ROUND:
            q = np.rint(v * scale)
            if q != 0.0:
                order[a + nz] = x
                keys[a + nz] = q
                nz += 1
        elif v > atol:
            order[a + nz] = x
            keys[a + nz] = v
            nz += 1
    if nz == 0:
        return 0
    # sort the nonzero members by value: members in order[a : a + nz], values in vals[:nz]
    if nz > 1:
        idx = np.argsort(keys[a : a + nz], kind="mergesort")  # O(t log t) in the worst case
        for k in range(nz):
            vals[k] = keys[a + idx[k]]
            scratch[k] = order[a + idx[k]]
        for k in range(nz):
            order[a + k] = scratch[k]
    else:
        vals[0] = keys[a]
    return nz


@njit(cache=True, nogil=True)
def _split_block(K, a, nz, rem, order, vals, cpart, ctr, mode, atol):
    """Split choice block ``K`` into its untouched remainder (``rem`` choices) and one piece per
    group of equal mass of its ``nz`` sorted members; queue the new splitters."""
    c_elems, c_pos, c_blk, c_start, c_end, c_pending, c_stack = cpart
    # move the nonzero members to the tail of K's segment, then write them there in sorted order
    bnd = c_end[K]
    for k in range(nz):
        x = order[a + k]
        bnd -= 1
        _swap_into(c_elems, c_pos, x, bnd)
    for k in range(nz):
        x = order[a + k]
        c_elems[bnd + k] = x
        c_pos[x] = bnd + k
    ctr[WORK] += nz
    # pieces: K keeps the untouched remainder, or the first group if nothing is untouched
    was_pending = c_pending[K]
    first_new = ctr[N_CBLOCKS]
    largest = K
    largest_size = rem
    if rem > 0:
        c_end[K] = bnd
    g0 = 0
    for k in range(1, nz + 1):
        if k < nz and not _new_group(vals[k - 1], vals[k], mode, atol):
            continue
        lo = bnd + g0
        hi = bnd + k
        if rem == 0 and g0 == 0:
            Bid = K
            c_start[K] = lo
            c_end[K] = hi
        else:
            Bid = ctr[N_CBLOCKS]
            ctr[N_CBLOCKS] += 1
            c_start[Bid] = lo
            c_end[Bid] = hi
            for i in range(lo, hi):
                c_blk[c_elems[i]] = Bid
        if hi - lo > largest_size:
            largest_size = hi - lo
            largest = Bid
        g0 = k
    # splitters: all new pieces if K was waiting, else every piece but the largest
    if not was_pending and largest != K:
        c_pending[K] = True
        c_stack[ctr[C_TOP]] = K
        ctr[C_TOP] += 1
    for Bid in range(first_new, ctr[N_CBLOCKS]):
        if was_pending or Bid != largest:
            c_pending[Bid] = True
            c_stack[ctr[C_TOP]] = Bid
            ctr[C_TOP] += 1


@njit(cache=True, nogil=True)
def _split_choices(C, T, spart, cpart, cwork, ctr, mode, atol, scale):
    """Split every choice block by the mass ``P(C | x)`` on state block ``C`` (docs/method.md#quotient-equality)."""
    c_blk, c_start, c_end = cpart[2], cpart[3], cpart[4]
    w, touched, order, cnt, boff, tb, vals, keys, scratch = cwork
    t = _gather_mass(C, T, spart, w, touched, ctr)
    nb = _group_touched(t, touched, c_blk, cnt, boff, tb, order)
    for j in range(nb):
        K = tb[j]
        a = boff[K]
        m = cnt[K]
        cnt[K] = 0
        nz = _sorted_nonzero(a, m, order, w, vals, keys, scratch, mode, atol, scale)
        if nz == 0:
            continue
        size = c_end[K] - c_start[K]
        rem = size - nz
        ngroups = 1
        for k in range(1, nz):
            if _new_group(vals[k - 1], vals[k], mode, atol):
                ngroups += 1
        if ngroups == 1 and rem == 0:
            continue
        _split_block(K, a, nz, rem, order, vals, cpart, ctr, mode, atol)
    for k in range(t):
        w[touched[k]] = 0.0


@njit(cache=True, nogil=True)
def refine_blocks(cs, T, cpart, spart, cwork, swork, ctr, mode, atol, scale, budget):
    """Process waiting splitters (choice splitters first) until none is left (True) or ``budget``
    work units have been spent in this call (False)."""
    c_pending, c_stack = cpart[5], cpart[6]
    s_pending, s_stack = spart[5], spart[6]
    work0 = ctr[WORK]
    while ctr[C_TOP] > 0 or ctr[S_TOP] > 0:
        if ctr[WORK] - work0 >= budget:
            return False
        if ctr[C_TOP] > 0:
            ctr[C_TOP] -= 1
            K = c_stack[ctr[C_TOP]]
            c_pending[K] = False
            ctr[N_CSPLIT] += 1
            _split_states(K, cs, cpart, spart, swork, ctr)
        else:
            ctr[S_TOP] -= 1
            C = s_stack[ctr[S_TOP]]
            s_pending[C] = False
            ctr[N_SSPLIT] += 1
            _split_choices(C, T, spart, cpart, cwork, ctr, mode, atol, scale)
    return True
