from rdabs.stages import run_from_snakemake

run_from_snakemake(snakemake, "sysadmin_scaling", module="rdabs.stages.tables", function="sysadmin_scaling")
