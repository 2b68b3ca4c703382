from rdabs.stages import make_link_from_snakemake, run_from_snakemake

if not make_link_from_snakemake(snakemake):  # a link job (an alias after an auto ladder) loads no runner
    from rdabs.stages.plan import run

    run_from_snakemake(snakemake, run)
