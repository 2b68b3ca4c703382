$schema: "https://json-schema.org/draft/2020-12/schema"
description: >-
  Configuration of the rdabs reproduction pipeline (config.yaml). Every key has a description: what it
  controls, its unit, and for a method choice which option produced the published numbers. The first
  sentence of a description is the key's short name, which results/comparison.md uses when it names the
  choices behind a paper-vs-exact difference (rdabs.analysis.comparison). Every number anywhere in the
  config must be finite: NaN and infinities are refused before any job starts, naming the key
  (rdabs.config.non_finite_numbers).
type: object
additionalProperties: false
# The domain registry (rdabs.domains.registry) adds to this schema when it is loaded
# (rdabs.config.load_schema): the sweep size keys (sysadmin_n), the known sources and the `mdp`
# block of each of the paper's domains; rdabs.config adds the one name pattern of variants and
# domain entries (rdabs.paths.NAME_PATTERN).
required: [variants, domains, defaults, variant_overrides]
properties:
  variants:
    type: array
    minItems: 1
    items: {type: string}
    description: >-
      Variants to build. Names of keys of variant_overrides; each gets its own results/<variant>/ tree.
      `paper` and `exact` (in this order) are compared in results/comparison.md; any further variant
      (e.g. an `ablate_*` single-choice ablation) attributes their differences.
  domains:
    type: array
    minItems: 1
    items: {type: string}
    description: >-
      Domains to build. Names of entries under defaults.domains: the paper's `four_rooms`, `taxi` and
      `doorkey` (Table 1 and Figure 1) and `sysadmin`, which stands for one ring per entry of
      sysadmin_n (the scaling table, Figure 2 and Table 2), or entries of your own (each with its
      per-domain report).
  limits:
    type: object
    additionalProperties: false
    default: {max_job_memory_mb: 16000}
    description: Resource limits. Checked before any job starts and again inside each job.
    properties:
      max_job_memory_mb:
        type: integer
        minimum: 1
        default: 16000
        description: >-
          Memory limit of one job, in MB (10^6 bytes). A domain whose estimated memory for some stage
          (the metric's n x n pair matrix and its working copies, the Blahut-Arimoto kernel, the
          planning arrays, exact-transport pairs; rdabs.sizing) exceeds it is refused, naming the
          domain, n and the estimate: at config validation from the domain's cheap size estimate,
          and in each job from the size of its mdp artifact. Each rule's mem_mb comes from the same
          estimate.
  metric_threads:
    type: integer
    minimum: 1
    description: >-
      Threads per metric job for the exact optimal-transport solves (Snakemake caps it at --cores).
      The metric artifacts are byte-identical for any value, so it is not a parameter of any job.
  batch:
    type: object
    additionalProperties: false
    description: >-
      Artifacts per job. How the RD fits and the fixed-beta plans of one ladder are grouped into jobs,
      per domain kind (docs/pipeline.md#batching; the domain registry adds one key per kind): a SysAdmin
      fit takes milliseconds, a job about 0.2 s of start-up. Changes no number and enters no recipe.
      Domains with an `auto` ladder run one artifact per job.
    properties: {}
  defaults:
    $ref: "#/$defs/variant"
    description: >-
      Variant defaults. The `paper` variant: the choices that produced the published numbers. Every
      variant is these defaults deep-merged with its override.
  variant_overrides:
    type: object
    additionalProperties: {type: object}
    description: >-
      Per-variant overrides. For each variant name, the keys that differ from `defaults` (mappings merge
      key by key, lists and scalars replace); the merged result is validated like `defaults`. Every
      variant name (and every domain entry name) starts with a letter and holds only letters, digits and
      _ (at most 64 characters; rdabs.paths.NAME_PATTERN, added to this schema by rdabs.config); names
      that differ only in case are refused.
$defs:
  batch_domain:
    type: object
    additionalProperties: false
    description: "Artifacts per job of one domain kind."
    properties:
      rd:
        $ref: "#/$defs/batch_size"
        description: >-
          Fits per job. The RD fits of one ladder of an owner variant that one job makes, in ladder
          order: an integer >= 1, or `ladder` for the whole ladder. Default 1.
      plan_fixed:
        $ref: "#/$defs/batch_size"
        description: >-
          Fixed-beta plans per job. The fixed-beta plan traces of one owner variant that one job makes:
          an integer >= 1, or `ladder` for the whole fixed ladder. Default 1.
  batch_size:
    description: "A number of artifacts per job: an integer >= 1, or `ladder` (all of one ladder)."
    oneOf:
      - {type: integer, minimum: 1}
      - {const: ladder}
  ladder:
    description: >-
      A beta ladder. Either a list of inverse temperatures beta >= 0 (in the raw units of the metric d,
      which is never normalised), an evenly spaced range {min, max, step}, both ends included, or
      `auto`: spread from beta = 0 to where the distortion is near 0, derived from the domain's metric
      (docs/method.md#auto-ladder, parameters rd.auto_ladder). At most 10,000 rungs
      (rdabs.rd.ladder.MAX_RUNGS): a range with more, or whose step does not advance max in floating
      point (max + step == max), is refused before any rung is generated.
    oneOf:
      - const: auto
      - type: array
        minItems: 1
        maxItems: 10000
        items: {type: number, minimum: 0}
      - type: object
        additionalProperties: false
        required: [min, max, step]
        properties:
          min: {type: number, minimum: 0, description: "Smallest beta of the range (included)."}
          max: {type: number, minimum: 0, description: "Largest beta of the range (included)."}
          step: {type: number, exclusiveMinimum: 0, description: "Spacing of the range's betas."}
  metric:
    type: object
    additionalProperties: false
    required: [ground_cost, wasserstein, iteration, tol, max_iter, certify]
    description: >-
      The fixed-point state-action metric d of a domain (paper Sec. 4.1 and App. C, "Ferns' fixed-point
      metric"): d(x, y) = |r(x) - r(y)| + gamma W_rho(P(.|x), P(.|y)), with the state ground metric rho
      iterated to a fixed point of an action-matching rule.
    properties:
      ground_cost:
        enum: [same_action, matching, hausdorff]
        description: >-
          Metric ground cost. How the state metric rho compares the actions of two states:
          `same_action` rho(s,u) = max_a d((s,a),(u,a)) (Ferns et al.); `matching` the bottleneck over
          bijections of the actions, min_phi max_a d((s,a),(u,phi(a))); `hausdorff` the Hausdorff / lax
          matching of the paper's theory (Def. 4, App. C). Published: `matching` in Four Rooms,
          `same_action` in Taxi, DoorKey and SysAdmin.
      wasserstein:
        enum: [auto, deterministic, exact_ot, four_rooms_exact, four_rooms_published]
        description: >-
          Wasserstein formula. How W_rho between next-state laws is evaluated: `deterministic` successor
          lookup (Taxi, DoorKey), `exact_ot` exact optimal transport (SysAdmin), `four_rooms_exact` the
          structured exact formula of the slippery grid, `four_rooms_published` the structured formula
          with the defect of the published Four Rooms runs (the non-reset mass scaled by (1 - p) twice
          in the mixed case), `auto` chosen from the MDP. Published: `four_rooms_published` (Four
          Rooms), `deterministic` (Taxi, DoorKey), `exact_ot` (SysAdmin).
      iteration:
        enum: [rho, joint]
        description: >-
          Metric iteration scheme. `rho`: iterate the state metric rho alone and form d once at the end;
          `joint`: iterate d and rho together, stopping on max(|change d|, |change rho|). Both have the
          same fixed point; only the stop test differs. Published: `joint` in Four Rooms, `rho`
          elsewhere.
      tol:
        type: number
        exclusiveMinimum: 0
        description: >-
          Metric tolerance. The iteration stops at the first update whose sup-norm change is below tol
          (strict; in the units of d, i.e. of the rewards). Published: 1e-4 (Four Rooms, DoorKey), 1e-8
          (Taxi), 1e-6 (SysAdmin).
      max_iter:
        type: integer
        minimum: 1
        description: >-
          Metric iteration cap. The largest number of metric updates; the last iterate is returned.
          Published: 200 (Four Rooms, DoorKey), 2000 (Taxi) and 40 in SysAdmin, which never reaches its
          tolerance, so its metric is the 40th Picard iterate from rho = 0 (the 40-iterate truncation).
      certify:
        type: boolean
        description: >-
          Exact fixed point solved and checked (certify). Deterministic domains with iteration `rho`:
          after the iteration has converged, replace the last iterate by the exact fixed point of the
          final action selections and verify it with one more update. Published: false (the last
          iterate is used).
  rd_domain:
    type: object
    additionalProperties: false
    required: [fixed_betas, adaptive_betas, max_outer, max_inner]
    description: "Rate-distortion fits of a domain: the two beta ladders and the solver's iteration limits."
    properties:
      fixed_betas:
        $ref: "#/$defs/ladder"
        description: >-
          Fixed-family ladder. The betas of the fixed abstractions (one plan trace each; the frontier of
          Figure 1 and Figure 2). Published: Four Rooms 0, 5, ..., 20; Taxi 0.02, ..., 0.10; DoorKey 6,
          7, 7.5, 8, 10; SysAdmin 0, 1, ..., 10.
      adaptive_betas:
        $ref: "#/$defs/ladder"
        description: >-
          Adaptive ladder. The rungs of the adaptive controller, in increasing beta (paper Sec. 5.2).
          Published: Four Rooms 0, 5, ..., 20; Taxi 0.02, ..., 0.10; DoorKey 6, 7, ..., 10; SysAdmin 0,
          0.1, ..., 10.
      max_outer:
        type: integer
        minimum: 1
        description: >-
          Blahut-Arimoto outer iterations. The largest number of medoid (decoder) updates of one fit
          (paper App. F, Algorithm 2). Published: 500 (Four Rooms), 10 (Taxi), 200 (DoorKey, SysAdmin).
      max_inner:
        type: integer
        minimum: 1
        description: >-
          Blahut-Arimoto inner iterations. The largest number of encoder/marginal updates per outer
          iteration. Published: 50 (Four Rooms, DoorKey, SysAdmin), 100 (Taxi).
  plan_domain:
    type: object
    additionalProperties: false
    required: [budget]
    description: "Planning of a domain."
    properties:
      budget:
        type: number
        exclusiveMinimum: 0
        description: >-
          Planning budget. B, in full concrete sweeps (B n pair backups): the base trace runs B sweeps,
          a fixed trace ceil(B n / |Z_beta|) abstract sweeps, the adaptive controller until its cost
          reaches B n. Published: 150 (Four Rooms), 100 elsewhere.
  domain:
    type: object
    additionalProperties: false
    required: [mdp, metric, rd, plan]
    description: "Everything domain-specific: its kind, the kind's parameters, the metric, the fits and the plan."
    properties:
      source:
        type: string
        description: >-
          Domain kind. How the MDP is made: one of the paper's builders (four_rooms, taxi, doorkey,
          sysadmin) or an outside source (gymnasium: a Gymnasium toy-text environment; file: a
          .npz/.h5 file of arrays; prism: a PRISM model built with stormpy; explicit: PRISM explicit
          model files .tra/.lab/...; drn: a Storm DRN file). Default: the entry's own
          name (rdabs.domains.registry).
      title:
        type: string
        description: >-
          Display name. The domain's name in tables and figures (default: the entry's name, or the
          kind's name for the paper's domains).
      gamma:
        type: [number, "null"]
        minimum: 0
        exclusiveMaximum: 1
        description: >-
          Discount of this domain. Overrides the variant's gamma; null (sources that store one: file)
          takes the source's gamma.
      mdp:
        type: object
        description: >-
          Parameters of the domain's kind. The schema fragment next to the kind's module in
          src/rdabs/domains/ (four_rooms.schema.yaml, ..., from_gymnasium.schema.yaml {id, kwargs},
          from_file.schema.yaml {path}, from_prism.schema.yaml {path, constants, reward, sense,
          deadlocks, absorbing}, from_explicit.schema.yaml {tra, lab, srew, trew, sta, chlab, reward,
          sense, absorbing, deadlocks, duplicate_labels}, from_drn.schema.yaml {path, reward, sense,
          absorbing, deadlocks, duplicate_labels}).
      metric: {$ref: "#/$defs/metric"}
      rd: {$ref: "#/$defs/rd_domain"}
      plan: {$ref: "#/$defs/plan_domain"}
  variant:
    type: object
    additionalProperties: false
    required: [gamma, domains, rd, plan, baselines, selection, figures]
    description: "One variant's complete set of choices (after merging its override into `defaults`)."
    properties:
      gamma:
        type: number
        minimum: 0
        exclusiveMaximum: 1
        description: "Discount factor. gamma of every domain's MDP, of the metric and of planning. Published: 0.95."
      domains:
        type: object
        additionalProperties: {$ref: "#/$defs/domain"}
        description: >-
          Per-domain blocks by entry name (mdp, metric, rd, plan; a sweep's block applies to every size):
          the paper's four_rooms, taxi, doorkey and sysadmin, whose mdp blocks follow their kinds'
          schemas (added by the registry), and entries of your own with a source.
      rd:
        type: object
        additionalProperties: false
        required: [tol, prune_threshold, q_floor, tie_rtol, warm_start, outer_stop, objective_eps, merge_duplicates, auto_ladder]
        description: "The flat Blahut-Arimoto solver (paper App. F, Algorithm 2), common to all domains."
        properties:
          tol:
            type: number
            exclusiveMinimum: 0
            description: >-
              Blahut-Arimoto inner tolerance. The inner loop stops when both max |change nu| and
              max |change q| are below tol (probabilities). Published: 1e-6.
          prune_threshold:
            type: number
            minimum: 0
            description: >-
              Code pruning threshold. After a fit, codes with marginal q(z) <= prune_threshold are
              dropped and the encoder rows renormalised (absolute probability). Published: 1e-4.
          q_floor:
            type: number
            exclusiveMinimum: 0
            exclusiveMaximum: 1
            description: >-
              Code marginal floor. Entrywise lower bound of q inside the solver (a probability in
              (0, 1)). Published: 1e-15.
          tie_rtol:
            type: number
            minimum: 0
            description: >-
              Medoid tie tolerance. In the decoder update the candidates are the pairs within relative
              tie_rtol of the minimum cost; the lowest index among them is taken. Published: 1e-9.
          warm_start:
            type: boolean
            description: >-
              Fitting mode (warm vs cold fits). true: the rungs of a ladder are fitted in increasing beta,
              each warm-started from the previous unpruned fit (diversified), as the paper's text
              describes; false: every beta is fitted independently from the cold start. Published: false
              (cold fits match the published DoorKey row).
          outer_stop:
            enum: [decoder, objective]
            description: >-
              Blahut-Arimoto outer stop rule. `decoder`: stop when the medoid step changes no
              representative; `objective`: stop when the objective changes by at most objective_eps (the
              paper's Algorithm 2). Published: `decoder`.
          objective_eps:
            type: number
            exclusiveMinimum: 0
            description: >-
              Objective stop tolerance. Used by outer_stop `objective` (in nats of the BA objective
              I + beta distortion). Published: unused.
          merge_duplicates:
            type: boolean
            description: >-
              Duplicate representatives merged. true: codes that share a representative are merged (their
              encoder columns added) before planning and cost accounting; false: they count separately in
              |Z| and in the planning cost. Published: false.
          auto_ladder:
            type: object
            additionalProperties: false
            required: [fixed_points, adaptive_points, distortion_fraction]
            description: >-
              Auto ladder rule. The parameters of every ladder written `auto` (docs/method.md#auto-ladder).
              Not used by the paper's ladders.
            properties:
              fixed_points:
                type: integer
                minimum: 2
                description: Auto fixed ladder length. Number of betas, evenly spaced from 0 to beta_max.
              adaptive_points:
                type: integer
                minimum: 2
                description: >-
                  Auto adaptive ladder length. Number of rungs, evenly spaced from 0 to beta_max; with
                  adaptive_points - 1 a multiple of fixed_points - 1 the fixed betas are rungs of it.
              distortion_fraction:
                type: number
                exclusiveMinimum: 0
                exclusiveMaximum: 1
                description: >-
                  Auto ladder end point. beta_max is where the soft-assignment distortion falls to this
                  fraction of its value at beta = 0.
      plan:
        type: object
        additionalProperties: false
        required: [residual, switch_error, tie_rtol, value_iteration_tol, value_iteration_max_iter]
        description: "Planning and the adaptive controller (paper Sec. 4.2, App. G, 'Planning and grounding')."
        properties:
          residual:
            enum: [grounded, abstract]
            description: >-
              Residual definition. The residual a checkpoint compares with the switching error:
              `grounded` max_s |max_a Q_next(s,a) - max_a Q(s,a)| of the grounded values, `abstract`
              the sup norm of the abstract update. Published: `grounded`.
          switch_error:
            enum: [mu_average, worst_case]
            description: >-
              Switching error. The threshold eps_i of the adaptive rule: `mu_average` the mu-average
              decoder distortion of the rung, `worst_case` the worst-case abstraction error Delta_H of
              Def. 4. Published: `mu_average`.
          tie_rtol:
            type: number
            minimum: 0
            description: >-
              Greedy tie tolerance. The greedy policy of a checkpoint takes the lowest action index among
              the actions within tie_rtol * max(1, max |Q|) of the state's maximum (relative to the sup
              norm of Q), so that actions tied in exact arithmetic are not decided by rounding; 0 is the
              plain argmax. Default: 1e-9 (the published runs used the plain argmax).
          value_iteration_tol:
            type: number
            exclusiveMinimum: 0
            description: >-
              Value iteration tolerance. Sup-norm change at which value iteration for the optimal V* and
              Q* stops (reward units). Published: 1e-12.
          value_iteration_max_iter:
            type: integer
            minimum: 1
            description: "Value iteration cap. Largest number of Bellman updates for V* and Q*. Published: 20000."
      quotient:
        type: object
        additionalProperties: false
        description: >-
          The exact quotient by state bisimulation (docs/method.md#quotient-stage): the `quotient` stage
          computes it for every domain, and the metric is computed on the quotient model and lifted to the
          original choices whenever it has fewer states than the model. Optional; both keys have defaults.
        properties:
          enabled:
            type: boolean
            default: true
            description: >-
              Quotient enabled. false: the quotient stage stores the identity partition (every state its own
              class), so every stage computes on the full model (to compare a quotient run with a full one).
              Default true.
          atol:
            type: number
            minimum: 0
            maximum: 1.0e-3
            default: 1.0e-12
            description: >-
              Quotient tolerance. Rewards and class masses within atol of each other (gap grouping) count as
              equal in the partition refinement (docs/method.md#quotient-equality); a wider atol gives an
              approximate bisimulation, whose measured defects are stored. Default 1e-12
              (rdabs.quotient.DEFAULT_ATOL).
      baselines:
        type: object
        additionalProperties: false
        required: [bisimulation_decimals, homomorphism_rel_tol]
        description: "The exact baselines of Table 1 (paper App. G, 'Exact bisimulation baselines')."
        properties:
          bisimulation_decimals:
            type: integer
            minimum: 0
            maximum: 15
            description: >-
              Bisimulation rounding. Rewards and block masses are compared after rounding to this many
              decimal places in the partition refinement. Published: 9.
          homomorphism_rel_tol:
            type: number
            minimum: 0
            description: >-
              Homomorphism zero-distance tolerance. Two pairs are linked when d <= tol x max(1, max d);
              the homomorphism rate counts the connected components. Published: 1e-8.
      selection:
        type: object
        additionalProperties: false
        required: [table1_rule, table1_tol, table1_nearest_fixed, sysadmin_fraction, sysadmin_star]
        description: "Which checkpoint and which RD row the tables report (paper Sec. 6, App. G)."
        properties:
          table1_rule:
            enum: [first_optimal, nearest_final_beta]
            description: >-
              Table 1 selection rule. `first_optimal`: the first adaptive checkpoint, in (cost, sweep)
              order, whose policy reaches the optimal return, with its rung's projected split;
              `nearest_final_beta`: the fixed row nearest the adaptive run's final beta, total from the
              raw I(X;Z). Published: `first_optimal`.
          table1_tol:
            type: number
            minimum: 0
            description: >-
              Table 1 optimality tolerance. A checkpoint reaches the optimum when its mean return is at
              least the optimal mean return minus table1_tol (return units). Published: 1e-9.
          table1_nearest_fixed:
            type: boolean
            description: >-
              Table 1 nearest-fixed lookup. true: the split is read from the fixed row nearest the
              selected rung's beta instead of the rung's own fit. Published: false.
          sysadmin_fraction:
            type: number
            exclusiveMinimum: 0
            maximum: 1
            description: >-
              SysAdmin near-optimal threshold. The selected checkpoint is the first whose return is at
              least this fraction of the base trace's final return. Published: 0.99.
          sysadmin_star:
            enum: [nearest_fixed, in_use]
            description: >-
              SysAdmin selection rule (nearest fixed row vs rung in use). Which RD row gives the star of
              Figure 2 and the selected numbers: `nearest_fixed` the fixed integer-beta row nearest the
              selected beta (ties to the lower), `in_use` the adaptive rung in use at the selected
              checkpoint. Published: `nearest_fixed`.
      figures:
        type: object
        additionalProperties: false
        required: [compute_axis, frontier_rate, max_sweep]
        description: "Presentation choices of Figure 1 (no table number depends on them)."
        properties:
          compute_axis:
            enum: [updates, equivalent_sweeps]
            description: >-
              Figure 1 compute axis. x-axis of the return traces: `updates` the raw sweep index,
              `equivalent_sweeps` the cumulative cost in full concrete sweeps. Published: `updates`.
          frontier_rate:
            enum: [raw, projected]
            description: >-
              Figure 1 frontier rate. y-axis of the toy frontiers: `raw` 2^I(X;Z)/n, `projected`
              2^(projected bits)/n as in Figure 2. Published: `raw`.
          max_sweep:
            type: integer
            minimum: 1
            description: "Figure 1 trace range. Largest sweep index shown in the return traces. Published: 30."
