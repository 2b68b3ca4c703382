# Configuration of the reproduction pipeline. Validated against src/rdabs/schemas/config.schema.yaml
# when the workflow starts. A *variant* is `defaults` deep-merged with `variant_overrides[<name>]`
# (mappings merge key by key, lists and scalars replace). Results go to results/<variant>/...

# --- what `snakemake` builds (override on the command line, e.g. --config variants=[paper] domains=[taxi])
variants: [paper, exact]
domains: [four_rooms, taxi, doorkey, sysadmin]   # entries of defaults.domains (your own too, see README)
sysadmin_n: [2, 3, 4, 5, 6, 7]
limits: {max_job_memory_mb: 16000}   # the size guard: a domain whose job would need more is refused
# threads per metric job for the exact transport solves (capped by --cores; never changes a result)
metric_threads: 2

# --- how many artifacts one job makes (no effect on any number; docs/pipeline.md#batching): SysAdmin's
# fits and fixed-beta plans take milliseconds each, so one job per ladder; the toy domains one per job
batch:
  sysadmin: {rd: ladder, plan_fixed: ladder}

# --- the `paper` variant: the choices that produced the published numbers (docs/method.md#choices)
defaults:
  gamma: 0.95
  domains:
    four_rooms:
      mdp: {slip: 0.1}
      # docs/method.md#metric-choices, docs/method.md#four-rooms-w: bottleneck bijective matching, joint d->rho iteration, published W defect
      metric: {ground_cost: matching, wasserstein: four_rooms_published, iteration: joint, tol: 1.0e-4, max_iter: 200, certify: false}
      rd:
        fixed_betas: [0, 5, 10, 15, 20]
        adaptive_betas: {min: 0, max: 20, step: 5}
        max_outer: 500
        max_inner: 50
      plan: {budget: 150}
    taxi:
      mdp: {}
      metric: {ground_cost: same_action, wasserstein: deterministic, iteration: rho, tol: 1.0e-8, max_iter: 2000, certify: false}
      rd:
        fixed_betas: [0.02, 0.04, 0.06, 0.08, 0.10]
        adaptive_betas: [0.02, 0.04, 0.06, 0.08, 0.10]
        max_outer: 10
        max_inner: 100
      plan: {budget: 100}
    doorkey:
      mdp: {reachable_only: false}
      metric: {ground_cost: same_action, wasserstein: deterministic, iteration: rho, tol: 1.0e-4, max_iter: 200, certify: false}
      rd:
        fixed_betas: [6, 7, 7.5, 8, 10]
        adaptive_betas: {min: 6, max: 10, step: 1}
        max_outer: 200
        max_inner: 50
      plan: {budget: 100}
    sysadmin:          # applies to every N in sysadmin_n
      mdp: {p_base: 0.95, rho: 0.15, p_recover: 0.05, p_reboot: 0.95, c_reboot: 0.2}
      # docs/method.md#sysadmin-truncation: the 40th Picard iterate from rho = 0 (never reaches the tolerance)
      metric: {ground_cost: same_action, wasserstein: exact_ot, iteration: rho, tol: 1.0e-6, max_iter: 40, certify: false}
      rd:
        fixed_betas: {min: 0, max: 10, step: 1}
        adaptive_betas: {min: 0, max: 10, step: 0.1}
        max_outer: 200
        max_inner: 50
      plan: {budget: 100}
  rd:
    tol: 1.0e-6
    prune_threshold: 1.0e-4
    q_floor: 1.0e-15
    tie_rtol: 1.0e-9
    warm_start: false          # docs/method.md#warm-vs-cold: independent cold fits match the published DoorKey row
    outer_stop: decoder        # decoder | objective (Algorithm 2's "objective changes by at most eps")
    objective_eps: 1.0e-6
    merge_duplicates: false    # docs/method.md#choice-duplicates
    auto_ladder: {fixed_points: 11, adaptive_points: 21, distortion_fraction: 0.01}  # ladders written `auto` (docs/method.md#auto-ladder)
  plan:
    residual: grounded         # grounded | abstract (docs/method.md#choice-residual)
    switch_error: mu_average   # mu_average | worst_case (docs/method.md#choice-switching-error)
    tie_rtol: 1.0e-9           # greedy ties: lowest action within 1e-9 * max(1, ||Q||_inf) of the max; 0 = plain argmax (docs/method.md#greedy-ties)
    value_iteration_tol: 1.0e-12
    value_iteration_max_iter: 20000
  quotient:
    enabled: true              # the metric runs on the exact quotient by state bisimulation and is lifted (docs/method.md#quotient-stage)
    atol: 1.0e-12              # rdabs.quotient.DEFAULT_ATOL: rewards and class masses within atol count as equal (docs/method.md#quotient-equality)
  baselines:
    bisimulation_decimals: 9       # docs/method.md#state-bisimulation: rewards and block masses compared after rounding
    homomorphism_rel_tol: 1.0e-8   # docs/method.md#homomorphism: edge where d <= tol * max(1, max d)
  selection:
    table1_rule: first_optimal # first_optimal | nearest_final_beta (docs/method.md#table1-selection)
    table1_tol: 1.0e-9
    table1_nearest_fixed: false
    sysadmin_fraction: 0.99
    sysadmin_star: nearest_fixed   # nearest_fixed | in_use (docs/method.md#choice-sysadmin-star)
  figures:
    compute_axis: updates      # updates | equivalent_sweeps (docs/method.md#choice-compute-axis)
    frontier_rate: raw         # raw | projected (docs/method.md#choice-frontier-rate)
    max_sweep: 30

