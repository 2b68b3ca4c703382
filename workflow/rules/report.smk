# Per-domain reports: every domain that takes part in the registry's `domain_report` output (the
# outside sources) gets results/<variant>/<domain>/report/: its Table-1-style row, the frontier, the
# planning traces and, when its state labels carry grid tokens, the map of its abstract states.


def report_inputs(w):
    v, d = w.variant, w.domain
    return {
        "mdp": mdp_path(v, d),
        "metric": metric_path(v, d),
        "baselines": paths.path("baselines", variant=v, domain=d),
        "base": plan_path(v, d, "base"),
        "adaptive": plan_path(v, d, "adaptive"),
        "fixed_plans": [plan_path(v, d, "fixed", b) for b in ladder(v, d, "fixed")],
        "fits": sorted({p for f in ("fixed", "adaptive") for p in family_fit_paths(v, d, f)}),
    }


def report_params(w):
    r = resolved(w.variant)
    return {"title": domain_of(w.domain).title, "selection": dict(r["selection"]), "figures": dict(r["figures"])}


rule domain_report:
    input:
        unpack(report_inputs),
    output:
        row_csv=paths.pattern("domain_row"),
        row_md=report(paths.pattern("domain_row_md"), caption="../report/domain_row.rst", category="Domains",
                      subcategory="{domain}"),
        frontier=report(paths.pattern("domain_frontier"), caption="../report/domain_frontier.rst",
                        category="Domains", subcategory="{domain}"),
        traces_pdf=paths.pattern("domain_traces"),
        traces_png=report(paths.pattern("domain_traces_png"), caption="../report/domain_traces.rst",
                          category="Domains", subcategory="{domain}"),
    log:
        paths.log_pattern("domain_row"),
    benchmark:
        paths.benchmark_pattern("domain_row")
    params:
        p=report_params,
        root=RESULTS,
        code=source_hash("report"),
    threads: 1
    resources:
        mem_mb=mem_mb("figures"),
        runtime=runtime("figures"),
    script:
        "../scripts/domain_report.py"


def grid_map_inputs(w):
    v, d = w.variant, w.domain
    return {
        "mdp": mdp_path(v, d),
        "row": paths.path("domain_row", variant=v, domain=d),
        "adaptive": plan_path(v, d, "adaptive"),
        "fits": sorted({p for f in ("fixed", "adaptive") for p in family_fit_paths(v, d, f)}),
    }


rule domain_grid_map:
    input:
        unpack(grid_map_inputs),
    output:
        pdf=paths.pattern("domain_grid_map"),
        png=report(paths.pattern("domain_grid_map_png"), caption="../report/domain_grid_map.rst",
                   category="Domains", subcategory="{domain}"),
    log:
        paths.log_pattern("domain_grid_map"),
    benchmark:
        paths.benchmark_pattern("domain_grid_map")
    params:
        p=lambda w: {"title": domain_of(w.domain).title},
        root=RESULTS,
        code=source_hash("report"),
    threads: 1
    resources:
        mem_mb=mem_mb("figures"),
        runtime=runtime("figures"),
    script:
        "../scripts/grid_map.py"


def has_grid(domain):
    d = domain_of(domain)
    return d.kind.grid(dblock(VARIANTS[0], domain).get("mdp") or {})


def report_targets(v):
    out = []
    for d in domains_for("domain_report"):
        out += [paths.path("domain_row", variant=v, domain=d), paths.path("domain_traces", variant=v, domain=d)]
        if has_grid(d):
            out.append(paths.path("domain_grid_map", variant=v, domain=d))
    return out


register_targets(report_targets)
