"""The neutral labelled model that PRISM's explicit files and Storm's DRN files hold
(docs/method.md#model-files).

A :class:`LabelledModel` is a Markov chain or an MDP on the choice layout of the package: ``S``
states, ``n`` choices numbered in state order (state ``s`` owns the rows
``row_groups[s] : row_groups[s+1]``), a CSR choice-by-state matrix ``P`` of shape ``(n, S)``, one
action label per choice (the empty string where the file gives none), atomic-proposition labels
(``name -> bool (S,)``), reward structures (``name -> RewardStructure``), the initial states and,
optionally, a name per state (the variable valuation ``x=1,y=2`` where the file has one).

Choices keep the order of the file: :func:`rdabs.formats.to_choice_arrays` reorders them by action
label for the pipeline and records the permutation.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

MODEL_TYPES = ("dtmc", "mdp")
#: What a reader does when two choices of a state carry the same action label (unlabelled
#: nondeterminism is the common case): refuse, or rename them by their index within the state.
DUPLICATE_LABELS = ("error", "index")
#: Rows of ``P`` must sum to 1 within this (the package's tolerance, rdabs.conventions).
ROW_SUM_ATOL = 1e-12


class ModelValidationError(ValueError):
    """A :class:`LabelledModel` breaks its invariants. ``state`` and ``choice`` (global choice
    index) name where, when the problem has a place (else ``None``)."""

    def __init__(self, problem: str, *, state: int | None = None, choice: int | None = None):
        self.problem = problem
        self.state = state
        self.choice = choice
        super().__init__(problem)


@dataclass(frozen=True)
class RewardStructure:
    """One reward structure: ``state`` rewards ``(S,)`` and/or ``choice`` rewards ``(n,)``
    (float64, finite; ``None`` where the structure has no such part).

    The expected immediate reward of choice ``x`` of state ``s`` under this structure is
    ``state[s] + choice[x]`` (a state reward is collected on leaving the state, whichever choice
    is taken: Storm's convention). A file's transition rewards ``r(x, s2)`` are stored already
    turned into the choice reward ``sum_s2 P(s2 | x) r(x, s2)`` (docs/method.md#model-files).
    """

    state: np.ndarray | None = None
    choice: np.ndarray | None = None

    def expected(self, choice_state: np.ndarray) -> np.ndarray:
        """``R[x] = state[choice_state[x]] + choice[x]`` of shape ``(n,)`` (absent parts skipped)."""
        n = len(choice_state)
        if self.state is None and self.choice is None:
            return np.zeros(n)
        if self.state is None:
            return np.array(self.choice, dtype=np.float64)
        r = np.asarray(self.state, dtype=np.float64)[choice_state]
        return r if self.choice is None else r + self.choice


@dataclass(frozen=True)
class LabelledModel:
    """A finite labelled Markov chain (``model_type="dtmc"``) or MDP (``"mdp"``) on the choice
    layout (module docstring; shapes: ``row_groups`` int64 ``(S+1,)``, ``P`` csr ``(n, S)``,
    ``choice_labels`` ``n`` strings, ``labels[name]`` bool ``(S,)``, ``initial_states`` int64).

    Construction validates (:meth:`validate`): every state owns at least one choice (one exactly
    in a DTMC), probabilities are finite and non-negative, every row sums to 1 within 1e-12, no
    state has two choices with the same action label, rewards are finite and of the right shapes,
    label arrays are ``(S,)`` bool, initial states are in range. ``P`` is stored canonical
    (sorted indices, duplicates summed, explicit zeros dropped).
    """

    model_type: str
    row_groups: np.ndarray
    P: sp.csr_array
    choice_labels: tuple[str, ...]
    labels: dict[str, np.ndarray] = field(default_factory=dict)
    rewards: dict[str, RewardStructure] = field(default_factory=dict)
    initial_states: np.ndarray = field(default_factory=lambda: np.zeros(1, dtype=np.int64))
    state_names: tuple[str, ...] | None = None
    meta: dict = field(default_factory=dict)

    def __post_init__(self):
        set_ = object.__setattr__
        set_(self, "row_groups", np.asarray(self.row_groups, dtype=np.int64))
        P = self.P
        if not sp.issparse(P):
            raise ModelValidationError(f"P must be a scipy sparse matrix (n, S), got {type(P).__name__}")
        P = sp.csr_array(P, dtype=np.float64)
        P.sum_duplicates()
        P.sort_indices()
        P.eliminate_zeros()
        set_(self, "P", P)
        set_(self, "choice_labels", tuple(str(a) for a in self.choice_labels))
        set_(self, "labels", {str(k): np.asarray(v) for k, v in self.labels.items()})
        set_(self, "initial_states", np.asarray(self.initial_states, dtype=np.int64).reshape(-1))
        if self.state_names is not None:
            set_(self, "state_names", tuple(str(x) for x in self.state_names))
        self.validate()

    # -- sizes ---------------------------------------------------------------------------------
    @property
    def n_states(self) -> int:
        """``S``."""
        return len(self.row_groups) - 1

    @property
    def n_choices(self) -> int:
        """``n``, the number of choices (rows of ``P``)."""
        return int(self.row_groups[-1])

    @property
    def n_transitions(self) -> int:
        """The number of non-zero entries of ``P``."""
        return int(self.P.nnz)

    @property
    def choice_state(self) -> np.ndarray:
        """int64 ``(n,)``: the state owning each choice, ``repeat(arange(S), diff(row_groups))``."""
        return np.repeat(np.arange(self.n_states, dtype=np.int64), np.diff(self.row_groups))

    def choice_location(self, x: int) -> str:
        """``state s, choice k (label 'a')`` for global choice ``x`` (used in error messages)."""
        s = int(np.searchsorted(self.row_groups, x, side="right") - 1)
        k = x - int(self.row_groups[s])
        lab = self.choice_labels[x] if x < len(self.choice_labels) else ""
        return f"state {s}, choice {k}" + (f" (label {lab!r})" if lab else "")

    # -- validation ----------------------------------------------------------------------------
    def validate(self) -> None:
        """Raise :class:`ModelValidationError` naming the first problem (class docstring)."""
        _check_layout(self)
        _check_probabilities(self)
        _check_action_labels(self)
        _check_labels_and_rewards(self)
        _check_initial_states(self)

    def row_sums(self) -> np.ndarray:
        """float64 ``(n,)``: ``sum_s2 P[x, s2]`` for every choice."""
        return np.add.reduceat(self.P.data, self.P.indptr[:-1]) if self.P.nnz else np.zeros(self.n_choices)

    # -- comparison ----------------------------------------------------------------------------
    def same_as(self, other: LabelledModel, *, atol: float = 0.0) -> list[str]:
        """The differences between two models (empty: equal). Probabilities and rewards are
        compared within ``atol`` (0: bit for bit; an absent reward part counts as zeros, as a
        file cannot tell them apart; so does a label absent from one model and holding nowhere in the
        other, which a DRN file cannot declare); everything else exactly. ``meta`` is ignored."""
        out = []
        if self.model_type != other.model_type:
            out.append(f"model_type {self.model_type!r} != {other.model_type!r}")
        if not np.array_equal(self.row_groups, other.row_groups):
            return out + ["row_groups differ"]
        if self.choice_labels != other.choice_labels:
            out.append("choice_labels differ")
        a, b = self.P, other.P
        if a.shape != b.shape or not np.array_equal(a.indptr, b.indptr) or not np.array_equal(a.indices, b.indices):
            out.append("P's sparsity pattern differs")
        elif not np.allclose(a.data, b.data, rtol=0.0, atol=atol):
            out.append(f"P differs by up to {float(np.abs(a.data - b.data).max())!r}")
        none = np.zeros(self.n_states, dtype=bool)
        for k in sorted(set(self.labels) | set(other.labels)):
            if not np.array_equal(self.labels.get(k, none), other.labels.get(k, none)):
                out.append(f"label {k!r} differs")
        if sorted(self.rewards) != sorted(other.rewards):
            out.append(f"reward structures {sorted(self.rewards)} != {sorted(other.rewards)}")
        else:
            for k, r in self.rewards.items():
                q = other.rewards[k]
                for part, size in (("state", self.n_states), ("choice", self.n_choices)):
                    u, v = (np.zeros(size) if a is None else a for a in (getattr(r, part), getattr(q, part)))
                    if not np.allclose(u, v, rtol=0.0, atol=atol):
                        out.append(f"reward {k!r}: {part} rewards differ by up to {float(np.abs(u - v).max())!r}")
        if not np.array_equal(self.initial_states, other.initial_states):
            out.append(f"initial states {self.initial_states.tolist()} != {other.initial_states.tolist()}")
        if self.state_names != other.state_names:
            out.append("state names differ")
        return out


def _check_layout(m: LabelledModel) -> None:
    """The model type and the choice layout: ``row_groups`` ``(S+1,)`` from 0, non-decreasing,
    every state with a choice (one in a DTMC); ``P`` ``(n, S)``; ``n`` choice labels."""
    if m.model_type not in MODEL_TYPES:
        raise ModelValidationError(f"model_type must be one of {MODEL_TYPES}, got {m.model_type!r}")
    rg = m.row_groups
    if rg.ndim != 1 or rg.size < 2:
        raise ModelValidationError(f"row_groups must have shape (S+1,) with S >= 1, got shape {rg.shape}")
    if rg[0] != 0:
        raise ModelValidationError(f"row_groups[0] must be 0, got {int(rg[0])}")
    sizes = np.diff(rg)
    if (sizes < 0).any():
        s = int(np.flatnonzero(sizes < 0)[0])
        raise ModelValidationError(f"row_groups decreases at state {s}", state=s)
    if (sizes == 0).any():
        bad = np.flatnonzero(sizes == 0)
        s = int(bad[0])
        raise ModelValidationError(
            f"state {s} has no choice (a deadlock; {bad.size} such state(s))",
            state=s,
        )
    S, n = m.n_states, m.n_choices
    if m.model_type == "dtmc" and (sizes != 1).any():
        s = int(np.flatnonzero(sizes != 1)[0])
        raise ModelValidationError(f"a DTMC has one choice per state; state {s} has {int(sizes[s])}", state=s)
    if m.P.shape != (n, S):
        raise ModelValidationError(f"P must have shape (n, S) = {(n, S)}, got {m.P.shape}")
    if len(m.choice_labels) != n:
        raise ModelValidationError(f"{len(m.choice_labels)} choice labels for {n} choices")


def _check_probabilities(m: LabelledModel) -> None:
    """Every ``P[x, s2]`` finite and non-negative; every row sum ``sum_s2 P[x, s2]`` is 1 within
    ``ROW_SUM_ATOL``."""
    data = m.P.data
    bad = ~np.isfinite(data) | (data < 0)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        x = int(np.searchsorted(m.P.indptr, k, side="right") - 1)
        kind = "not finite" if not np.isfinite(data[k]) else "negative"
        raise ModelValidationError(
            f"{m.choice_location(x)}: probability of successor {int(m.P.indices[k])} is {kind}: {float(data[k])!r}",
            state=int(m.choice_state[x]),
            choice=x,
        )
    sums = m.row_sums()
    bad = np.abs(sums - 1.0) > ROW_SUM_ATOL
    if bad.any():
        x = int(np.flatnonzero(bad)[0])
        raise ModelValidationError(
            f"{m.choice_location(x)}: probabilities sum to {float(sums[x])!r}, not 1 "
            f"(|sum - 1| > {ROW_SUM_ATOL:g}; {int(bad.sum())} such choice(s))",
            state=int(m.choice_state[x]),
            choice=x,
        )


def _check_action_labels(m: LabelledModel) -> None:
    """No state has two choices with the same action label."""
    S, n = m.n_states, m.n_choices
    labels = np.asarray(m.choice_labels, dtype=object)
    cs = m.choice_state
    if n > S:  # a state with two choices can repeat a label
        order = np.lexsort((labels.astype(str), cs))
        same = (cs[order][1:] == cs[order][:-1]) & (labels[order][1:] == labels[order][:-1])
        if same.any():
            x = int(order[1:][np.flatnonzero(same)[0]])
            s = int(cs[x])
            raise ModelValidationError(
                f"state {s} has two choices with the same action label {labels[x]!r}", state=s, choice=x
            )


def _check_labels_and_rewards(m: LabelledModel) -> None:
    """Label arrays bool ``(S,)``; reward parts finite float ``(S,)`` (state) and ``(n,)`` (choice)."""
    S, n = m.n_states, m.n_choices
    cs = m.choice_state
    for name, v in m.labels.items():
        if v.dtype != bool or v.shape != (S,):
            raise ModelValidationError(
                f"label {name!r} must be a bool array of shape (S,) = ({S},), got {v.dtype} {v.shape}"
            )
    for name, r in m.rewards.items():
        if not isinstance(r, RewardStructure):
            raise ModelValidationError(f"reward structure {name!r} must be a RewardStructure, got {type(r).__name__}")
        for part, arr, size in (("state", r.state, S), ("choice", r.choice, n)):
            if arr is None:
                continue
            a = np.asarray(arr)
            if a.shape != (size,) or not np.issubdtype(a.dtype, np.floating):
                raise ModelValidationError(
                    f"reward structure {name!r}: {part} rewards must be float of shape ({size},), got {a.dtype} {a.shape}"
                )
            if not np.isfinite(a).all():
                i = int(np.flatnonzero(~np.isfinite(a))[0])
                where = f"state {i}" if part == "state" else m.choice_location(i)
                raise ModelValidationError(
                    f"reward structure {name!r}: {part} reward of {where} is not finite: {float(a[i])!r}",
                    state=i if part == "state" else int(cs[i]),
                    choice=None if part == "state" else i,
                )


def _check_initial_states(m: LabelledModel) -> None:
    """Initial states in range and strictly increasing; ``S`` state names where there are names."""
    S = m.n_states
    init = m.initial_states
    if init.size == 0:
        raise ModelValidationError("the model has no initial state")
    if init.min() < 0 or init.max() >= S:
        raise ModelValidationError(f"initial state {int(init[(init < 0) | (init >= S)][0])} is out of range (S = {S})")
    if (np.diff(init) <= 0).any():
        raise ModelValidationError(f"initial_states must be strictly increasing, got {init.tolist()[:10]}")
    if m.state_names is not None and len(m.state_names) != S:
        raise ModelValidationError(f"{len(m.state_names)} state names for {S} states")


def rename_duplicate_labels(row_groups: np.ndarray, labels) -> tuple[str, ...]:
    """The ``duplicate_labels="index"`` rule of the readers (docs/method.md#model-files): in each
    state, every choice whose label another choice of the same state also carries is renamed
    ``<label>_<k>``, ``k`` its index within the state (an unlabelled choice: ``_<k>``); other labels
    are kept. A new name that another choice of the state already has raises
    :class:`ModelValidationError`."""
    labels = list(labels)
    rg = np.asarray(row_groups)
    for s in range(len(rg) - 1):
        lo, hi = int(rg[s]), int(rg[s + 1])
        if hi - lo < 2:
            continue
        mine = labels[lo:hi]
        if len(set(mine)) == len(mine):
            continue
        counts = {a: mine.count(a) for a in mine}
        new = [f"{a}_{k}" if counts[a] > 1 else a for k, a in enumerate(mine)]
        if len(set(new)) != len(new):
            dup = next(a for a in new if new.count(a) > 1)
            raise ModelValidationError(f"state {s}: renaming repeated labels gives {dup!r} twice", state=s)
        labels[lo:hi] = new
    return tuple(labels)
