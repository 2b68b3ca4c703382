"""The ``quotient`` stage: the exact quotient of a domain's MDP by its coarsest state bisimulation,
written as ``results/<variant>/<domain>/quotient.h5`` (docs/method.md#quotient-stage).

The artifact holds the maps between model and quotient (``state_class`` ``(S,)``, ``choice_class``
``(n,)``, the representatives, ``class_sizes``, ``choice_weights`` ``(n_q,)``) and the quotient
model on the choice layout (``row_groups``, ``choice_action``, ``P`` as CSR parts, ``R``; ``gamma``
is the model's), :func:`rdabs.store.quotient_datasets`; attributes: its sizes and the original
ones, the measured defects, the tolerance ``atol``, ``enabled`` and ``trivial`` (``S_q == S``: every
class one state, and every later stage computes on the model exactly as without the quotient).
With ``enabled: false`` the partition is the identity (every state its own class).
"""

from __future__ import annotations

import time

import numpy as np

from rdabs.provenance import source_hash
from rdabs.quotient import quotient, quotient_model
from rdabs.stages.common import guard_mdp
from rdabs.store import load_mdp, quotient_datasets, write_artifact


def quotient_of_mdp(mdp, *, enabled: bool, atol: float, log=None):
    """The :class:`rdabs.quotient.Quotient` of :class:`rdabs.model.MDP` ``mdp``: by its coarsest state
    bisimulation with tolerance ``atol`` (:func:`rdabs.quotient.quotient`, no initial partition) when
    ``enabled``, else by the identity partition (docs/method.md#quotient-stage)."""
    if enabled:
        return quotient(mdp.row_groups, mdp.choice_action, mdp.P, mdp.R, atol=atol, log=log)
    ident = np.arange(mdp.n_states, dtype=np.int64)
    return quotient_model(mdp.row_groups, mdp.choice_action, mdp.P, mdp.R, ident)


def run(inputs, outputs, params, *, variant, domain, log, results_root, artifact_id=None, recipe=""):
    """params (:func:`rdabs.pipeline.artifacts.quotient_params`): ``{"enabled": bool, "atol": float}``."""
    mdp = load_mdp(inputs["mdp"])
    guard_mdp(domain, mdp, stage="quotient", log=log)
    log(f"{domain}: |S|={mdp.n_states} n={mdp.n_choices} choices, {mdp.n_transitions} transitions; quotient {params}")
    t0 = time.perf_counter()
    q = quotient_of_mdp(mdp, enabled=bool(params["enabled"]), atol=float(params["atol"]), log=log)
    trivial = q.n_states == mdp.n_states
    log(
        f"quotient: {mdp.n_states} -> {q.n_states} states, {mdp.n_choices} -> {q.n_choices} choices, "
        f"{mdp.n_transitions} -> {q.P.nnz} transitions ({'trivial' if trivial else 'non-trivial'}); defects "
        f"reward {q.defect_reward:.3g}, mass {q.defect_mass:.3g}; {time.perf_counter() - t0:.2f} s"
    )
    return write_artifact(
        outputs["h5"],
        stage="quotient",
        variant=variant,
        domain=domain,
        params=params,
        datasets=quotient_datasets(q),
        attrs={
            "gamma": float(mdp.gamma),
            "n_states": q.n_states,
            "n_choices": q.n_choices,
            "n_transitions": int(q.P.nnz),
            "n_original_states": q.n_original_states,
            "n_original_choices": q.n_original_choices,
            "defect_reward": float(q.defect_reward),
            "defect_mass": float(q.defect_mass),
            "atol": float(params["atol"]),
            "enabled": bool(params["enabled"]),
            "trivial": bool(trivial),
        },
        inputs=inputs,
        source_hash=source_hash("quotient", params),
        results_root=results_root,
        artifact_id=artifact_id,
        recipe=recipe,
    )
