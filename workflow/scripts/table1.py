from rdabs.stages import run_from_snakemake
from rdabs.stages.tables import table1

run_from_snakemake(snakemake, table1)
