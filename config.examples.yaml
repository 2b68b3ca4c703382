# Example overlay: the method on MDPs from outside the paper, one of each source.
#   snakemake --cores 2 --configfile config.yaml config.examples.yaml
# Every entry names its source and that source's parameters under `mdp` (schema: the fragments
# src/rdabs/domains/from_<source>.schema.yaml), and carries the usual metric, rd and plan blocks.
# Ladders are `auto` (docs/method.md#auto-ladder): spread from beta = 0 to where the distortion is
# near 0, derived from each domain's metric. Each domain gets its own report under
# results/<variant>/<domain>/report/ (a Table-1-style row, the rate-distortion frontier, the
# planning traces and, on a grid, the map of the abstract states). Measured cost: bench/results/examples.json.
variants: [exact]
domains: [frozenlake8, cliffwalking, random_sparse, die_selection, maze, sysadmin_ring]

defaults:
  domains:
    # Gymnasium FrozenLake 8x8, slippery: a move goes in the intended or one of the two
    # perpendicular directions with probability 1/3 each; holes and the goal end the episode
    # (one added absorbing state). 65 states x 4 actions.
    frozenlake8:
      source: gymnasium
      title: FrozenLake 8x8
      mdp: {id: FrozenLake-v1, kwargs: {map_name: 8x8, is_slippery: true}}
      metric: &exact_metric {ground_cost: hausdorff, wasserstein: auto, iteration: rho, tol: 1.0e-9, max_iter: 100000, certify: false}
      rd: &auto_rd {fixed_betas: auto, adaptive_betas: auto, max_outer: 200, max_inner: 50}
      plan: {budget: 100}
    # Gymnasium CliffWalking: a 4 x 12 grid, -1 per step, -100 and back to the start on the cliff;
    # deterministic, so the metric's fixed point is solved exactly and checked (certify).
    cliffwalking:
      source: gymnasium
      title: CliffWalking
      mdp: {id: CliffWalking-v1}
      metric: {ground_cost: hausdorff, wasserstein: auto, iteration: rho, tol: 1.0e-9, max_iter: 100000, certify: true}
      rd: *auto_rd
      plan: {budget: 100}
    # A seeded random sparse MDP stored as sparse triplets (examples/mdps/generate.py writes it):
    # 40 states x 3 actions, 4 successors per pair; gamma: null takes the file's gamma (0.95).
    random_sparse:
      source: file
      title: Random sparse (seed 0)
      gamma: null
      mdp: {path: examples/mdps/random_sparse_s40_a3_k4_seed0.npz}
      metric: *exact_metric
      rd: *auto_rd
      plan: {budget: 100}
    # Knuth's die from fair coins with a choice of coin at every flip (fair, or biased 0.6 or 0.7),
    # shipped with stormpy; its reward structure counts coin flips, read as a cost.
    die_selection:
      source: prism
      title: Die selection (PRISM)
      mdp: {path: "stormpy-examples:die_selection.nm", reward: coin_flips, sense: cost}
      metric: *exact_metric
      rd: *auto_rd
      plan: {budget: 100}
    # Littman's maze as an MDP, shipped with stormpy: four moves on 14 cells from a uniformly
    # random start; its reward structure counts steps, read as a cost.
    maze:
      source: prism
      title: Maze (PRISM)
      mdp: {path: "stormpy-examples:maze_2.nm", sense: cost}
      metric: *exact_metric
      rd: *auto_rd
      plan: {budget: 100}
    # The paper's SysAdmin ring with N = 3 written in PRISM (rdabs.domains.sysadmin.sysadmin_ring_prism);
    # the same MDP as sysadmin_n3, states in stormpy's exploration order.
    sysadmin_ring:
      source: prism
      title: SysAdmin ring N = 3 (PRISM)
      mdp: {path: examples/prism/sysadmin_ring_n3.nm}
      metric: *exact_metric
      rd: *auto_rd
      plan: {budget: 100}
