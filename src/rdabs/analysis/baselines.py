"""Exact baselines of Table 1: state bisimulation and the MDP homomorphism (paper Sec. 6.1, App. G
"Exact bisimulation baselines"; docs/method.md#state-bisimulation, docs/method.md#homomorphism).

* :func:`state_bisimulation` - the coarsest action-label-preserving state bisimulation of ``(P, R)``
  on the enabled choices, by signature-based partition refinement. Two states are bisimilar iff they
  enable the same set of action labels and, for every label ``a`` they enable, ``r(s, a) = r(t, a)``
  and, for every block ``B`` of the partition, ``sum_{s2 in B} P(s2|s,a) = sum_{s2 in B} P(s2|t,a)``
  (docs/method.md#state-bisimulation; the zero set of the ``same_action`` metric). It keeps the
  actions, so its normalised state-action rate is ``#blocks / |S|``.
* :func:`homomorphism_components` - connected components of the zero-distance relation of a pair
  metric ``d`` (``d(x, y) <= rel_tol * max(1, max d)``); normalised rate ``#components / n``.

Numerical equality (docs/method.md#state-bisimulation). Two modes:

* ``decimals=9`` (default, the published rule): rewards and block masses are compared after rounding to
  ``decimals`` decimal places. Rounding is a quantisation, not a tolerance ball: two values that differ
  by 1e-16 but straddle a rounding boundary ``(k + 1/2) 10^-decimals`` are split. Masses that are
  finite decimals with a 5 in the tenth place (e.g. 2^-10 = 0.0009765625) sit exactly on a boundary.
  For the project's domains both modes give the same (discrete) partition (checked by the tests).
* ``atol=<float>``: values are grouped by gaps: all values (rewards, or the nonzero block masses of a
  round) are sorted and a new class starts wherever two consecutive values differ by more than
  ``atol``; masses <= ``atol`` count as 0. No straddle problem; exact whenever distinct values differ
  by more than ``atol`` and equal values by less (chains of values spaced < ``atol`` would merge).

For models whose probabilities are rationals with small denominators distinct values differ by far
more than 1e-9 and floating-point sums of equal rationals differ by ~1e-16, so both modes give the
exact partition (barring the boundary case above in rounding mode). :func:`is_bisimulation` checks a partition with an absolute tolerance afterwards.

Array conventions: :mod:`rdabs.conventions` (``P`` is the ``(n, S)`` choice-by-state matrix, ``R`` is
``(n,)``, the choices of state ``s`` are ``row_groups[s]:row_groups[s+1]`` with action labels
``choice_action``; ``x = s * A + a`` in the full layout).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from rdabs import checks
from rdabs import conventions as cv
from rdabs.lifted import LiftedMatrix

__all__ = [
    "canonical_labels",
    "refine_once",
    "state_bisimulation",
    "is_bisimulation",
    "BisimulationResult",
    "state_bisimulation_result",
    "homomorphism_components",
    "homomorphism_threshold",
    "n_blocks",
    "state_bisimulation_rate",
    "homomorphism_rate",
]


# ----------------------------------------------------------------------------------------------
# helpers
# ----------------------------------------------------------------------------------------------


def canonical_labels(labels) -> np.ndarray:
    """Relabel a partition so that block ids are ``0, 1, ...`` in order of first occurrence.

    ``labels`` is any 1-D integer array (length m); returns int64 (m,). Two partitions are equal iff
    their canonical labels are equal.
    """
    labels = np.asarray(labels)
    if labels.ndim != 1:
        raise ValueError(f"labels must be 1-D, got shape {labels.shape}")
    if labels.size == 0:
        return labels.astype(np.int64)
    _, first, inv = np.unique(labels, return_index=True, return_inverse=True)
    order = np.argsort(first, kind="stable")  # unique values sorted by first occurrence
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size)
    return rank[inv.reshape(-1)].astype(np.int64)


def _rows_to_labels(keys: np.ndarray) -> np.ndarray:
    """Canonical labels of the distinct rows of a 2-D array (exact comparison).

    Lexicographic sort of the rows (``np.lexsort``, one stable pass per column) and a comparison of
    neighbours: O(m * width * log m), no pairwise row comparisons.
    """
    m = keys.shape[0]
    if m == 0:
        return np.zeros(0, dtype=np.int64)
    if keys.ndim == 1:
        keys = keys[:, None]
    if keys.shape[1] == 0:
        return np.zeros(m, dtype=np.int64)
    order = np.lexsort(keys.T[::-1])  # primary key = column 0
    sk = keys[order]
    start = np.empty(m, dtype=bool)
    start[0] = True
    start[1:] = np.any(sk[1:] != sk[:-1], axis=1)
    lab = np.empty(m, dtype=np.int64)
    lab[order] = np.cumsum(start) - 1
    return canonical_labels(lab)


def n_blocks(labels) -> int:
    """Number of distinct blocks of a partition given as labels."""
    return int(np.unique(np.asarray(labels)).size)


def _check_PR(P, R, row_groups, choice_action, where: str):
    """``(P, R, row_groups, choice_action)`` (canonical CSR, float64 ``(n,)``, int64 layout) after the
    MDP convention check of :func:`rdabs.conventions.validate_mdp` (layout, finite, ``P >= 0``, rows
    of ``P`` summing to 1)."""
    try:
        P = cv.canonical_transitions(P, where=where)
        R = np.ascontiguousarray(R, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{where}: P and R must be numeric arrays: {e}") from None
    ca = np.asarray(choice_action)
    A = int(ca.max()) + 1 if ca.size and np.issubdtype(ca.dtype, np.integer) else 1
    cv.validate_mdp(P, R, 0.0, row_groups, choice_action, n_actions=A, where=where)  # no discount here
    rg, ca = cv.validate_layout(row_groups, choice_action, A)
    return P, R, rg, ca


def _check_P(P, row_groups, choice_action, where: str):
    """``P`` checked as in :func:`_check_PR` (with a zero reward)."""
    n = P.shape[0] if hasattr(P, "shape") and len(P.shape) == 2 else None
    if n is None:
        raise ValueError(f"{where}: P must be the (n, S) choice-by-state matrix, got {getattr(P, 'shape', None)}")
    return _check_PR(P, np.zeros(n), row_groups, choice_action, where)


def _check_decimals(decimals) -> int:
    if isinstance(decimals, bool) or not isinstance(decimals, (int, np.integer)) or not (0 <= decimals <= 15):
        raise ValueError(f"decimals must be an integer in [0, 15], got {decimals!r}")
    return int(decimals)


def _check_atol(atol):
    if atol is None:
        return None
    try:
        atol = float(atol)
    except (TypeError, ValueError):
        raise ValueError(f"atol must be a positive number or None, got {atol!r}") from None
    if not (atol > 0 and np.isfinite(atol)):
        raise ValueError(f"atol must be a positive number or None, got {atol!r}")
    return atol


def _gap_classes(values: np.ndarray, atol: float) -> np.ndarray:
    """Integer class ids of 1-D ``values``: sorted, new class where the gap to the previous exceeds atol."""
    if values.size == 0:
        return np.zeros(0, dtype=np.int64)
    order = np.argsort(values, kind="stable")
    sv = values[order]
    cls = np.empty(values.size, dtype=np.int64)
    cls[order] = np.concatenate([[0], np.cumsum(np.diff(sv) > atol)])
    return cls


def _reward_partition(R: np.ndarray, rg, ca, decimals: int, atol=None) -> np.ndarray:
    """Initial partition of docs/method.md#state-bisimulation step 1: identical label sets with
    identical (rounded / atol-grouped) rewards per label, ``{(a, r(s, a))}`` over the choices of ``s``."""
    if atol is None:
        Rr = np.round(R, decimals) + 0.0  # + 0.0 maps -0.0 to 0.0
    else:
        Rr = _gap_classes(R, atol).astype(np.float64)
    S = rg.size - 1
    k = np.diff(rg)
    K = int(k.max(initial=1))
    keys = np.zeros((S, 1 + 2 * K))
    keys[:, 0] = k
    st = cv.choice_state(rg)
    pos = np.arange(rg[-1]) - rg[st]
    keys[:, 1::2] = -1.0  # padding: no label
    keys[st, 1 + 2 * pos] = ca
    keys[st, 2 + 2 * pos] = Rr
    return _rows_to_labels(keys)


def _transition_matrix(P) -> sp.csr_matrix:
    T = sp.csr_matrix(P)
    T.eliminate_zeros()
    T.sort_indices()
    return T


def _refine(T: sp.csr_matrix, rg, ca, labels: np.ndarray, decimals: int, atol=None) -> np.ndarray:
    """One signature-refinement round (docs/method.md#state-bisimulation step 2) on the sparse
    choice-by-state transition matrix T (n, S).

    Signature of s: (current block, sorted list of (a, B, quantised sum_{s2 in B} P(s2|x))) over the
    choices x = (s, a) of s and the nonzero quantised masses. The per-(x, B) masses are one sparse
    product T @ E with the block indicator E (S, #blocks): O(nnz(P)) work, then lexicographic sorts of
    the (a, B, mass) triples and of the S signatures. (Label sets are already separated by the
    initial partition, and every choice has a nonzero mass, so equal signatures mean equal label sets.)
    """
    S = rg.size - 1
    nb = int(labels.max()) + 1
    E = sp.csr_matrix((np.ones(S), (np.arange(S), labels)), shape=(S, nb))
    C = (T @ E).tocsr()
    C.sort_indices()
    rows = np.repeat(np.arange(C.shape[0], dtype=np.int64), np.diff(C.indptr))
    cols = C.indices.astype(np.int64)
    if atol is None:
        q = np.rint(C.data * 10.0**decimals).astype(np.int64)  # masses in [0, 1 + eps]: no overflow
        keep = q != 0
    else:
        keep = C.data > atol
        q = np.zeros(C.data.size, dtype=np.int64)
        q[keep] = _gap_classes(C.data[keep], atol) + 1
    q, rows, cols = q[keep], rows[keep], cols[keep]
    s_of = cv.choice_state(rg)[rows]
    a_of = np.asarray(ca, dtype=np.int64)[rows]
    # one integer id per distinct (a, B, q) triple
    ab = a_of * nb + cols
    tid = _rows_to_labels(np.stack([ab, q], axis=1)) if q.size else np.zeros(0, dtype=np.int64)
    # entries are sorted by (s, a, B) already (CSR rows in choice order, sorted column indices)
    deg = np.bincount(s_of, minlength=S)
    width = int(deg.max()) if deg.size and deg.max() > 0 else 0
    keys = np.full((S, width + 2), -1, dtype=np.int64)
    keys[:, 0] = labels
    keys[:, 1] = deg
    if width:
        start = np.zeros(S, dtype=np.int64)
        start[1:] = np.cumsum(deg)[:-1]
        pos = np.arange(s_of.size, dtype=np.int64) - start[s_of]
        keys[s_of, 2 + pos] = tid
    return _rows_to_labels(keys)


def refine_once(P, labels, *, row_groups, choice_action, decimals: int = 9, atol: float | None = None) -> np.ndarray:
    """Apply one refinement round to the state partition ``labels`` (S,) and return canonical labels.

    A partition is stable (a bisimulation, if it also respects label sets and rewards) iff
    ``refine_once`` leaves it unchanged. Used by the tests and for checking stored partitions.
    """
    P, _, rg, ca = _check_P(P, row_groups, choice_action, "refine_once")
    S = rg.size - 1
    labels = canonical_labels(labels)
    if labels.shape != (S,):
        raise ValueError(f"labels must have shape (S,) = ({S},), got {labels.shape}")
    decimals = _check_decimals(decimals)
    return _refine(_transition_matrix(P), rg, ca, labels, decimals, _check_atol(atol))


def state_bisimulation(
    P,
    R,
    *,
    row_groups,
    choice_action,
    decimals: int = 9,
    atol: float | None = None,
    log: Callable[[str], None] | None = None,
) -> np.ndarray:
    """Coarsest action-label-preserving state bisimulation of ``(P, R)`` on the enabled choices, by
    partition refinement (docs/method.md#state-bisimulation).

    1. Initial partition: states with the same set of action labels and identical rewards per label
       ``{(a, r(s, a))}`` after rounding to ``decimals`` decimal places.
    2. Refinement: split blocks by the signature ``(block(s), (sum_{s2 in B} P(s2|s,a))_{a,B})`` over
       the labels ``a`` of ``s``, masses rounded to ``decimals`` places, with hashing/sorting of
       signatures (no pairwise comparisons).
    3. Repeat until no block splits (at most |S| rounds).

    Starting from the reward partition and only ever splitting, the fixed point is the coarsest
    partition that is reward-respecting and stable, i.e. the coarsest bisimulation (Paige-Tarjan
    argument: every bisimulation refines every iterate).

    Parameters
    ----------
    P : (n, S) choice-by-state matrix (canonical CSR or dense), ``P[x, s2] = P(s2 | x)``.
    R : (n,) float64 expected rewards of the choices.
    row_groups, choice_action : the layout (:mod:`rdabs.conventions`).
    decimals : rounding used for equality of rewards and masses (published runs: 9); ignored if ``atol`` is set.
    atol : if given, group values by gaps > ``atol`` instead of rounding (see the module docstring).
    log : optional callable receiving progress lines (round, #blocks, elapsed seconds).

    Returns
    -------
    labels : (S,) int64, canonical (block ids 0.. by first occurrence).
    """
    return state_bisimulation_result(
        P, R, row_groups=row_groups, choice_action=choice_action, decimals=decimals, atol=atol, log=log
    ).labels


@dataclass(frozen=True)
class BisimulationResult:
    """Outcome of :func:`state_bisimulation_result`.

    labels: (S,) canonical block labels; n_blocks: #blocks; n_states: |S|; rounds: refinement rounds
    performed (including the final round that changed nothing); rate: n_blocks / |S|; decimals and
    atol used (atol None = rounding mode).
    """

    labels: np.ndarray
    n_blocks: int
    n_states: int
    rounds: int
    rate: float
    decimals: int
    atol: float | None = None


def state_bisimulation_result(
    P,
    R,
    *,
    row_groups,
    choice_action,
    decimals: int = 9,
    atol: float | None = None,
    log: Callable[[str], None] | None = None,
) -> BisimulationResult:
    """:func:`state_bisimulation` with its block count, round count and normalised rate."""
    P, R, rg, ca = _check_PR(P, R, row_groups, choice_action, "state_bisimulation")
    decimals = _check_decimals(decimals)
    atol = _check_atol(atol)
    S = rg.size - 1
    t0 = time.perf_counter()
    T = _transition_matrix(P)
    labels = _reward_partition(R, rg, ca, decimals, atol)
    nb = int(labels.max()) + 1
    if log is not None:
        log(f"bisimulation: reward partition {nb} blocks of {S} states ({time.perf_counter() - t0:.3f}s)")
    rounds = 0
    while True:
        rounds += 1
        new = _refine(T, rg, ca, labels, decimals, atol)
        nb_new = int(new.max()) + 1
        if log is not None:
            log(f"bisimulation: round {rounds}: {nb_new} blocks ({time.perf_counter() - t0:.3f}s)")
        if nb_new == nb:  # refinement only splits: same count <=> same partition
            break
        labels, nb = new, nb_new
        if rounds > S + 1:  # cannot happen (each productive round adds a block)
            raise RuntimeError("partition refinement did not terminate within |S| rounds")
    return BisimulationResult(
        labels=labels, n_blocks=nb, n_states=S, rounds=rounds, rate=nb / S, decimals=decimals, atol=atol
    )


def is_bisimulation(P, R, labels, *, row_groups, choice_action, atol: float = 1e-9) -> bool:
    """Check that the state partition ``labels`` (S,) is an action-label-preserving bisimulation of
    ``(P, R)`` within ``atol``.

    Every state is compared with the first state of its block: the same label set, and for every
    label ``|r(s,a) - r(t,a)| <= atol`` and ``|P(B|s,a) - P(B|t,a)| <= atol`` for all blocks. (Checks
    that it is *a* bisimulation, not that it is the coarsest one.)
    """
    P, R, rg, ca = _check_PR(P, R, row_groups, choice_action, "is_bisimulation")
    atol = checks.real("atol", atol, minimum=0.0)
    S = rg.size - 1
    labels = canonical_labels(labels)
    if labels.shape != (S,):
        raise ValueError(f"labels must have shape (S,) = ({S},), got {labels.shape}")
    _, first = np.unique(labels, return_index=True)
    rep = first[labels]
    k = np.diff(rg)
    for s in range(S):  # same label sets as the block's first state
        t = rep[s]
        if k[s] != k[t] or not np.array_equal(ca[rg[s] : rg[s + 1]], ca[rg[t] : rg[t + 1]]):
            return False
    rep_rows = np.repeat(rg[rep], k) + (np.arange(rg[-1]) - np.repeat(rg[:-1], k))  # aligned choices
    if np.max(np.abs(R - R[rep_rows])) > atol:
        return False
    nb = int(labels.max()) + 1
    E = sp.csr_matrix((np.ones(S), (np.arange(S), labels)), shape=(S, nb))
    C = (_transition_matrix(P) @ E).tocsr()  # (n, nb)
    diff = C - C[rep_rows]
    return bool(diff.nnz == 0 or np.max(np.abs(diff.data)) <= atol)


# ----------------------------------------------------------------------------------------------
# MDP homomorphism (zero-distance components of the pair metric)
# ----------------------------------------------------------------------------------------------


def _check_D(D):
    if isinstance(D, LiftedMatrix):
        checks.array("D (on the quotient)", D.quotient, ndim=2)
        return D
    D = checks.array("D", D, ndim=2)
    if D.shape[0] != D.shape[1]:
        raise ValueError(f"D must be a square (n, n) pair metric, got shape {D.shape}")
    return D


def homomorphism_threshold(D, rel_tol: float = 1e-8) -> float:
    """The zero-distance threshold ``rel_tol * max(1, max D)`` of docs/method.md#homomorphism."""
    D = _check_D(D)
    rel_tol = checks.real("rel_tol", rel_tol, minimum=0.0)
    dmax = float(D.max()) if D.shape[0] else 0.0
    return float(rel_tol) * max(1.0, dmax)


def homomorphism_components(D, rel_tol: float = 1e-8) -> tuple[np.ndarray, int]:
    """Connected components of the zero-distance relation of the pair metric (docs/method.md#homomorphism).

    Undirected graph on the n pairs with an edge {x, y} wherever ``D[x, y] <= rel_tol * max(1, max D)``
    (either orientation, so a slightly asymmetric D is handled). Transitive closure is taken, so chains
    of near-zero distances merge.

    Parameters
    ----------
    D : (n, n) float64 pair metric ``d(x, y)`` on the choices, or a
        :class:`rdabs.lifted.LiftedMatrix` (a metric stored on a bisimulation quotient): then
        the components are found on the quotient's classes and lifted, the same labels
        (:func:`lifted_components`).
    rel_tol : relative tolerance (paper: 1e-8).

    Returns
    -------
    labels : (n,) int64 canonical component ids (first occurrence order).
    count : number of components; normalised rate = count / n (:func:`homomorphism_rate`).
    """
    D = _check_D(D)
    thr = homomorphism_threshold(D, rel_tol)
    n = D.shape[0]
    if n == 0:
        return np.zeros(0, dtype=np.int64), 0
    if isinstance(D, LiftedMatrix):
        return lifted_components(D, thr)
    G = sp.csr_matrix(D <= thr)
    count, labels = connected_components(G, directed=False)
    return canonical_labels(labels), int(count)


def lifted_components(D: LiftedMatrix, thr: float) -> tuple[np.ndarray, int]:
    """The components of the graph ``{x, y}: D[x, y] <= thr`` on the ``n`` pairs of a lifted matrix
    ``D[x, y] = D_q[c(x), c(y)]``, found on the ``m`` classes (docs/method.md#class-level-readers).

    The members of a class have the same neighbours. Classes ``I != J`` with ``D_q[I, J] <= thr``
    (either orientation) join all their members; a class whose own entry ``D_q[I, I] <= thr`` (0 for a
    pseudometric) or that has a neighbour is connected inside; a class of several members with neither
    falls apart into singletons. Returns the canonical labels ``(n,)`` and the count, equal to those
    of the graph on the formed lift."""
    Dq, c = D.quotient, D.labels
    near = Dq <= thr
    E = near | near.T
    self_linked = np.diag(E).copy()
    np.fill_diagonal(E, False)
    has_neighbour = E.any(axis=1)
    count, comp_q = connected_components(sp.csr_matrix(E), directed=False)
    comp = comp_q[c].astype(np.int64)
    apart = (~self_linked) & (~has_neighbour) & (D.counts > 1)
    split = apart[c]
    if split.any():  # isolated classes without a self link: one component per member
        idx = np.flatnonzero(split)
        comp[idx] = count + np.arange(idx.size)
        count += idx.size - int(apart.sum())
    return canonical_labels(comp), int(count)


# ----------------------------------------------------------------------------------------------
# normalised rates
# ----------------------------------------------------------------------------------------------


def _rate(labels_or_count, size, size_name: str, what: str) -> float:
    m = checks.count(size_name, size)
    if np.isscalar(labels_or_count):
        k = checks.count(f"the number of {what}", labels_or_count)
    else:
        labels = np.asarray(labels_or_count)
        if labels.shape != (m,):
            raise ValueError(f"{what} labels must have shape ({size_name},) = ({m},), got {labels.shape}")
        k = n_blocks(labels)
    if k > m:
        raise ValueError(f"{k} {what} but only {size_name} = {m}")
    return float(k) / float(m)


def state_bisimulation_rate(labels_or_count, n_states: int) -> float:
    """#blocks / |S| (the actions are kept, so this is also the state-action rate). ``labels_or_count``
    is the block labels (S,) or the block count, an integer in [1, S]."""
    return _rate(labels_or_count, n_states, "n_states", "blocks")


def homomorphism_rate(labels_or_count, n_pairs: int) -> float:
    """#components / n (``n`` the number of choices). ``labels_or_count`` is the component labels (n,)
    or the count, in [1, n]."""
    return _rate(labels_or_count, n_pairs, "n_pairs", "components")
