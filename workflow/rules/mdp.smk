# Stage `mdp`: build each domain's (P, R, gamma) -> results/<variant>/<domain>/mdp.h5


def mdp_params(variant, domain):
    d = domain_of(domain)
    return registry.mdp_params(dblock(variant, domain), d, domain_gamma(resolved(variant), domain))


def mdp_inputs(w):
    """The outside files a source reads (so that a changed file reruns the domain)."""
    d = domain_of(w.domain)
    return {"files": d.kind.files(dblock(w.variant, w.domain).get("mdp") or {})}


rule mdp:
    input:
        unpack(mdp_inputs),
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
