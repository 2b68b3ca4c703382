"""Bad input to a public numeric function gives a ``ValueError`` or a finite, documented result.

:data:`TABLE` lists every public numeric function of ``rdabs.metric``, ``rdabs.rd``,
``rdabs.plan`` and the numeric modules of ``rdabs.analysis`` once, with a valid call on a small
instance and the *contract* of each argument it checks:

=============== =====================================================================================
contract        what is valid (corruptions that break it must raise ``ValueError``)
=============== =====================================================================================
``finite``      any finite array (a negative entry or a scaled array is valid: finite result)
``nonneg``      finite and >= 0 (scaled: valid)
``stochastic``  finite, >= 0, every slice along the last axis sums to 1 (``rdabs.checks.ROW_SUM_ATOL``;
                for ``P`` the MDP tolerance 1e-12)
``total1``      finite, >= 0, total mass 1
``index``       integer indices in ``[0, upper)``
``real``        a finite number (negative: valid)
``nonneg_s``    a finite number >= 0;  ``pos``: > 0;  ``unit``: in [0, 1);  ``unit_closed``: [0, 1];
                ``unit_open``: (0, 1);  ``fraction``: (0, 1];  ``beta``: >= 0, ``inf`` allowed
``count``       an integer >= 1
=============== =====================================================================================

Corruptions: NaN, +inf, -inf, a negative entry / value, the whole array scaled by 2
(non-normalised), an index below 0 or at ``upper``; for counts 0, -3, 2.5 and NaN.
:func:`test_every_corruption_of_every_argument` applies each one to each argument (at a drawn
position for arrays, with hypothesis); :func:`test_table_covers_the_public_numeric_api` fails when a
public function is neither in the table nor in :data:`EXEMPT` (with the reason), so a new public
function without checks is easy to spot.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
from collections.abc import Callable

import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import rdabs.analysis.baselines as bl
import rdabs.analysis.factor_probes as fp
import rdabs.analysis.rates as rates
import rdabs.analysis.scaling as scaling
import rdabs.analysis.selection as sel
import rdabs.analysis.table1 as t1
import rdabs.metric as metric
import rdabs.plan as plan
import rdabs.rd as rd
from rdabs.conventions import full_layout

# ------------------------------------------------------------------------------------------------
# one small valid instance (S = 3 states, A = 2 actions, n = 6 choices in the full layout; P as its
# dense (n, S) block, which every function converts to the canonical CSR matrix, and R (n,))

S, A = 3, 2
N_PAIRS = S * A
RG0, CA0 = full_layout(S, A)
LAY = {"row_groups": RG0, "choice_action": CA0}
_rng = np.random.default_rng(20261215)
P3 = _rng.random((S, A, S)) + 0.1
P3 /= P3.sum(axis=2, keepdims=True)
R3 = _rng.random((S, A))
P0 = P3.reshape(N_PAIRS, S)
R0 = R3.reshape(-1)
GAMMA = 0.9
_x = _rng.random(N_PAIRS) * 3
D0 = np.abs(_x[:, None] - _x[None, :])  # a metric on pairs
_y = _rng.random(S) * 2
RHO0 = np.abs(_y[:, None] - _y[None, :])  # a metric on states
ENC0 = _rng.random((N_PAIRS, 3)) + 0.05
ENC0 /= ENC0.sum(axis=1, keepdims=True)
DEC0 = np.array([0, 3, 5])
T0 = np.abs(_rng.random(4)[:, None] - _rng.random(4)[None, :])
np.fill_diagonal(T0, 0.0)
IDX0 = np.array([0, 1, 2, 3, 1, 0])
V_STAR, Q_STAR = plan.value_iteration(P0, R0, GAMMA, row_groups=RG0)
D_H0 = metric.hausdorff_state_distance(D0, RG0)
NU_S0 = _rng.random((S, 2)) + 0.1
NU_S0 /= NU_S0.sum(axis=1, keepdims=True)
ETA_S0 = _rng.random((2, S)) + 0.1
ETA_S0 /= ETA_S0.sum(axis=1, keepdims=True)
NU_A0 = _rng.random((N_PAIRS, 2)) + 0.1
NU_A0 /= NU_A0.sum(axis=1, keepdims=True)
NU_A3 = NU_A0.reshape(S, A, 2)
ETA_A0 = _rng.random((2, 2, A)) + 0.1
ETA_A0 /= ETA_A0.sum(axis=2, keepdims=True)
G_STRUCT = np.array([[0, 1], [4, 5]])
REP_STATES, KAPPA0 = plan.flat_state_projection(ENC0, DEC0, RG0)
# SysAdmin N = 2 (S = 4, A = 3) for the factor probes
_enc12 = _rng.random((12, 5)) + 0.05
_enc12 /= _enc12.sum(axis=1, keepdims=True)
JOINT0 = rd.projected_joint(_enc12, np.array([0, 4, 7, 9, 11]), *full_layout(4, 3), 3)
TRACE0 = pd.DataFrame(
    {"sweep": [0, 1, 2, 3], "cost": [0.0, 2.0, 4.0, 6.0], "policy_return": [0.1, 0.5, 0.9, 1.0], "beta": [0, 1, 1, 2]}
)
RD0 = pd.DataFrame({"beta": [0.0, 1.0, 2.0], "state_bits_projected": [0.1, 0.5, 0.9]})
CERT0 = plan.CertificateInputs(D_H=D_H0, rho=RHO0, d=D0)

VALID = {
    "P": P0,
    "R": R0,
    "gamma": GAMMA,
    "D": D0,
    "d": D0,
    "rho": RHO0,
    "encoder": ENC0,
    "decoder": DEC0,
    "T": T0,
    "idx": IDX0,
    "V": V_STAR,
    "V_star": V_STAR,
    "Q": Q_STAR,
    "Q_star": Q_STAR,
    "Qbar": np.array([0.5, -1.0, 2.0]),
    "Vbar": np.array([0.3, 1.2]),
    "W": V_STAR,
    "D_H": D_H0,
    "nu_S": NU_S0,
    "eta_S": ETA_S0,
    "nu_A": NU_A0,
    "beta": 2.0,
    "lam": 0.5,
    "tol": 1e-6,
    "max_iter": 50,
    "budget": 3.0,
    "error": 0.2,
    "rtol": 1e-9,
    "p_joint": JOINT0,
    "trace_df": TRACE0,
}


@dataclasses.dataclass(frozen=True)
class Arg:
    """An argument of a table entry: its contract, its valid value (default ``VALID[name]``) and,
    for an index array, the number of valid indices."""

    name: str
    contract: str
    value: object = None
    upper: int | None = None
    mention: str | None = None  # what the error message must contain (default: the name)

    def valid(self):
        return VALID[self.name] if self.value is None else self.value


@dataclasses.dataclass(frozen=True)
class Entry:
    """``call(**{arg.name: value})``; ``ok(result)`` says whether a result is finite and documented."""

    public: str  # dotted name of the public function
    call: Callable
    args: tuple
    ok: Callable = None

    @property
    def id(self):
        return self.public.rsplit(".", 1)[1] + ("" if self.call.__name__ == "<lambda>" else "")


def _finite(x) -> bool:
    """Every number reachable in ``x`` (arrays, mappings, sequences, dataclasses, frames) is finite."""
    if x is None or isinstance(x, (str, bytes, bool, np.bool_)):
        return True
    if isinstance(x, (int, np.integer)):
        return True
    if isinstance(x, (float, np.floating)):
        return math.isfinite(x)
    if isinstance(x, np.ndarray):
        return x.dtype.kind not in "fc" or bool(np.isfinite(x).all())
    if isinstance(x, pd.DataFrame):
        return _finite(x.select_dtypes("number").to_numpy(dtype=float))
    if isinstance(x, pd.Series):
        return all(_finite(v) for v in x.to_numpy())
    if isinstance(x, dict):
        return all(_finite(v) for v in x.values()) and _finite(getattr(x, "attrs", None))
    if isinstance(x, (list, tuple)):
        return all(_finite(v) for v in x)
    if dataclasses.is_dataclass(x):
        return all(_finite(getattr(x, f.name)) for f in dataclasses.fields(x))
    if hasattr(x, "__dict__"):
        return all(_finite(v) for v in vars(x).values())
    return True


def E(public, call, *args, ok=None):
    return Entry(public, call, tuple(args), ok or _finite)


def _trace_ok(trace):
    """Every column finite except the documented NaNs: the base trace's ``beta`` (no beta) and the
    residual of the adaptive trace's initial ``sweep = -1`` row (before any update)."""
    cols = {k: np.asarray(v, dtype=float) for k, v in trace.items()}
    attrs = dict(trace.attrs)
    if trace.attrs.get("kind") == "base":
        cols.pop("beta")
    if "sweep" in cols and cols["sweep"].size and cols["sweep"][0] == -1:
        cols["residual"] = cols["residual"][1:]
    # a rung's beta may be +inf (the identity abstraction's label), reported as given
    for k in ("beta", "from_beta", "to_beta"):
        if k in cols:
            cols[k] = np.where(np.isposinf(cols[k]), 0.0, cols[k])
        if isinstance(attrs.get(k), float) and math.isinf(attrs[k]) and attrs[k] > 0:
            attrs[k] = 0.0
    if "betas" in attrs:
        attrs["betas"] = [0.0 if b == math.inf else b for b in attrs["betas"]]
    events = [{k: (0.0 if k.endswith("beta") and v == math.inf else v) for k, v in ev.items()} for ev in trace.events]
    return _finite(cols) and _finite(attrs) and _finite(events)


