# Local default profile (Snakemake picks up profiles/default automatically).
cores: 2
printshellcmds: false
rerun-incomplete: true
keep-going: false
latency-wait: 5
# Reruns follow content, not modification times (docs/pipeline.md#triggers): an input newer than a
# job's output counts as changed only if its sha256 differs from the one recorded when the job ran
# (Snakemake records and compares checksums of inputs up to this size: all of ours); `code` is off
# because its only extra check is the workflow scripts' mtimes (a fresh clone's are newer than any
# copied result). Code changes still rerun: every job's `code` param holds the package code hash of
# its stage and the hash of its script, and the `params` trigger compares them.
rerun-triggers: [mtime, params, input, software-env]
max-checksum-file-size: 1TB
