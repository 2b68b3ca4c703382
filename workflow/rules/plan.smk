# Stage `plan`: base (full-resolution), fixed-beta and adaptive traces with exact evaluation and
# the Theorem 1 certificate at every checkpoint. Fixed-beta plans are batched like the fits (rd.smk):
# a chunk of one plan is a job of the pattern rule `plan_fixed`, a chunk of several a rule of its own.


rule plan_base:
    input:
        unpack(link_owner_of(PLAN, "plan_base")),  # a link job: the owner's file (an alias rule precedes it)
        mdp=mdp_of(PLAN, "plan_base"),
        metric=metric_of(PLAN, "plan_base"),
    output:
        h5=paths.pattern("plan_base"),
    log:
        paths.log_pattern("plan_base"),
    benchmark:
        paths.benchmark_pattern("plan_base")
    params:
        **job_params(PLAN, "plan_base"),
    threads: 1
    resources:
        **job_resources(PLAN, "plan_base"),
    script:
        "../scripts/plan.py"


rule plan_adaptive:
    input:
        unpack(link_owner_of(PLAN, "plan_adaptive")),  # a link job after an auto ladder: the owner's file
        mdp=mdp_of(PLAN, "plan_adaptive"),
        metric=metric_of(PLAN, "plan_adaptive"),
        fits=fits_of(PLAN, "plan_adaptive"),
    output:
        h5=paths.pattern("plan_adaptive"),
    log:
        paths.log_pattern("plan_adaptive"),
    benchmark:
        paths.benchmark_pattern("plan_adaptive")
    params:
        **job_params(PLAN, "plan_adaptive"),
    threads: 1
    resources:
        **job_resources(PLAN, "plan_adaptive"),
    script:
        "../scripts/plan.py"


rule plan_fixed:
    input:
        unpack(link_owner_of(PLAN, "plan_fixed")),  # a link job after an auto ladder: the owner's file
        mdp=mdp_of(PLAN, "plan_fixed"),
        metric=metric_of(PLAN, "plan_fixed"),
        fit=fit_of(PLAN, "plan_fixed"),
    output:
        h5=paths.pattern("plan_fixed"),
    log:
        paths.log_pattern("plan_fixed"),
    benchmark:
        paths.benchmark_pattern("plan_fixed")
    params:
        **batch_job_params(PLAN, "plan_fixed"),
    wildcard_constraints:
        domain=explicit_ladder_domains(PLAN),  # not those with an auto ladder: plan_fixed_auto (ladder.smk)
    threads: 1
    resources:
        **job_resources(PLAN, "plan_fixed"),
    script:
        "../scripts/plan.py"


# chunks of several fixed-beta plans: a rule each, taking precedence over `plan_fixed` (as in rd.smk)
for _job in generated(PLAN, "plan_fixed"):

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
            "../scripts/plan.py"

    workflow.ruleorder(_job.rule, _job.overrides)
