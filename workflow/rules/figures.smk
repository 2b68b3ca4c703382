# Figures 1 (toy domains) and 2 (SysAdmin scaling), PDF and PNG; {subset} as for the tables.


rule figure1:
    input:
        mdp=mdp_of(PLAN, "figure1"),
        fixed_fits=fixed_fits_of(PLAN, "figure1"),
        plans=plans_of(PLAN, "figure1"),
    output:
        pdf=paths.pattern("figure1"),
        png=report(paths.pattern("figure1_png"), caption="../report/figure1.rst", category="Figures",
                   subcategory="{variant}"),
    log:
        paths.log_pattern("figure1"),
    benchmark:
        paths.benchmark_pattern("figure1")
    params:
        **job_params(PLAN, "figure1"),
    threads: 1
    resources:
        **job_resources(PLAN, "figure1"),
    script:
        "../scripts/figure1.py"


rule figure2:
    input:
        scaling=scaling_table_of(PLAN, "figure2"),
        frontier=frontier_of(PLAN, "figure2"),
    output:
        pdf=paths.pattern("figure2"),
        png=report(paths.pattern("figure2_png"), caption="../report/figure2.rst", category="Figures",
                   subcategory="{variant}"),
    log:
        paths.log_pattern("figure2"),
    benchmark:
        paths.benchmark_pattern("figure2")
    params:
        **job_params(PLAN, "figure2"),
    threads: 1
    resources:
        **job_resources(PLAN, "figure2"),
    script:
        "../scripts/figure2.py"
