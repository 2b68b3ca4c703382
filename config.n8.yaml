# Non-default overlay: the SysAdmin sweep extended to N = 8 (256 states x 9 actions, n = 2304),
# both variants, so Figure 2, the scaling table and Table 2 cover N = 2..8.
#   snakemake --cores 2 --configfile config.yaml config.n8.yaml
# Measured cost and where the time goes: bench/results/n8.json and the README's "SysAdmin at N = 8".
variants: [paper, exact]
domains: [sysadmin]
sysadmin_n: [2, 3, 4, 5, 6, 7, 8]
