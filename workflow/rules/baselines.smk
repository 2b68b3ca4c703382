# Stage `baselines`: exact state bisimulation (partition refinement on P, R) and the MDP
# homomorphism from the zero-distance components of the pair metric.


rule baselines:
    input:
        mdp=lambda w: mdp_path(w.variant, w.domain),
        metric=lambda w: metric_path(w.variant, w.domain),
    output:
        h5=paths.pattern("baselines"),
    log:
        paths.log_pattern("baselines"),
    benchmark:
        paths.benchmark_pattern("baselines")
    params:
        p=lambda w: dict(resolved(w.variant)["baselines"]),
        root=RESULTS,
        code=source_hash("baselines"),
    threads: 1
    resources:
        mem_mb=mem_mb("baselines"),
        runtime=runtime("baselines"),
    script:
        "../scripts/baselines.py"


register_targets(lambda v: [paths.path("baselines", variant=v, domain=d) for d in DOMAINS])
