$schema: "https://json-schema.org/draft/2020-12/schema"
description: Configuration of the rdabs reproduction pipeline (config.yaml).
type: object
additionalProperties: false
required: [variants, domains, sysadmin_n, defaults, variant_overrides]
properties:
  variants:
    type: array
    minItems: 1
    items: {type: string, pattern: "^[A-Za-z][A-Za-z0-9_-]*$"}
    description: names of the variants to build (keys of variant_overrides)
  domains:
    type: array
    minItems: 1
    items: {enum: [four_rooms, taxi, doorkey, sysadmin]}
  sysadmin_n:
    type: array
    items: {type: integer, minimum: 2, maximum: 12}
  batch:
    type: object
    description: >-
      artifacts per job, per domain kind: `rd` fits and `plan_fixed` plans of one ladder chunk are
      made by one job (an integer >= 1, or `ladder` for the whole ladder; default 1). Changes no number
      and enters no recipe (docs/pipeline.md#batching).
    propertyNames: {enum: [four_rooms, taxi, doorkey, sysadmin]}
    additionalProperties:
      type: object
      additionalProperties: false
      properties:
        rd: {$ref: "#/$defs/batch_size"}
        plan_fixed: {$ref: "#/$defs/batch_size"}
  defaults: {$ref: "#/$defs/variant"}
  variant_overrides:
    type: object
    additionalProperties: {type: object}
    description: per-variant overrides of `defaults` (validated after merging)
$defs:
  batch_size:
    oneOf:
      - {type: integer, minimum: 1}
      - {const: ladder}
  ladder:
    oneOf:
      - type: array
        minItems: 1
        items: {type: number, minimum: 0}
      - type: object
        additionalProperties: false
        required: [min, max, step]
        properties:
          min: {type: number, minimum: 0}
          max: {type: number, minimum: 0}
          step: {type: number, exclusiveMinimum: 0}
  metric:
    type: object
    additionalProperties: false
    required: [ground_cost, wasserstein, iteration, tol, max_iter, certify]
    properties:
      certify: {type: boolean, description: "deterministic domains: solve the fixed point exactly after Picard and check it"}
      ground_cost: {enum: [same_action, matching, hausdorff]}
      wasserstein: {enum: [auto, deterministic, exact_ot, four_rooms_exact, four_rooms_published]}
      iteration: {enum: [rho, joint]}
      tol: {type: number, exclusiveMinimum: 0}
      max_iter: {type: integer, minimum: 1}
  rd_domain:
    type: object
    additionalProperties: false
    required: [fixed_betas, adaptive_betas, max_outer, max_inner]
    properties:
      fixed_betas: {$ref: "#/$defs/ladder"}
      adaptive_betas: {$ref: "#/$defs/ladder"}
      max_outer: {type: integer, minimum: 1}
      max_inner: {type: integer, minimum: 1}
  plan_domain:
    type: object
    additionalProperties: false
    required: [budget]
    properties:
      budget: {type: number, exclusiveMinimum: 0}
  domain:
    type: object
    additionalProperties: false
    required: [mdp, metric, rd, plan]
    properties:
      mdp: {type: object}
      metric: {$ref: "#/$defs/metric"}
      rd: {$ref: "#/$defs/rd_domain"}
      plan: {$ref: "#/$defs/plan_domain"}
  variant:
    type: object
    additionalProperties: false
    required: [gamma, seed, domains, rd, plan, baselines, selection, figures]
    properties:
      gamma: {type: number, minimum: 0, exclusiveMaximum: 1}
      seed: {type: integer, minimum: 0}
      domains:
        type: object
        additionalProperties: false
        required: [four_rooms, taxi, doorkey, sysadmin]
        properties:
          four_rooms:
            allOf:
              - {$ref: "#/$defs/domain"}
              - properties:
                  mdp:
                    type: object
                    additionalProperties: false
                    properties: {slip: {type: number, minimum: 0, maximum: 1}}
          taxi:
            allOf:
              - {$ref: "#/$defs/domain"}
              - properties:
                  mdp: {type: object, additionalProperties: false, properties: {}}
          doorkey:
            allOf:
              - {$ref: "#/$defs/domain"}
              - properties:
                  mdp:
                    type: object
                    additionalProperties: false
                    properties: {reachable_only: {type: boolean}}
          sysadmin:
            allOf:
              - {$ref: "#/$defs/domain"}
              - properties:
                  mdp:
                    type: object
                    additionalProperties: false
                    required: [p_base, rho, p_recover, p_reboot, c_reboot]
                    properties:
                      p_base: {type: number, minimum: 0, maximum: 1}
                      rho: {type: number, minimum: 0}
                      p_recover: {type: number, minimum: 0, maximum: 1}
                      p_reboot: {type: number, minimum: 0, maximum: 1}
                      c_reboot: {type: number}
      rd:
        type: object
        additionalProperties: false
        required: [tol, prune_threshold, q_floor, tie_rtol, warm_start, outer_stop, objective_eps, merge_duplicates]
        properties:
          tol: {type: number, exclusiveMinimum: 0}
          prune_threshold: {type: number, minimum: 0}
          q_floor: {type: number, minimum: 0}
          tie_rtol: {type: number, minimum: 0}
          warm_start: {type: boolean}
          outer_stop: {enum: [decoder, objective]}
          objective_eps: {type: number, exclusiveMinimum: 0}
          merge_duplicates: {type: boolean}
      plan:
        type: object
        additionalProperties: false
        required: [residual, switch_error, value_iteration_tol, value_iteration_max_iter]
        properties:
          residual: {enum: [grounded, abstract]}
          switch_error: {enum: [mu_average, worst_case]}
          value_iteration_tol: {type: number, exclusiveMinimum: 0}
          value_iteration_max_iter: {type: integer, minimum: 1}
      baselines:
        type: object
        additionalProperties: false
        required: [bisimulation_decimals, homomorphism_rel_tol]
        properties:
          bisimulation_decimals: {type: integer, minimum: 0, maximum: 15}
          homomorphism_rel_tol: {type: number, minimum: 0}
      selection:
        type: object
        additionalProperties: false
        required: [table1_rule, table1_tol, table1_nearest_fixed, sysadmin_fraction, sysadmin_star]
        properties:
          table1_rule: {enum: [first_optimal, nearest_final_beta]}
          table1_tol: {type: number, minimum: 0}
          table1_nearest_fixed: {type: boolean}
          sysadmin_fraction: {type: number, exclusiveMinimum: 0, maximum: 1}
          sysadmin_star: {enum: [nearest_fixed, in_use]}
      figures:
        type: object
        additionalProperties: false
        required: [compute_axis, frontier_rate, max_sweep]
        properties:
          compute_axis: {enum: [updates, equivalent_sweeps]}
          frontier_rate: {enum: [raw, projected]}
          max_sweep: {type: integer, minimum: 1}
