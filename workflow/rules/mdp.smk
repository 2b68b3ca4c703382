# Stage `mdp`: build each domain's (P, R, gamma) -> results/<variant>/<domain>/mdp.h5


rule mdp:
    input:
        unpack(link_owner_of(PLAN, "mdp")),  # a link job: the owner's file (an alias rule precedes it)
        unpack(outside_files_of(PLAN, "mdp")),  # files: a source's outside file (a changed file reruns the domain)
    output:
        h5=paths.pattern("mdp"),
    log:
        paths.log_pattern("mdp"),
    benchmark:
        paths.benchmark_pattern("mdp")
    params:
        **job_params(PLAN, "mdp"),
    threads: 1
    resources:
        **job_resources(PLAN, "mdp"),
    script:
        "../scripts/mdp.py"
