from rdabs.stages import run_from_snakemake

run_from_snakemake(snakemake, "table2", module="rdabs.stages.tables", function="table2")
