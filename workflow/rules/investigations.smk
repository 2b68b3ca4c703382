# Investigations: research analyses of the differences that remain between the `paper` variant and
# the published numbers, run on the artifacts of a finished run (they are not part of `rule all`):
#
#   snakemake --cores 2 investigations            # all four, or one: results/investigations/<name>.md
#
#   certificate_failures  where the Theorem 1 bound or its hypothesis fails (paper, exact)    1 s
#   table1_split_ties     Table 1 split of Taxi / DoorKey under medoid tie rules and rungs   150 s
#   table1_warm_mode      the same split from sequential warm fits, and BA run to convergence 210 s
#   table2_readings       Table 2 under every reading of the factor-probe protocol            40 s
# (wall times of one run, two jobs at a time on a loaded 2-core machine: 3 min 37 s for all four)
#
# Each writes one Markdown page (rdabs.analysis.investigations.<name>; no timings in it, the same
# artifacts give the same bytes) and logs its progress to logs/investigations/<name>.log. Inputs are
# the artifacts they read, so a missing or outdated artifact is rebuilt first. The findings they
# support are summarised in docs/findings.md.

from rdabs.analysis.paper_values import TABLE1_SPLIT_DIFFERS

INVESTIGATED_SPLITS = [d for d in TABLE1_SPLIT_DIFFERS if d in DOMAINS]  # Table 1 rows whose split differs


def _domain_artifacts(v, d):
    fits = {p for f in ("fixed", "adaptive") for p in family_fit_paths(v, d, f)}
    return [mdp_path(v, d), metric_path(v, d), plan_path(v, d, "base"), plan_path(v, d, "adaptive"), *sorted(fits)]


def _rd_ladders(v, domains):
    return {d: {**{k: dblock(v, d)["rd"][k] for k in ("max_outer", "max_inner")},
                "fixed_betas": ladder(v, d, "fixed"), "adaptive_betas": ladder(v, d, "adaptive")} for d in domains}


def _split_params(w):
    return {"variant": "paper", "rd": dict(resolved("paper")["rd"]), "domains": _rd_ladders("paper", INVESTIGATED_SPLITS),
            "table1_tol": resolved("paper")["selection"]["table1_tol"]}


def _table2_params(w):
    doms = sysadmin_domains()
    return {"variants": ["paper", "exact"], "domains": [[domain_of(d).size, d] for d in doms],
            "sysadmin_fraction": resolved("paper")["selection"]["sysadmin_fraction"], "rd": dict(resolved("paper")["rd"]),
            "ladders": _rd_ladders("paper", doms[:1])[doms[0]] if doms else {}}


INVESTIGATION_INPUTS = {
    "certificate_failures": lambda w: [paths.path("certificate_summary", variant=v) for v in ("paper", "exact")]
    + [p for v in ("paper", "exact") for d in DOMAINS for p in plan_targets_for(v, d)],
    "table1_split_ties": lambda w: [p for d in INVESTIGATED_SPLITS for p in _domain_artifacts("paper", d)],
    "table1_warm_mode": lambda w: [p for d in INVESTIGATED_SPLITS for p in _domain_artifacts("paper", d)],
    "table2_readings": lambda w: [paths.path("table2", variant="paper")]
    + [p for v in ("paper", "exact") for d in sysadmin_domains() for p in _domain_artifacts(v, d)],
}
INVESTIGATION_PARAMS = {
    "certificate_failures": lambda w: {"variants": ["paper", "exact"]},
    "table1_split_ties": _split_params,
    "table1_warm_mode": _split_params,
    "table2_readings": _table2_params,
}

# One rule per investigation (a loop would bind every rule's script to the last name: Snakemake
# evaluates `script:` when the job runs).
rule certificate_failures:
    input:
        INVESTIGATION_INPUTS["certificate_failures"],
    output:
        md=paths.path("investigation", investigation="certificate_failures"),
    log:
        paths.log_pattern("investigation").format(investigation="certificate_failures"),
    params:
        p=INVESTIGATION_PARAMS["certificate_failures"],
        root=RESULTS,
        code=source_hash("certificate_failures"),
    threads: 1
    resources:
        mem_mb=4000,
        runtime=30,
    script:
        "../scripts/certificate_failures.py"


rule table1_split_ties:
    input:
        INVESTIGATION_INPUTS["table1_split_ties"],
    output:
        md=paths.path("investigation", investigation="table1_split_ties"),
    log:
        paths.log_pattern("investigation").format(investigation="table1_split_ties"),
    params:
        p=INVESTIGATION_PARAMS["table1_split_ties"],
        root=RESULTS,
        code=source_hash("table1_split_ties"),
    threads: 1
    resources:
        mem_mb=4000,
        runtime=30,
    script:
        "../scripts/table1_split_ties.py"


rule table1_warm_mode:
    input:
        INVESTIGATION_INPUTS["table1_warm_mode"],
    output:
        md=paths.path("investigation", investigation="table1_warm_mode"),
    log:
        paths.log_pattern("investigation").format(investigation="table1_warm_mode"),
    params:
        p=INVESTIGATION_PARAMS["table1_warm_mode"],
        root=RESULTS,
        code=source_hash("table1_warm_mode"),
    threads: 1
    resources:
        mem_mb=4000,
        runtime=30,
    script:
        "../scripts/table1_warm_mode.py"


rule table2_readings:
    input:
        INVESTIGATION_INPUTS["table2_readings"],
    output:
        md=paths.path("investigation", investigation="table2_readings"),
    log:
        paths.log_pattern("investigation").format(investigation="table2_readings"),
    params:
        p=INVESTIGATION_PARAMS["table2_readings"],
        root=RESULTS,
        code=source_hash("table2_readings"),
    threads: 1
    resources:
        mem_mb=4000,
        runtime=30,
    script:
        "../scripts/table2_readings.py"


rule investigations:
    input:
        [paths.path("investigation", investigation=n) for n in INVESTIGATION_INPUTS],