def _rung(beta=1.0, encoder=ENC0, decoder=DEC0, error=0.2):
    return plan.Rung(beta, encoder, decoder, error)


# ------------------------------------------------------------------------------------------------
# THE TABLE: every public numeric function, once

MDP_ARGS = (Arg("P", "stochastic"), Arg("R", "finite"), Arg("gamma", "unit"))
# a quotient of the instance's pairs: 3 quotient pairs (representatives 0 < 2 < 3 increase), its distortion
CC0 = np.array([0, 0, 1, 2, 1, 2])
DQ0 = D0[np.ix_([0, 2, 3], [0, 2, 3])]
FIT_Q0 = rd.fit_flat_weighted(DQ0, 1.0, choice_class=CC0, max_outer=3, max_inner=5)
CCQ = Arg("choice_class", "index", CC0, upper=3)
DQ = Arg("D_q", "nonneg", DQ0)

ENC = Arg("encoder", "stochastic")
DEC = Arg("decoder", "index", upper=N_PAIRS)
DIST = Arg("D", "nonneg")

TABLE = [
    # ---- rdabs.metric
    E(
        "rdabs.metric.compute_metric",
        lambda P, R, gamma, tol, max_iter: metric.compute_metric(
            P, R, gamma, **LAY, ground_cost="hausdorff", tol=tol, max_iter=max_iter
        ),
        *MDP_ARGS,
        Arg("tol", "pos"),
        Arg("max_iter", "count"),
    ),
    E(
        "rdabs.metric.one_step_metric",
        lambda P, R, gamma, C: metric.one_step_metric(P, R, gamma, **LAY, kind="tv", C=C),
        *MDP_ARGS,
        Arg("C", "nonneg_s", 1.0),
    ),
    E(
        "rdabs.metric.one_step_metric",
        lambda P, R, gamma, rho: metric.one_step_metric(P, R, gamma, **LAY, kind="lipschitz", rho=rho),
        *MDP_ARGS,
        Arg("rho", "nonneg"),
    ),
    E("rdabs.metric.state_update", lambda d: metric.state_update(d, RG0, CA0, "matching"), Arg("d", "finite")),
    E("rdabs.metric.hausdorff_state_distance", lambda d: metric.hausdorff_state_distance(d, RG0), Arg("d", "finite")),
    E(
        "rdabs.metric.mismatch_distance",
        metric.mismatch_distance,
        Arg("R", "finite"),
        Arg("gamma", "unit"),
        ok=lambda v: math.isfinite(v) and v > 0,
    ),
    E(
        "rdabs.metric.state_update_table",
        lambda T, idx, R, gamma: metric.state_update_table(T, idx, R, RG0, CA0, gamma, "hausdorff"),
        Arg("T", "finite"),
        Arg("idx", "index", upper=4),
        Arg("R", "finite"),
        Arg("gamma", "nonneg_s"),
    ),
    E(
        "rdabs.metric.pair_metric_from_table",
        metric.pair_metric_from_table,
        Arg("T", "finite"),
        Arg("idx", "index", upper=4),
        Arg("R", "finite"),
        Arg("gamma", "nonneg_s"),
    ),
    E(
        "rdabs.metric.is_pseudometric",
        metric.is_pseudometric,
        Arg("rho", "finite", RHO0),
        Arg("atol", "nonneg_s", 1e-12),
    ),
    E("rdabs.metric.bottleneck_assignment", metric.bottleneck_assignment, Arg("B", "finite", T0)),
    E("rdabs.metric.dedupe_distributions", metric.dedupe_distributions, Arg("P", "stochastic", P0)),
    E(
        "rdabs.metric.w1",
        lambda p, q, rho: metric.w1(p, q, rho),
        Arg("p", "stochastic", P0[0]),
        Arg("q", "stochastic", P0[A + 1]),
        Arg("rho", "nonneg", RHO0),
    ),
    # ---- rdabs.rd
    E(
        "rdabs.rd.fit_flat",
        lambda D, beta, tol, objective_eps, prune_threshold, q_floor, tie_rtol, max_outer: rd.fit_flat(
            D,
            beta,
            max_outer=max_outer,
            max_inner=20,
            tol=tol,
            objective_eps=objective_eps,
            prune_threshold=prune_threshold,
            q_floor=q_floor,
            tie_rtol=tie_rtol,
        ),
        DIST,
        Arg("beta", "nonneg_s"),
        Arg("tol", "pos"),
        Arg("objective_eps", "nonneg_s", 1e-6),
        Arg("prune_threshold", "nonneg_s", 1e-4),
        Arg("q_floor", "unit_open", 1e-15),
        Arg("tie_rtol", "nonneg_s", 1e-9),
        Arg("max_outer", "count", 5),
    ),
    E(
        "rdabs.rd.fit_flat",
        lambda D, encoder, decoder: rd.fit_flat(D, 1.0, max_outer=3, max_inner=5, init=(encoder, decoder)),
        DIST,
        ENC,
        DEC,
    ),
    E(
        "rdabs.rd.fit_flat_weighted",
        lambda D_q, choice_class, beta, tol, prune_threshold, q_floor: rd.fit_flat_weighted(
            D_q,
            beta,
            choice_class=choice_class,
            max_outer=3,
            max_inner=10,
            tol=tol,
            prune_threshold=prune_threshold,
            q_floor=q_floor,
        ),
        DQ,
        CCQ,
        Arg("beta", "nonneg_s"),
        Arg("tol", "pos"),
        Arg("prune_threshold", "nonneg_s", 1e-4),
        Arg("q_floor", "unit_open", 1e-15),
    ),
    E("rdabs.rd.lift_weighted_fit", lambda D_q: rd.lift_weighted_fit(FIT_Q0, D_q), DQ),
    E(
        "rdabs.rd.quotient_warm_start",
        rd.quotient_warm_start,
        Arg("encoder_q", "nonneg", FIT_Q0.encoder_q),
        Arg("decoder_full", "index", FIT_Q0.decoder_full, upper=N_PAIRS),
        Arg("code_class", "index", FIT_Q0.code_class, upper=FIT_Q0.encoder_q.shape[1]),
        CCQ,
        DQ,
        Arg("eps", "unit_closed", 1e-3),
    ),
    E(
        "rdabs.rd.lifted_distortion",
        rd.lifted_distortion,
        Arg("encoder", "nonneg", ENC0),
        Arg("decoder", "index", DEC0, upper=N_PAIRS),
        DQ,
        CCQ,
    ),
    E(
        "rdabs.rd.fit_structured",
        lambda D, beta, lam, tol: rd.fit_structured(
            D, S, A, beta, lam, n_abstract_states=2, n_abstract_actions=2, max_iter=3, tol=tol
        ),
        DIST,
        Arg("beta", "nonneg_s"),
        Arg("lam", "nonneg_s"),
        Arg("tol", "nonneg_s"),
    ),
    E(
        "rdabs.rd.structured_objective",
        lambda nu_S, nu_A, decoder, D, beta, lam: rd.structured_objective(nu_S, nu_A, decoder, D, S, A, beta, lam),
        Arg("nu_S", "stochastic"),
        Arg("nu_A", "stochastic"),
        Arg("decoder", "index", G_STRUCT, upper=N_PAIRS),
        DIST,
        Arg("beta", "nonneg_s"),
        Arg("lam", "nonneg_s"),
    ),
    E(
        "rdabs.rd.information_diagnostics",
        lambda encoder, decoder, D: rd.information_diagnostics(encoder, decoder, D, RG0),
        ENC,
        DEC,
        DIST,
    ),
    E("rdabs.rd.raw_rate_bits", rd.raw_rate_bits, ENC),
    E("rdabs.rd.joint_split_bits", lambda encoder: rd.joint_split_bits(encoder, RG0), ENC),
    E(
        "rdabs.rd.projected_split_bits",
        lambda encoder, decoder: rd.projected_split_bits(encoder, decoder, RG0),
        ENC,
        DEC,
    ),
    E(
        "rdabs.rd.projected_joint",
        lambda encoder, decoder: rd.projected_joint(encoder, decoder, RG0, CA0, A),
        ENC,
        DEC,
    ),
    E("rdabs.rd.mean_distortion", rd.mean_distortion, ENC, DEC, DIST),
    E("rdabs.rd.soft_distortion", rd.soft_distortion, Arg("d", "nonneg"), Arg("beta", "nonneg_s", 1.0)),
    E(
        "rdabs.rd.auto_beta_max",
        rd.auto_beta_max,
        Arg("d", "nonneg"),
        Arg("distortion_fraction", "unit_open", 0.01),
    ),
    E("rdabs.rd.auto_ladder", rd.auto_ladder, Arg("beta_max", "nonneg_s", 2.0), Arg("points", "count", 5)),
    E("rdabs.rd.merge_duplicate_codes", rd.merge_duplicate_codes, Arg("encoder", "nonneg"), DEC),
    E("rdabs.rd.medoid_tie_range", rd.medoid_tie_range, Arg("encoder", "nonneg"), DIST, Arg("rtol", "nonneg_s")),
    E(
        "rdabs.rd.medoid_tie_break",
        lambda cost, rtol: rd.medoid_tie_break(cost, rtol, "lowest"),
        Arg("cost", "finite", D0[:3]),
        Arg("rtol", "nonneg_s"),
    ),
    E(
        "rdabs.rd.prune",
        rd.prune,
        Arg("nu_full", "stochastic", ENC0),
        Arg("g_full", "index", DEC0, upper=N_PAIRS),
        Arg("threshold", "nonneg_s", 0.2),
        DIST,
    ),
    E(
        "rdabs.rd.warm_start_init",
        rd.warm_start_init,
        Arg("nu_full", "stochastic", ENC0),
        Arg("g_full", "index", np.array([0, 0, 5]), upper=N_PAIRS),
        DIST,
        Arg("eps", "unit_closed", 1e-3),
    ),
    E("rdabs.rd.cold_start", rd.cold_start, Arg("n", "count", 6), Arg("n_codes", "count", 3)),
    E(
        "rdabs.rd.dense_ladder",
        rd.dense_ladder,
        Arg("beta_min", "nonneg_s", 0.0),
        Arg("beta_max", "nonneg_s", 2.0),
        Arg("step", "pos", 0.5),
    ),
    E("rdabs.rd.plogp_bits", rd.plogp_bits, Arg("p", "nonneg", JOINT0)),
    E("rdabs.rd.entropy_bits", rd.entropy_bits, Arg("p", "total1", np.array([0.2, 0.3, 0.5]))),
    E("rdabs.rd.mutual_information_bits", rd.mutual_information_bits, Arg("p_fu", "nonneg", JOINT0.sum(axis=2))),
    E(
        "rdabs.rd.conditional_mutual_information_bits",
        rd.conditional_mutual_information_bits,
        Arg("p_fua", "nonneg", JOINT0),
    ),
    # ---- rdabs.plan
    E(
        "rdabs.plan.value_iteration",
        lambda P, R, gamma, tol, max_iter: plan.value_iteration(
            P, R, gamma, tol=tol, max_iter=max_iter, row_groups=RG0
        ),
        *MDP_ARGS,
        Arg("tol", "pos", 1e-10),
        Arg("max_iter", "count", 2000),
    ),
    E(
        "rdabs.plan.greedy_policy",
        lambda Q, tie_rtol: plan.greedy_policy(Q, RG0, tie_rtol=tie_rtol),
        Arg("Q", "finite"),
        Arg("tie_rtol", "nonneg_s", 0.0),
    ),
    E(
        "rdabs.plan.PolicyEvaluator",
        lambda P, R, gamma, pi: plan.PolicyEvaluator(P, R, gamma, row_groups=RG0).mean_return(RG0[:-1] + pi),
        *MDP_ARGS,
        Arg("pi", "index", np.array([0, 1, 1]), upper=A),
    ),
    E(
        "rdabs.plan.base_trace",
        lambda P, R, gamma, budget, V_star, Q_star, D_H, rho, d: plan.base_trace(
            P,
            R,
            gamma,
            budget,
            row_groups=RG0,
            V_star=V_star,
            Q_star=Q_star,
            certificate_inputs=plan.CertificateInputs(D_H, rho, d),
        ),
        *MDP_ARGS,
        Arg("budget", "pos"),
        Arg("V_star", "finite"),
        Arg("Q_star", "finite"),
        Arg("D_H", "nonneg"),
        Arg("rho", "nonneg"),
        Arg("d", "nonneg"),
        ok=_trace_ok,
    ),
    E(
        "rdabs.plan.fixed_trace",
        lambda P, R, gamma, beta, encoder, decoder, error, budget, V_star: plan.fixed_trace(
            P,
            R,
            gamma,
            _rung(beta, encoder, decoder, error),
            budget,
            row_groups=RG0,
            V_star=V_star,
            Q_star=Q_STAR,
            certificate_inputs=CERT0,
        ),
        *MDP_ARGS,
        Arg("beta", "beta"),
        ENC,
        DEC,
        Arg("error", "nonneg_s"),
        Arg("budget", "pos"),
        Arg("V_star", "finite"),
        ok=_trace_ok,
    ),
    E(
        "rdabs.plan.adaptive_trace",
        lambda P, R, gamma, encoder, error, beta, budget, Q_star: plan.adaptive_trace(
            P,
            R,
            gamma,
            [_rung(0.5, encoder, DEC0, error), _rung(beta, ENC0, DEC0, 0.1)],
            budget,
            row_groups=RG0,
            V_star=V_STAR,
            Q_star=Q_star,
            certificate_inputs=CERT0,
        ),
        *MDP_ARGS,
        ENC,
        Arg("error", "nonneg_s"),
        Arg("beta", "beta"),
        Arg("budget", "pos"),
        Arg("Q_star", "finite"),
        ok=_trace_ok,
    ),
    E(
        "rdabs.plan.abstract_value_iteration",
        lambda P, R, gamma, encoder, tol, max_iter: plan.abstract_value_iteration(
            P, R, gamma, _rung(1.0, encoder), tol=tol, max_iter=max_iter, row_groups=RG0
        ),
        *MDP_ARGS,
        ENC,
        Arg("tol", "pos", 1e-10),
        Arg("max_iter", "count", 500),
    ),
    E(
        "rdabs.plan.certificate",
        lambda P, R, gamma, encoder, decoder, Qbar, V_star, D_H, rho, d: plan.certificate(
            P,
            R,
            gamma,
            encoder,
            decoder,
            Qbar,
            row_groups=RG0,
            V_star=V_star,
            certificate_inputs={"D_H": D_H, "rho": rho, "d": d},
        ),
        *MDP_ARGS,
        ENC,
        DEC,
        Arg("Qbar", "finite"),
        Arg("V_star", "finite"),
        Arg("D_H", "nonneg"),
        Arg("rho", "nonneg"),
        Arg("d", "nonneg"),
    ),
    E(
        "rdabs.plan.pair_abstraction_error",
        plan.pair_abstraction_error,
        Arg("nu_U", "stochastic", ENC0),
        Arg("reps", "index", DEC0, upper=N_PAIRS),
        Arg("d", "nonneg"),
    ),
    E(
        "rdabs.plan.bellman_excess",
        plan.bellman_excess,
        Arg("b", "finite", np.linspace(0.0, 1.0, N_PAIRS)),
        Arg("d", "nonneg"),
    ),
    E(
        "rdabs.plan.hausdorff_abstraction_error",
        plan.hausdorff_abstraction_error,
        Arg("kappa_S", "stochastic", KAPPA0),
        Arg("rep_states", "index", REP_STATES, upper=S),
        Arg("D_H", "nonneg"),
    ),
    E("rdabs.plan.lipschitz_excess", plan.lipschitz_excess, Arg("W", "finite"), Arg("rho", "nonneg")),
    E(
        "rdabs.plan.soft_abstract_mdp",
        lambda P, R, gamma, nu_S, nu_A, eta_S, eta_A: plan.soft_abstract_mdp(
            P, R, gamma, row_groups=RG0, nu_S=nu_S, nu_A=nu_A, eta_S=eta_S, eta_A=eta_A
        ),
        *MDP_ARGS,
        Arg("nu_S", "stochastic"),
        Arg("nu_A", "stochastic", NU_A3),
        Arg("eta_S", "stochastic"),
        Arg("eta_A", "stochastic", ETA_A0),
    ),
    E(
        "rdabs.plan.abstract_bellman_optimality",
        lambda Vbar: plan.abstract_bellman_optimality(
            plan.soft_abstract_mdp(P0, R0, GAMMA, row_groups=RG0, nu_S=NU_S0, nu_A=NU_A3, eta_S=ETA_S0, eta_A=ETA_A0),
            Vbar,
        ),
        Arg("Vbar", "finite"),
    ),
    E(
        "rdabs.plan.deterministic_abstraction",
        lambda f_S, g_S: plan.deterministic_abstraction(
            f_S, np.zeros((S, A), int), g_S, np.zeros((2, 1), int), S, A, 2, 1
        ),
        Arg("f_S", "index", np.array([0, 1, 1]), upper=2),
        Arg("g_S", "index", np.array([0, 2]), upper=S),
    ),
    E(
        "rdabs.plan.flat_state_projection",
        lambda encoder, decoder: plan.flat_state_projection(encoder, decoder, RG0),
        ENC,
        DEC,
    ),
    E(
        "rdabs.plan.backup",
        lambda P, R, gamma, V: plan.backup(P, R, gamma, V, row_groups=RG0),
        *MDP_ARGS,
        Arg("V", "finite"),
    ),
    E(
        "rdabs.plan.bellman_optimality",
        lambda P, R, gamma, V: plan.bellman_optimality(P, R, gamma, V, row_groups=RG0),
        *MDP_ARGS,
        Arg("V", "finite"),
    ),
    E(
        "rdabs.plan.concrete_update",
        lambda P, R, gamma, Q: plan.concrete_update(P, R, gamma, Q, row_groups=RG0),
        *MDP_ARGS,
        Arg("Q", "finite"),
    ),
    E(
        "rdabs.plan.abstract_update",
        lambda P, R, gamma, encoder, decoder, Qbar: plan.abstract_update(
            P, R, gamma, encoder, decoder, Qbar, row_groups=RG0
        ),
        *MDP_ARGS,
        ENC,
        DEC,
        Arg("Qbar", "finite"),
    ),
    E("rdabs.plan.ground", lambda encoder, Qbar: plan.ground(encoder, Qbar), ENC, Arg("Qbar", "finite")),
    E("rdabs.plan.lift", lambda decoder, Q: plan.lift(decoder, Q), DEC, Arg("Q", "finite")),
    E(
        "rdabs.plan.lift",
        lambda eta, Q: plan.lift(eta, Q),
        Arg("eta", "stochastic", ENC0.T / ENC0.T.sum(1, keepdims=True), mention="decoder"),
        Arg("Q", "finite"),
    ),
    E("rdabs.plan.lift_value", plan.lift_value, Arg("V", "finite"), Arg("eta_S", "stochastic")),
    E("rdabs.plan.ground_value", plan.ground_value, Arg("Vbar", "finite"), Arg("nu_S", "stochastic")),
    E(
        "rdabs.plan.deformed_operator",
        lambda P, R, gamma, nu_S, eta_S, Vbar: plan.deformed_operator(P, R, gamma, nu_S, eta_S, Vbar, row_groups=RG0),
        *MDP_ARGS,
        Arg("nu_S", "stochastic"),
        Arg("eta_S", "stochastic"),
        Arg("Vbar", "finite"),
    ),
    E(
        "rdabs.plan.fixed_sweeps",
        plan.fixed_sweeps,
        Arg("budget", "pos"),
        Arg("n_pairs", "count", 6),
        Arg("n_codes", "count", 3),
    ),
    E(
        "rdabs.plan.max_adaptive_sweeps",
        lambda budget, n_pairs: plan.max_adaptive_sweeps(budget, n_pairs, [3, 4]),
        Arg("budget", "pos"),
        Arg("n_pairs", "count", 6),
    ),
    # ---- rdabs.analysis
    E(
        "rdabs.analysis.baselines.state_bisimulation",
        lambda P, R: bl.state_bisimulation(P, R, **LAY),
        Arg("P", "stochastic"),
        Arg("R", "finite"),
    ),
    E(
        "rdabs.analysis.baselines.state_bisimulation_result",
        lambda P, R: bl.state_bisimulation_result(P, R, **LAY),
        Arg("P", "stochastic"),
        Arg("R", "finite"),
    ),
    E(
        "rdabs.analysis.baselines.is_bisimulation",
        lambda P, R, atol: bl.is_bisimulation(P, R, np.array([0, 1, 2]), **LAY, atol=atol),
        Arg("P", "stochastic"),
        Arg("R", "finite"),
        Arg("atol", "nonneg_s", 1e-9),
    ),
    E(
        "rdabs.analysis.baselines.refine_once",
        lambda P: bl.refine_once(P, np.array([0, 0, 1]), **LAY),  # labels: any integers (a partition)
        Arg("P", "stochastic"),
    ),
    E(
        "rdabs.analysis.baselines.homomorphism_components",
        bl.homomorphism_components,
        Arg("D", "finite"),
        Arg("rel_tol", "nonneg_s", 1e-8),
    ),
    E(
        "rdabs.analysis.baselines.homomorphism_threshold",
        bl.homomorphism_threshold,
        Arg("D", "finite"),
        Arg("rel_tol", "nonneg_s", 1e-8),
    ),
    E(
        "rdabs.analysis.baselines.state_bisimulation_rate",
        bl.state_bisimulation_rate,
        Arg("labels_or_count", "count", 2, mention="blocks"),
        Arg("n_states", "count", 3),
    ),
    E(
        "rdabs.analysis.baselines.homomorphism_rate",
        bl.homomorphism_rate,
        Arg("labels_or_count", "count", 4, mention="components"),
        Arg("n_pairs", "count", 6),
    ),
    E(
        "rdabs.analysis.rates.projected_rates",
        lambda sb, ab, raw: rates.projected_rates(
            {"state_bits_projected": sb, "action_bits_projected": ab, "rate_bits": raw}, S, A
        ),
        Arg("sb", "nonneg_s", 0.7, mention="state_bits_projected"),
        Arg("ab", "nonneg_s", 0.4, mention="action_bits_projected"),
        Arg("raw", "nonneg_s", 1.3, mention="rate_bits"),
    ),
    E(
        "rdabs.analysis.factor_probes.state_factor_information",
        lambda p: fp.state_factor_information(p, np.array([0, 1, 1, 2])),
        Arg("p", "total1", JOINT0),
    ),
    E(
        "rdabs.analysis.factor_probes.action_factor_information",
        lambda p: fp.action_factor_information(p, np.arange(12) % 3),
        Arg("p", "total1", JOINT0),
    ),
    E(
        "rdabs.analysis.factor_probes.probe_abstraction",
        lambda p: fp.probe_abstraction(p, 2),
        Arg("p", "total1", JOINT0),
        # the relevance of a constant factor is NaN (documented); the bits must be finite
        ok=lambda df: _finite(df["bits"].to_numpy()),
    ),
    E(
        "rdabs.analysis.selection.first_optimal_checkpoint",
        lambda optimal_return, tol: sel.first_optimal_checkpoint(TRACE0, optimal_return, tol),
        Arg("optimal_return", "real", 0.95),
        Arg("tol", "nonneg_s", 1e-9),
    ),
    E(
        "rdabs.analysis.selection.near_optimal_checkpoint",
        lambda reference_return, fraction: sel.near_optimal_checkpoint(TRACE0, reference_return, fraction),
        Arg("reference_return", "real", 1.0),
        Arg("fraction", "fraction", 0.99),
    ),
    E(
        "rdabs.analysis.selection.first_reaching",
        lambda threshold: sel.first_reaching(TRACE0, threshold),
        Arg("threshold", "real", 0.5),
    ),
    E(
        "rdabs.analysis.selection.nearest_fixed_beta",
        lambda beta, ladder, atol: sel.nearest_fixed_beta(beta, ladder, atol=atol),
        Arg("beta", "real", 1.2),
        Arg("ladder", "finite", np.array([0.0, 1.0, 2.0])),
        Arg("atol", "nonneg_s", 1e-9),
    ),
    E(
        "rdabs.analysis.selection.rd_row_for_beta",
        lambda beta, atol: sel.rd_row_for_beta(RD0, beta, atol=atol),
        Arg("beta", "nonneg_s", 1.0),
        Arg("atol", "nonneg_s", 1e-9),
    ),
]

