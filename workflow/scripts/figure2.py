from rdabs.stages import run_from_snakemake
from rdabs.stages.figures import figure2

run_from_snakemake(snakemake, figure2)
