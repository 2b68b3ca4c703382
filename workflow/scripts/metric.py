from rdabs.stages import run_from_snakemake

run_from_snakemake(snakemake, "metric")
