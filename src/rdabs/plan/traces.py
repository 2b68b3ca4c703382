"""Base and fixed-beta planning traces (paper App. G "Planning and grounding", "Evaluation"; docs/method.md#base-trace, docs/method.md#fixed-traces, docs/method.md#evaluation, docs/method.md#compute-accounting).

A *trace* records one row per checkpoint (see :data:`TRACE_COLUMNS`); it is a ``dict`` of 1-D
arrays (:class:`Trace`) with the scalar metadata in ``trace.attrs`` (``optimal_return =
mean_s V*(s)``, ``gamma``, ``kind``, budgets and costs) and, for the adaptive controller,
``trace.events`` (switch and probe decisions).

Row ``k`` of the base and fixed traces evaluates ``Q_k`` (grounded), the Q *before* update
``k + 1``, for ``k = 0..S_sweeps`` (``S_sweeps + 1`` rows):

* base (docs/method.md#base-trace): ``Q_0 = 0``, ``Q_{k+1} = F Q_k``, ``S_sweeps = B``, cost ``k * n``;
* fixed (docs/method.md#fixed-traces): ``Qbar_0 = 0``, ``Qbar_{k+1} = Fbar Qbar_k``, ``S_beta = ceil(B n / |Z_beta|)``,
  cost ``k * |Z_beta|`` (duplicate representatives counted, docs/method.md#compute-accounting), ``Q_k = nu Qbar_k``.

Per row: the greedy concrete policy (ties to the lowest action), its exact mean return (dense
solve, cached per policy), ``q_error = ||Q_k - Q*||_inf``, ``value_error = ||max_a Q_k - V*||_inf``,
the residual ``max_s |max_a Q_{k+1}(s,a) - max_a Q_k(s,a)|`` (grounded; or ``||Qbar_{k+1} -
Qbar_k||_inf`` with ``residual="abstract"``) and, with ``certificate_inputs``, the Theorem 1
certificate (:mod:`rdabs.plan.certificate`; NaN columns otherwise).

**Real cost** (column ``real_cost``, cumulative before the row's update, like ``cost``), in
*equivalent concrete pair backups*: multiply-add counts divided by the per-pair cost of a full
concrete sweep, ``(nnz(P) + 2n) / n``. A full sweep counts ``nnz(P) + n + n`` (backup products,
reward add, action max); an abstract sweep counts ``nnz(nu_U) + n + nnz(P[reps]) + |U|``
(grounding through the merged encoder, action max, backup at the ``|U|`` distinct representatives
only). Because every ``Qbar`` produced by ``Fbar`` or by the decoder read-out lift depends on
``z`` only through ``g(z)``, codes sharing a representative are merged exactly before planning
(``nu_U[:, u] = sum_{z: g(z)=u} nu[:, z]``), so the real cost of the beta = 0 rung is ~``2n``
per sweep and not ``n^2``. Evaluation and the certificate are diagnostics and are not counted;
adaptive probes are counted in ``real_cost`` (they are free in the notional ``cost``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from rdabs.plan.certificate import (
    CERTIFICATE_COLUMNS,
    StageCertifier,
    as_certificate_inputs,
    as_operator,
    hausdorff_abstraction_error,
)
from rdabs.plan.evaluation import PolicyEvaluator
from rdabs.plan.operators import check_mdp_arrays, greedy_actions
from rdabs.plan.soft_mdp import _group_columns

__all__ = [
    "Stage",
    "Trace",
    "TRACE_COLUMNS",
    "EXTRA_COLUMNS",
    "base_trace",
    "fixed_trace",
    "trace_to_dataframe",
    "fixed_sweeps",
    "abstract_value_iteration",
]

TRACE_COLUMNS = (
    "sweep",
    "beta",
    "stage",
    "active_codes",
    "cost",
    "residual",
    "abstraction_error",
    "policy_return",
    "q_error",
    "value_error",
    "switch",
    "learning_term",
    "abstraction_term",
    "bound",
    "true_error",
    "hypothesis_holds",
)
"""Published trace columns, one entry per checkpoint."""

EXTRA_COLUMNS = ("real_cost", "distinct_representatives", "lipschitz_excess", "bound_holds")
"""Additional columns: real cost (equivalent pair backups), number of distinct representatives,
the Lipschitz excess of ``Gamma Vbar`` and whether the Theorem 1 bound holds at the row."""

_INT_COLUMNS = ("sweep", "stage", "active_codes", "switch", "distinct_representatives")
_ENCODER_ROW_ATOL = 1e-8
_LOG_EVERY_S = 10.0


@dataclass
class Stage:
    """One pruned abstraction of a ladder (docs/method.md#pruning, docs/method.md#fixed-traces, docs/method.md#adaptive-controller).

    * ``beta``: the rung's beta.
    * ``encoder``: pruned soft encoder ``nu`` ``(n, K)`` (rows sum to 1). May be any array-like,
      e.g. an h5py dataset; it is read only when the stage is first used.
    * ``decoder``: ``(K,)`` pair indices ``g(z)``.
    * ``error``: the mu-average distortion ``eps = sum_x mu(x) sum_z nu(z|x) d(x, g(z))`` of the
      pruned abstraction, computed by the caller (the switching error of the paper profile).
    * ``worst_case``: optional worst-case error (Def. 4 ``Delta_H``) used by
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


# ----------------------------------------------------------------------------------------------
# internal machinery shared with rdabs.plan.adaptive


class _Context:
    """Concrete MDP, optimal references and the cached evaluator of one trace."""

    def __init__(self, P, R, gamma, V_star, Q_star, certificate_inputs, evaluator, tie_tol=0.0):
        P, R, gamma = check_mdp_arrays(P, R, gamma)
        if not (float(tie_tol) >= 0):
            raise ValueError(f"tie_tol must be >= 0, got {tie_tol!r}")
        self.tie_tol = float(tie_tol)
        S, A, _ = P.shape
        self.P, self.R, self.gamma, self.S, self.A, self.n = P, R, gamma, S, A, S * A
        self.P2 = P.reshape(self.n, S)
        self.r = np.ascontiguousarray(R.reshape(-1))
        V_star = np.asarray(V_star, dtype=np.float64)
        if V_star.shape != (S,):
            raise ValueError(f"V_star must have shape (S,) = ({S},), got {V_star.shape}")
        Q_star = np.asarray(Q_star, dtype=np.float64)
        if Q_star.shape not in ((S, A), (self.n,)):
            raise ValueError(f"Q_star must have shape (S, A) = {(S, A)} or (n,), got {Q_star.shape}")
        self.V_star, self.Q_star = V_star, Q_star.reshape(-1)
        self.cert_inputs = as_certificate_inputs(certificate_inputs, S)
        if evaluator is None:
            evaluator = PolicyEvaluator(P, R, gamma)
        elif not isinstance(evaluator, PolicyEvaluator) or evaluator.P.shape != P.shape:
            raise ValueError("evaluator must be a PolicyEvaluator of the same MDP")
        self.evaluator = evaluator
        self.base_sweep_flops = int(np.count_nonzero(self.P2)) + 2 * self.n
        self.pair_unit = self.base_sweep_flops / self.n  # flops of one equivalent pair backup

    def optimal_return(self) -> float:
        return float(np.mean(self.V_star))

    def metrics(self, Q_gr, V_gr, certifier):
        """Row metrics of a grounded Q ``(n,)`` with greedy values ``V_gr`` ``(S,)``."""
        pi = greedy_actions(Q_gr.reshape(self.S, self.A), self.tie_tol)  # ties -> lowest action index
        _, ret = self.evaluator._solve(pi)
        out = {
            "policy_return": ret,
            "q_error": float(np.max(np.abs(Q_gr - self.Q_star))),
            "value_error": float(np.max(np.abs(V_gr - self.V_star))),
        }
        if certifier is not None:
            out.update(certifier.evaluate(V_gr))
        else:
            out.update({c: np.nan for c in CERTIFICATE_COLUMNS})
        return out


class _Compiled:
    """A stage prepared for planning: merged encoder, backup rows at the distinct representatives.

    ``identity=True`` gives the concrete (base) operator: no grounding, reps = all pairs.
    """

    def __init__(self, ctx: _Context, stage: Stage | None, *, identity=False, need_certificate=True, name="stage"):
        self.ctx = ctx
        n, S, A = ctx.n, ctx.S, ctx.A
        t0 = time.perf_counter()
        if identity:
            self.beta, self.error, self.worst_case = np.nan, 0.0, 0.0
            self.K = n
            self.reps = np.arange(n, dtype=np.int64)
            self.W, self.W_nnz = None, 0
            rep_states = np.arange(S, dtype=np.int64)
            nu_S = np.eye(S)
        else:
            self.beta = float(stage.beta)
            self.error = float(stage.error)
            if not (np.isfinite(self.error) and self.error >= 0):
                raise ValueError(f"{name}: error (mu-average distortion) must be finite and >= 0, got {stage.error!r}")
            enc = np.asarray(stage.encoder, dtype=np.float64)
            dec = np.asarray(stage.decoder)
            if enc.ndim != 2 or enc.shape[0] != n or enc.shape[1] < 1:
                raise ValueError(f"{name}: encoder must have shape (n, K) with n = {n}, K >= 1, got {enc.shape}")
            K = enc.shape[1]
            if dec.shape != (K,) or not np.issubdtype(dec.dtype, np.integer):
                raise ValueError(
                    f"{name}: decoder must be an integer array of shape ({K},), got {dec.dtype} {dec.shape}"
                )
            if dec.min() < 0 or dec.max() >= n:
                raise ValueError(f"{name}: decoder indices must lie in [0, {n}), got [{dec.min()}, {dec.max()}]")
            if not np.isfinite(enc).all() or (enc < 0).any():
                raise ValueError(f"{name}: encoder entries must be finite and >= 0")
            rows = enc.sum(axis=1)
            bad = np.abs(rows - 1.0) > _ENCODER_ROW_ATOL
            if bad.any():
                x = int(np.argmax(bad))
                raise ValueError(f"{name}: encoder row {x} sums to {rows[x]!r}, not 1")
            self.K = K
            reps, cls = np.unique(dec.astype(np.int64), return_inverse=True)
            self.reps = reps
            W = _group_columns(enc, cls, reps.size)  # nu_U (n, U), exact merge of duplicate codes
            self.W, self.W_nnz = as_operator(W)
            self.worst_case = None if stage.worst_case is None else float(stage.worst_case)
            rep_states_all = reps // A
            rep_states, scls = np.unique(rep_states_all, return_inverse=True)
            nu_S = _group_columns(W.reshape(S, A, -1).sum(axis=1), scls, rep_states.size) / A
            del W, enc
        self.U = self.reps.size
        self.P_rep, self.P_nnz = as_operator(ctx.P2[self.reps])
        self.r_rep = ctx.r[self.reps]
        self.sweep_flops = self.W_nnz + n + self.P_nnz + self.U if not identity else ctx.base_sweep_flops
        self.probe_flops = 2 * self.W_nnz + 2 * n + self.P_nnz + self.U
        self.rep_states = rep_states
        self.certifier = None
        if ctx.cert_inputs is not None and need_certificate:
            self.certifier = StageCertifier(ctx.P, ctx.R, ctx.gamma, rep_states, nu_S, ctx.cert_inputs, ctx.V_star)
            if self.worst_case is None:
                self.worst_case = self.certifier.abstraction_term
        elif self.worst_case is None and ctx.cert_inputs is not None:
            self.worst_case = hausdorff_abstraction_error(nu_S, rep_states, ctx.cert_inputs.D_H)
        self.setup_seconds = time.perf_counter() - t0

    # Qbar is stored per distinct representative ("class"), qc (U,)
    def ground(self, qc):
        return qc if self.W is None else self.W @ qc

    def values(self, Q_gr):
        return Q_gr.reshape(self.ctx.S, self.ctx.A).max(axis=1)

    def update(self, V_gr):
        """``Fbar``: backup at the distinct representatives, ``r(g) + gamma P(.|g) . V_gr``."""
        return self.r_rep + self.ctx.gamma * (self.P_rep @ V_gr)

    def lift(self, Q_gr):
        """Decoder read-out ``(L Q)(z) = Q(g(z))`` (per class)."""
        return Q_gr[self.reps]

    def expand(self, qc, decoder):
        """Per-code ``Qbar(z)`` from the per-class vector."""
        return qc[np.searchsorted(self.reps, np.asarray(decoder, dtype=np.int64))]


class _Recorder:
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
            cols[k] = np.asarray(v, dtype=np.int64 if k in _INT_COLUMNS else np.float64)
        lengths = {len(v) for v in cols.values()}
        if len(lengths) != 1:
            raise RuntimeError(f"internal error: ragged trace columns {[(k, len(v)) for k, v in cols.items()]}")
        return Trace(cols, attrs, events)


def _check_budget(budget):
    try:
        B = float(budget)
    except (TypeError, ValueError):
        raise ValueError(f"budget must be a positive number of full sweeps, got {budget!r}") from None
    if not (B > 0 and math.isfinite(B)):
        raise ValueError(f"budget must be a positive number of full sweeps, got {budget!r}")
    return B


def fixed_sweeps(budget, n_pairs, n_codes) -> int:
    """docs/method.md#fixed-traces sweep budget ``S_beta = ceil(B n / |Z_beta|)`` (exact integer arithmetic for integer B)."""
    B = _check_budget(budget)
    n, K = int(n_pairs), int(n_codes)
    if K < 1:
        raise ValueError(f"n_codes must be >= 1, got {n_codes!r}")
    if B == int(B):
        return -(-(int(B) * n) // K)
    return int(math.ceil((B * n - 1e-12) / K))


def _residual(mode, V_next, V, q_next, q):
    if mode == "grounded":
        return float(np.max(np.abs(V_next - V)))
    return float(np.max(np.abs(q_next - q)))


def _check_residual(residual):
    if residual not in ("grounded", "abstract"):
        raise ValueError(f"residual must be 'grounded' or 'abstract', got {residual!r}")


def _run_single(ctx: _Context, comp: _Compiled, n_sweeps: int, *, kind, residual, log, label):
    rec = _Recorder()
    qc = np.zeros(comp.U)
    Q_gr = comp.ground(qc)
    V_gr = comp.values(Q_gr)
    cum_flops = 0
    frozen_metrics = None
    frozen_at = None
    t0 = last_log = time.perf_counter()
    stage_index = -1 if kind == "base" else 0
    for k in range(n_sweeps + 1):
        if frozen_metrics is None:
            qc_next = comp.update(V_gr)
            Q_next = comp.ground(qc_next)
            V_next = comp.values(Q_next)
            e = _residual(residual, V_next, V_gr, qc_next, qc)
            metrics = ctx.metrics(Q_gr, V_gr, comp.certifier)
            if np.array_equal(qc_next, qc):  # exact floating-point fixed point: all later rows are equal
                frozen_metrics, frozen_e, frozen_at = metrics, e, k
        else:
            metrics, e = frozen_metrics, frozen_e
        rec.add(
            metrics=metrics,
            sweep=k,
            beta=comp.beta,
            stage=stage_index,
            active_codes=comp.K,
            cost=float(k * comp.K),
            residual=e,
            abstraction_error=comp.error,
            switch=0,
            real_cost=cum_flops / ctx.pair_unit,
            distinct_representatives=comp.U,
        )
        cum_flops += comp.sweep_flops
        if frozen_metrics is None:
            qc, Q_gr, V_gr = qc_next, Q_next, V_next
        now = time.perf_counter()
        if log is not None and (now - last_log > _LOG_EVERY_S or k == n_sweeps):
            last_log = now
            log(
                f"{label} sweep {k}/{n_sweeps}: residual {e:.3e} return {metrics['policy_return']:.6f} "
                f"({now - t0:.1f}s)"
            )
    attrs = {
        "kind": kind,
        "optimal_return": ctx.optimal_return(),
        "gamma": ctx.gamma,
        "n_pairs": ctx.n,
        "n_sweeps": n_sweeps,
        "active_codes": comp.K,
        "distinct_representatives": comp.U,
        "residual_mode": residual,
        "real_cost_unit_flops": ctx.pair_unit,
        "sweep_real_cost": comp.sweep_flops / ctx.pair_unit,
        "setup_seconds": comp.setup_seconds,
        "elapsed_seconds": time.perf_counter() - t0,
        "policy_solves": ctx.evaluator.n_solves,
        "certificate": ctx.cert_inputs is not None,
        "frozen_at_sweep": -1 if frozen_at is None else frozen_at,
        "tie_tol": ctx.tie_tol,
    }
    return rec, attrs


def base_trace(
    P,
    R,
    gamma,
    budget,
    *,
    V_star,
    Q_star,
    certificate_inputs=None,
    residual="grounded",
    evaluator=None,
    tie_tol=0.0,
    log=None,
) -> Trace:
    """Full-resolution base trace (docs/method.md#base-trace): ``Q_0 = 0``, ``Q_{k+1} = F Q_k``, rows ``k = 0..B``.

    ``budget`` B in full sweeps (150 in Four Rooms, 100 elsewhere); cost ``k * n``. With
    ``certificate_inputs`` the certificate is that of the identity abstraction (abstraction term 0,
    ``Vbar = max_a Q_k``). Returns a :class:`Trace` (module docstring).
    """
    _check_residual(residual)
    ctx = _Context(P, R, gamma, V_star, Q_star, certificate_inputs, evaluator, tie_tol)
    B = _check_budget(budget)
    n_sweeps = fixed_sweeps(B, ctx.n, ctx.n)
    comp = _Compiled(ctx, None, identity=True)
    rec, attrs = _run_single(ctx, comp, n_sweeps, kind="base", residual=residual, log=log, label="base")
    attrs["budget"] = B
    return rec.finish(attrs)


def fixed_trace(
    P,
    R,
    gamma,
    stage: Stage,
    budget,
    *,
    V_star,
    Q_star,
    certificate_inputs=None,
    residual="grounded",
    evaluator=None,
    tie_tol=0.0,
    log=None,
) -> Trace:
    """Fixed-beta trace (docs/method.md#fixed-traces): ``Qbar_0 = 0``, ``Qbar_{k+1} = Fbar_beta Qbar_k`` for
    ``S_beta = ceil(B n / |Z_beta|)`` sweeps; rows ``k = 0..S_beta`` evaluate ``Q_k = nu Qbar_k``.

    ``stage`` is a :class:`Stage` (pruned encoder ``(n, K)``, decoder ``(K,)``, mu-average error).
    Cost ``k * K``. Returns a :class:`Trace` (module docstring).
    """
    _check_residual(residual)
    if not isinstance(stage, Stage):
        raise ValueError(f"stage must be a rdabs.plan.Stage, got {type(stage).__name__}")
    ctx = _Context(P, R, gamma, V_star, Q_star, certificate_inputs, evaluator, tie_tol)
    B = _check_budget(budget)
    comp = _Compiled(ctx, stage, name=f"stage beta={stage.beta}")
    n_sweeps = fixed_sweeps(B, ctx.n, comp.K)
    rec, attrs = _run_single(
        ctx, comp, n_sweeps, kind="fixed", residual=residual, log=log, label=f"fixed beta={comp.beta:g}"
    )
    attrs.update(
        {
            "budget": B,
            "beta": comp.beta,
            "error": comp.error,
            "worst_case_error": np.nan if comp.worst_case is None else comp.worst_case,
        }
    )
    return rec.finish(attrs)


def abstract_value_iteration(P, R, gamma, stage: Stage, tol=1e-12, max_iter=20000, *, log=None):
    """``Qbar*_beta`` by iterating ``Fbar`` from 0 until the sup change is ``< tol`` (docs/method.md#operators; used only
    for optional abstract-error diagnostics). Returns ``(Qbar (K,) per code, sweeps, converged)``."""
    if not isinstance(stage, Stage):
        raise ValueError(f"stage must be a rdabs.plan.Stage, got {type(stage).__name__}")
    P, R, gamma = check_mdp_arrays(P, R, gamma)
    S, A, _ = P.shape
    ctx = _Context(P, R, gamma, np.zeros(S), np.zeros((S, A)), None, None)
    comp = _Compiled(ctx, stage, need_certificate=False, name=f"stage beta={stage.beta}")
    qc = np.zeros(comp.U)
    converged, it = False, 0
    for it in range(1, int(max_iter) + 1):
        nxt = comp.update(comp.values(comp.ground(qc)))
        change = float(np.max(np.abs(nxt - qc)))
        qc = nxt
        if change < tol:
            converged = True
            break
    if log is not None:
        log(f"abstract value iteration beta={comp.beta:g}: {it} sweeps, converged={converged}")
    return comp.expand(qc, stage.decoder), it, converged
