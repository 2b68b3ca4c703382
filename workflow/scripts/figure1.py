from rdabs.stages import run_from_snakemake

run_from_snakemake(snakemake, "figure1", module="rdabs.stages.figures", function="figure1")
