"""Investigations of the differences that remain between the `paper` variant and the published
numbers (research analyses, not benchmarks), each a pure function of a finished run's artifacts that
returns a Markdown :class:`~rdabs.analysis.investigations.common.Report`:

* :mod:`~rdabs.analysis.investigations.certificate_failures` - where the Theorem 1 bound or its
  hypothesis fails;
* :mod:`~rdabs.analysis.investigations.table1_split_ties` - Table 1's state/action split under
  medoid tie rules and rung choices;
* :mod:`~rdabs.analysis.investigations.table1_warm_mode` - the same split from sequential warm fits;
* :mod:`~rdabs.analysis.investigations.table2_readings` - Table 2 under every reading of the
  factor-probe protocol.

Each module's ``run`` is the Snakemake entry of the rule of the same name in
``workflow/rules/investigations.smk`` (``snakemake --cores 2 investigations`` writes
``results/investigations/<name>.md``); docs/findings.md summarises what they show.
"""
