# Non-default overlay: the SysAdmin sweep extended to N = 9 (512 states x 10 actions, n = 5120),
# both variants, so Figure 2, the scaling table and Table 2 cover N = 2..9.
#   snakemake --cores 2 --configfile config.yaml config.n9.yaml
# Its N = 2..8 artifacts are those of the default run and of config.n8.yaml (same recipes). The N = 9
# metric is the whole cost: see the README's "SysAdmin at N = 9" for the measured per-solve cost and
# the estimate; give it the cores of a cluster node with metric_threads (the artifact is the same
# for any thread count).
variants: [paper, exact]
domains: [sysadmin]
sysadmin_n: [2, 3, 4, 5, 6, 7, 8, 9]
