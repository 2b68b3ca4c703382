from rdabs.stages import run_from_snakemake
from rdabs.stages.tables import sysadmin_scaling

run_from_snakemake(snakemake, sysadmin_scaling)
