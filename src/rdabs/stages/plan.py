"""The ``plan`` stage: base, fixed-beta and adaptive traces (docs/method.md#planning) with exact evaluation of the
greedy concrete policy at every checkpoint and the Theorem 1 certificate (paper Section 4)."""

from __future__ import annotations

import numpy as np

from rdabs.plan import TRACE_COLUMNS, CertificateInputs, Rung, adaptive_trace, base_trace, fixed_trace, value_iteration
from rdabs.provenance import source_hash
from rdabs.rd import merge_duplicate_codes
from rdabs.sizing import ADAPTIVE_RUNGS_HELD, trace_rows_bound
from rdabs.stages.common import deterministic, guard_mdp, stored_metric_size
from rdabs.store import load_mdp, read_artifact, read_metric, write_artifact


def load_rung(path, *, merge_duplicates: bool = False, stored: bool = False) -> Rung:
    """A ladder :class:`~rdabs.plan.Rung` from an ``rd`` artifact (pruned encoder, decoder,
    mu-average error); ``merge_duplicates`` merges codes that share a representative first.

    The artifact is read and checked whole (its content hash over every dataset). ``stored``: the
    rung keeps a :class:`StoredEncoder` in place of the encoder's array, so that it holds no ``(n, K)``
    array until the rung is compiled (an adaptive ladder, docs/pipeline.md#plan-memory)."""
    fit = read_artifact(path, "rd")
    enc, dec = fit["encoder"], fit["decoder"]
    raw_decoder = dec
    if merge_duplicates:
        enc, dec = merge_duplicate_codes(enc, dec)
    if stored:
        enc = StoredEncoder(path, enc.shape, raw_decoder, merge_duplicates)
    return Rung(beta=float(fit.attrs["beta"]), encoder=enc, decoder=dec, error=float(fit.attrs["distortion"]))


class StoredEncoder:
    """The pruned encoder ``nu`` ``(n, K)`` of an ``rd`` artifact, read from its file each time it is
    turned into an array (``numpy.asarray``) and never kept: :class:`rdabs.plan.CompiledRung` reads it
    once, when the adaptive controller first uses the rung, and keeps only the merged pair encoder.

    ``shape``: the shape of the (merged) encoder; ``decoder``: the fit's own decoder ``(K_fit,)``,
    with which the columns are merged when ``merge_duplicates`` (as :func:`load_rung` merged them when
    it checked the artifact). The file is an input of the running job, checked whole by
    :func:`load_rung`; this read checks the shape again."""

    def __init__(self, path, shape, decoder, merge_duplicates: bool):
        self.path = str(path)
        self.shape = tuple(int(v) for v in shape)
        self.decoder = np.asarray(decoder)
        self.merge_duplicates = bool(merge_duplicates)

    def __array__(self, dtype=None, copy=None):
        import h5py

        with h5py.File(self.path, "r") as f:
            enc = f["encoder"][()]
        if self.merge_duplicates:
            enc, _ = merge_duplicate_codes(enc, self.decoder)
        if enc.shape != self.shape:
            raise ValueError(f"{self.path}: encoder has shape {enc.shape}, {self.shape} when the job started")
        return enc if dtype is None else enc.astype(dtype, copy=False)


def fit_codes(path, *, merge_duplicates: bool = False) -> tuple[int, int]:
    """``(K, K_plan)`` of an ``rd`` artifact, read from its shapes and attributes only: the codes ``K``
    of its stored encoder ``(n, K)`` and the codes the plan runs, ``K_plan <= K`` (those with distinct
    representatives when ``merge_duplicates``)."""
    import h5py

    with h5py.File(path, "r") as f:
        K = int(f["encoder"].shape[1])
        distinct = int(f.attrs.get("n_distinct_representatives", K))
    return K, (min(K, distinct) if merge_duplicates else K)


def job_counts(inputs, params, n: int) -> tuple[int, int]:
    """``(codes, trace_rows)`` of a plan job (docs/pipeline.md#plan-memory): the codes of the encoders it
    holds at once (the ``K`` of its fit for a fixed-beta trace; for an adaptive ladder the
    :data:`rdabs.sizing.ADAPTIVE_RUNGS_HELD` largest ``K``, the compiled rung and the one it probes,
    since the rungs' encoders stay in their files until compiled; 0 for the base trace) and the most rows its trace can have
    (:func:`rdabs.sizing.trace_rows_bound` with the fewest codes of its fits; the base trace runs ``B``
    sweeps)."""
    kind, merge = params["kind"], bool(params.get("merge_duplicates", False))
    fits = {"fixed": [inputs.get("fit")], "adaptive": list(inputs.get("fits") or [])}.get(kind, [])
    shapes = [fit_codes(p, merge_duplicates=merge) for p in fits if p is not None]
    fewest = min((k for _, k in shapes), default=n)
    codes = sum(sorted((K for K, _ in shapes), reverse=True)[:ADAPTIVE_RUNGS_HELD])
    return codes, trace_rows_bound(params["budget"], n, fewest)


