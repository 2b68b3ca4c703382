# Stage `quotient`: the exact quotient of each domain's MDP by its coarsest state bisimulation and the
# maps between quotient and model -> results/<variant>/<domain>/quotient.h5


rule quotient:
    input:
        unpack(link_owner_of(PLAN, "quotient")),  # a link job: the owner's file (an alias rule precedes it)
        mdp=mdp_of(PLAN, "quotient"),
    output:
        h5=paths.pattern("quotient"),
    log:
        paths.log_pattern("quotient"),
    benchmark:
        paths.benchmark_pattern("quotient")
    params:
        **job_params(PLAN, "quotient"),
    threads: 1
    resources:
        **job_resources(PLAN, "quotient"),
    script:
        "../scripts/quotient.py"
