"""The choice layout of an MDP, checked at the boundary of the quotient functions (docs/method.md#quotient).

A model has ``S`` states and ``n`` *choices* (the state-action pairs the source enables), numbered
in state order:

* ``row_groups``: int64 ``(S+1,)``, ``row_groups[0] = 0``, ``row_groups[S] = n``, strictly
  increasing: state ``s`` owns the choices ``row_groups[s] : row_groups[s+1]`` (at least one);
* ``choice_action``: int64 ``(n,)``, the action label index of each choice, strictly increasing
  within a state (so unique within it); a Markov chain has one label and one choice per state;
* ``P``: ``scipy.sparse.csr_array`` ``(n, S)``, float64, canonical (sorted indices, no duplicate
  entries, no explicit zeros), ``P[x, s2] = P(s2 | x)``, every row summing to 1 within
  :data:`rdabs.conventions.STOCHASTIC_ATOL`;
* ``R``: float64 ``(n,)``, the expected immediate reward of each choice.

Where every action is enabled in every state, ``row_groups = arange(0, S*A + 1, A)`` and
``choice_action = tile(arange(A), S)``, so choice ``x = s*A + a`` is the package's pair index
(:func:`from_dense`).

:func:`check_layout` returns the arrays in that canonical form (a sparse or dense ``P`` is
converted; duplicate entries are summed, explicit zeros dropped, indices sorted) or raises
``ValueError`` naming the array, the first offending index and the problem.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import scipy.sparse as sp

from rdabs.conventions import STOCHASTIC_ATOL

__all__ = ["Layout", "check_layout", "check_state_labels", "from_dense", "choice_state"]


class Layout(NamedTuple):
    """The four arrays of a model on the choice layout (module docstring), canonical."""

    row_groups: np.ndarray
    choice_action: np.ndarray
    P: sp.csr_array
    R: np.ndarray

    @property
    def n_states(self) -> int:
        return int(self.row_groups.size - 1)

    @property
    def n_choices(self) -> int:
        return int(self.choice_action.size)


def choice_state(row_groups) -> np.ndarray:
    """``choice_state[x]``: the state owning choice ``x``, int64 ``(n,)`` (``repeat(arange(S), diff(row_groups))``)."""
    rg = np.asarray(row_groups, dtype=np.int64)
    return np.repeat(np.arange(rg.size - 1, dtype=np.int64), np.diff(rg))


def _int_array(name: str, v, where: str) -> np.ndarray:
    a = np.asarray(v)
    if a.ndim != 1:
        raise ValueError(f"{where}: {name} must be 1-D, got shape {a.shape}")
    if a.size and not (np.issubdtype(a.dtype, np.integer) or a.dtype == bool):
        if not np.issubdtype(a.dtype, np.floating) or not np.all(np.isfinite(a)) or np.any(a != np.rint(a)):
            raise ValueError(f"{where}: {name} must hold integers, got dtype {a.dtype}")
    return np.ascontiguousarray(a, dtype=np.int64)


def check_layout(row_groups, choice_action, P, R, *, where: str = "model") -> Layout:
    """The model ``(row_groups, choice_action, P, R)`` checked and in canonical form (module docstring).

    ``P`` may be any scipy sparse matrix or array, or a dense ``(n, S)`` array.
    """
    rg = _checked_row_groups(row_groups, where)
    n = int(rg[-1])
    ca = _checked_choice_action(choice_action, rg, where)
    Pm = _checked_P(P, rg, ca, where)
    try:
        Rv = np.ascontiguousarray(R, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{where}: R must be a numeric (n,) array: {e}") from None
    if Rv.shape != (n,):
        raise ValueError(f"{where}: R must have shape (n,) = ({n},), got {Rv.shape}")
    bad = ~np.isfinite(Rv)
    if bad.any():
        x = int(np.flatnonzero(bad)[0])
        raise ValueError(f"{where}: R[{x}] is not finite: {float(Rv[x])!r}")
    return Layout(rg, ca, Pm, Rv)


def _checked_row_groups(row_groups, where: str) -> np.ndarray:
    """``row_groups`` int64 ``(S+1,)`` from 0, every state owning at least one choice."""
    rg = _int_array("row_groups", row_groups, where)
    if rg.size < 2:
        raise ValueError(f"{where}: row_groups must have shape (S+1,) with S >= 1, got {rg.shape}")
    if rg[0] != 0:
        raise ValueError(f"{where}: row_groups[0] must be 0, got {int(rg[0])}")
    steps = np.diff(rg)
    bad = np.flatnonzero(steps < 1)
    if bad.size:
        s = int(bad[0])
        raise ValueError(
            f"{where}: state {s} owns no choice (row_groups[{s}] = {int(rg[s])}, row_groups[{s + 1}] = {int(rg[s + 1])}); "
            "every state needs at least one choice"
        )
    return rg


def _checked_choice_action(choice_action, rg: np.ndarray, where: str) -> np.ndarray:
    """``choice_action`` int64 ``(n,)``, non-negative, strictly increasing within each state."""
    n = int(rg[-1])
    ca = _int_array("choice_action", choice_action, where)
    if ca.shape != (n,):
        raise ValueError(f"{where}: choice_action must have shape (n,) = ({n},) (row_groups[S] = n), got {ca.shape}")
    if n and ca.min() < 0:
        x = int(np.flatnonzero(ca < 0)[0])
        raise ValueError(f"{where}: choice_action[{x}] is negative: {int(ca[x])}")
    if n > 1:
        same_state = np.ones(n - 1, dtype=bool)
        same_state[rg[1:-1] - 1] = False  # x and x+1 in different states
        bad = np.flatnonzero(same_state & (ca[1:] <= ca[:-1]))
        if bad.size:
            x = int(bad[0])
            s = int(np.searchsorted(rg, x, side="right") - 1)
            raise ValueError(
                f"{where}: the choices of state {s} are not ordered by action label or repeat one "
                f"(choice_action[{x}] = {int(ca[x])}, choice_action[{x + 1}] = {int(ca[x + 1])}); labels must be "
                "strictly increasing within a state"
            )
    return ca


def _checked_P(P, rg: np.ndarray, ca: np.ndarray, where: str) -> sp.csr_array:
    """``P`` as canonical csr ``(n, S)`` with int64 indices: entries finite and non-negative, every
    row summing to 1 within ``STOCHASTIC_ATOL``."""
    S = rg.size - 1
    n = int(rg[-1])
    if sp.issparse(P):
        Pm = sp.csr_array(P, dtype=np.float64, copy=True)
    else:
        try:
            Pd = np.asarray(P, dtype=np.float64)
        except (TypeError, ValueError) as e:
            raise ValueError(f"{where}: P must be a sparse or dense numeric (n, S) array: {e}") from None
        if Pd.ndim != 2:
            raise ValueError(f"{where}: P must have shape (n, S) = ({n}, {S}), got {Pd.shape}")
        Pm = sp.csr_array(Pd)
    if Pm.shape != (n, S):
        raise ValueError(f"{where}: P must have shape (n, S) = ({n}, {S}), got {Pm.shape}")
    Pm.sum_duplicates()
    bad = ~np.isfinite(Pm.data)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        x = int(np.searchsorted(Pm.indptr, k, side="right") - 1)
        raise ValueError(f"{where}: P[{x}, {int(Pm.indices[k])}] is not finite: {float(Pm.data[k])!r}")
    bad = Pm.data < 0
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        x = int(np.searchsorted(Pm.indptr, k, side="right") - 1)
        raise ValueError(f"{where}: P[{x}, {int(Pm.indices[k])}] is negative: {float(Pm.data[k])!r}")
    Pm.eliminate_zeros()
    Pm.sort_indices()
    Pm.indices = Pm.indices.astype(np.int64, copy=False)
    Pm.indptr = Pm.indptr.astype(np.int64, copy=False)
    sums = np.add.reduceat(Pm.data, Pm.indptr[:-1]) if Pm.data.size else np.zeros(n)
    sums[np.diff(Pm.indptr) == 0] = 0.0
    bad = np.abs(sums - 1.0) > STOCHASTIC_ATOL
    if bad.any():
        x = int(np.flatnonzero(bad)[0])
        s = int(np.searchsorted(rg, x, side="right") - 1)
        raise ValueError(
            f"{where}: row {x} of P (state {s}, action label {int(ca[x])}) sums to {float(sums[x])!r}, "
            f"not 1 (tolerance {STOCHASTIC_ATOL:g})"
        )
    return Pm


def check_state_labels(labels, n_states: int, *, name: str = "initial", where: str = "model") -> np.ndarray:
    """An initial partition of the states as int64 ``(S,)`` labels (any integers; equal label = same block)."""
    lab = _int_array(name, labels, where)
    if lab.shape != (n_states,):
        raise ValueError(f"{where}: {name} must have shape (S,) = ({n_states},), got {lab.shape}")
    return lab


def from_dense(P, R, enabled=None) -> Layout:
    """The choice layout of a dense MDP ``P`` (S, A, S), ``R`` (S, A) (the package's ``MDP.P``, ``MDP.R``).

    With ``enabled`` (an ``(S, A)`` bool mask, ``MDP.enabled``) only the enabled pairs become choices;
    without it every pair does, and choice ``x = s*A + a`` is the pair index.
    """
    P = np.asarray(P, dtype=np.float64)
    R = np.asarray(R, dtype=np.float64)
    if P.ndim != 3 or P.shape[2] != P.shape[0]:
        raise ValueError(f"from_dense: P must have shape (S, A, S), got {P.shape}")
    S, A, _ = P.shape
    if R.shape != (S, A):
        raise ValueError(f"from_dense: R must have shape (S, A) = {(S, A)}, got {R.shape}")
    if enabled is None:
        mask = np.ones((S, A), dtype=bool)
    else:
        mask = np.asarray(enabled, dtype=bool)
        if mask.shape != (S, A):
            raise ValueError(f"from_dense: enabled must have shape (S, A) = {(S, A)}, got {mask.shape}")
    rows = np.flatnonzero(mask.reshape(-1))
    rg = np.concatenate([[0], np.cumsum(mask.sum(axis=1))]).astype(np.int64)
    ca = (rows % A).astype(np.int64)
    return check_layout(rg, ca, sp.csr_array(P.reshape(S * A, S)[rows]), R.reshape(-1)[rows], where="from_dense")
