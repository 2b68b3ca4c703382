from rdabs.analysis.investigations.certificate_failures import run
from rdabs.stages import run_from_snakemake

run_from_snakemake(snakemake, run)
