# Stage `rd`: Blahut-Arimoto fits, one artifact per beta, batched (docs/pipeline.md#batching): one job
# per chunk of an owner variant's ladder (top-level config `batch`; a chunk of one by default). A chunk
# of one fit is a job of the pattern rule `rd` (the fits after an `auto` ladder: of `rd_auto`,
# ladder.smk, which also makes link jobs). A chunk of several fits is a rule of its own: a
# rule's outputs are patterns over one set of wildcards, so k betas cannot be one pattern without
# another artifact layout. Its outputs are flagged update(): Snakemake keeps them and the job keeps
# every fit whose recipe, content hash and inputs are right; it takes precedence over `rd` (ruleorder),
# as an alias rule does. With warm_start each rung reads the previous rung's unpruned fit (a chain).


rule rd:
    input:
        unpack(link_owner_of(PLAN, "rd")),  # a link job after an auto ladder: the owner's file
        mdp=mdp_of(PLAN, "rd"),
        metric=metric_of(PLAN, "rd"),
        previous=previous_fit_of(PLAN, "rd"),  # warm start: the previous rung's fit
    output:
        h5=paths.pattern("rd"),
    log:
        paths.log_pattern("rd"),
    benchmark:
        paths.benchmark_pattern("rd")
    params:
        **batch_job_params(PLAN, "rd"),
    wildcard_constraints:
        domain=explicit_ladder_domains(PLAN),  # not those with an auto ladder: rd_auto (ladder.smk)
        family="fixed|adaptive",
    threads: 1
    resources:
        **job_resources(PLAN, "rd"),
    script:
        "../scripts/rd.py"


for _job in generated(PLAN, "rd"):

    rule:
        name:
            _job.rule
        input:
            **_job.inputs,
        output:
            batch_outputs(_job, update),
        log:
            _job.log,
        benchmark:
            _job.benchmark
        params:
            **batch_params(_job),
        threads: 1
        resources:
            mem_mb=_job.mem_mb,
            runtime=_job.runtime,
        script:
            "../scripts/rd.py"

    workflow.ruleorder(_job.rule, _job.overrides)
