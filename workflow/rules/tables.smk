# Tables: Table 1 (toy domains), the SysAdmin scaling table + RD frontier rows, Table 2 (factor
# probes), the Theorem 1 certificate summary. Inputs are lists of artifacts; the runners group them by
# their recorded domain/kind. {subset} names the domains covered when they are not the paper's full
# set (docs/pipeline.md#subsets), so a subset run never overwrites tables built from more. The report
# shows each table as the HTML page of its Markdown or CSV file (output `<name>_html`, written by
# rdabs.stages.run_from_snakemake after the runner).


rule table1:
    input:
        mdp=mdp_of(PLAN, "table1"),
        baselines=baselines_of(PLAN, "table1"),
        adaptive=adaptive_plan_of(PLAN, "table1"),
        fits=fits_of(PLAN, "table1"),
    output:
        csv=paths.pattern("table1"),
        md=paths.pattern("table1_md"),
        md_html=report(paths.pattern("table1_html"), caption="../report/table1.rst", category="Tables",
                       subcategory="{variant}"),
    log:
        paths.log_pattern("table1"),
    benchmark:
        paths.benchmark_pattern("table1")
    params:
        **job_params(PLAN, "table1"),
    threads: 1
    resources:
        **job_resources(PLAN, "table1"),
    script:
        "../scripts/table1.py"


rule sysadmin_scaling:
    input:
        mdp=mdp_of(PLAN, "sysadmin_scaling"),
        metric=metric_of(PLAN, "sysadmin_scaling"),
        base=base_plan_of(PLAN, "sysadmin_scaling"),
        adaptive=adaptive_plan_of(PLAN, "sysadmin_scaling"),
        fits=fits_of(PLAN, "sysadmin_scaling"),
    output:
        csv=paths.pattern("sysadmin_scaling"),
        md=paths.pattern("sysadmin_scaling_md"),
        md_html=report(paths.pattern("sysadmin_scaling_html"), caption="../report/sysadmin_scaling.rst",
                       category="Tables", subcategory="{variant}"),
        frontier=paths.pattern("sysadmin_frontier"),
    log:
        paths.log_pattern("sysadmin_scaling"),
    benchmark:
        paths.benchmark_pattern("sysadmin_scaling")
    params:
        **job_params(PLAN, "sysadmin_scaling"),
    threads: 1
    resources:
        **job_resources(PLAN, "sysadmin_scaling"),
    script:
        "../scripts/sysadmin_scaling.py"


rule table2:
    input:
        mdp=mdp_of(PLAN, "table2"),
        metric=metric_of(PLAN, "table2"),
        base=base_plan_of(PLAN, "table2"),
        adaptive=adaptive_plan_of(PLAN, "table2"),
        fits=fits_of(PLAN, "table2"),
    output:
        csv=paths.pattern("table2"),
        summary=paths.pattern("table2_summary"),
        md=paths.pattern("table2_md"),
        md_html=report(paths.pattern("table2_html"), caption="../report/table2.rst", category="Tables",
                       subcategory="{variant}"),
    log:
        paths.log_pattern("table2_md"),
    benchmark:
        paths.benchmark_pattern("table2_md")
    params:
        **job_params(PLAN, "table2"),
    threads: 1
    resources:
        **job_resources(PLAN, "table2"),
    script:
        "../scripts/table2.py"


rule certificate_summary:
    input:
        plans=plans_of(PLAN, "certificate_summary"),
    output:
        csv=paths.pattern("certificate_summary"),
        csv_html=report(paths.pattern("certificate_summary_html"), caption="../report/certificates.rst",
                        category="Tables", subcategory="{variant}"),
    log:
        paths.log_pattern("certificate_summary"),
    benchmark:
        paths.benchmark_pattern("certificate_summary")
    params:
        **job_params(PLAN, "certificate_summary"),
    threads: 1
    resources:
        **job_resources(PLAN, "certificate_summary"),
    script:
        "../scripts/certificate_summary.py"
