# JSON-schema fragment (draft 2020-12) of the `mdp` block of a Taxi domain (rdabs.domains.taxi).
$schema: "https://json-schema.org/draft/2020-12/schema"
description: >-
  Taxi (paper App. G): the Taxi-v3 dynamics (5x5 grid, four depots, pickup and dropoff) with an
  absorbing success state. It has no parameters.
type: object
additionalProperties: false
properties: {}
