from rdabs.stages import run_from_snakemake
from rdabs.stages.report import grid_map

run_from_snakemake(snakemake, grid_map)
