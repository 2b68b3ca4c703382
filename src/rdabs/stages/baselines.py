"""The ``baselines`` stage: exact state bisimulation and MDP-homomorphism components (docs/method.md#state-bisimulation, docs/method.md#homomorphism)."""

from __future__ import annotations

from rdabs.analysis.baselines import (
    homomorphism_components,
    homomorphism_rate,
    state_bisimulation,
    state_bisimulation_rate,
)
from rdabs.provenance import source_hash
from rdabs.stages.common import guard_mdp, stored_metric_size
from rdabs.store import load_mdp, read_metric, write_artifact


def run(inputs, outputs, params, *, variant, domain, log, results_root, artifact_id=None, recipe=""):
    mdp = load_mdp(inputs["mdp"])
    guard_mdp(domain, mdp, stage="baselines", metric_size=stored_metric_size(inputs["metric"]), log=log)
    # on a quotient: the components by class pairs, lifted (docs/method.md#class-level-readers)
    D = read_metric(inputs["metric"], lazy=True)["d"]
    labels = state_bisimulation(
        mdp.P,
        mdp.R,
        row_groups=mdp.row_groups,
        choice_action=mdp.choice_action,
        decimals=params["bisimulation_decimals"],
        log=log,
    )
    blocks = int(labels.max()) + 1
    comp, count = homomorphism_components(D, rel_tol=params["homomorphism_rel_tol"])
    log(f"state bisimulation: {blocks}/{mdp.n_states} blocks; homomorphism: {count}/{mdp.n_choices} components")
    return write_artifact(
        outputs["h5"],
        stage="baselines",
        variant=variant,
        domain=domain,
        params=params,
        datasets={"state_partition": labels, "pair_components": comp},
        attrs={
            "state_blocks": blocks,
            "state_bisimulation_rate": state_bisimulation_rate(blocks, mdp.n_states),
            "homomorphism_components": int(count),
            "homomorphism_rate": homomorphism_rate(count, mdp.n_pairs),
            "n_states": mdp.n_states,
            "n_pairs": mdp.n_pairs,
        },
        inputs=inputs,
        source_hash=source_hash("baselines", params),
        results_root=results_root,
        artifact_id=artifact_id,
        recipe=recipe,
    )
