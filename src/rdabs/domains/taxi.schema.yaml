# JSON-schema fragment (draft 2020-12) of the `mdp` block of a Taxi domain (rdabs.domains.taxi).
$schema: https://json-schema.org/draft/2020-12/schema
description: 'Taxi: the 5x5 taxi task (paper App. G, "Taxi"); its MDP has no parameters.'
type: object
additionalProperties: false
properties: {}
