# Non-default overlay: the SysAdmin sweep extended to N = 9 (512 states x 10 actions, n = 5120),
# both variants, so Figure 2, the scaling table and Table 2 cover N = 2..9.
#   snakemake --cores 2 --configfile config.yaml config.n9.yaml
# Its N = 2..8 artifacts are those of the default run and of config.n8.yaml (same recipes). At the
# default limit of 16000 MB the size guard refuses N = 9 before any job starts: from the sizes alone
# (an upper bound) it estimates 44 GB for the adaptive trace (101 rungs of two n x n encoders); the
# metric (83 GB on the sizes alone: every pair of up to n next-state laws, no symmetry) is checked by
# its job once the quotient is known, and that job counts its transport problems (438,799 orbit
# pairs under the ring's symmetry): 4.5 GB (docs/performance.md#n9). Run it on a node with at least
# 32 GB and raise the limit past the pre-run bound (uncomment the `limits` line below); give the
# metric the node's cores with metric_threads (the artifact is the same for any thread count).
variants: [paper, exact]
domains: [sysadmin]
sysadmin_n: [2, 3, 4, 5, 6, 7, 8, 9]
# limits: {max_job_memory_mb: 90000}
