"""Adaptive controller (paper Sec. 4.2 "adaptive abstraction principle", Sec. 5.2, App. G; docs/method.md#adaptive-controller exactly).

Rungs ``i = 0..L-1`` (increasing beta) with pruned ``(nu_i, g_i)``, sizes ``|Z_i|`` and switching
errors ``eps_i`` (the mu-average distortion; or the worst-case ``Delta_H`` with
``switch_error="worst_case"``, docs/method.md#choice-switching-error). Controller state ``(i, Qbar, c)`` starts at
``(0, 0, 0)``; at most ``ceil(B n / min_i |Z_i|)`` sweeps ``k = 0, 1, ...``:

1. ``Q_gr = Gamma_i Qbar``, ``Qbar+ = Fbar_i Qbar``, ``Q_gr+ = Gamma_i Qbar+``;
   residual ``e_k = max_s |max_a Q_gr+(s,a) - max_a Q_gr(s,a)|`` (``residual="grounded"``, the
   paper profile) or ``||Qbar+ - Qbar||_inf`` (``residual="abstract"``, docs/method.md#choice-residual).
2. Switch iff ``i < L-1`` and ``e_k <= eps_i`` (non-strict).
3. On a switch: ``Q_T = Gamma_i Qbar+``; for ``j = i+1..L-1``: ``Qbar_j = L_j Q_T`` (decoder
   read-out), probe residual ``e'_j`` (same definition as ``e_k`` at rung ``j``); accept the
   first ``j`` with ``e'_j > eps_j`` (strict), otherwise fall back to ``L-1``. The new state is
   ``(j, Qbar_j)``; the probe update is not adopted. The switch is logged at update ``k+1``.
   Otherwise the new state is ``(i, Qbar+)``.
4. ``c += |Z_i|`` (the rung that performed the update; probes are free).
5. Stop after this sweep if ``c >= B n - 1e-12`` or it was the last allowed sweep; the result of
   the final update is never evaluated.

Rows: an initial row ``sweep = -1`` (``Qbar = 0``, cost 0, residual NaN), then one row per sweep
``k`` evaluating the *pre-update* Q of sweep ``k`` with the current rung's index (column ``rung``), beta, error,
``e_k`` and the cost before the update. ``switch = 1`` on the row ``sweep = k+1`` after a
switch at sweep ``k``. ``trace.events`` lists each switch with its probes.
"""

from __future__ import annotations

import time

import numpy as np

from rdabs import checks
from rdabs.plan.core import (
    CompiledRung,
    PlanningContext,
    Rung,
    Trace,
    TraceRecorder,
    check_budget,
    check_residual,
    checkpoint_residual,
    fixed_sweeps,
)
from rdabs.plan.operators import GREEDY_TIE_RTOL

__all__ = ["adaptive_trace", "max_adaptive_sweeps"]


def max_adaptive_sweeps(budget, n_pairs, code_counts) -> int:
    """``ceil(B n / min_i |Z_i|)`` (docs/method.md#adaptive-controller)."""
    return fixed_sweeps(budget, n_pairs, int(min(code_counts)))


def adaptive_trace(
    P,
    R,
    gamma,
    rungs,
    budget,
    *,
    row_groups,
    V_star,
    Q_star,
    residual="grounded",
    switch_error="mu_average",
    certificate_inputs=None,
    evaluator=None,
    tie_rtol=GREEDY_TIE_RTOL,
    log=None,
) -> Trace:
    """Run the adaptive controller of docs/method.md#adaptive-controller on the ladder ``rungs`` (list of
    :class:`~rdabs.plan.core.Rung`, increasing beta). Returns a :class:`Trace` with the published columns (module docstring) plus
    ``real_cost`` etc.; ``trace.events`` holds the switch/probe log and ``trace.attrs`` the
    metadata (``optimal_return``, ``switch_updates``, ``rung_sequence``, ...).

    Rungs are prepared lazily (on first use) and released once the controller has moved past
    them, a probe it skips before the next is prepared, so that at most two rungs are prepared at
    once and a ladder whose encoders are lazy array-likes (h5py datasets,
    :class:`rdabs.stages.plan.StoredEncoder`) is never resident in memory as a whole
    (docs/pipeline.md#plan-memory).
    """
    rungs, betas = _check_ladder(rungs, residual, switch_error)
    ctx = PlanningContext(P, R, gamma, V_star, Q_star, certificate_inputs, evaluator, tie_rtol, row_groups=row_groups)
    if switch_error == "worst_case" and ctx.cert_inputs is None and any(st.worst_case is None for st in rungs):
        raise ValueError(
            "switch_error='worst_case' needs Rung.worst_case for every rung or certificate_inputs (to compute Delta_H)"
        )
    B = check_budget(budget)
    n = ctx.n
    code_counts = [st.n_codes for st in rungs]
    max_sweeps = max_adaptive_sweeps(B, n, code_counts)
    run = _run_controller(ctx, _RungCache(ctx, rungs), residual, switch_error, B, max_sweeps, log)
    rec, events, k, c, rung_sequence, t0 = run
    for ev in events:
        ev["recorded"] = ev["update"] <= k
    attrs = {
        "kind": "adaptive",
        "optimal_return": ctx.optimal_return(),
        "gamma": ctx.gamma,
        "n_pairs": n,
        "budget": B,
        "max_sweeps": max_sweeps,
        "n_sweeps": k + 1,
        "final_cost": c,
        "residual_mode": residual,
        "switch_error": switch_error,
        "betas": betas,
        "switch_updates": [ev["update"] for ev in events],
        "rung_sequence": rung_sequence,
        "real_cost_unit_flops": ctx.pair_unit,
        "elapsed_seconds": time.perf_counter() - t0,
        "policy_solves": ctx.evaluator.n_solves,
        "certificate": ctx.cert_inputs is not None,
        "tie_rtol": ctx.tie_rtol,
    }
    if log is not None:
        log(
            f"adaptive done: {k + 1} sweeps, cost {c / n:.3f} full sweeps, rungs {rung_sequence}, "
            f"switch updates {attrs['switch_updates']} ({attrs['elapsed_seconds']:.1f}s)"
        )
    return rec.finish(attrs, events)


