"""Measured job resources of the paper's domains, for the plan's ``runtime`` and ``mem_mb``
(:func:`rdabs.pipeline.resources`), keyed by domain id like the published numbers.

Sized from measured runs (benchmarks/*.tsv, 2-core x86_64): the default config (2026-12-13) and, for
sysadmin_n8, config.n8.yaml (bench/results/n8.json). mem_mb is ~2.5x the largest max_rss seen for that
rule and domain, runtime (minutes) >= 5x the longest wall time of a one-artifact job. SysAdmin beyond
N = 8 is not measured: its metric gets the N = 8 runtime scaled by the ~20x cost growth per added
machine (4x orbit pairs x 5x per transport solve), every other rule generous sizes. The plan takes the
larger of these and the size guard's estimate (:func:`rdabs.sizing.job_mem_mb`) for ``mem_mb``.
"""

from __future__ import annotations

MEASURED = {  # rule: (default mem_mb, default runtime, {domain id: (mem_mb, runtime)})
    "mdp": (500, 2, {}),
    "quotient": (500, 2, {}),
    "metric": (
        1000,
        3,
        {
            "four_rooms": (1000, 5),
            "taxi": (1000, 5),
            "sysadmin_n6": (1000, 5),
            "sysadmin_n7": (2000, 10),
            "sysadmin_n8": (8000, 180),
        },
    ),
    "ladder": (500, 2, {}),
    "rd": (500, 3, {"taxi": (1500, 5), "four_rooms": (1000, 5), "sysadmin_n8": (1000, 3)}),
    "plan_base": (1000, 3, {}),
    "plan_fixed": (1000, 3, {"taxi": (1000, 5)}),
    "plan_adaptive": (1000, 3, {"sysadmin_n7": (2500, 5), "taxi": (1500, 5), "sysadmin_n8": (6000, 5)}),
    "baselines": (1000, 2, {}),
    "tables": (1000, 3, {}),
    "figures": (1000, 3, {}),
    "report": (1000, 3, {}),
    "comparison": (500, 2, {}),
    "alias": (100, 1, {}),
    # the research analyses of workflow/rules/investigations.smk (not in `all`; they refit ladders:
    # measured 1 s to 210 s and well under 1 GB each, sized generously)
    "investigation": (4000, 30, {}),
}

BEYOND_MEASURED = {"sysadmin": (8, {"metric": (32000, 3600)}, (16000, 240))}
"""Sweep kind -> (largest measured size, {rule: (mem_mb, runtime)}, (mem_mb, runtime) of other rules)
for the sizes above the largest measured one."""

__all__ = ["BEYOND_MEASURED", "MEASURED"]
