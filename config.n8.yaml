# Non-default overlay: the SysAdmin sweep extended to N = 8 (256 states x 9 actions, n = 2304).
#   snakemake --cores 2 --configfile config.yaml config.n8.yaml
variants: [paper]
domains: [sysadmin]
sysadmin_n: [8]