#: Public callables of the covered modules that take no numeric input a corruption could break, or
#: whose numeric inputs are the arguments of functions in the table, with the reason.
EXEMPT = {
    "rdabs.metric.label_set_ids": "layout helper on the integer layout arrays (checked where they are used)",
    "rdabs.metric.MetricResult": "result container",
    "rdabs.rd.FlatFit": "result container",
    "rdabs.rd.StructuredFit": "result container",
    "rdabs.rd.WeightedFit": "result container (lift_weighted_fit, in the table, reads it)",
    "rdabs.rd.check_choice_class": "is itself a check",
    "rdabs.rd.representative_pairs": "the lowest member of each class of an integer map (callers check it with check_choice_class)",
    "rdabs.plan.Rung": "container; its fields are checked where a rung is used (fixed_trace, adaptive_trace)",
    "rdabs.plan.Trace": "result container",
    "rdabs.plan.SoftAbstractMDP": "result container",
    "rdabs.plan.CertificateInputs": "container; checked by every function that takes it (base_trace, certificate)",
    "rdabs.plan.trace_to_dataframe": "re-arranges columns, no arithmetic",
    "rdabs.analysis.baselines.canonical_labels": "relabels integer labels, no arithmetic",
    "rdabs.analysis.baselines.n_blocks": "counts distinct labels",
    "rdabs.analysis.baselines.BisimulationResult": "result container",
    "rdabs.analysis.rates.positive_int": "is itself a check",
    "rdabs.analysis.selection.require_columns": "is itself a check",
    "rdabs.analysis.selection.ordered_checkpoints": "sorts rows; the numbers it sorts are checked by the selection rules",
    "rdabs.analysis.selection.final_checkpoint": "picks a row; see ordered_checkpoints",
    "rdabs.analysis.selection.reference_return": "reads a value; near_optimal_checkpoint checks it",
    "rdabs.analysis.selection.nearest_final_beta_rule": "composes nearest_fixed_beta and rd_row_for_beta (in the table)",
    "rdabs.analysis.factor_probes.Factor": "container",
    "rdabs.analysis.factor_probes.state_index": "bit strings to an index (checked)",
    "rdabs.analysis.factor_probes.state_string": "index to a bit string (checked)",
    "rdabs.analysis.factor_probes.machine_bits": "integer tables of N",
    "rdabs.analysis.factor_probes.cyclic_run_lengths": "integer run lengths of a 0/1 configuration",
    "rdabs.analysis.factor_probes.state_factor_values": "integer tables of N",
    "rdabs.analysis.factor_probes.action_factor_values": "integer tables of N",
    "rdabs.analysis.factor_probes.sysadmin_factors": "integer tables of N",
    "rdabs.analysis.factor_probes.factor_information": "dispatches to state/action_factor_information (in the table)",
    "rdabs.analysis.factor_probes.factor_table": "DataFrame aggregation of probe_abstraction rows",
    "rdabs.analysis.factor_probes.table2_summary": "DataFrame aggregation",
    "rdabs.analysis.factor_probes.compare_table2_with_paper": "DataFrame formatting",
    "rdabs.analysis.factor_probes.table2_markdown": "text formatting",
    "rdabs.analysis.scaling.sysadmin_scaling_row": "assembles a row from the selection and rates functions (in the table); max_d checked",
    "rdabs.analysis.scaling.sysadmin_scaling_table": "DataFrame assembly",
    "rdabs.analysis.scaling.rd_frontier_rows": "DataFrame assembly from projected_rates (in the table)",
    "rdabs.analysis.table1.table1_row": "assembles a row from the selection and rates functions (in the table)",
    "rdabs.analysis.table1.table1_frame": "DataFrame assembly",
    "rdabs.analysis.table1.table1_paper_layout": "text formatting",
    "rdabs.analysis.table1.compare_table1_with_paper": "DataFrame formatting",
}

