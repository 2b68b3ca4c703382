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


def _report_rule_outputs(grid):
    outs = {
        "row_csv": paths.pattern("domain_row"),
        "row_md": report(paths.pattern("domain_row_md"), caption="../report/domain_row.rst", category="Domains",
                         subcategory="{domain}"),
        "frontier": report(paths.pattern("domain_frontier"), caption="../report/domain_frontier.rst",
                           category="Domains", subcategory="{domain}"),
        "traces_pdf": paths.pattern("domain_traces"),
        "traces_png": report(paths.pattern("domain_traces_png"), caption="../report/domain_traces.rst",
                             category="Domains", subcategory="{domain}"),
    }
    if grid:
        outs["grid_pdf"] = paths.pattern("domain_grid_map")
        outs["grid_png"] = report(paths.pattern("domain_grid_map_png"), caption="../report/domain_grid_map.rst",
                                  category="Domains", subcategory="{domain}")
    return outs


def has_grid(domain):
    d = domain_of(domain)
    return d.kind.grid(dblock(VARIANTS[0], domain).get("mdp") or {})


def _only(grid):
    """Input function that keeps a report rule to the domains with (or without) a grid map."""
    def check(w):
        if has_grid(w.domain) != grid:
            raise ValueError(f"{w.domain}: its report is made by the rule {'with' if not grid else 'without'} a grid map")
        return []
    return check


for _grid in (False, True):
    rule:
        name:
            "domain_report_grid" if _grid else "domain_report"
        input:
            _only(_grid),
            unpack(report_inputs),
        output:
            **_report_rule_outputs(_grid),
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


def report_targets(v):
    out = []
    for d in domains_for("domain_report"):
        out += [paths.path("domain_row", variant=v, domain=d), paths.path("domain_traces", variant=v, domain=d)]
        if has_grid(d):
            out.append(paths.path("domain_grid_map", variant=v, domain=d))
    return out


register_targets(report_targets)
