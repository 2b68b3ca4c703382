# Domains whose config writes a ladder as `auto` (docs/method.md#auto-ladder): the betas come from the
# domain's metric, so a `ladder` checkpoint writes results/<variant>/<domain>/ladder.h5 after the metric
# job and the plan reads it (rdabs.pipeline.Plan, ladder_reader). Their RD fits and fixed-beta plans are
# jobs of the pattern rules `rd` and `plan_fixed`, one artifact per job (their number is known only after
# the checkpoint; the plan's lookups for them go through this checkpoint); a variant that shares such an
# artifact gets a link job of the same rule (docs/pipeline.md#auto-ladders).

if AUTO_DOMAINS:
    _AUTO = "|".join(AUTO_DOMAINS)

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
