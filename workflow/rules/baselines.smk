# Stage `baselines`: exact state bisimulation (partition refinement on P, R) and the MDP
# homomorphism from the zero-distance components of the pair metric.


rule baselines:
    input:
        unpack(link_owner_of(PLAN, "baselines")),  # a link job: the owner's file (an alias rule precedes it)
        mdp=mdp_of(PLAN, "baselines"),
        metric=metric_of(PLAN, "baselines"),
    output:
        h5=paths.pattern("baselines"),
    log:
        paths.log_pattern("baselines"),
    benchmark:
        paths.benchmark_pattern("baselines")
    params:
        **job_params(PLAN, "baselines"),
    threads: 1
    resources:
        **job_resources(PLAN, "baselines"),
    script:
        "../scripts/baselines.py"
