"""The ``metric`` stage: fixed-point pair metric ``d`` (n x n), state metric ``rho`` (S x S) and the
Hausdorff state distance ``D_H`` used by the Theorem 1 certificate.

It reads the MDP and its quotient (the ``quotient`` stage). When the quotient is trivial (every class
one state) the metric is computed on the MDP and stored exactly as without a quotient. Otherwise it
is computed on the quotient model and stored there: ``d`` ``(n_q, n_q)``, ``rho``, ``rho_ground``,
``state_hausdorff`` ``(S_q, S_q)``, with the maps ``choice_class`` ``(n,)`` and ``state_class``
``(S,)`` and the attribute ``on_quotient``; :func:`rdabs.store.read_metric` lifts it to the original
pairs, exactly (docs/method.md#quotient-stage, docs/method.md#quotient-lifting). The structured Four
Rooms formulas (``wasserstein`` ``four_rooms_*``) read the grid's uniform reset, which a quotient does
not keep: with them the metric is always computed on the MDP.
"""

from __future__ import annotations

import numpy as np

from rdabs.metric import compute_metric, hausdorff_state_distance
from rdabs.provenance import source_hash
from rdabs.sizing import transport_counts
from rdabs.stages.common import deterministic, guard_mdp, guard_quotient, warn_degenerate
from rdabs.store import load_mdp, load_quotient, write_artifact

FULL_MODEL_WASSERSTEIN = ("four_rooms_exact", "four_rooms_published")
"""``wasserstein`` modes computed on the MDP even when its quotient is non-trivial: their formulas
need every next-state law to be a uniform reset over the model's states plus atoms, and a quotient's
laws put the reset's mass on classes of different sizes (docs/method.md#quotient-stage)."""


def metric_model(mdp, quotient, quotient_attrs, wasserstein: str, *, log=None):
    """``(P, R, row_groups, choice_action, q)``: the model the metric is computed on, the quotient
    model (``q`` the :class:`rdabs.quotient.Quotient`) when it is non-trivial and ``wasserstein``
    allows it, else the MDP (``q`` None); docs/method.md#quotient-stage."""
    if quotient_attrs["trivial"]:
        return mdp.P, mdp.R, mdp.row_groups, mdp.choice_action, None
    if wasserstein in FULL_MODEL_WASSERSTEIN:
        if log is not None:
            log(
                f"quotient has {quotient.n_states} classes, but wasserstein={wasserstein!r} needs the model: metric on the model"
            )
        return mdp.P, mdp.R, mdp.row_groups, mdp.choice_action, None
    q = quotient
    if log is not None:
        log(
            f"metric on the quotient: {q.n_states} classes of {mdp.n_states} states, {q.n_choices} of {mdp.n_choices} choices"
        )
    return q.P, q.R, q.row_groups, q.choice_action, q


def run(inputs, outputs, params, *, variant, domain, log, results_root, artifact_id=None, recipe="", threads: int = 1):
    """``inputs``: ``mdp`` and ``quotient`` (the workflow always passes both; without ``quotient`` the
    metric is computed on the MDP, as for a trivial quotient). ``threads``: threads for the exact-OT
    pair solves (the job's, from Snakemake; not a parameter: the artifact is byte-identical for any
    thread count)."""
    mdp = load_mdp(inputs["mdp"])
    quotient, q_attrs = load_quotient(inputs["quotient"]) if "quotient" in inputs else (None, {"trivial": True})
    log(
        f"{domain}: |S|={mdp.n_states} |A|={mdp.n_actions} n={mdp.n_choices} choices, {mdp.n_transitions} "
        f"transitions; metric {params}; threads {threads}"
    )
    P, R, rg, ca, q = metric_model(mdp, quotient, q_attrs, params["wasserstein"], log=log)
    # the transport problems counted exactly on the model the metric is computed on: laws, their
    # supports, the orbit pairs of the verified symmetry
    laws = transport_counts(P, R, rg, ca, params["wasserstein"]) or 0
    counts = {"metric_iterations": int(params["max_iter"])}
    if q is None:
        guard_mdp(domain, mdp, stage="metric", ot_laws=laws, counts=counts, log=log)
    else:
        guard_quotient(domain, q, stage="metric", ot_laws=laws, counts=counts, log=log)
    res = compute_metric(
        P,
        R,
        mdp.gamma,
        row_groups=rg,
        choice_action=ca,
        ground_cost=params["ground_cost"],
        wasserstein=params["wasserstein"],
        iteration=params["iteration"],
        tol=params["tol"],
        max_iter=params["max_iter"],
        certify=params["certify"],
        threads=threads,
        log=log,
    )
    log(
        f"iterations {res.iterations}, final change {res.final_change:.3e}, converged {res.converged}, "
        f"max d {res.max_d:.6g}"
    )
    warn_degenerate(domain, mdp.R, max_d=res.max_d, log=log)
    D_H = hausdorff_state_distance(res.d, rg)
    datasets = {
        "d": res.d,
        "rho": res.rho,
        "rho_ground": res.rho_ground,
        "state_hausdorff": D_H,
        "changes": np.asarray(res.changes, float),
    }
    attrs = {
        "ground_cost": params["ground_cost"],
        "wasserstein": params["wasserstein"],
        "iterations": int(res.iterations),
        "final_change": float(res.final_change),
        "converged": bool(res.converged),
        "max_d": float(res.max_d),
        "info_json": deterministic(res.info or {}, log),
    }
    if q is not None:  # stored at quotient level with the maps (rdabs.store.read_metric lifts it)
        datasets.update(choice_class=q.choice_class, state_class=q.state_class)
        attrs.update(on_quotient=True, n_quotient_states=q.n_states, n_quotient_choices=q.n_choices)
    return write_artifact(
        outputs["h5"],
        stage="metric",
        variant=variant,
        domain=domain,
        params=params,
        datasets=datasets,
        attrs=attrs,
        inputs=inputs,
        source_hash=source_hash("metric", params),
        results_root=results_root,
        artifact_id=artifact_id,
        recipe=recipe,
    )
