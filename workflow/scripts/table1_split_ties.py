from rdabs.analysis.investigations.table1_split_ties import run
from rdabs.stages import run_from_snakemake

run_from_snakemake(snakemake, run)
