"""Stage runners: read input artifacts, call the science functions, write the output artifact.

Each stage module has ``run(inputs, outputs, params, *, variant, domain, log, results_root)``.
The Snakemake scripts in ``workflow/scripts/`` call :func:`run_from_snakemake`; ``python -m rdabs
verify`` calls the same runner from an artifact's recorded provenance.
"""

from __future__ import annotations

import importlib
import inspect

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
    (module defaults to the stage's runner module) inside a :class:`StageLog` on the job's log. A
    runner that takes ``threads`` gets the job's thread count (``snakemake.threads``); it is not a
    parameter of the artifact, whose bytes must not depend on it."""
    from rdabs.stages.common import StageLog, snakemake_io

    inputs, outputs, params = snakemake_io(smk)
    mod = importlib.import_module(module) if module else get_stage(stage)
    fn = getattr(mod, function)
    extra = {}
    if "threads" in inspect.signature(fn).parameters:
        extra["threads"] = max(1, int(getattr(smk, "threads", 1) or 1))
    with StageLog(smk.log[0] if len(smk.log) else None, stage=stage) as log:
        fn(
            inputs,
            outputs,
            params,
            variant=smk.wildcards.get("variant", params.get("variant")),
            domain=smk.wildcards.get("domain", params.get("domain", "")),
            log=log,
            results_root=smk.params.get("root", "results"),
            **extra,
        )