#: Modules whose public callables the table must cover, with how their public names are listed.
COVERED_MODULES = {"rdabs.metric": metric, "rdabs.rd": rd, "rdabs.plan": plan}
COVERED_ANALYSIS = {
    "rdabs.analysis.baselines": bl,
    "rdabs.analysis.rates": rates,
    "rdabs.analysis.selection": sel,
    "rdabs.analysis.factor_probes": fp,
    "rdabs.analysis.scaling": scaling,
    "rdabs.analysis.table1": t1,
}


def _public_callables() -> set[str]:
    out = set()
    for prefix, mod in {**COVERED_MODULES, **COVERED_ANALYSIS}.items():
        names = getattr(mod, "__all__", None)
        if names is None:
            names = [
                n
                for n, v in vars(mod).items()
                if not n.startswith("_") and getattr(v, "__module__", None) == mod.__name__
            ]
        for n in names:
            v = getattr(mod, n)
            if callable(v) and (inspect.isfunction(v) or inspect.isclass(v)):
                out.add(f"{prefix}.{n}")
    return out


def test_table_covers_the_public_numeric_api():
    public = _public_callables()
    listed = {e.public for e in TABLE}
    missing = sorted(public - listed - set(EXEMPT))
    assert not missing, f"public functions neither in TABLE nor in EXEMPT (add a row with their checks): {missing}"
    stale = sorted((listed | set(EXEMPT)) - public)
    assert not stale, f"TABLE / EXEMPT name functions that are not public (any more): {stale}"
    assert not (listed & set(EXEMPT)), listed & set(EXEMPT)


