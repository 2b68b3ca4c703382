# JSON-schema fragment (draft 2020-12) of the `mdp` block of a Four Rooms domain (rdabs.domains.four_rooms).
$schema: "https://json-schema.org/draft/2020-12/schema"
description: >-
  Four Rooms (paper App. G): an 11x11 grid of four rooms joined by hallways, four goals, uniform
  reset over all states on reaching the current goal.
type: object
additionalProperties: false
properties:
  slip:
    type: number
    minimum: 0
    maximum: 1
    default: 0.1
    description: >-
      Slip probability. With this probability a move leaves the agent in place. Published: 0.1.
