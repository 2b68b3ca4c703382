# JSON-schema fragment (draft 2020-12) of the `mdp` block of a DoorKey domain (rdabs.domains.doorkey).
$schema: "https://json-schema.org/draft/2020-12/schema"
description: >-
  DoorKey (paper App. G): a fully observable 5x5 grid with a wall, a locked door, a key and a
  goal; the agent turns, moves forward, picks up the key and toggles the door.
type: object
additionalProperties: false
properties:
  reachable_only:
    type: boolean
    default: false
    description: >-
      Reachable states only. true drops the closed-door states of the right room, which no
      trajectory from the left room reaches; false keeps them. Published: false (233 states).
