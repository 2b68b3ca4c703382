"""The ``rd`` stage: one flat Blahut-Arimoto fit (Algorithm 2 / docs/method.md#flat-ba) at one beta, with the
information diagnostics of docs/method.md#information as attributes."""

from __future__ import annotations

import numpy as np

from rdabs.provenance import source_hash
from rdabs.rd import fit_flat, information_diagnostics, warm_start_init
from rdabs.stages.common import guard_size
from rdabs.store import read_artifact, read_metric, write_artifact

DIAGNOSTIC_ATTRS = (
    "distortion",
    "rate_bits",
    "state_bits_joint",
    "action_bits_joint",
    "state_bits_projected",
    "action_bits_projected",
    "projected_bits",
    "n_active",
    "n_distinct_representatives",
    "state_fraction",
    "action_fraction",
    "total_fraction",
    "raw_fraction",
)


def run(inputs, outputs, params, *, variant, domain, log, results_root, artifact_id=None, recipe=""):
    mdp_art = read_artifact(inputs["mdp"], "mdp")
    S, A = int(mdp_art.attrs["n_states"]), int(mdp_art.attrs["n_actions"])
    n, m = int(mdp_art.attrs["n_choices"]), int(mdp_art.attrs["n_transitions"])
    row_groups = mdp_art["row_groups"]
    guard_size(domain, S, n, m, stage="rd", counts={"fit_iterations": int(params["max_outer"])}, log=log)
    D = read_metric(inputs["metric"])["d"]
    init = None
    if "previous" in inputs:
        prev = read_artifact(inputs["previous"], "rd")
        if "encoder_full" not in prev.datasets:
            raise ValueError(f"{inputs['previous']}: warm start needs the unpruned encoder (store_full_encoder)")
        init = warm_start_init(prev["encoder_full"], prev["decoder_full"], D)
        log(f"warm start from beta={prev.attrs['beta']}")
    beta = float(params["beta"])
    log(f"{domain}: fitting beta={beta} n={D.shape[0]} ({params['family']})")
    fit = fit_flat(
        D,
        beta,
        max_outer=params["max_outer"],
        max_inner=params["max_inner"],
        tol=params["tol"],
        init=init,
        outer_stop=params["outer_stop"],
        objective_eps=params["objective_eps"],
        prune_threshold=params["prune_threshold"],
        q_floor=params["q_floor"],
        tie_rtol=params["tie_rtol"],
        log=log,
    )
    diag = information_diagnostics(fit.encoder, fit.decoder, D, row_groups)
    log(
        f"outer {fit.outer_iterations}, inner {fit.inner_iterations}, converged {fit.converged}, "
        f"active {diag['n_active']}, eps {diag['distortion']:.6g}, I {diag['rate_bits']:.4f} bits, "
        f"projected {diag['state_bits_projected']:.4f} + {diag['action_bits_projected']:.4f} bits"
    )
    datasets = {
        "encoder": fit.encoder,
        "decoder": np.asarray(fit.decoder, np.int64),
        "marginal": fit.marginal,
        "decoder_full": np.asarray(fit.decoder_full, np.int64),
        "objective": np.asarray(fit.objective, float),
    }
    if params.get("store_full_encoder"):
        datasets["encoder_full"] = fit.encoder_full
    attrs = {k: diag[k] for k in DIAGNOSTIC_ATTRS}
    attrs.update(
        {
            "beta": beta,
            "family": params["family"],
            "outer_iterations": int(fit.outer_iterations),
            "inner_iterations": int(fit.inner_iterations),
            "converged": bool(fit.converged),
            "n_states": S,
            "n_actions": A,
            "n_choices": n,
        }
    )
    return write_artifact(
        outputs["h5"],
        stage="rd",
        variant=variant,
        domain=domain,
        params=params,
        datasets=datasets,
        attrs=attrs,
        inputs=inputs,
        source_hash=source_hash("rd", params),
        results_root=results_root,
        artifact_id=artifact_id,
        recipe=recipe,
    )
