# JSON-schema fragment (draft 2020-12) of the description of a Gymnasium source (rdabs.domains.from_gymnasium).
$schema: "https://json-schema.org/draft/2020-12/schema"
description: >-
  A finite MDP read from a Gymnasium environment that exposes the toy-text transition table
  env.unwrapped.P[s][a] = [(p, s2, r, terminated), ...] (FrozenLake-v1, CliffWalking-v1, Taxi-v4).
type: object
additionalProperties: false
required: [id]
properties:
  id:
    type: string
    minLength: 1
    description: registered Gymnasium id, e.g. FrozenLake-v1, CliffWalking-v1, Taxi-v4
  kwargs:
    type: object
    default: {}
    description: >-
      keyword arguments of the environment's constructor, e.g. {map_name: 8x8, is_slippery: false}
      or {desc: [SFFF, FHFH, FFFH, HFFG]} for FrozenLake
