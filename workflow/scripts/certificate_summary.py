from rdabs.stages import run_from_snakemake

run_from_snakemake(snakemake, "certificate_summary", module="rdabs.stages.tables", function="certificate_summary")
