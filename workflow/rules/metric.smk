# Stage `metric`: fixed-point state-action bisimulation metric d (n x n) and state metric rho.


rule metric:
    input:
        mdp=lambda w: mdp_path(w.variant, w.domain),
    output:
        h5=paths.pattern("metric"),
    log:
        paths.log_pattern("metric"),
    benchmark:
        paths.benchmark_pattern("metric")
    params:
        p=lambda w: dict(dblock(w.variant, w.domain)["metric"]),
        root=RESULTS,
        code=source_hash("metric"),
    # exact-OT pair solves run on this many threads; the artifact does not depend on it
    threads: config.get("metric_threads", 2)
    resources:
        mem_mb=mem_mb("metric"),
        runtime=runtime("metric"),
    script:
        "../scripts/metric.py"


register_targets(lambda v: [metric_path(v, d) for d in DOMAINS])
