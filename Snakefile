# Reproduction pipeline for "Adaptive state-action abstractions via rate-distortion".
# Thin: config + schema validation + one rule file per stage + `rule all`. See README.md.
from snakemake.utils import min_version

min_version("9.27")

configfile: "config.yaml"


report: "workflow/report/workflow.rst"


include: "workflow/rules/common.smk"
include: "workflow/rules/mdp.smk"
include: "workflow/rules/quotient.smk"
include: "workflow/rules/metric.smk"
include: "workflow/rules/rd.smk"
include: "workflow/rules/plan.smk"
include: "workflow/rules/baselines.smk"
include: "workflow/rules/tables.smk"
include: "workflow/rules/figures.smk"
include: "workflow/rules/comparison.smk"
include: "workflow/rules/ladder.smk"
include: "workflow/rules/report.smk"
include: "workflow/rules/aliases.smk"
include: "workflow/rules/investigations.smk"  # not in `all`: snakemake investigations


# Light jobs (well under a second of work) run on the submitting host under a cluster executor.
localrules:
    all,
    mdp,
    quotient,
    baselines,
    table1,
    sysadmin_scaling,
    table2,
    certificate_summary,
    figure1,
    figure2,
    comparison,
    domain_report,
    domain_grid_map,
    investigations,


rule all:
    input:
        PLAN.targets(),
        # the fits and plans of domains with an `auto` ladder are known after their ladder checkpoint
        (lambda w: PLAN.after_ladder_targets()) if AUTO_DOMAINS else [],
    default_target: True
