# Domains whose config writes a ladder as `auto` (docs/method.md#auto-ladder): the betas come from the
# domain's metric, so a `ladder` checkpoint writes results/<variant>/<domain>/ladder.h5 after the metric
# job and the plan reads it (rdabs.pipeline.Plan, ladder_reader). Their RD fits and fixed-beta plans are
# the pattern rules below, one artifact per job (their number is known only after the checkpoint; the
# plan's lookups for them go through it): the same jobs as `rd` and `plan_fixed`, which leave these
# domains to them, with a link job's param too: a variant that shares such an artifact gets a link job
# of the same rule (docs/pipeline.md#auto-ladders).

if AUTO_DOMAINS:
    _AUTO = "|".join(AUTO_DOMAINS)
    AUTO_RULE_OF = {"rd": "rd_auto", "plan_fixed": "plan_fixed_auto"}

    checkpoint ladder:
        input:
            unpack(link_owner_of(PLAN, "ladder")),  # a link job: the owner's file (an alias rule precedes it)
            mdp=mdp_of(PLAN, "ladder"),
            metric=metric_of(PLAN, "ladder"),
        output:
            h5=paths.pattern("ladder"),
        log:
            paths.log_pattern("ladder"),
        benchmark:
            paths.benchmark_pattern("ladder")
        params:
            **job_params(PLAN, "ladder"),
        wildcard_constraints:
            domain=_AUTO,
        threads: 1
        resources:
            **job_resources(PLAN, "ladder"),
        script:
            "../scripts/ladder.py"

    rule rd_auto:
        input:
            unpack(link_owner_of(PLAN, "rd_auto")),  # a link job: the owner's file
            mdp=mdp_of(PLAN, "rd_auto"),
            metric=metric_of(PLAN, "rd_auto"),
            previous=previous_fit_of(PLAN, "rd_auto"),  # warm start: the previous rung's fit
        output:
            h5=paths.pattern("rd"),
        log:
            paths.log_pattern("rd"),
        benchmark:
            paths.benchmark_pattern("rd")
        params:
            **job_params(PLAN, "rd_auto"),
        wildcard_constraints:
            domain=_AUTO,
        threads: 1
        resources:
            **job_resources(PLAN, "rd_auto"),
        script:
            "../scripts/rd.py"

    rule plan_fixed_auto:
        input:
            unpack(link_owner_of(PLAN, "plan_fixed_auto")),  # a link job: the owner's file
            mdp=mdp_of(PLAN, "plan_fixed_auto"),
            metric=metric_of(PLAN, "plan_fixed_auto"),
            fit=fit_of(PLAN, "plan_fixed_auto"),
        output:
            h5=paths.pattern("plan_fixed"),
        log:
            paths.log_pattern("plan_fixed"),
        benchmark:
            paths.benchmark_pattern("plan_fixed")
        params:
            **job_params(PLAN, "plan_fixed_auto"),
        wildcard_constraints:
            domain=_AUTO,
        threads: 1
        resources:
            **job_resources(PLAN, "plan_fixed_auto"),
        script:
            "../scripts/plan.py"

    # a variant with explicit ladders in such a domain: its batches of several and its aliases of fits
    # and plans take precedence over these rules too
    for _job in generated(PLAN, "rd") + generated(PLAN, "plan_fixed") + generated(PLAN, "alias"):
        if _job.domain in AUTO_DOMAINS and _job.overrides in AUTO_RULE_OF:
            workflow.ruleorder(_job.rule, AUTO_RULE_OF[_job.overrides])
