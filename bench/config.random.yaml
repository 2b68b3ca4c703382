# Overlay of the random-model benchmark (bench/bench_random_pipeline.py, docs/performance.md#random-pipeline):
# a seeded random sparse MDP (rdabs.domains.from_file.random_sparse_mdp: S states, 4 actions, 3
# successors per pair, n = 4 S pairs, seed 0) through every stage on the exact variant.
#   snakemake --cores 2 --keep-going --configfile <checkout>/config.yaml <checkout>/bench/config.random.yaml
# run in a work directory that holds models/random_sparse.npz (the benchmark script writes it with
# rdabs.domains.from_file.write_mdp_file, sparse triplets, gamma = 0.95, for the S of its --states).
# Every next-state law of such a model is distinct and no two states are bisimilar, so the quotient
# is the model itself and the metric holds about L^2 / 2 law pairs (docs/performance.md#metric-memory).
# The metric block is the exact variant's SysAdmin block (policy iteration over optimal couplings);
# the ladders are `auto` (docs/method.md#auto-ladder), as for the example MDPs (config.examples.yaml).
variants: [exact]
domains: [random_sparse_pipeline]
defaults:
  domains:
    random_sparse_pipeline:
      source: file
      title: Random sparse MDP (4 actions, 3 successors, seed 0)
      gamma: null
      mdp: {path: models/random_sparse.npz}
      metric: {ground_cost: hausdorff, wasserstein: exact_ot, iteration: rho, tol: 1.0e-9, max_iter: 100000, certify: false}
      rd: {fixed_betas: auto, adaptive_betas: auto, max_outer: 200, max_inner: 50}
      plan: {budget: 100}
