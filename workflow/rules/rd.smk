# Stage `rd`: one Blahut-Arimoto fit per (variant, domain, family, beta). Cold fits are
# independent jobs; with warm_start each rung reads the previous rung's unpruned fit (a chain).


def rd_params(w):
    rd = resolved(w.variant)["rd"]
    dom = dblock(w.variant, w.domain)["rd"]
    return {
        "family": w.family, "beta": float(w.beta), "max_outer": dom["max_outer"], "max_inner": dom["max_inner"],
        "tol": rd["tol"], "prune_threshold": rd["prune_threshold"], "q_floor": rd["q_floor"],
        "tie_rtol": rd["tie_rtol"], "outer_stop": rd["outer_stop"], "objective_eps": rd["objective_eps"],
        "warm_start": rd["warm_start"], "store_full_encoder": rd["warm_start"],
    }


def rd_inputs(w):
    inputs = {"mdp": mdp_path(w.variant, w.domain), "metric": metric_path(w.variant, w.domain)}
    if resolved(w.variant)["rd"]["warm_start"]:
        lad = ladder(w.variant, w.domain, w.family)
        i = [format_beta(b) for b in lad].index(w.beta)
        if i > 0:
            inputs["previous"] = rd_path(w.variant, w.domain, w.family, lad[i - 1])
    return inputs


def _check_rd_wildcards(w):
    names = [format_beta(b) for b in ladder(w.variant, w.domain, w.family)]
    if w.beta not in names:
        raise ValueError(f"rd: beta={w.beta} is not on the {w.family} ladder of {w.variant}/{w.domain}: {names}")
    return []


rule rd:
    input:
        _check_rd_wildcards,
        unpack(rd_inputs),
    output:
        h5=paths.pattern("rd"),
    log:
        paths.log_pattern("rd"),
    benchmark:
        paths.benchmark_pattern("rd")
    params:
        p=rd_params,
        root=RESULTS,
        code=source_hash("rd"),
    threads: 1
    resources:
        mem_mb=mem_mb("rd"),
        runtime=runtime("rd"),
    script:
        "../scripts/rd.py"


def rd_targets(v):
    out = []
    for d in DOMAINS:
        out += family_fit_paths(v, d, "fixed") + family_fit_paths(v, d, "adaptive")
    return sorted(set(out))


register_targets(rd_targets)
