# The Theorem 1 certificate summary per variant, and results/comparison.{md,csv,png,pdf}: every
# published number under the `paper` and the `exact` variant, side by side, with the choices behind
# each difference and its measured cause when single-choice ablation variants are in the run, e.g.
#   snakemake --config variants=[paper,exact,ablate_ground_cost,ablate_convergence,ablate_four_rooms_w,ablate_selection,ablate_warm]


def certificate_inputs(w):
    return [p for d in DOMAINS for p in plan_targets_for(w.variant, d)]


def plan_targets_for(v, d):
    return [plan_path(v, d, "base"), plan_path(v, d, "adaptive")] + [plan_path(v, d, "fixed", b) for b in ladder(v, d, "fixed")]


rule certificate_summary:
    input:
        plans=certificate_inputs,
    output:
        csv=report(paths.pattern("certificate_summary"), caption="../report/certificates.rst",
                   category="Tables", subcategory="{variant}"),
    log:
        paths.log_pattern("certificate_summary"),
    benchmark:
        paths.benchmark_pattern("certificate_summary")
    params:
        p={},
        root=RESULTS,
        code=source_hash("tables"),
    threads: 1
    resources:
        mem_mb=mem_mb("tables"),
        runtime=runtime("tables"),
    script:
        "../scripts/certificate_summary.py"


COMPARED = ("paper", "exact")
ABLATION_PREFIX = "ablate_"


def compared_variants():
    """paper, exact, then every other variant of the run (config `variants`): the ablations whose
    single switches attribute each paper-vs-exact difference (rdabs.analysis.comparison)."""
    return list(COMPARED) + [v for v in VARIANTS if v not in COMPARED]


def comparison_inputs(w):
    out = {}
    for v in compared_variants():
        out[f"certificates_{v}"] = paths.path("certificate_summary", variant=v)
        if toy_domains():
            out[f"table1_{v}"] = paths.path("table1", variant=v)
        if sysadmin_domains():
            out[f"scaling_{v}"] = paths.path("sysadmin_scaling", variant=v)
            out[f"table2_{v}"] = paths.path("table2_summary", variant=v)
    return out


# The choices' short names: the first sentence of each option's description in the config schema.
from rdabs.analysis.comparison import choice_names

CHOICE_NAMES = choice_names(load_schema(Path(workflow.basedir) / "workflow" / "schemas" / "config.schema.yaml"))


def comparison_params(w):
    vs = compared_variants()
    return {"variants": vs, "resolved": {v: resolved(v) for v in vs}, "names": CHOICE_NAMES,
            # only for the "not attributed: run with ..." hint when no ablation is in the run
            "defined_ablations": [] if len(vs) > 2 else
            sorted(v for v in config["variant_overrides"] if v.startswith(ABLATION_PREFIX))}


rule comparison:
    input:
        unpack(comparison_inputs),
    output:
        md=report(paths.pattern("comparison"), caption="../report/comparison.rst", category="Comparison"),
        csv=paths.pattern("comparison_csv"),
        png=report(paths.pattern("comparison_png"), caption="../report/comparison_figure.rst", category="Comparison"),
        pdf=paths.pattern("comparison_pdf"),
    log:
        paths.log_pattern("comparison"),
    benchmark:
        paths.benchmark_pattern("comparison")
    params:
        p=comparison_params,
        root=RESULTS,
        code=source_hash("comparison"),
    threads: 1
    resources:
        mem_mb=mem_mb("comparison"),
        runtime=runtime("comparison"),
    script:
        "../scripts/comparison.py"


register_targets(lambda v: [paths.path("certificate_summary", variant=v)])
register_targets(lambda v: [paths.path("comparison")] if all(c in VARIANTS for c in COMPARED) else [])
