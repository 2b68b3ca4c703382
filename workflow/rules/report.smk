# Per-domain reports: every domain that takes part in the registry's `domain_report` output (the
# outside sources) gets results/<variant>/<domain>/report/: its Table-1-style row, the frontier, the
# planning traces and, when its state labels carry grid tokens, the map of its abstract states. Inputs,
# params and targets come from the plan (rdabs.pipeline.Plan, REPORT_RULES, report_targets).


rule domain_report:
    input:
        mdp=mdp_of(PLAN, "domain_report"),
        metric=metric_of(PLAN, "domain_report"),
        baselines=baselines_of(PLAN, "domain_report"),
        base=base_plan_of(PLAN, "domain_report"),
        adaptive=adaptive_plan_of(PLAN, "domain_report"),
        fixed_plans=fixed_plans_of(PLAN, "domain_report"),
        fits=fits_of(PLAN, "domain_report"),
    output:
        row_csv=paths.pattern("domain_row"),
        row_md=paths.pattern("domain_row_md"),
        row_md_html=report(paths.pattern("domain_row_html"), caption="../report/domain_row.rst", category="Domains",
                           subcategory="{domain}"),
        frontier=paths.pattern("domain_frontier"),
        frontier_html=report(paths.pattern("domain_frontier_html"), caption="../report/domain_frontier.rst",
                             category="Domains", subcategory="{domain}"),
        traces_pdf=paths.pattern("domain_traces"),
        traces_png=report(paths.pattern("domain_traces_png"), caption="../report/domain_traces.rst",
                          category="Domains", subcategory="{domain}"),
    log:
        paths.log_pattern("domain_row"),
    benchmark:
        paths.benchmark_pattern("domain_row")
    params:
        **job_params(PLAN, "domain_report"),
    threads: 1
    resources:
        **job_resources(PLAN, "domain_report"),
    script:
        "../scripts/domain_report.py"


rule domain_grid_map:
    input:
        mdp=mdp_of(PLAN, "domain_grid_map"),
        adaptive=adaptive_plan_of(PLAN, "domain_grid_map"),
        fits=fits_of(PLAN, "domain_grid_map"),
        row=report_row_of(PLAN, "domain_grid_map"),
    output:
        pdf=paths.pattern("domain_grid_map"),
        png=report(paths.pattern("domain_grid_map_png"), caption="../report/domain_grid_map.rst",
                   category="Domains", subcategory="{domain}"),
    log:
        paths.log_pattern("domain_grid_map"),
    benchmark:
        paths.benchmark_pattern("domain_grid_map")
    params:
        **job_params(PLAN, "domain_grid_map"),
    threads: 1
    resources:
        **job_resources(PLAN, "domain_grid_map"),
    script:
        "../scripts/grid_map.py"
