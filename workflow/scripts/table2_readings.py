from rdabs.analysis.investigations.table2_readings import run
from rdabs.stages import run_from_snakemake

run_from_snakemake(snakemake, run)