def _check_ladder(rungs, residual, switch_error):
    """The validated ladder: ``(rungs, betas)``, rungs ordered by increasing beta (docs/method.md#adaptive-controller)."""
    check_residual(residual)
    if switch_error not in ("mu_average", "worst_case"):
        raise ValueError(f"switch_error must be 'mu_average' or 'worst_case', got {switch_error!r}")
    rungs = list(rungs)
    if not rungs:
        raise ValueError("rungs must be a non-empty list of rdabs.plan.Rung")
    for idx, st in enumerate(rungs):
        if not isinstance(st, Rung):
            raise ValueError(f"rungs[{idx}] must be a rdabs.plan.Rung, got {type(st).__name__}")
    # scalars of every rung up front; each rung's encoder and decoder when it is first used (lazily)
    betas = [checks.real(f"rungs[{idx}].beta", st.beta, minimum=0.0, finite=False) for idx, st in enumerate(rungs)]
    for idx, st in enumerate(rungs):
        checks.real(f"rungs[{idx}].error", st.error, minimum=0.0)
        if st.worst_case is not None:
            checks.real(f"rungs[{idx}].worst_case", st.worst_case, minimum=0.0)
    if any(b2 < b1 for b1, b2 in zip(betas, betas[1:])):
        raise ValueError(f"rungs must be ordered by increasing beta, got {betas}")
    return rungs, betas


class _RungCache:
    """Rungs compiled on first use and released once the controller has moved past them (docs/method.md#adaptive-controller)."""

    def __init__(self, ctx, rungs):
        self.ctx = ctx
        self.rungs = rungs
        self.compiled: dict[int, CompiledRung] = {}

    def get(self, j):
        """The compiled rung ``j`` (``Gamma_j``, ``Fbar_j``, ``L_j`` of docs/method.md#adaptive-controller)."""
        compiled = self.compiled
        if j not in compiled:
            rungs = self.rungs
            compiled[j] = CompiledRung(self.ctx, rungs[j], name=f"rungs[{j}] (beta={rungs[j].beta})")
        return compiled[j]

    def release(self, j):
        """Drop the compiled rung ``j`` (a probe the controller skipped: it switches past it)."""
        self.compiled.pop(j, None)

    def release_below(self, i):
        """Drop the compiled rungs below ``i`` (the controller never returns to them, docs/method.md#adaptive-controller)."""
        compiled = self.compiled
        for j in [j for j in compiled if j < i]:
            del compiled[j]


def _threshold(comp: CompiledRung, switch_error):
    """The switching error ``eps_i`` of a rung (docs/method.md#choice-switching-error)."""
    return comp.error if switch_error == "mu_average" else comp.worst_case


