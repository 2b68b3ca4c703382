# Overlay of the large-model benchmark (bench/bench_large_model.py, docs/performance.md#large-model):
# a PRISM Markov chain of 111,294 states whose bisimulation quotient has 109 classes, through every
# stage on the exact variant.
#   snakemake --cores 2 --keep-going --configfile <checkout>/config.yaml <checkout>/bench/config.large.yaml
# run in a work directory that holds models/crowds_positive.pm: the PRISM benchmark collection's
# dtmcs/crowds/crowds.pm (github.com/prismmodelchecker/prism-benchmarks) with one label appended,
#   label "positive" = observe0 > 1;
# (the event of its property "positive": the adversary observes the real sender more than once).
# The benchmark script writes that file from a checkout of the collection (--benchmarks) and runs this
# overlay in a fresh work directory. The model has no reward structure: R(s) = 1 where "positive"
# holds, 0 elsewhere (the discounted time the sender's identity has been exposed).
#
# crowds: explicit ladders of a few betas and a small planning budget; crowds_auto: the same model with
# `auto` ladders (the ladder checkpoint of docs/pipeline.md#auto-ladders). The default memory limit
# (16000 MB per job) holds: the stages after the quotient size themselves on its sizes
# (docs/pipeline.md#size-guard-quotient).
variants: [exact]
domains: [crowds, crowds_auto]
defaults:
  domains:
    crowds:
      source: prism
      title: Crowds (TotalRuns = 5, CrowdSize = 10)
      mdp:
        path: models/crowds_positive.pm
        constants: {TotalRuns: 5, CrowdSize: 10}
        reward: {label: positive}
      metric: &metric {ground_cost: hausdorff, wasserstein: auto, iteration: rho, tol: 1.0e-9, max_iter: 100000, certify: false}
      rd: {fixed_betas: [1, 4, 16], adaptive_betas: {min: 0, max: 16, step: 4}, max_outer: 50, max_inner: 50}
      plan: {budget: 5}
    crowds_auto:
      source: prism
      title: Crowds, auto ladders
      mdp:
        path: models/crowds_positive.pm
        constants: {TotalRuns: 5, CrowdSize: 10}
        reward: {label: positive}
      metric: *metric
      rd: {fixed_betas: auto, adaptive_betas: auto, max_outer: 50, max_inner: 50}
      plan: {budget: 5}
