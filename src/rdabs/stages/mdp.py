"""The ``mdp`` stage: build a domain's MDP and write ``results/<variant>/<domain>/mdp.h5``.

The domain's kind (one of the paper's builders or an outside source) comes from the domain registry
(:mod:`rdabs.domains.registry`); a source records how it converted its input in the MDP's ``meta``,
written as the attribute ``meta_json``. The MDP is stored on its enabled choices with ``P`` as
sparse CSR parts (:func:`rdabs.store.mdp_datasets`), so the job's memory grows with the number of
transitions. The size guard (:mod:`rdabs.sizing`) refuses an MDP too large for the memory limit
before anything is written (a PRISM model already before it is converted, from stormpy's counts).
"""

from __future__ import annotations

from pathlib import Path

from rdabs import sizing
from rdabs.domains.registry import build_from_params, kind_of
from rdabs.provenance import source_hash
from rdabs.stages.common import guard_size, warn_degenerate
from rdabs.store import mdp_attrs, mdp_datasets, write_artifact


def guard_source_files(params, domain: str, *, log=None) -> None:
    """Refuse (:class:`rdabs.sizing.SizeError`) before anything reads it a source file whose reading
    would exceed the job's memory limit (:func:`rdabs.sizing.file_problem`; only its size is looked at)."""
    k = kind_of(params)
    if not k.source:
        return
    for f in k.files(params.get("spec") or {}):
        if Path(f).is_file():
            msg = sizing.file_problem(f, k.read_bytes, sizing.limit_mb(), where=f" of domain {domain!r}")
            if msg:
                raise sizing.SizeError(msg)
            if log is not None:
                log(f"source file {f}: {Path(f).stat().st_size} bytes")


def run(inputs, outputs, params, *, variant, domain, log, results_root, artifact_id=None, recipe=""):
    """params (:func:`rdabs.domains.registry.mdp_params`): ``{"kind": "sysadmin", "build": {...builder
    keywords incl. gamma and n...}}`` for the paper's kinds, ``{"kind": "gymnasium", "spec": {...},
    "gamma": 0.95}`` for a source."""
    log(f"building {params['kind']} with {params.get('build', params.get('spec'))}")
    guard_source_files(params, domain, log=log)

    # the stages on the model itself; the later ones are checked by their jobs on the quotient's sizes
    def guard(S, n, m):  # a PRISM model: stormpy's counts; a model file: its header counts; before conversion
        log(f"{params['kind']} source: |S| = {S}, {n} choices, {m} transitions (before conversion)")
        guard_size(domain, S, n, m, stages=sizing.MODEL_STAGES, log=log)

    mdp = build_from_params(params, name=domain, guard=guard)
    log(
        f"|S| = {mdp.n_states}, |A| = {mdp.n_actions} action labels, n = {mdp.n_choices} choices, "
        f"{mdp.n_transitions} transitions"
    )
    guard_size(domain, mdp.n_states, mdp.n_choices, mdp.n_transitions, stages=sizing.MODEL_STAGES, log=log)
    warn_degenerate(domain, mdp.R, log=log)
    return write_artifact(
        outputs["h5"],
        stage="mdp",
        variant=variant,
        domain=domain,
        params=params,
        datasets=mdp_datasets(mdp),
        attrs={**mdp_attrs(mdp), "meta_json": mdp.meta},
        inputs=inputs,
        source_hash=source_hash("mdp", params),
        results_root=results_root,
        artifact_id=artifact_id,
        recipe=recipe,
    )