def _run_controller(ctx, cache, residual, switch_error, B, max_sweeps, log):
    """Sweeps ``k = 0, 1, ...`` of docs/method.md#adaptive-controller (steps 1-5) from ``(i, Qbar, c) = (0, 0, 0)``.

    Returns ``(recorder, events, k, c, rung_sequence, t0)``: the last sweep index and the final cost."""
    n = ctx.n
    L = len(cache.rungs)
    stop_cost = B * n - 1e-12
    t0 = last_log = time.perf_counter()
    rec = TraceRecorder()
    events = []
    i = 0
    comp = cache.get(0)
    qc = np.zeros(comp.U)
    Q_gr = comp.ground(qc)
    V_gr = comp.values(Q_gr)
    c = 0  # notional cost, integer sum of |Z_i|
    cum_flops = 0
    metrics = ctx.metrics(Q_gr, V_gr, comp.certifier, comp.ground(comp.update(V_gr)))
    _add_row(rec, ctx, comp, i, c, cum_flops, switch_error, -1, metrics, np.nan, 0)
    pending_switch = 0
    frozen = None  # (metrics, e) once the last rung reaches an exact fixed point
    rung_sequence = [0]
    k = -1
    for k in range(max_sweeps):
        if frozen is None:
            qc_plus = comp.update(V_gr)
            Q_plus = comp.ground(qc_plus)
            V_plus = comp.values(Q_plus)
            e = checkpoint_residual(residual, V_plus, V_gr, qc_plus, qc)
            metrics = ctx.metrics(Q_gr, V_gr, comp.certifier, Q_plus)
        else:
            metrics, e = frozen
        _add_row(rec, ctx, comp, i, c, cum_flops, switch_error, k, metrics, e, pending_switch)
        pending_switch = 0
        K_update = comp.K
        flops = comp.sweep_flops
        thr = _threshold(comp, switch_error)
        if frozen is None and i < L - 1 and e <= thr:
            # ---- switch: probe finer rungs with the transferred Q ----
            chosen, probes, fallback, flops = _probe_finer(cache, i, Q_plus, residual, switch_error, flops)
            j, cj, qj, Qj, Vj = chosen
            events.append(_switch_event(k, i, j, comp, cj, e, thr, fallback, probes, c, log))
            i, comp, qc, Q_gr, V_gr = j, cj, qj, Qj, Vj
            cache.release_below(i)
            rung_sequence.append(i)
            pending_switch = 1
        elif frozen is None:
            if i == L - 1 and np.array_equal(qc_plus, qc):
                frozen = (metrics, e)
            qc, Q_gr, V_gr = qc_plus, Q_plus, V_plus
        c += K_update
        cum_flops += flops
        now = time.perf_counter()
        if log is not None and now - last_log > 10.0:
            last_log = now
            log(
                f"adaptive sweep {k}/{max_sweeps}: rung {i} beta {comp.beta:g} residual {e:.3e} "
                f"cost {c / n:.2f}/{B:g} full sweeps ({now - t0:.1f}s)"
            )
        if c >= stop_cost:
            break
    return rec, events, k, c, rung_sequence, t0


def _add_row(rec, ctx, comp, i, c, cum_flops, switch_error, sweep, metrics, e, switch):
    """One trace row: the pre-update Q of ``sweep`` at rung ``i``, cost ``c`` before the update (docs/method.md#adaptive-controller)."""
    rec.add(
        metrics=metrics,
        sweep=sweep,
        beta=comp.beta,
        rung=i,
        active_codes=comp.K,
        cost=float(c),
        residual=e,
        abstraction_error=_threshold(comp, switch_error),
        switch=switch,
        real_cost=cum_flops / ctx.pair_unit,
        distinct_representatives=comp.U,
    )


def _probe_finer(cache, i, Q_T, residual, switch_error, flops):
    """Step 3 of docs/method.md#adaptive-controller: ``Qbar_j = L_j Q_T`` for ``j = i+1..L-1``, the first with ``e'_j > eps_j``.

    Returns ``((j, rung, qbar_j, Q_j, V_j), probes, fallback, flops)``, ``flops`` plus the probes'."""
    L = len(cache.rungs)
    probes = []
    chosen = None
    for j in range(i + 1, L):
        cj = cache.get(j)
        qj = cj.lift(Q_T)
        Qj = cj.ground(qj)
        Vj = cj.values(Qj)
        qj_plus = cj.update(Vj)
        if residual == "grounded":
            ej = float(np.max(np.abs(cj.values(cj.ground(qj_plus)) - Vj)))
        else:
            ej = float(np.max(np.abs(qj_plus - qj)))
        flops += cj.probe_flops
        tj = _threshold(cj, switch_error)
        accepted = ej > tj
        probes.append(
            {
                "rung": j,
                "beta": cj.beta,
                "residual": ej,
                "threshold": tj,
                "decision": "accepted" if accepted else "skipped",
            }
        )
        if accepted:
            chosen = (j, cj, qj, Qj, Vj)
            break
        if j < L - 1:  # skipped: the switch goes past it (the last rung is the fallback's), so it is
            cache.release(j)  # dropped now and at most two rungs are compiled at once
            cj = None
    fallback = chosen is None
    if fallback:  # go to the last rung with its lifted Q (the last probe)
        chosen = (L - 1, cj, qj, Qj, Vj)
    return chosen, probes, fallback, flops


def _switch_event(k, i, j, comp, cj, e, thr, fallback, probes, c, log):
    """The event of a switch at sweep ``k`` from rung ``i`` to ``j`` (logged at update ``k+1``, docs/method.md#adaptive-controller)."""
    event = {
        "sweep": k,
        "update": k + 1,
        "from_rung": i,
        "to_rung": j,
        "from_beta": comp.beta,
        "to_beta": cj.beta,
        "residual": e,
        "threshold": thr,
        "fallback": bool(fallback),
        "probes": probes,
        "cost_before": c,
    }
    if log is not None:
        log(
            f"adaptive sweep {k}: residual {e:.4g} <= eps {thr:.4g}: switch rung {i} -> {j} "
            f"(beta {comp.beta:g} -> {cj.beta:g}){' [fallback]' if fallback else ''}; probes "
            + ", ".join(f"{p['beta']:g}:{p['residual']:.4g}/{p['threshold']:.4g}" for p in probes)
        )
    return event
