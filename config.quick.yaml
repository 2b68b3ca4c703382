# Quick overlay for tests, CI and the SLURM check: small ladders and budgets, DoorKey + SysAdmin N=2,3.
#   snakemake --configfile config.yaml config.quick.yaml
variants: [paper, exact]
domains: [doorkey, sysadmin]
sysadmin_n: [2, 3]
defaults:
  domains:
    doorkey:
      rd: {fixed_betas: [6, 8], adaptive_betas: {min: 6, max: 8, step: 1}, max_outer: 30}
      plan: {budget: 20}
    sysadmin:
      rd: {fixed_betas: {min: 0, max: 4, step: 2}, adaptive_betas: {min: 0, max: 4, step: 1}, max_outer: 30}
      plan: {budget: 20}
