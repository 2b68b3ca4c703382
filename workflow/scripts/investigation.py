from rdabs.stages import run_from_snakemake

run_from_snakemake(snakemake, snakemake.rule, module=f"rdabs.analysis.investigations.{snakemake.rule}", function="run")