def run(inputs, outputs, params, *, variant, domain, log, results_root, artifact_id=None, recipe=""):
    mdp = load_mdp(inputs["mdp"])
    rungs = len(inputs["fits"]) if params["kind"] == "adaptive" else 0
    codes, rows = job_counts(inputs, params, mdp.n_choices)
    metric_size = stored_metric_size(inputs["metric"])
    guard_mdp(
        domain,
        mdp,
        stage="plan",
        rungs=rungs,
        codes=codes,
        counts={"trace_rows": rows},
        metric_size=metric_size,
        log=log,
    )
    # a metric stored on the quotient is read by class pairs, never formed at (n, n) (docs/method.md#class-level-readers)
    met = read_metric(inputs["metric"], lazy=True)
    P, R, gamma, rg = mdp.P, mdp.R, mdp.gamma, mdp.row_groups
    V_star, Q_star = value_iteration(
        P, R, gamma, tol=params["value_iteration_tol"], max_iter=params["value_iteration_max_iter"], row_groups=rg
    )
    log(f"{domain}: optimal mean return {V_star.mean():.6f}")
    # Theorem 1's hypothesis is tested on d itself (Bellman compatibility); rho_ground feeds the Lipschitz proxy
    cert = CertificateInputs(D_H=met["state_hausdorff"], rho=met["rho_ground"], d=met["d"])
    kind, budget = params["kind"], params["budget"]
    # greedy tie rule (docs/method.md#greedy-ties); artifacts made before the key existed used the plain argmax
    tie_rtol = float(params.get("tie_rtol", 0.0))
    common = dict(row_groups=rg, V_star=V_star, Q_star=Q_star, certificate_inputs=cert, tie_rtol=tie_rtol, log=log)
    if kind == "base":
        trace = base_trace(P, R, gamma, budget, **common)
    elif kind == "fixed":
        rung = load_rung(inputs["fit"], merge_duplicates=params["merge_duplicates"])
        log(f"fixed beta={rung.beta}: {rung.n_codes} codes, eps={rung.error:.6g}")
        trace = fixed_trace(P, R, gamma, rung, budget, residual=params["residual"], **common)
    elif kind == "adaptive":
        rungs = [load_rung(p, merge_duplicates=params["merge_duplicates"], stored=True) for p in inputs["fits"]]
        betas = [r.beta for r in rungs]
        if betas != sorted(betas) or [float(b) for b in params["betas"]] != betas:
            raise ValueError(f"adaptive ladder mismatch: fits have betas {betas}, params say {params['betas']}")
        log(f"adaptive ladder of {len(rungs)} rungs: codes {[r.n_codes for r in rungs]}")
        trace = adaptive_trace(
            P, R, gamma, rungs, budget, residual=params["residual"], switch_error=params["switch_error"], **common
        )
    else:
        raise ValueError(f"plan: unknown kind {kind!r} (base, fixed, adaptive)")
    cols = {k: np.asarray(v) for k, v in trace.items()}
    missing = [c for c in TRACE_COLUMNS if c not in cols]
    if missing:
        raise ValueError(f"plan: trace lacks columns {missing}")
    attrs = {
        k: v for k, v in deterministic(trace.attrs, log).items() if isinstance(v, (int, float, str, bool, np.generic))
    }
    attrs.update(
        {"optimal_return": float(V_star.mean()), "gamma": float(gamma), "kind": kind, "events_json": list(trace.events)}
    )
    log(
        f"{len(cols['sweep'])} checkpoints; final return {cols['policy_return'][-1]:.6f}; "
        f"bound violated at {int(np.sum(cols.get('bound_holds', np.ones(1)) == 0))} checkpoints"
    )
    return write_artifact(
        outputs["h5"],
        stage="plan",
        variant=variant,
        domain=domain,
        params=params,
        datasets={"trace": cols, "V_star": V_star},
        attrs=attrs,
        inputs=inputs,
        source_hash=source_hash("plan", params),
        results_root=results_root,
        artifact_id=artifact_id,
        recipe=recipe,
    )