def test_every_valid_call_gives_a_finite_result():
    for e in TABLE:
        out = e.call(**{a.name: a.valid() for a in e.args})
        assert e.ok(out), e.public


# ------------------------------------------------------------------------------------------------
# corruptions

ARRAY_CONTRACTS = {"finite", "nonneg", "stochastic", "total1"}
SCALAR_CONTRACTS = {"real", "nonneg_s", "pos", "unit", "unit_closed", "unit_open", "fraction", "beta"}
CORRUPTIONS = {
    **{c: ("nan", "inf", "-inf", "negative", "scale") for c in ARRAY_CONTRACTS},
    **{c: ("nan", "inf", "-inf", "negative") for c in SCALAR_CONTRACTS},
    "index": ("below", "above"),
    "count": ("zero", "negative", "fraction", "nan"),
}
#: (contract, corruption) pairs that leave the argument valid: the call must succeed with a finite,
#: documented result. Every other pair must raise ValueError.
STILL_VALID = {
    ("finite", "negative"),
    ("finite", "scale"),
    ("nonneg", "scale"),
    ("real", "negative"),
    ("beta", "inf"),
}


def _corrupt(arg: Arg, corruption: str, position: int):
    v = arg.valid()
    if arg.contract == "index":
        a = np.array(v, dtype=np.int64, copy=True)
        a.flat[position % a.size] = -1 if corruption == "below" else arg.upper
        return a
    if arg.contract == "count":
        return {"zero": 0, "negative": -3, "fraction": 2.5, "nan": float("nan")}[corruption]
    if arg.contract in SCALAR_CONTRACTS:
        x = float(v)
        return {"nan": math.nan, "inf": math.inf, "-inf": -math.inf, "negative": -(abs(x) + 1.0)}[corruption]
    a = np.array(v, dtype=np.float64, copy=True)
    if corruption == "scale":
        return a * 2.0
    k = np.unravel_index(position % a.size, a.shape)
    a[k] = {"nan": math.nan, "inf": math.inf, "-inf": -math.inf, "negative": -(abs(a[k]) + 0.5)}[corruption]
    return a


