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
        pdf=f"{RESULTS}/{{variant}}/figures/figure1.pdf",
        png=report(f"{RESULTS}/{{variant}}/figures/figure1.png", caption="../report/figure1.rst", category="Figures",
                   subcategory="{variant}"),
    log:
        "logs/{variant}/figures/figure1.log",
    benchmark:
        "benchmarks/{variant}/figures/figure1.tsv"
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
        scaling=f"{RESULTS}/{{variant}}/tables/sysadmin_scaling.csv",
        frontier=f"{RESULTS}/{{variant}}/tables/sysadmin_frontier.csv",
    output:
        pdf=f"{RESULTS}/{{variant}}/figures/figure2.pdf",
        png=report(f"{RESULTS}/{{variant}}/figures/figure2.png", caption="../report/figure2.rst", category="Figures",
                   subcategory="{variant}"),
    log:
        "logs/{variant}/figures/figure2.log",
    benchmark:
        "benchmarks/{variant}/figures/figure2.tsv"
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
        out += [f"{RESULTS}/{v}/figures/figure1.pdf"]
    if sysadmin_domains():
        out += [f"{RESULTS}/{v}/figures/figure2.pdf"]
    return out


register_targets(figure_targets)
