from rdabs.stages import run_from_snakemake
from rdabs.stages.quotient import run

run_from_snakemake(snakemake, run)
