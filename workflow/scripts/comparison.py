from rdabs.stages import run_from_snakemake

run_from_snakemake(snakemake, "comparison", module="rdabs.stages.comparison", function="run")
