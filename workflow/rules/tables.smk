# Tables: Table 1 (toy domains), the SysAdmin scaling table + RD frontier rows, Table 2 (factor
# probes). Inputs are lists of artifacts; the runners group them by their recorded domain/kind.


def toy_table_inputs(w):
    doms = toy_domains()
    return {
        "mdp": [mdp_path(w.variant, d) for d in doms],
        "baselines": [f"{RESULTS}/{w.variant}/{d}/baselines.h5" for d in doms],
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
        csv=f"{RESULTS}/{{variant}}/tables/table1.csv",
        md=report(f"{RESULTS}/{{variant}}/tables/table1.md", caption="../report/table1.rst", category="Tables",
                  subcategory="{variant}"),
    log:
        "logs/{variant}/tables/table1.log",
    benchmark:
        "benchmarks/{variant}/tables/table1.tsv"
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
        csv=f"{RESULTS}/{{variant}}/tables/sysadmin_scaling.csv",
        md=report(f"{RESULTS}/{{variant}}/tables/sysadmin_scaling.md", caption="../report/sysadmin_scaling.rst",
                  category="Tables", subcategory="{variant}"),
        frontier=f"{RESULTS}/{{variant}}/tables/sysadmin_frontier.csv",
    log:
        "logs/{variant}/tables/sysadmin_scaling.log",
    benchmark:
        "benchmarks/{variant}/tables/sysadmin_scaling.tsv"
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
        csv=f"{RESULTS}/{{variant}}/tables/table2_factor_probes.csv",
        summary=f"{RESULTS}/{{variant}}/tables/table2_summary.csv",
        md=report(f"{RESULTS}/{{variant}}/tables/table2.md", caption="../report/table2.rst", category="Tables",
                  subcategory="{variant}"),
    log:
        "logs/{variant}/tables/table2.log",
    benchmark:
        "benchmarks/{variant}/tables/table2.tsv"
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
        out += [f"{RESULTS}/{v}/tables/table1.csv", f"{RESULTS}/{v}/tables/table1.md"]
    if sysadmin_domains():
        out += [f"{RESULTS}/{v}/tables/sysadmin_scaling.csv", f"{RESULTS}/{v}/tables/table2_factor_probes.csv"]
    return out


register_targets(table_targets)
