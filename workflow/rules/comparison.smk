# results/comparison.{md,csv,png,pdf} and results/results.md (the headline tables of the run): every published number under the `paper` and the `exact`
# variant, side by side, with the choices behind each difference and its measured cause when
# single-choice ablation variants are in the run, e.g.
#   snakemake --config variants=[paper,exact,ablate_ground_cost,ablate_convergence,ablate_four_rooms_w,ablate_selection,ablate_warm]
# A comparison of other variants or a domain subset goes to results/subsets/<tag>/ (docs/pipeline.md#subsets).


rule comparison:
    input:
        # certificates_<v>, table1_<v>, scaling_<v>, table2_<v> of each compared variant v
        unpack(compared_tables_of(PLAN)),
    output:
        md=paths.pattern("comparison"),
        md_html=report(paths.pattern("comparison_html"), caption="../report/comparison.rst", category="Comparison"),
        csv=paths.pattern("comparison_csv"),
        png=report(paths.pattern("comparison_png"), caption="../report/comparison_figure.rst", category="Comparison"),
        pdf=paths.pattern("comparison_pdf"),
        summary=paths.pattern("results_summary"),
        summary_html=report(paths.pattern("results_summary_html"), caption="../report/results_summary.rst",
                            category="Comparison"),
    log:
        paths.log_pattern("comparison"),
    benchmark:
        paths.benchmark_pattern("comparison")
    params:
        **job_params(PLAN, "comparison"),
    threads: 1
    resources:
        **job_resources(PLAN, "comparison"),
    script:
        "../scripts/comparison.py"
