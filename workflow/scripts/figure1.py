from rdabs.stages import run_from_snakemake
from rdabs.stages.figures import figure1

run_from_snakemake(snakemake, figure1)
