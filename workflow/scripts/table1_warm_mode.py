from rdabs.analysis.investigations.table1_warm_mode import run
from rdabs.stages import run_from_snakemake

run_from_snakemake(snakemake, run)