def _check(entry: Entry, arg: Arg, corruption: str, position: int):
    kwargs = {a.name: a.valid() for a in entry.args}
    kwargs[arg.name] = _corrupt(arg, corruption, position)
    where = f"{entry.public}({arg.name}: {arg.contract}, {corruption} at {position})"
    if (arg.contract, corruption) in STILL_VALID:
        out = entry.call(**kwargs)
        assert entry.ok(out), f"{where}: not a finite result: {out!r}"
    else:
        with pytest.raises(ValueError) as err:
            out = entry.call(**kwargs)
            pytest.fail(f"{where}: no ValueError, returned {out!r}")
        mention = arg.mention or arg.name
        assert mention in str(err.value), f"{where}: the message does not name {mention!r}: {err.value}"


IDS = [f"{e.public.rsplit('.', 1)[1]}-{i}" for i, e in enumerate(TABLE)]


@pytest.mark.parametrize("entry", TABLE, ids=IDS)
def test_every_corruption_of_every_argument(entry):
    """Each corruption of each argument, at the first entry of an array."""
    for arg in entry.args:
        for corruption in CORRUPTIONS[arg.contract]:
            _check(entry, arg, corruption, 0)


@pytest.mark.parametrize("entry", TABLE, ids=IDS)
@settings(max_examples=25, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_corruptions_at_random_positions(entry, data):
    arg = data.draw(st.sampled_from(entry.args), label="argument")
    corruption = data.draw(st.sampled_from(CORRUPTIONS[arg.contract]), label="corruption")
    position = data.draw(st.integers(0, 10_000), label="position")
    _check(entry, arg, corruption, position)


# ------------------------------------------------------------------------------------------------
# extreme finite inputs

EXTREME_SCALAR = 1e308  # near the largest float: products and sums of it overflow
EXTREME_SCALE = 1e300  # an array scaled by it stays finite, its squares and products do not


def _extreme(arg: Arg):
    if arg.contract in ("real", "nonneg_s", "pos", "beta"):
        return EXTREME_SCALAR
    if arg.contract in ("finite", "nonneg"):
        return np.asarray(arg.valid(), dtype=np.float64) * EXTREME_SCALE
    return None


@pytest.mark.parametrize("entry", TABLE, ids=IDS)
def test_extreme_finite_inputs_give_a_named_error_or_a_finite_result(entry):
    """Each scalar argument at 1e308 and each real array scaled by 1e300, all finite: either a
    ``ValueError`` naming the argument or a finite, documented result (never NaN from an overflow, a
    hang or an unbounded loop: ``fit_structured(beta=1e308)`` was an all-NaN fit, ``auto_ladder(1e308)``
    held inf, a trace of budget 1e308 never ended)."""
    import warnings

    for arg in entry.args:
        value = _extreme(arg)
        if value is None:
            continue
        kwargs = {a.name: a.valid() for a in entry.args}
        kwargs[arg.name] = value
        where = f"{entry.public}({arg.name}={'1e308' if np.ndim(value) == 0 else 'x 1e300'})"
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            try:
                out = entry.call(**kwargs)
            except ValueError as e:
                mention = arg.mention or arg.name
                assert mention in str(e), f"{where}: the message does not name {mention!r}: {e}"
                continue
        assert entry.ok(out), f"{where}: not a finite result: {out!r}"


def test_the_extreme_cases_named_in_the_checks():
    """The cases that returned garbage before they were checked."""
    nan = np.full((3, 3), np.nan)
    for call, mention in (
        (lambda: metric.is_pseudometric(nan), "rho"),  # was True: every comparison with NaN is false
        (lambda: metric.bottleneck_assignment(nan), "B"),  # was 1e-323
        (lambda: metric.dedupe_distributions(np.where(P0 > 0.3, np.nan, P0)), "P"),  # passed NaN through
        (lambda: rd.auto_ladder(2.0, 10**12), "points"),  # took 1.1 GB in 25 s
        (lambda: rd.fit_structured(D0 * 2, S, A, 1e308, 0.5, n_abstract_states=2, n_abstract_actions=2), "beta"),
    ):
        with pytest.raises(ValueError, match=mention):
            call()
    ladder = rd.auto_ladder(1e308, 5)  # held inf (k * beta_max overflowed)
    assert ladder == [0.0, 2.5e307, 5e307, 7.5e307, 1e308]
    # a distortion below 1.79 keeps beta * d finite at beta = 1e308 (it was an all-NaN fit): a finite
    # fit, the hard-assignment limit
    D = D0 / (D0.max() * 1.01)
    fit = rd.fit_structured(D, S, A, 1e308, 0.5, n_abstract_states=2, n_abstract_actions=2, max_iter=5)
    assert np.isfinite(fit.nu_S).all() and np.isfinite(fit.nu_A).all() and np.isfinite(fit.distortion)
    hard = rd.fit_structured(D, S, A, 1e12, 0.5, n_abstract_states=2, n_abstract_actions=2, max_iter=5)
    assert fit.distortion == pytest.approx(hard.distortion, rel=1e-9)
