# JSON-schema fragment (draft 2020-12) of the `mdp` block of a Four Rooms domain (rdabs.domains.four_rooms).
$schema: https://json-schema.org/draft/2020-12/schema
description: 'Four Rooms: the 4-room grid world with a slippery move (paper App. G, "Four Rooms").'
type: object
additionalProperties: false
properties:
  slip:
    type: number
    minimum: 0
    maximum: 1
    default: 0.1
    description: 'Four Rooms slip probability. With probability 1 - slip the chosen move is executed,
      otherwise the agent stays. Published: 0.1.'
