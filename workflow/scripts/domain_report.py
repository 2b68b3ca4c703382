from rdabs.stages import run_from_snakemake
from rdabs.stages.report import domain_report

run_from_snakemake(snakemake, domain_report)
