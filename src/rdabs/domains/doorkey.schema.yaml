# JSON-schema fragment (draft 2020-12) of the `mdp` block of a DoorKey domain (rdabs.domains.doorkey).
$schema: https://json-schema.org/draft/2020-12/schema
description: 'DoorKey: the fully observable key-door-goal grid (paper App. G, "DoorKey").'
type: object
additionalProperties: false
properties:
  reachable_only:
    type: boolean
    default: false
    description: 'DoorKey reachable states only. false keeps the right-room states of the closed-door
      phases, which cannot be reached (233 states); they enter the metric, the rates and the returns.
      Published: false.'
