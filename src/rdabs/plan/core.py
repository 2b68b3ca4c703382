"""Planning machinery shared by the base / fixed-beta traces (:mod:`rdabs.plan.traces`) and the
adaptive controller (:mod:`rdabs.plan.adaptive`) (paper App. G "Planning and grounding",
"Evaluation"; docs/method.md#planning).

* :class:`Rung` - one rung of a beta ladder (pruned encoder, decoder, switching error);
* :class:`Trace`, :data:`TRACE_COLUMNS`, :data:`EXTRA_COLUMNS`, :data:`INT_COLUMNS`,
  :func:`trace_to_dataframe` - the checkpoint table every trace produces;
* :class:`PlanningContext` - the concrete MDP, the optimal references and the cached exact evaluator
  of one trace, and the metrics of a checkpoint;
* :class:`CompiledRung` - a rung prepared for planning (duplicate codes merged, backups only at the
  distinct representatives, its Theorem 1 certifier);
* :class:`TraceRecorder` - row accumulator;
* :func:`check_budget`, :func:`check_residual`, :func:`checkpoint_residual`, :func:`fixed_sweeps`.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp

from rdabs import checks
from rdabs import conventions as cv
from rdabs.conventions import TRACE_COLUMNS
from rdabs.plan.certificate import (
    CERTIFICATE_COLUMNS,
    RungCertifier,
    as_certificate_inputs,
    as_operator,
    hausdorff_abstraction_error,
)
from rdabs.plan.evaluation import PolicyEvaluator
from rdabs.plan.operators import GREEDY_TIE_RTOL, check_mdp_arrays, check_tie_rtol, greedy_actions
from rdabs.plan.soft_mdp import group_columns

__all__ = [
    "Rung",
    "Trace",
    "TRACE_COLUMNS",
    "EXTRA_COLUMNS",
    "INT_COLUMNS",
    "trace_to_dataframe",
    "PlanningContext",
    "CompiledRung",
    "TraceRecorder",
    "check_budget",
    "check_residual",
    "checkpoint_residual",
    "fixed_sweeps",
]

"""Published trace columns, one entry per checkpoint (``rung`` is the index of the ladder rung in use;
-1 for the base trace, 0 for a fixed trace)."""

EXTRA_COLUMNS = ("real_cost", "distinct_representatives") + tuple(
    c for c in CERTIFICATE_COLUMNS if c not in TRACE_COLUMNS
)
"""Additional columns: real cost (equivalent pair backups), number of distinct representatives, and
the certificate columns beyond the published ones (:data:`rdabs.plan.certificate.CERTIFICATE_COLUMNS`:
the Bellman and Lipschitz excesses, the Lipschitz proxy, whether the bound holds, the trivial cap and
informativeness, and the pair-level certificate)."""

INT_COLUMNS = ("sweep", "rung", "active_codes", "switch", "distinct_representatives")
"""Trace columns stored as int64 (the others are float64)."""


@dataclass
class Rung:
    """One rung of a beta ladder: a pruned abstraction (docs/method.md#pruning, docs/method.md#fixed-traces, docs/method.md#adaptive-controller).

    * ``beta``: the rung's beta, >= 0 (``inf`` allowed: the identity abstraction's limit).
    * ``encoder``: pruned soft encoder ``nu`` ``(n, K)`` over the choices (finite, >= 0, rows sum to 1 within
      :data:`rdabs.checks.ROW_SUM_ATOL`). May be any array-like, e.g. an h5py dataset; it is read
      (and checked) only when the rung is first used.
    * ``decoder``: ``(K,)`` choice indices ``g(z)``.
    * ``error``: the mu-average distortion ``eps = sum_x mu(x) sum_z nu(z|x) d(x, g(z))`` of the
      pruned abstraction, computed by the caller (the switching error of the paper profile); finite, >= 0.
    * ``worst_case``: optional worst-case error (Def. 4 ``Delta_H``, finite, >= 0) used by
      ``switch_error="worst_case"``; if None it is computed from ``certificate_inputs``.
    """

    beta: float
    encoder: Any
    decoder: Any
    error: float
    worst_case: float | None = None

    @property
    def n_codes(self) -> int:
        return int(np.shape(self.encoder)[1])


class Trace(dict):
    """``dict`` of 1-D column arrays (one entry per checkpoint) with ``attrs`` and ``events``."""

    def __init__(self, columns, attrs=None, events=None):
        super().__init__(columns)
        self.attrs = dict(attrs or {})
        self.events = list(events or [])

    def __repr__(self):
        n = len(next(iter(self.values()))) if self else 0
        return f"Trace(kind={self.attrs.get('kind')!r}, rows={n}, columns={list(self)})"


def trace_to_dataframe(trace):
    """Turn a trace (a :class:`Trace` or any mapping of equal-length 1-D columns, e.g. an HDF5
    ``trace`` group read into a dict) into a :class:`pandas.DataFrame`; published columns first,
    ``attrs`` copied to ``df.attrs``."""
    import pandas as pd

    cols = {k: np.asarray(v) for k, v in dict(trace).items()}
    lengths = {k: v.shape for k, v in cols.items()}
    bad = [k for k, v in cols.items() if v.ndim != 1]
    if bad:
        raise ValueError(f"trace columns must be 1-D, got shapes {[(k, lengths[k]) for k in bad]}")
    if len({v.shape[0] for v in cols.values()}) > 1:
        raise ValueError(f"trace columns have different lengths: {lengths}")
    order = [c for c in TRACE_COLUMNS if c in cols] + [c for c in cols if c not in TRACE_COLUMNS]
    df = pd.DataFrame({c: cols[c] for c in order})
    df.attrs.update(getattr(trace, "attrs", {}) or {})
    return df


class PlanningContext:
    """Concrete MDP, optimal references and the cached evaluator of one trace.

    ``P`` the ``(n, S)`` choice-by-state matrix, ``R`` (n,), ``gamma``, ``row_groups`` the layout
    (state ``s`` owns choices ``row_groups[s]:row_groups[s+1]``); ``V_star`` (S,) and ``Q_star`` (n,)
    the optimal values the errors are measured against; ``certificate_inputs`` (or None) for
    Theorem 1; ``evaluator`` a :class:`~rdabs.plan.evaluation.PolicyEvaluator` of the same MDP to
    share (None: a new one); ``tie_rtol`` the relative tie tolerance of the greedy policy (ties to the
    lowest choice of the state, :func:`rdabs.plan.operators.greedy_policy`, docs/method.md#greedy-ties).
    ``pair_unit`` is the flop count of one equivalent concrete pair backup (the unit of ``real_cost``).
    """

    def __init__(
        self, P, R, gamma, V_star, Q_star, certificate_inputs, evaluator, tie_rtol=GREEDY_TIE_RTOL, *, row_groups
    ):
        P, R, gamma, rg = check_mdp_arrays(P, R, gamma, row_groups, where="planning")
        self.tie_rtol = check_tie_rtol(tie_rtol)
        S, n = rg.size - 1, int(rg[-1])
        self.P, self.R, self.gamma, self.S, self.n = P, R, gamma, S, n
        self.row_groups = rg
        self.choice_state = cv.choice_state(rg)
        self.counts = cv.choice_counts(rg)
        self.width = cv.uniform_width(rg)  # k if every state has k choices, else 0
        self.r = R
        V_star = checks.array("V_star", V_star, shape=(S,))
        Q_star = checks.array("Q_star", Q_star)
        if Q_star.shape != (n,):
            raise ValueError(f"Q_star must have shape (n,) = ({n},), one value per choice, got {Q_star.shape}")
        self.V_star, self.Q_star = V_star, Q_star
        self.cert_inputs = as_certificate_inputs(certificate_inputs, S, n)
        if evaluator is None:
            evaluator = PolicyEvaluator(P, R, gamma, row_groups=rg)
        elif not isinstance(evaluator, PolicyEvaluator) or evaluator.P.shape != P.shape:
            raise ValueError("evaluator must be a PolicyEvaluator of the same MDP")
        self.evaluator = evaluator
        self.base_sweep_flops = int(P.nnz) + 2 * self.n
        self.pair_unit = self.base_sweep_flops / self.n  # flops of one equivalent pair backup

    def state_values(self, Q):
        """``max_{x in s} Q(x)`` for every state (``(n,)`` -> ``(S,)``)."""
        return cv.state_max(Q, self.row_groups)

    def optimal_return(self) -> float:
        return float(np.mean(self.V_star))

    def metrics(self, Q_gr, V_gr, certifier, Q_next):
        """Row metrics of a grounded Q ``(n,)`` with greedy values ``V_gr`` ``(S,)`` and grounded update
        ``Q_next`` ``(n,)`` (used by the pair-level certificate)."""
        pi = greedy_actions(Q_gr, self.row_groups, self.tie_rtol)  # ties within tau -> lowest choice of the state
        ret = self.evaluator.mean_return(pi)
        out = {
            "policy_return": ret,
            "q_error": float(np.max(np.abs(Q_gr - self.Q_star))),
            "value_error": float(np.max(np.abs(V_gr - self.V_star))),
        }
        if certifier is not None:
            out.update(certifier.evaluate(V_gr, Q_gr, Q_next))
        else:
            out.update({c: np.nan for c in CERTIFICATE_COLUMNS})
        return out


class CompiledRung:
    """A rung prepared for planning: merged encoder, backup rows at the distinct representatives.

    ``identity=True`` gives the concrete (base) operator: no grounding, reps = all pairs. ``Qbar`` is
    stored per distinct representative ("class"), ``qc`` of shape ``(U,)``; :meth:`ground`,
    :meth:`values`, :meth:`update`, :meth:`lift` and :meth:`expand` are the operators of the module
    docstring of :mod:`rdabs.plan.traces`. ``sweep_flops`` / ``probe_flops`` are the real costs of
    one update / one adaptive probe.
    """

    def __init__(self, ctx: PlanningContext, rung: Rung | None, *, identity=False, need_certificate=True, name="rung"):
        self.ctx = ctx
        n, S = ctx.n, ctx.S
        t0 = time.perf_counter()
        if identity:
            self.beta, self.error, self.worst_case = np.nan, 0.0, 0.0
            self.K = n
            self.reps = np.arange(n, dtype=np.int64)
            self.W, self.W_nnz = None, 0
            rep_states = np.arange(S, dtype=np.int64)
            nu_S = sp.identity(S, format="csr")  # the identity kernel, stored (S,) entries (not (S, S))
        else:
            self.beta = checks.real(f"{name}: beta", rung.beta, minimum=0.0, finite=False)
            self.error = checks.real(f"{name}: error (mu-average distortion)", rung.error, minimum=0.0)
            enc = checks.stochastic_rows(f"{name}: encoder", rung.encoder, shape=(n, None))
            K = enc.shape[1]
            dec = checks.index_array(f"{name}: decoder", rung.decoder, n, shape=(K,), kind="choice index")
            self.K = K
            reps, cls = np.unique(dec.astype(np.int64), return_inverse=True)
            self.reps = reps
            W = group_columns(enc, cls, reps.size)  # nu_U (n, U), exact merge of duplicate codes
            self.W, self.W_nnz = as_operator(W)
            self.worst_case = (
                None if rung.worst_case is None else checks.real(f"{name}: worst_case", rung.worst_case, minimum=0.0)
            )
            rep_states_all = ctx.choice_state[reps]
            rep_states, scls = np.unique(rep_states_all, return_inverse=True)
            per_state = cv.state_sum(W, ctx.row_groups)  # (S, U): sum_{x in s} nu_U(u|x)
            nu_S = group_columns(per_state, scls, rep_states.size)
            nu_S = nu_S / ctx.width if ctx.width else nu_S / ctx.counts[:, None]  # mu(x|s) = 1/k_s
            del W, enc, per_state
        self.U = self.reps.size
        self.P_rep, self.P_nnz = as_operator(ctx.P[self.reps])
        self.r_rep = ctx.r[self.reps]
        self.sweep_flops = self.W_nnz + n + self.P_nnz + self.U if not identity else ctx.base_sweep_flops
        self.probe_flops = 2 * self.W_nnz + 2 * n + self.P_nnz + self.U
        self.rep_states = rep_states
        self.certifier = None
        if ctx.cert_inputs is not None and need_certificate:
            self.certifier = RungCertifier(
                ctx.P,
                ctx.R,
                ctx.gamma,
                ctx.row_groups,
                rep_states,
                nu_S,
                ctx.cert_inputs,
                ctx.V_star,
                ctx.Q_star,
                pair=None if identity else (self.W, self.reps),
            )
            if self.worst_case is None:
                self.worst_case = self.certifier.abstraction_term
        elif self.worst_case is None and ctx.cert_inputs is not None:
            self.worst_case = hausdorff_abstraction_error(nu_S, rep_states, ctx.cert_inputs.D_H)
        self.setup_seconds = time.perf_counter() - t0

    def ground(self, qc):
        """Grounded ``Q = nu_U Qbar`` ``(n,)`` of the per-class ``qc``."""
        return qc if self.W is None else self.W @ qc

    def values(self, Q_gr):
        """Greedy values ``max_{x in s} Q(x)`` ``(S,)``."""
        return self.ctx.state_values(Q_gr)

    def update(self, V_gr):
        """``Fbar``: backup at the distinct representatives, ``r(g) + gamma P(.|g) . V_gr``."""
        return self.r_rep + self.ctx.gamma * (self.P_rep @ V_gr)

    def lift(self, Q_gr):
        """Decoder read-out ``(L Q)(z) = Q(g(z))`` (per class)."""
        return Q_gr[self.reps]

    def expand(self, qc, decoder):
        """Per-code ``Qbar(z)`` from the per-class vector."""
        return qc[np.searchsorted(self.reps, np.asarray(decoder, dtype=np.int64))]


class TraceRecorder:
    """Accumulates trace rows (:data:`TRACE_COLUMNS` + :data:`EXTRA_COLUMNS`); :meth:`finish` makes
    the :class:`Trace`."""

    def __init__(self):
        self.rows: dict[str, list] = {c: [] for c in TRACE_COLUMNS + EXTRA_COLUMNS}

    def add(self, *, metrics, **fields):
        for k, v in fields.items():
            self.rows[k].append(v)
        for k, v in metrics.items():
            self.rows[k].append(v)

    def finish(self, attrs, events=None) -> Trace:
        cols = {}
        for k, v in self.rows.items():
            cols[k] = np.asarray(v, dtype=np.int64 if k in INT_COLUMNS else np.float64)
        lengths = {len(v) for v in cols.values()}
        if len(lengths) != 1:
            raise RuntimeError(f"internal error: ragged trace columns {[(k, len(v)) for k, v in cols.items()]}")
        return Trace(cols, attrs, events)


def check_budget(budget) -> float:
    """The budget B (a positive finite number of full sweeps) as a float."""
    return checks.real("budget (full sweeps)", budget, minimum=0.0, exclusive_minimum=True)


def fixed_sweeps(budget, n_pairs, n_codes) -> int:
    """docs/method.md#fixed-traces sweep budget ``S_beta = ceil(B n / |Z_beta|)`` (exact integer arithmetic for integer B).

    A trace keeps one row per sweep: a budget whose trace would not fit the memory limit
    (:func:`rdabs.sizing.limit_mb`, :data:`rdabs.sizing.TRACE_ROW_BYTES` per row) is a ``ValueError``
    naming it, before any sweep."""
    from rdabs import sizing

    B = check_budget(budget)
    n, K = checks.count("n_pairs", n_pairs), checks.count("n_codes", n_codes)
    sweeps = -(-(int(B) * n) // K) if B == int(B) else int(math.ceil((B * n - 1e-12) / K))
    limit = sizing.limit_mb()
    mb = sizing.estimate_mb("plan", 1, 1, counts={"trace_rows": sweeps + 2})
    if mb > limit:
        raise ValueError(
            f"budget (full sweeps) {B!r}: a trace of {sweeps:,} sweeps (B n / |Z| with n = {n}, |Z| = {K}) would hold "
            f"an estimated {mb:,.0f} MB of checkpoints, above the memory limit of {limit:g} MB (rdabs.sizing)"
        )
    return sweeps


def checkpoint_residual(mode, V_next, V, q_next, q) -> float:
    """The residual of a checkpoint (docs/method.md#base-trace, docs/method.md#fixed-traces, docs/method.md#adaptive-controller): ``max_s |V_next(s) - V(s)|`` of the greedy values
    (``mode="grounded"``, the published choice) or ``||q_next - q||_inf`` in the abstract space
    (``mode="abstract"``)."""
    if mode == "grounded":
        return float(np.max(np.abs(V_next - V)))
    return float(np.max(np.abs(q_next - q)))


def check_residual(residual) -> None:
    """Reject a ``residual`` mode other than ``'grounded'`` / ``'abstract'``."""
    if residual not in ("grounded", "abstract"):
        raise ValueError(f"residual must be 'grounded' or 'abstract', got {residual!r}")
