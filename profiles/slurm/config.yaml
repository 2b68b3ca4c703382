# Cluster profile: every job is submitted with sbatch (snakemake-executor-plugin-slurm 2.8.0).
#   snakemake --profile profiles/slurm [--configfile config.yaml config.quick.yaml]
# Tested end to end on a one-node SLURM 22.05 without accounting by .ci/slurm_check.sh (facts and
# traps: docs/cluster.md#traps); tests/workflow/test_slurm_profile.py checks the keys.
# On a real cluster, look at the lines marked SITE (docs/cluster.md#site; resources: docs/cluster.md#resources).
#
# Snakemake also applies profiles/default (the workflow profile) on top of this file, and it wins
# for keys set in both: cores 2, latency-wait 5, keep-going, rerun-incomplete, printshellcmds come
# from there. Command-line flags beat both, e.g. SITE: `--latency-wait 60` on a slow shared file
# system. `--workflow-profile none` drops profiles/default.
executor: slurm
# Reruns follow content, as in profiles/default (docs/pipeline.md#triggers); repeated here so that the
# cluster profile keeps them under `--workflow-profile none`.
rerun-triggers: [mtime, params, input, software-env]
max-checksum-file-size: 1TB
jobs: 50                   # SITE: SLURM jobs in flight at once (more wait in the SLURM queue, not here)
cores: 2                   # local rules (`all`) and the CPU cap of any group job (see docs/cluster.md#traps)
retries: 1                 # resubmit a failed job once (node trouble); a real error still fails the run
# Status through squeue, not sacct: without accounting, sacct never reports a failed job and
# Snakemake waits forever (ignoring SIGTERM). squeue needs MinJobAge >= 120 s in slurm.conf, or the
# plugin silently switches back to sacct. SITE: on a cluster with slurmdbd, `sacct` works too.
slurm-status-command: squeue
# The default 40 s before the first status check makes a short DAG take ~4x longer.
slurm-init-seconds-before-status-checks: 1
# SITE: submit without --account (account guessing through sacct fails without accounting). On a
# cluster that bills an account, delete this line and set `slurm_account` below.
slurm-no-account: true
default-resources:         # each rule sets its own threads, mem_mb and runtime; these fill gaps
  mem_mb: 1000             # MB per job (sbatch --mem)
  runtime: 10              # minutes (sbatch -t)
  # slurm_partition: debug # SITE: partition; unset = the cluster's default partition
  # slurm_account: myproj  # SITE: with `slurm-no-account` removed
