from rdabs.stages import run_from_snakemake
from rdabs.stages.tables import table2

run_from_snakemake(snakemake, table2)
