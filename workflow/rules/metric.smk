# Stage `metric`: fixed-point state-action bisimulation metric d (n x n) and state metric rho.


rule metric:
    input:
        unpack(link_owner_of(PLAN, "metric")),  # a link job: the owner's file (an alias rule precedes it)
        mdp=mdp_of(PLAN, "metric"),
        quotient=quotient_of(PLAN, "metric"),
    output:
        h5=paths.pattern("metric"),
    log:
        paths.log_pattern("metric"),
    benchmark:
        paths.benchmark_pattern("metric")
    params:
        **job_params(PLAN, "metric"),
    # exact-OT pair solves run on this many threads; the artifact does not depend on it
    threads: config.get("metric_threads", 2)
    resources:
        **job_resources(PLAN, "metric"),
    script:
        "../scripts/metric.py"
