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
compiled with numba (``cache=True``, ``nogil=True``; :mod:`rdabs.quotient.kernels`) and run in the
calling thread. Small models (rounds of work at most :data:`NUMPY_MAX_WORK`) are refined instead by
rounds in numpy, the same two splits applied to every block at once until a round splits nothing (no
compiled code to load in the job); both give the coarsest bisimulation, the same partition (tested
against each other and against a brute force).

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
import scipy.sparse as sp

from rdabs.quotient.layout import check_layout, check_state_labels, choice_state

__all__ = ["DEFAULT_ATOL", "Partition", "bisimulation_partition", "canonical_labels", "equality_mode"]

#: Default tolerance of the quotient: gap grouping at 1e-12 (docs/method.md#quotient-equality).
DEFAULT_ATOL = 1e-12

MODE_GAP = 0
MODE_ROUND = 1

#: Work units (edge and choice visits) per kernel call between two progress lines.
LOG_BUDGET = 20_000_000

#: Models whose rounds in numpy take at most this much work, ``rounds (m + n + S)`` (``m``
#: transitions, ``n`` choices), are refined by them (:func:`bisimulation_partition`: no compiled code
#: to load or compile in the job); the rounds stop when the next one would exceed it (about 0.5 s
#: of work) and the compiled splitter refinement starts instead.
NUMPY_MAX_WORK = 1 << 22
#: ... and with rounding, or gap grouping at most this wide: a wider ``atol`` groups masses that are
#: not equal, and which ones depends on the order of the splits, so such a model always takes the
#: compiled splitter refinement (docs/method.md#quotient-algorithm).
NUMPY_MAX_ATOL = 1e-9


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
    * cost counters: ``state_splitters``, ``choice_splitters`` processed (the compiled splitter
      refinement; 0 in numpy), ``rounds`` (the numpy refinement's rounds; 0 when compiled), ``work``
      (edge and choice visits), ``seconds`` (wall time of the refinement; the first compiled call in
      a process also loads the kernels from numba's cache, or compiles them, about 0.3 s and 7 s).
    """

    state_class: np.ndarray
    choice_class: np.ndarray
    n_classes: int
    n_choice_blocks: int
    atol: float | None
    decimals: int | None
    state_splitters: int
    choice_splitters: int
    rounds: int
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
    S = lay.n_states
    init = (
        np.zeros(S, dtype=np.int64)
        if initial is None
        else check_state_labels(initial, S, where="bisimulation_partition")
    )
    cs = choice_state(lay.row_groups)
    found = None
    if mode == MODE_ROUND or atol_v <= NUMPY_MAX_ATOL:
        found = _signature_refinement(lay, cs, init, mode, atol_v, decimals_v, log, t0)
    if found is None:
        found = _splitter_refinement(lay, cs, init, mode, atol_v, decimals_v, log, t0)
    labels, n_classes, counts = found
    state_class = canonical_labels(labels)
    return Partition(
        state_class=state_class,
        choice_class=_quotient_choices(state_class, lay.row_groups, cs, n_classes),
        n_classes=n_classes,
        atol=atol_v if mode == MODE_GAP else None,
        decimals=decimals_v,
        **counts,
    )


def _splitter_refinement(lay, cs, init, mode, atol_v, decimals_v, log, t0):
    """The splitter-based refinement of the module docstring (compiled: :mod:`rdabs.quotient.kernels`).
    Returns ``(state labels, number of classes, counters)``."""
    from rdabs.quotient import kernels as kn

    S, n = lay.n_states, lay.n_choices
    cpart, n_cb = _initial_choice_blocks(lay, mode, atol_v, decimals_v)
    spart, n_sb, n_waiting = _initial_state_blocks(init)
    T = _predecessors(lay.P)
    cwork, swork = _scratch(n, S)
    ctr = np.zeros(7, dtype=np.int64)
    ctr[kn.N_CBLOCKS], ctr[kn.N_SBLOCKS], ctr[kn.C_TOP], ctr[kn.S_TOP] = n_cb, n_sb, n_cb, n_waiting
    scale = 10.0**decimals_v if mode == MODE_ROUND else 1.0
    if log is not None:
        log(
            f"quotient: {S} states, {n} choices, {T[2].size} transitions; initial {n_sb} state blocks, "
            f"{n_cb} choice blocks; splitter refinement ({time.perf_counter() - t0:.2f}s)"
        )
    t_ref = time.perf_counter()
    done = False
    while not done:
        done = kn.refine_blocks(cs, T, cpart, spart, cwork, swork, ctr, mode, atol_v, scale, LOG_BUDGET)
        if log is not None:
            log(
                f"quotient: {int(ctr[kn.N_SSPLIT])} state / {int(ctr[kn.N_CSPLIT])} choice splitters, "
                f"{int(ctr[kn.N_SBLOCKS])} classes, {int(ctr[kn.N_CBLOCKS])} choice blocks, "
                f"{int(ctr[kn.S_TOP] + ctr[kn.C_TOP])} waiting, work {int(ctr[kn.WORK]):.3g} "
                f"({time.perf_counter() - t0:.2f}s)"
            )
    counts = {
        "n_choice_blocks": int(ctr[kn.N_CBLOCKS]),
        "state_splitters": int(ctr[kn.N_SSPLIT]),
        "choice_splitters": int(ctr[kn.N_CSPLIT]),
        "rounds": 0,
        "work": int(ctr[kn.WORK]),
        "seconds": time.perf_counter() - t_ref,
    }
    return spart[2], int(ctr[kn.N_SBLOCKS]), counts


def _signature_refinement(lay, cs, init, mode, atol_v, decimals_v, log, t0):
    """Round-based refinement in numpy for small models (docs/method.md#quotient-algorithm): each
    round splits the state classes by the choice blocks their choices lie in, then every choice block
    by the masses ``P(C | x)`` on the new classes, grouped within the block and class as the compiled
    refinement groups them (:data:`MODE_GAP` gaps above ``atol`` / :data:`MODE_ROUND` rounded keys;
    masses that count as 0 are left out), until a round splits nothing. Returns ``(state labels,
    number of classes, counters)``, or None when the next round would take the work past
    :data:`NUMPY_MAX_WORK`."""
    S, n, P = lay.n_states, lay.n_choices, lay.P
    per_round = int(P.nnz) + n + S
    if per_round > NUMPY_MAX_WORK:
        return None
    rcls = reward_classes(lay.R, mode, atol_v, decimals_v)
    cb = _renumber(np.column_stack([lay.choice_action, rcls]))
    sc = _renumber(init[:, None])
    if log is not None:
        log(
            f"quotient: {S} states, {n} choices, {P.nnz} transitions; initial {int(sc.max(initial=-1)) + 1} "
            f"state blocks, {int(cb.max(initial=-1)) + 1} choice blocks; signature refinement in numpy "
            f"({time.perf_counter() - t0:.2f}s)"
        )
    t_ref = time.perf_counter()
    rounds = 0
    while True:
        if (rounds + 1) * per_round > NUMPY_MAX_WORK:
            if log is not None:
                log(f"quotient: {rounds} numpy rounds reach the work limit; splitter refinement instead")
            return None
        rounds += 1
        sc_new = _renumber(np.column_stack([sc, _padded_sets(cs, cb, S)]))
        cb_new = _mass_split(P, cb, sc_new, mode, atol_v, decimals_v)
        if sc_new.max(initial=-1) == sc.max(initial=-1) and cb_new.max(initial=-1) == cb.max(initial=-1):
            break
        sc, cb = sc_new, cb_new
    n_classes, n_cb = int(sc.max(initial=-1)) + 1, int(cb.max(initial=-1)) + 1
    if log is not None:
        log(f"quotient: {rounds} rounds, {n_classes} classes, {n_cb} choice blocks ({time.perf_counter() - t0:.2f}s)")
    counts = {
        "n_choice_blocks": n_cb,
        "state_splitters": 0,
        "choice_splitters": 0,
        "rounds": rounds,
        "work": rounds * per_round,
        "seconds": time.perf_counter() - t_ref,
    }
    return sc, n_classes, counts


def _renumber(keys: np.ndarray) -> np.ndarray:
    """``(m,)`` int64 ids ``0..k-1`` of the distinct rows of the integer array ``keys`` ``(m, w)``."""
    m = keys.shape[0]
    if m == 0:
        return np.zeros(0, dtype=np.int64)
    order = np.lexsort(keys.T[::-1])  # rows in lexicographic order (first column first)
    srt = keys[order]
    ids = np.empty(m, dtype=np.int64)
    ids[order] = np.concatenate([[0], np.cumsum(np.any(srt[1:] != srt[:-1], axis=1))])
    return ids


def _padded_sets(owner: np.ndarray, ids: np.ndarray, m: int) -> np.ndarray:
    """``(m, w)``: row ``i`` holds the sorted ``ids[k]`` of the items ``k`` with ``owner[k] = i``, padded
    with -1 (``w`` the largest count; one column of -1 if there is no item)."""
    counts = np.bincount(owner, minlength=m)
    w = max(1, int(counts.max(initial=0)))
    out = np.full((m, w), -1, dtype=np.int64)
    if owner.size:
        order = np.lexsort((ids, owner))
        start = np.concatenate([[0], np.cumsum(counts)[:-1]])
        o = owner[order]
        out[o, np.arange(owner.size) - start[o]] = ids[order]
    return out


def _mass_split(P, cb, sc, mode, atol_v, decimals_v):
    """The choice blocks ``cb`` split by the masses ``P(C | x)`` on the state classes ``sc``: the masses
    of one block and class sorted and grouped (gaps above ``atol`` / equal rounded keys), the masses
    that count as 0 left out (``<= atol`` / rounded to 0); returns the new block ids."""
    n, S = P.shape
    k = int(sc.max(initial=-1)) + 1
    E = sp.csr_matrix((np.ones(S), (np.arange(S), sc)), shape=(S, k))
    M = sp.csr_matrix(P @ E)
    M.sum_duplicates()
    x = np.repeat(np.arange(n, dtype=np.int64), np.diff(M.indptr))
    C = M.indices.astype(np.int64)
    v = np.rint(M.data * 10.0**decimals_v) if mode == MODE_ROUND else M.data
    keep = v != 0.0 if mode == MODE_ROUND else v > atol_v
    x, C, v = x[keep], C[keep], v[keep]
    order = np.lexsort((v, C, cb[x]))
    x, C, v, b = x[order], C[order], v[order], cb[x[order]]
    new = np.ones(x.size, dtype=bool)
    step = (v[1:] != v[:-1]) if mode == MODE_ROUND else (v[1:] - v[:-1] > atol_v)
    new[1:] = (b[1:] != b[:-1]) | (C[1:] != C[:-1]) | step
    gid = np.cumsum(new) - 1
    return _renumber(np.column_stack([cb, _padded_sets(x, gid, n)]))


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
