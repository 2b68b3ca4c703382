# Stage `plan`: base (full-resolution), fixed-beta and adaptive traces with exact evaluation and
# the Theorem 1 certificate at every checkpoint.


def plan_params(w, kind):
    pl = resolved(w.variant)["plan"]
    p = {
        "kind": kind, "budget": dblock(w.variant, w.domain)["plan"]["budget"],
        "residual": pl["residual"], "switch_error": pl["switch_error"], "tie_rtol": pl["tie_rtol"],
        "value_iteration_tol": pl["value_iteration_tol"], "value_iteration_max_iter": pl["value_iteration_max_iter"],
        "merge_duplicates": resolved(w.variant)["rd"]["merge_duplicates"],
    }
    if kind == "fixed":
        p["beta"] = float(w.beta)
    if kind == "adaptive":
        p["betas"] = ladder(w.variant, w.domain, "adaptive")
    return p


def _plan_common_inputs(w):
    return {"mdp": mdp_path(w.variant, w.domain), "metric": metric_path(w.variant, w.domain)}


rule plan_base:
    input:
        unpack(_plan_common_inputs),
    output:
        h5=paths.pattern("plan_base"),
    log:
        paths.log_pattern("plan_base"),
    benchmark:
        paths.benchmark_pattern("plan_base")
    params:
        p=lambda w: plan_params(w, "base"),
        root=RESULTS,
        code=source_hash("plan"),
    threads: 1
    resources:
        mem_mb=mem_mb("plan_base"),
        runtime=runtime("plan_base"),
    script:
        "../scripts/plan.py"


rule plan_fixed:
    input:
        unpack(_plan_common_inputs),
        fit=lambda w: stage_fit_path(w.variant, w.domain, "fixed", w.beta),
    output:
        h5=paths.pattern("plan_fixed"),
    log:
        paths.log_pattern("plan_fixed"),
    benchmark:
        paths.benchmark_pattern("plan_fixed")
    params:
        p=lambda w: plan_params(w, "fixed"),
        root=RESULTS,
        code=source_hash("plan"),
    threads: 1
    resources:
        mem_mb=mem_mb("plan_fixed"),
        runtime=runtime("plan_fixed"),
    script:
        "../scripts/plan.py"


rule plan_adaptive:
    input:
        unpack(_plan_common_inputs),
        fits=lambda w: family_fit_paths(w.variant, w.domain, "adaptive"),
    output:
        h5=paths.pattern("plan_adaptive"),
    log:
        paths.log_pattern("plan_adaptive"),
    benchmark:
        paths.benchmark_pattern("plan_adaptive")
    params:
        p=lambda w: plan_params(w, "adaptive"),
        root=RESULTS,
        code=source_hash("plan"),
    threads: 1
    resources:
        mem_mb=mem_mb("plan_adaptive"),
        runtime=runtime("plan_adaptive"),
    script:
        "../scripts/plan.py"


def plan_targets(v):
    out = []
    for d in DOMAINS:
        out.append(plan_path(v, d, "base"))
        out += [plan_path(v, d, "fixed", b) for b in ladder(v, d, "fixed")]
        out.append(plan_path(v, d, "adaptive"))
    return out


register_targets(plan_targets)
