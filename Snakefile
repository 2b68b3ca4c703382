# Reproduction pipeline for "Adaptive state-action abstractions via rate-distortion".
# Thin: config + schema validation + one rule file per stage + `rule all`. See README.md.

configfile: "config.yaml"


include: "workflow/rules/common.smk"
include: "workflow/rules/mdp.smk"


rule all:
    input:
        all_targets(),
    default_target: True
