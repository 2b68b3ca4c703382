"""The ``mdp`` stage: build a domain's MDP and write ``results/<variant>/<domain>/mdp.h5``."""

from __future__ import annotations

from rdabs.domains import build
from rdabs.provenance import source_hash
from rdabs.store import write_artifact


def run(inputs, outputs, params, *, variant, domain, log, results_root, artifact_id=None, recipe=""):
    """params: ``{"kind": "sysadmin", "build": {...builder kwargs incl. gamma and n...}}``."""
    log(f"building {params['kind']} with {params['build']}")
    mdp = build(params["kind"], **params["build"])
    log(f"|S| = {mdp.n_states}, |A| = {mdp.n_actions}, n = {mdp.n_pairs}")
    return write_artifact(
        outputs["h5"],
        stage="mdp",
        variant=variant,
        domain=domain,
        params=params,
        datasets={
            "P": mdp.P,
            "R": mdp.R,
            "state_labels": list(mdp.state_labels),
            "action_names": list(mdp.action_names),
            "enabled": mdp.enabled,
        },
        attrs={"gamma": float(mdp.gamma), "n_states": mdp.n_states, "n_actions": mdp.n_actions, "meta_json": mdp.meta},
        inputs=inputs,
        source_hash=source_hash("mdp"),
        results_root=results_root,
        artifact_id=artifact_id,
        recipe=recipe,
    )
