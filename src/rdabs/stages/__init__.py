"""Stage runners: read input artifacts, call the science functions, write the output artifact.

Each one-artifact stage module has ``run(inputs, outputs, params, *, variant, domain, log,
results_root)``; the table, figure and comparison modules have one such function per output. The
Snakemake scripts in ``workflow/scripts/`` import their runner function by name and hand it to
:func:`run_from_snakemake`; ``python -m rdabs verify`` calls a stage's ``run`` from an artifact's
recorded provenance. The stages themselves are listed once, in :mod:`rdabs.stages.registry`.
"""

from __future__ import annotations

import importlib
import inspect

from rdabs.stages.registry import STAGES, stage


def get_stage(name: str):
    """The runner module of stage ``name`` (imported on first use)."""
    return importlib.import_module(stage(name).runner)


def run_from_snakemake(smk, runner) -> None:
    """Entry point of every workflow script: ``run_from_snakemake(snakemake, run)``.

    Calls ``runner(inputs, outputs, params, variant=, domain=, log=, results_root=)`` inside a
    :class:`~rdabs.stages.common.StageLog` on the job's log; the stage named in the log is the
    runner's module (``rdabs.stages.<stage>``) and function. A runner that takes ``threads`` gets the
    job's thread count (``snakemake.threads``); it is not a parameter of the artifact, whose bytes
    must not depend on it."""
    from rdabs.stages.common import StageLog, snakemake_io

    inputs, outputs, params = snakemake_io(smk)
    label = runner.__module__.rpartition(".")[2] + ("" if runner.__name__ == "run" else f".{runner.__name__}")
    extra = {}
    if "threads" in inspect.signature(runner).parameters:
        extra["threads"] = max(1, int(getattr(smk, "threads", 1) or 1))
    with StageLog(smk.log[0] if len(smk.log) else None, stage=label) as log:
        runner(
            inputs,
            outputs,
            params,
            variant=smk.wildcards.get("variant", params.get("variant")),
            domain=smk.wildcards.get("domain", params.get("domain", "")),
            log=log,
            results_root=smk.params.get("root", "results"),
            **extra,
        )


__all__ = ["STAGES", "get_stage", "run_from_snakemake", "stage"]
