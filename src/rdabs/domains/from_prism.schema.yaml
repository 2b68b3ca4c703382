# JSON-schema fragment (draft 2020-12) of the description of a PRISM source (rdabs.domains.from_prism).
$schema: "https://json-schema.org/draft/2020-12/schema"
description: >-
  A finite MDP built with stormpy from a PRISM MDP model (.nm): the states reachable from the
  initial states, actions from the command labels, rewards from one reward structure.
type: object
additionalProperties: false
required: [path]
properties:
  path:
    type: string
    minLength: 1
    description: >-
      path of the .nm file (relative to the working directory), or stormpy-examples:<file> for a
      model shipped with stormpy (stormpy/examples/files/mdp/<file>), e.g. stormpy-examples:slipgrid.nm
  constants:
    type: object
    default: {}
    additionalProperties: {type: [integer, number, boolean]}
    description: >-
      values of the model's undefined constants (every one must be given; constants the file
      defines cannot be overridden), e.g. {N: 4, p: 0.1}
  reward:
    type: [string, "null"]
    default: null
    description: >-
      name of the reward structure that gives R(s, a) (state + action + expected transition
      reward); null uses the model's only reward structure (an error if it has none or several)
  sense:
    enum: [reward, cost]
    default: reward
    description: >-
      whether the reward structure is a reward to maximise (reward: R is its expected value) or a
      cost to minimise (cost: R is the negated expected value), e.g. cost for a structure that
      counts steps
  disabled_actions:
    enum: [self_loop_min_reward, error]
    default: self_loop_min_reward
    description: >-
      how an action that a state does not enable is represented: self_loop_min_reward (a
      self-loop whose reward is the minimum reward over enabled pairs; never strictly better than
      an enabled action) or error (refuse the model)
  deadlocks:
    enum: [absorb, error]
    default: absorb
    description: >-
      what a state without any enabled command becomes: absorb (absorbing, every action a
      self-loop with reward 0) or error (refuse the model)