# --- variants: small overrides of `defaults`. Where variants share an artifact (same recipe), it is
# computed once, under the first of them in this order (docs/pipeline.md#owners): add new variants at the end.
variant_overrides:
  paper: {}
  exact:   # the principled choices the paper's mathematics asks for
    domains:
      four_rooms: {metric: {ground_cost: hausdorff, wasserstein: four_rooms_exact, iteration: rho, tol: 1.0e-9, max_iter: 100000}}
      # deterministic domains: Picard to 1e-9, then the fixed point solved exactly and checked (certify)
      taxi: {metric: {ground_cost: hausdorff, tol: 1.0e-9, max_iter: 100000, certify: true}}
      doorkey: {metric: {ground_cost: hausdorff, tol: 1.0e-9, max_iter: 100000, certify: true}}
      # policy iteration over optimal couplings, stopped when no plan improves (residual ~1e-14)
      sysadmin: {metric: {ground_cost: hausdorff, tol: 1.0e-9, max_iter: 100000}}
    selection: {sysadmin_star: in_use}
    figures: {frontier_rate: projected, compute_axis: equivalent_sweeps}
  # --- single-choice ablations: `paper` with exactly ONE group of choices switched to its `exact`
  # value. Not in the default `variants`; results/comparison.md attributes every paper-vs-exact
  # difference to them when they are in the run:
  #   snakemake --config variants=[paper,exact,ablate_ground_cost,ablate_convergence,ablate_four_rooms_w,ablate_selection,ablate_warm]
  # (the comparison derives what each one switches from the resolved configs, not from its name).
  ablate_ground_cost:   # docs/method.md#choice-ground-cost: Hausdorff ground cost in every domain; everything else paper
    # (Four Rooms keeps the published W, joint iteration and 1e-4/200; SysAdmin keeps its 40 iterates)
    domains:
      four_rooms: {metric: {ground_cost: hausdorff}}
      taxi: {metric: {ground_cost: hausdorff}}
      doorkey: {metric: {ground_cost: hausdorff}}
      sysadmin: {metric: {ground_cost: hausdorff}}
  ablate_convergence:   # docs/method.md#choice-sysadmin-iterations, docs/method.md#choice-metric-tolerance: converged metrics (tol 1e-9, a cap that never binds),
    # paper ground costs. SysAdmin: no 40-iterate truncation (policy iteration, as in `exact`); Taxi
    # and DoorKey: the certified exact fixed point, as in `exact`; Four Rooms keeps the published W
    # and the joint d->rho iteration (joint and rho iterations share the fixed point; only the stop
    # test differs, so that switch is not ablated on its own).
    domains:
      four_rooms: {metric: {tol: 1.0e-9, max_iter: 100000}}
      taxi: {metric: {tol: 1.0e-9, max_iter: 100000, certify: true}}
      doorkey: {metric: {tol: 1.0e-9, max_iter: 100000, certify: true}}
      sysadmin: {metric: {tol: 1.0e-9, max_iter: 100000}}
  ablate_four_rooms_w:  # docs/method.md#choice-four-rooms-w, docs/method.md#four-rooms-w: the exact structured W in Four Rooms only (bottleneck
    # matching, joint iteration and 1e-4/200 kept); the other domains are the paper variant
    domains:
      four_rooms: {metric: {wasserstein: four_rooms_exact}}
  ablate_selection:     # docs/method.md#choice-sysadmin-star: SysAdmin star/selected numbers from the adaptive rung in use
    selection: {sysadmin_star: in_use}
  ablate_warm:          # docs/method.md#choice-fitting-mode, docs/method.md#warm-vs-cold: the text's sequential warm-started fits. `exact` is cold
    # too, so this is a sensitivity run: the comparison shows it but never names it as a cause
    rd: {warm_start: true}
