"""The ``metric`` stage: fixed-point pair metric ``d`` (n x n), state metric ``rho`` (S x S) and the
Hausdorff state distance ``D_H`` used by the Theorem 1 certificate."""

from __future__ import annotations

import numpy as np

from rdabs.metric import compute_metric, hausdorff_state_distance
from rdabs.provenance import source_hash
from rdabs.sizing import transport_counts
from rdabs.stages.common import deterministic, guard_mdp, warn_degenerate
from rdabs.store import load_mdp, write_artifact


def run(inputs, outputs, params, *, variant, domain, log, results_root, artifact_id=None, recipe="", threads: int = 1):
    """``threads``: threads for the exact-OT pair solves (the job's, from Snakemake; not a parameter:
    the artifact is byte-identical for any thread count)."""
    mdp = load_mdp(inputs["mdp"])
    log(
        f"{domain}: |S|={mdp.n_states} |A|={mdp.n_actions} n={mdp.n_choices} choices, {mdp.n_transitions} "
        f"transitions; metric {params}; threads {threads}"
    )
    # the transport problems counted exactly: laws, their supports, the orbit pairs of the verified symmetry
    laws = transport_counts(mdp.P, mdp.R, mdp.row_groups, mdp.choice_action, params["wasserstein"]) or 0
    guard_mdp(domain, mdp, stage="metric", ot_laws=laws, counts={"metric_iterations": int(params["max_iter"])}, log=log)
    res = compute_metric(
        mdp.P,
        mdp.R,
        mdp.gamma,
        row_groups=mdp.row_groups,
        choice_action=mdp.choice_action,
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
    D_H = hausdorff_state_distance(res.d, mdp.row_groups)
    return write_artifact(
        outputs["h5"],
        stage="metric",
        variant=variant,
        domain=domain,
        params=params,
        datasets={
            "d": res.d,
            "rho": res.rho,
            "rho_ground": res.rho_ground,
            "state_hausdorff": D_H,
            "changes": np.asarray(res.changes, float),
        },
        attrs={
            "ground_cost": params["ground_cost"],
            "wasserstein": params["wasserstein"],
            "iterations": int(res.iterations),
            "final_change": float(res.final_change),
            "converged": bool(res.converged),
            "max_d": float(res.max_d),
            "info_json": deterministic(res.info or {}, log),
        },
        inputs=inputs,
        source_hash=source_hash("metric", params),
        results_root=results_root,
        artifact_id=artifact_id,
        recipe=recipe,
    )
