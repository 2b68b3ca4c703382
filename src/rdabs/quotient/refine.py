"""The coarsest state bisimulation of an MDP on the choice layout, by splitter-based partition refinement
in ``O(m log n)`` (docs/method.md#quotient, docs/method.md#quotient-algorithm).

Definition (docs/method.md#quotient-definition). States ``s ~ u`` iff they lie in the same block of the
initial partition (``initial``, e.g. atomic-proposition labels; default: one block), enable the same
action labels, and for every label ``a`` they both enable, ``r(s, a) = r(u, a)`` and
``P(C | s, a) = P(C | u, a)`` for every class ``C``. A Markov chain is the one-label case.

Algorithm (docs/method.md#quotient-algorithm). Two partitions are refined together: one of the ``n``
choices (two choices are equivalent iff they have the same label, the same reward and the same mass
on every state class) and one of the ``S`` states (two states are equivalent iff they own choices in
the same choice blocks). A *state splitter* ``C`` splits every choice block by the mass ``P(C | x)``,
computed from the predecessors of ``C`` only (the transposed ``P``); a *choice splitter* ``K`` splits
every state block into the states that own a choice in ``K`` and the others. When a block that is
not waiting as a splitter splits, every piece but the largest becomes a splitter (the mass on the
largest piece, or its membership, follows from the others: "process the smaller half", Paige and
Tarjan 1987; Derisavi, Hermanns and Sanders 2003; Valmari and Franceschinis 2010); when a waiting
block splits, all its pieces wait. Each state and each choice is therefore in a processed splitter
at most ``log2`` of its count times, so the work is ``O((m + n) log n)`` edge visits, plus the sorts
of the masses within each touched block (``O(t log t)`` for ``t`` touched choices). The loops are
compiled with numba (``cache=True``, ``nogil=True``) and run in the calling thread.

Numerical equality (docs/method.md#quotient-equality): rewards and masses are floats, compared in
one of two modes, those of :func:`rdabs.analysis.baselines.state_bisimulation`:

* ``atol`` (gap grouping; the default, :data:`DEFAULT_ATOL` = 1e-12): sorted values start a new
  group wherever two neighbours differ by more than ``atol``; masses ``<= atol`` count as 0;
* ``decimals`` (the published rounding rule): values equal iff equal after rounding to ``decimals``
  places (rewards ``round(r, decimals)``, masses ``rint(p * 10**decimals)``).

The classes are numbered canonically (by first occurrence in state order), so the labels do not
depend on the order in which blocks were split.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numba import njit

from rdabs.quotient.layout import check_layout, check_state_labels, choice_state

__all__ = ["DEFAULT_ATOL", "Partition", "bisimulation_partition", "canonical_labels", "equality_mode"]

#: Default tolerance of the quotient: gap grouping at 1e-12 (docs/method.md#quotient-equality).
DEFAULT_ATOL = 1e-12

MODE_GAP = 0
MODE_ROUND = 1

# counters of the refinement state (one int64 array shared with the kernel)
_N_CBLOCKS, _N_SBLOCKS, _C_TOP, _S_TOP, _N_CSPLIT, _N_SSPLIT, _WORK = range(7)

#: Work units (edge and choice visits) per kernel call between two progress lines.
LOG_BUDGET = 20_000_000


def canonical_labels(labels) -> np.ndarray:
    """``labels`` renumbered ``0, 1, ...`` in order of first occurrence (int64, same shape, 1-D)."""
    labels = np.asarray(labels)
    if labels.ndim != 1:
        raise ValueError(f"labels must be 1-D, got shape {labels.shape}")
    if labels.size == 0:
        return labels.astype(np.int64)
    _, first, inv = np.unique(labels, return_index=True, return_inverse=True)
    rank = np.empty(first.size, dtype=np.int64)
    rank[np.argsort(first, kind="stable")] = np.arange(first.size)
    return rank[inv.reshape(-1)]


def equality_mode(atol=None, decimals=None) -> tuple[int, float, int | None]:
    """``(mode, atol, decimals)`` of the equality rule: ``decimals`` given -> rounding, else gap
    grouping with ``atol`` (default :data:`DEFAULT_ATOL`). Both given is an error."""
    if atol is not None and decimals is not None:
        raise ValueError(f"give atol or decimals, not both (got atol={atol!r}, decimals={decimals!r})")
    if decimals is not None:
        if isinstance(decimals, bool) or not isinstance(decimals, int | np.integer) or not 0 <= decimals <= 15:
            raise ValueError(f"decimals must be an integer in [0, 15], got {decimals!r}")
        return MODE_ROUND, 0.0, int(decimals)
    if atol is None:
        atol = DEFAULT_ATOL
    if isinstance(atol, bool):
        raise ValueError(f"atol must be a positive number, got {atol!r}")
    try:
        a = float(atol)
    except (TypeError, ValueError):
        raise ValueError(f"atol must be a positive number, got {atol!r}") from None
    if not (a > 0 and np.isfinite(a)):
        raise ValueError(f"atol must be a positive finite number, got {atol!r}")
    return MODE_GAP, a, None


def reward_classes(R: np.ndarray, mode: int, atol: float, decimals: int | None) -> np.ndarray:
    """Integer class of each reward value, over all choices at once (docs/method.md#quotient-equality)."""
    if mode == MODE_ROUND:
        return np.unique(np.round(R, decimals) + 0.0, return_inverse=True)[1].reshape(-1)  # + 0.0: -0.0 -> 0.0
    order = np.argsort(R, kind="stable")
    cls = np.empty(R.size, dtype=np.int64)
    if R.size:
        cls[order] = np.concatenate([[0], np.cumsum(np.diff(R[order]) > atol)])
    return cls


# ----------------------------------------------------------------------------------------------
# compiled kernel
# ----------------------------------------------------------------------------------------------


@njit(cache=True, nogil=True, inline="always")
def _new_group(prev, cur, mode, atol):
    """Whether sorted value ``cur`` starts a new group after ``prev`` (rounded keys differ / gap > atol)."""
    if mode == MODE_ROUND:
        return cur != prev
    return cur - prev > atol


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
        p = s_pos[s]
        u = s_elems[b]
        s_elems[b] = s
        s_pos[s] = b
        s_elems[p] = u
        s_pos[u] = p
        s_bnd[B] = b
    ctr[_WORK] += c_end[K] - c_start[K]
    for j in range(nb):
        B = s_tb[j]
        m = s_cnt[B]
        s_cnt[B] = 0
        size = s_end[B] - s_start[B]
        if m == size:
            continue
        N = ctr[_N_SBLOCKS]
        ctr[_N_SBLOCKS] += 1
        s_start[N] = s_bnd[B]
        s_end[N] = s_end[B]
        s_end[B] = s_bnd[B]
        for i in range(s_start[N], s_end[N]):
            s_blk[s_elems[i]] = N
        ctr[_WORK] += m
        if s_pending[B] or m <= size - m:
            push = N
        else:
            push = B
        s_pending[push] = True
        s_stack[ctr[_S_TOP]] = push
        ctr[_S_TOP] += 1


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
    ctr[_WORK] += edges + t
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
        p = c_pos[x]
        u = c_elems[bnd]
        c_elems[bnd] = x
        c_pos[x] = bnd
        c_elems[p] = u
        c_pos[u] = p
    for k in range(nz):
        x = order[a + k]
        c_elems[bnd + k] = x
        c_pos[x] = bnd + k
    ctr[_WORK] += nz
    # pieces: K keeps the untouched remainder, or the first group if nothing is untouched
    was_pending = c_pending[K]
    first_new = ctr[_N_CBLOCKS]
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
            Bid = ctr[_N_CBLOCKS]
            ctr[_N_CBLOCKS] += 1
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
        c_stack[ctr[_C_TOP]] = K
        ctr[_C_TOP] += 1
    for Bid in range(first_new, ctr[_N_CBLOCKS]):
        if was_pending or Bid != largest:
            c_pending[Bid] = True
            c_stack[ctr[_C_TOP]] = Bid
            ctr[_C_TOP] += 1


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
def _refine(cs, T, cpart, spart, cwork, swork, ctr, mode, atol, scale, budget):
    """Process waiting splitters (choice splitters first) until none is left (True) or ``budget``
    work units have been spent in this call (False)."""
    c_pending, c_stack = cpart[5], cpart[6]
    s_pending, s_stack = spart[5], spart[6]
    work0 = ctr[_WORK]
    while ctr[_C_TOP] > 0 or ctr[_S_TOP] > 0:
        if ctr[_WORK] - work0 >= budget:
            return False
        if ctr[_C_TOP] > 0:
            ctr[_C_TOP] -= 1
            K = c_stack[ctr[_C_TOP]]
            c_pending[K] = False
            ctr[_N_CSPLIT] += 1
            _split_states(K, cs, cpart, spart, swork, ctr)
        else:
            ctr[_S_TOP] -= 1
            C = s_stack[ctr[_S_TOP]]
            s_pending[C] = False
            ctr[_N_SSPLIT] += 1
            _split_choices(C, T, spart, cpart, cwork, ctr, mode, atol, scale)
    return True


# ----------------------------------------------------------------------------------------------
# public entry point
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Partition:
    """The coarsest state bisimulation of a model on the choice layout (docs/method.md#quotient).

    * ``state_class``: int64 ``(S,)``, the class of each state, numbered by first occurrence in state
      order (class ``c``'s first state is its *representative*);
    * ``choice_class``: int64 ``(n,)``, the quotient choice of each choice: choice ``x`` of state ``s``
      maps to the choice with the same label of the representative of ``s``'s class, numbered on
      the quotient's layout (docs/method.md#quotient-model);
    * ``n_classes``; ``n_choice_blocks``: the number of classes of choices (same label, reward and
      class law; choices of different state classes may share one);
    * the equality rule (``atol`` or ``decimals``, the other ``None``);
    * cost counters: ``state_splitters``, ``choice_splitters`` processed, ``work`` (edge and choice
      visits), ``seconds`` (wall time of the compiled refinement; the first call in a process also
      loads the compiled kernels from numba's cache, or compiles them, about 1 s and 7 s).
    """

    state_class: np.ndarray
    choice_class: np.ndarray
    n_classes: int
    n_choice_blocks: int
    atol: float | None
    decimals: int | None
    state_splitters: int
    choice_splitters: int
    work: int
    seconds: float

    @property
    def n_states(self) -> int:
        return int(self.state_class.size)

    @property
    def n_choices(self) -> int:
        return int(self.choice_class.size)


def _segments(labels: np.ndarray, capacity: int):
    """Refinable-partition arrays of the blocks ``labels`` (ids 0..k-1): elements grouped by block."""
    k = int(labels.max()) + 1 if labels.size else 0
    elems = np.argsort(labels, kind="stable").astype(np.int64)
    pos = np.empty_like(elems)
    pos[elems] = np.arange(elems.size, dtype=np.int64)
    counts = np.bincount(labels, minlength=k).astype(np.int64)
    start = np.zeros(capacity, dtype=np.int64)
    end = np.zeros(capacity, dtype=np.int64)
    end[:k] = np.cumsum(counts)
    start[:k] = end[:k] - counts
    return elems, pos, labels.astype(np.int64).copy(), start, end, k, counts


def bisimulation_partition(
    row_groups,
    choice_action,
    P,
    R,
    *,
    initial=None,
    atol: float | None = None,
    decimals: int | None = None,
    log: Callable[[str], None] | None = None,
) -> Partition:
    """The coarsest state bisimulation of ``(row_groups, choice_action, P, R)`` (module docstring;
    docs/method.md#quotient).

    Parameters
    ----------
    row_groups : int ``(S+1,)``; choice_action : int ``(n,)``; P : sparse or dense ``(n, S)``;
        R : float ``(n,)`` -- the choice layout (:mod:`rdabs.quotient.layout`).
    initial : optional ``(S,)`` integer labels of an initial partition (e.g. atomic propositions):
        states with different labels are never merged.
    atol, decimals : the equality rule (docs/method.md#quotient-equality); default gap grouping at
        :data:`DEFAULT_ATOL`.
    log : optional callable receiving progress lines (splitters processed, classes, work, elapsed).
    """
    t0 = time.perf_counter()
    lay = check_layout(row_groups, choice_action, P, R, where="bisimulation_partition")
    mode, atol_v, decimals_v = equality_mode(atol, decimals)
    S, n = lay.n_states, lay.n_choices
    init = (
        np.zeros(S, dtype=np.int64)
        if initial is None
        else check_state_labels(initial, S, where="bisimulation_partition")
    )
    cs = choice_state(lay.row_groups)
    cpart, n_cb = _initial_choice_blocks(lay, mode, atol_v, decimals_v)
    spart, n_sb, n_waiting = _initial_state_blocks(init)
    T = _predecessors(lay.P)
    cwork, swork = _scratch(n, S)
    ctr = np.zeros(7, dtype=np.int64)
    ctr[_N_CBLOCKS], ctr[_N_SBLOCKS], ctr[_C_TOP], ctr[_S_TOP] = n_cb, n_sb, n_cb, n_waiting
    scale = 10.0**decimals_v if mode == MODE_ROUND else 1.0
    if log is not None:
        log(
            f"quotient: {S} states, {n} choices, {T[2].size} transitions; initial {n_sb} state blocks, "
            f"{n_cb} choice blocks ({time.perf_counter() - t0:.2f}s)"
        )
    t_ref = time.perf_counter()
    done = False
    while not done:
        done = _refine(cs, T, cpart, spart, cwork, swork, ctr, mode, atol_v, scale, LOG_BUDGET)
        if log is not None:
            log(
                f"quotient: {int(ctr[_N_SSPLIT])} state / {int(ctr[_N_CSPLIT])} choice splitters, "
                f"{int(ctr[_N_SBLOCKS])} classes, {int(ctr[_N_CBLOCKS])} choice blocks, "
                f"{int(ctr[_S_TOP] + ctr[_C_TOP])} waiting, work {int(ctr[_WORK]):.3g} ({time.perf_counter() - t0:.2f}s)"
            )
    seconds = time.perf_counter() - t_ref
    state_class = canonical_labels(spart[2])
    n_classes = int(ctr[_N_SBLOCKS])
    return Partition(
        state_class=state_class,
        choice_class=_quotient_choices(state_class, lay.row_groups, cs, n_classes),
        n_classes=n_classes,
        n_choice_blocks=int(ctr[_N_CBLOCKS]),
        atol=atol_v if mode == MODE_GAP else None,
        decimals=decimals_v,
        state_splitters=int(ctr[_N_SSPLIT]),
        choice_splitters=int(ctr[_N_CSPLIT]),
        work=int(ctr[_WORK]),
        seconds=seconds,
    )


def _scratch(n: int, S: int) -> tuple:
    """``(cwork, swork)``: the kernel's scratch arrays over the choices and over the states, zeroed."""
    nn = max(n, 1)
    cwork = (
        np.zeros(nn),  # w
        np.zeros(nn, dtype=np.int64),  # touched
        np.zeros(nn, dtype=np.int64),  # order
        np.zeros(nn, dtype=np.int64),  # cnt
        np.zeros(nn, dtype=np.int64),  # boff
        np.zeros(nn, dtype=np.int64),  # tb
        np.zeros(nn),  # vals
        np.zeros(nn),  # keys
        np.zeros(nn, dtype=np.int64),  # scratch
    )
    swork = (np.zeros(S, dtype=np.int64), np.zeros(S, dtype=np.int64), np.zeros(S, dtype=np.int64))
    return cwork, swork


def _initial_choice_blocks(lay, mode: int, atol_v: float, decimals_v: int | None):
    """``(cpart, number of blocks)``: the choices grouped by (label, reward class); all wait as splitters."""
    n = lay.n_choices
    rcls = reward_classes(lay.R, mode, atol_v, decimals_v)
    key = lay.choice_action * (int(rcls.max(initial=0)) + 1) + rcls  # < n * n: no overflow for n < 3e9
    cb0 = np.unique(key, return_inverse=True)[1].reshape(-1)
    c_elems, c_pos, c_blk, c_start, c_end, n_cb, _ = _segments(cb0, max(n, 1))
    c_pending = np.zeros(max(n, 1), dtype=np.bool_)
    c_pending[:n_cb] = True
    c_stack = np.zeros(max(n, 1), dtype=np.int64)
    c_stack[:n_cb] = np.arange(n_cb - 1, -1, -1)  # block 0 is processed first
    return (c_elems, c_pos, c_blk, c_start, c_end, c_pending, c_stack), n_cb


def _initial_state_blocks(init: np.ndarray):
    """``(spart, number of blocks, number waiting)``: the initial partition's blocks; every block
    but the largest waits as a splitter."""
    S = init.size
    sb0 = np.unique(init, return_inverse=True)[1].reshape(-1)
    s_elems, s_pos, s_blk, s_start, s_end, n_sb, s_counts = _segments(sb0, S)
    s_pending = np.zeros(S, dtype=np.bool_)
    s_stack = np.zeros(S, dtype=np.int64)
    waiting = np.flatnonzero(np.arange(n_sb) != int(np.argmax(s_counts)))
    s_pending[waiting] = True
    s_stack[: waiting.size] = waiting[::-1]
    return (s_elems, s_pos, s_blk, s_start, s_end, s_pending, s_stack), n_sb, waiting.size


def _predecessors(P) -> tuple:
    """``(T_ptr, T_row, T_val)``: the transposed ``P`` (state ``s2`` -> the choices ``x`` with ``P(s2 | x) > 0``)."""
    T = P.tocsc()
    T.sort_indices()
    return T.indptr.astype(np.int64), T.indices.astype(np.int64), T.data.astype(np.float64)


def _quotient_choices(state_class: np.ndarray, rg: np.ndarray, cs: np.ndarray, n_classes: int) -> np.ndarray:
    """The quotient choice of each choice: the same position within the row group of its class's
    representative (first) state, numbered on the quotient's layout."""
    S, n = rg.size - 1, int(rg[-1])
    first = np.full(n_classes, -1, dtype=np.int64)
    first[state_class[::-1]] = np.arange(S - 1, -1, -1)  # first state of every class
    counts_q = np.diff(rg)[first]
    rgq = np.concatenate([[0], np.cumsum(counts_q)]).astype(np.int64)
    return rgq[state_class[cs]] + (np.arange(n, dtype=np.int64) - rg[cs])
