# Stage `mdp`: build each domain's (P, R, gamma) -> results/<variant>/<domain>/mdp.h5


def mdp_params(variant, domain):
    kind, extra = domain_kind(domain)
    return {"kind": kind, "build": {**dblock(variant, domain)["mdp"], **extra, "gamma": resolved(variant)["gamma"]}}


rule mdp:
    output:
        h5=paths.pattern("mdp"),
    log:
        paths.log_pattern("mdp"),
    benchmark:
        paths.benchmark_pattern("mdp")
    params:
        p=lambda w: mdp_params(w.variant, w.domain),
        root=RESULTS,
        code=source_hash("mdp"),
    threads: 1
    resources:
        mem_mb=mem_mb("mdp"),
        runtime=runtime("mdp"),
    script:
        "../scripts/mdp.py"


register_targets(lambda v: [mdp_path(v, d) for d in DOMAINS])
