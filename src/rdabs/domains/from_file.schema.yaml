# JSON-schema fragment (draft 2020-12) of the description of a file source (rdabs.domains.from_file).
$schema: "https://json-schema.org/draft/2020-12/schema"
description: >-
  A finite MDP read from a .npz or .h5 file: dense P (S, A, S) or sparse triplets (s, a, s2, p,
  n_states, n_actions), R (S, A) or (S, A, S), optional gamma, state_labels, action_names, enabled.
type: object
additionalProperties: false
required: [path]
properties:
  path:
    type: string
    minLength: 1
    description: >-
      path of the .npz or .h5/.hdf5 file (relative paths are relative to the working directory;
      ~ is expanded)
