from rdabs.stages import run_from_snakemake
from rdabs.stages.tables import certificate_summary

run_from_snakemake(snakemake, certificate_summary)
