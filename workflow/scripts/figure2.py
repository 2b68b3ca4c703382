from rdabs.stages import run_from_snakemake

run_from_snakemake(snakemake, "figure2", module="rdabs.stages.figures", function="figure2")
