# Tables: Table 1 (toy domains), the SysAdmin scaling table + RD frontier rows, Table 2 (factor
# probes). Inputs are lists of artifacts; the runners group them by their recorded domain/kind.


def toy_table_inputs(w):
    doms = toy_domains()
    return {
        "mdp": [mdp_path(w.variant, d) for d in doms],
        "baselines": [paths.path("baselines", variant=w.variant, domain=d) for d in doms],
        "adaptive": [plan_path(w.variant, d, "adaptive") for d in doms],
        "fits": sorted({p for d in doms for f in ("fixed", "adaptive") for p in family_fit_paths(w.variant, d, f)}),
    }


def sysadmin_table_inputs(w):
    doms = sysadmin_domains()
    return {
        "mdp": [mdp_path(w.variant, d) for d in doms],
        "metric": [metric_path(w.variant, d) for d in doms],
        "base": [plan_path(w.variant, d, "base") for d in doms],
        "adaptive": [plan_path(w.variant, d, "adaptive") for d in doms],
        "fits": sorted({p for d in doms for f in ("fixed", "adaptive") for p in family_fit_paths(w.variant, d, f)}),
    }


def selection_params(w):
    return dict(resolved(w.variant)["selection"])


rule table1:
    input:
        unpack(toy_table_inputs),
    output:
        csv=paths.pattern("table1"),
        md=report(paths.pattern("table1_md"), caption="../report/table1.rst", category="Tables",
                  subcategory="{variant}"),
    log:
        paths.log_pattern("table1"),
    benchmark:
        paths.benchmark_pattern("table1")
    params:
        p=selection_params,
        root=RESULTS,
        code=source_hash("tables"),
    threads: 1
    resources:
        mem_mb=mem_mb("tables"),
        runtime=runtime("tables"),
    script:
        "../scripts/table1.py"


rule sysadmin_scaling:
    input:
        unpack(sysadmin_table_inputs),
    output:
        csv=paths.pattern("sysadmin_scaling"),
        md=report(paths.pattern("sysadmin_scaling_md"), caption="../report/sysadmin_scaling.rst",
                  category="Tables", subcategory="{variant}"),
        frontier=paths.pattern("sysadmin_frontier"),
    log:
        paths.log_pattern("sysadmin_scaling"),
    benchmark:
        paths.benchmark_pattern("sysadmin_scaling")
    params:
        p=selection_params,
        root=RESULTS,
        code=source_hash("tables"),
    threads: 1
    resources:
        mem_mb=mem_mb("tables"),
        runtime=runtime("tables"),
    script:
        "../scripts/sysadmin_scaling.py"


rule table2:
    input:
        unpack(sysadmin_table_inputs),
    output:
        csv=paths.pattern("table2"),
        summary=paths.pattern("table2_summary"),
        md=report(paths.pattern("table2_md"), caption="../report/table2.rst", category="Tables",
                  subcategory="{variant}"),
    log:
        paths.log_pattern("table2_md"),
    benchmark:
        paths.benchmark_pattern("table2_md")
    params:
        p=selection_params,
        root=RESULTS,
        code=source_hash("tables"),
    threads: 1
    resources:
        mem_mb=mem_mb("tables"),
        runtime=runtime("tables"),
    script:
        "../scripts/table2.py"


def table_targets(v):
    out = []
    if toy_domains():
        out += [paths.path("table1", variant=v), paths.path("table1_md", variant=v)]
    if sysadmin_domains():
        out += [paths.path("sysadmin_scaling", variant=v), paths.path("table2", variant=v)]
    return out


register_targets(table_targets)
