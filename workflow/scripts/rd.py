from rdabs.stages import run_from_snakemake
from rdabs.stages.rd import run

run_from_snakemake(snakemake, run)
