# Stage `plan`: base (full-resolution), fixed-beta and adaptive traces with exact evaluation and
# the Theorem 1 certificate at every checkpoint. Fixed-beta plans are batched like the fits.


rule plan_base:
    input:
        unpack(job_inputs("plan_base")),
    output:
        h5=paths.pattern("plan_base"),
    log:
        paths.log_pattern("plan_base"),
    benchmark:
        paths.benchmark_pattern("plan_base")
    params:
        **job_params("plan_base"),
        root=RESULTS,
    threads: 1
    resources:
        **job_resources("plan_base"),
    script:
        "../scripts/plan.py"


rule plan_adaptive:
    input:
        unpack(job_inputs("plan_adaptive")),
    output:
        h5=paths.pattern("plan_adaptive"),
    log:
        paths.log_pattern("plan_adaptive"),
    benchmark:
        paths.benchmark_pattern("plan_adaptive")
    params:
        **job_params("plan_adaptive"),
        root=RESULTS,
    threads: 1
    resources:
        **job_resources("plan_adaptive"),
    script:
        "../scripts/plan.py"


for _job in generated("plan_fixed"):

    rule:
        name:
            _job.rule
        input:
            **_job.inputs,
        output:
            batch_outputs(_job),
        log:
            _job.log,
        benchmark:
            _job.benchmark
        params:
            **batch_params(_job),
            root=RESULTS,
        threads: 1
        resources:
            mem_mb=_job.mem_mb,
            runtime=_job.runtime,
        script:
            "../scripts/plan.py"
