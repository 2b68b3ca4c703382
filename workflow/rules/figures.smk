# Figures 1 (toy domains) and 2 (SysAdmin scaling), PDF and PNG.


def figure1_inputs(w):
    doms = toy_domains()
    return {
        "mdp": [mdp_path(w.variant, d) for d in doms],
        "fixed_fits": [p for d in doms for p in family_fit_paths(w.variant, d, "fixed")],
        "plans": [p for d in doms for p in ([plan_path(w.variant, d, "base"), plan_path(w.variant, d, "adaptive")]
                                             + [plan_path(w.variant, d, "fixed", b) for b in ladder(w.variant, d, "fixed")])],
    }


rule figure1:
    input:
        unpack(figure1_inputs),
    output:
        pdf=paths.pattern("figure1"),
        png=report(paths.pattern("figure1_png"), caption="../report/figure1.rst", category="Figures",
                   subcategory="{variant}"),
    log:
        paths.log_pattern("figure1"),
    benchmark:
        paths.benchmark_pattern("figure1")
    params:
        p=lambda w: dict(resolved(w.variant)["figures"]),
        root=RESULTS,
        code=source_hash("figures"),
    threads: 1
    resources:
        mem_mb=mem_mb("figures"),
        runtime=runtime("figures"),
    script:
        "../scripts/figure1.py"


rule figure2:
    input:
        scaling=paths.pattern("sysadmin_scaling"),
        frontier=paths.pattern("sysadmin_frontier"),
    output:
        pdf=paths.pattern("figure2"),
        png=report(paths.pattern("figure2_png"), caption="../report/figure2.rst", category="Figures",
                   subcategory="{variant}"),
    log:
        paths.log_pattern("figure2"),
    benchmark:
        paths.benchmark_pattern("figure2")
    params:
        p=lambda w: {**resolved(w.variant)["figures"], "sysadmin_star": resolved(w.variant)["selection"]["sysadmin_star"]},
        root=RESULTS,
        code=source_hash("figures"),
    threads: 1
    resources:
        mem_mb=mem_mb("figures"),
        runtime=runtime("figures"),
    script:
        "../scripts/figure2.py"


def figure_targets(v):
    out = []
    if toy_domains():
        out += [paths.path("figure1", variant=v)]
    if sysadmin_domains():
        out += [paths.path("figure2", variant=v)]
    return out


register_targets(figure_targets)
