"""Stage runners: read input artifacts, call the science functions, write the output artifact.

Each stage module has ``run(inputs, outputs, params, *, variant, domain, log, results_root)``.
The Snakemake scripts in ``workflow/scripts/`` call :func:`run_from_snakemake`; ``python -m rdabs
verify`` calls the same runner from an artifact's recorded provenance.
"""

from __future__ import annotations

import importlib

STAGE_MODULES = {
    "mdp": "rdabs.stages.mdp",
    "metric": "rdabs.stages.metric",
    "rd": "rdabs.stages.rd",
    "plan": "rdabs.stages.plan",
    "baselines": "rdabs.stages.baselines",
}


def get_stage(stage: str):
    if stage not in STAGE_MODULES:
        raise KeyError(f"unknown stage {stage!r}; known: {sorted(STAGE_MODULES)}")
    return importlib.import_module(STAGE_MODULES[stage])


def run_from_snakemake(smk, stage: str, module: str | None = None, function: str = "run"):
    """Entry point of every workflow script: ``run_from_snakemake(snakemake, "metric")``.

    Calls ``<module>.<function>(inputs, outputs, params, variant=, domain=, log=, results_root=)``
    (module defaults to the stage's runner module) inside a :class:`StageLog` on the job's log."""
    from rdabs.stages.common import StageLog, snakemake_io

    inputs, outputs, params = snakemake_io(smk)
    mod = importlib.import_module(module) if module else get_stage(stage)
    with StageLog(smk.log[0] if len(smk.log) else None, stage=stage) as log:
        getattr(mod, function)(
            inputs,
            outputs,
            params,
            variant=smk.wildcards.get("variant", params.get("variant")),
            domain=smk.wildcards.get("domain", params.get("domain", "")),
            log=log,
            results_root=smk.params.get("root", "results"),
        )
