"""The results summary: ``results/results.md``, one Markdown page with the headline tables of a run.

Written by the ``comparison`` job next to ``results/comparison.md`` from the same input tables
(Table 1, the SysAdmin scaling table, the Table 2 summary and the certificate summary of each
compared variant), so it is regenerated whenever one of them changes and cannot go stale.
``docs/results.md`` is the committed copy of the default run's page; ``.ci/run`` checks that a
fresh default run writes exactly that file.

Nothing here computes a number: every cell is a value of an input table, rounded for display.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import pandas as pd

from rdabs.analysis.table1 import TABLE1_COLUMNS
from rdabs.outputs import to_markdown

#: Columns shown per table (those missing from a table are skipped, so older tables still render);
#: Table 1 shows the columns of its own Markdown table (:data:`rdabs.analysis.table1.TABLE1_COLUMNS`).
SCALING_COLUMNS = (
    "N",
    "n_states",
    "n_actions",
    "selected_beta",
    "selected_sweep",
    "fixed_beta",
    "total_rate",
    "state_rate",
    "action_rate",
    "normalised_distortion",
    "max_d",
    "in_use_total_rate",
)
TABLE2_COLUMNS = (
    "rank",
    "state_factor",
    "state_bits",
    "state_relevance",
    "action_factor",
    "action_bits",
    "action_relevance",
)
CERTIFICATE_COLUMNS = (
    "domain",
    "checkpoints",
    "violations",
    "max_ratio",
    "hypothesis_share",
    "informative_share",
    "pair_violations",
    "pair_informative_share",
)

INTRO = """\
# Results

The headline tables of the run, as the pipeline wrote them: written by the `comparison` job to
`results/results.md` from `results/<variant>/tables/` (do not edit this page by hand; `.ci/run`
checks that a fresh default run writes exactly the committed `docs/results.md`). The published
values beside ours, table by table: `results/<variant>/tables/*.md`; every published number under
both variants with the choice that moves it: `results/comparison.md`. What the columns mean:
[Table 1 selection](method.md#table1-selection), [SysAdmin quantities](method.md#sysadmin-quantities),
[Table 2](method.md#table2), [the certificate](method.md#certificate); open questions and evidence:
[docs/findings.md](findings.md).
"""


def pick(df: pd.DataFrame, columns: Sequence[str]) -> pd.DataFrame:
    """The ``columns`` of ``df`` that it has, in that order."""
    return df[[c for c in columns if c in df.columns]]


def certificate_rows(df: pd.DataFrame) -> pd.DataFrame:
    """The per-domain aggregate rows (``kind == "all_abstract"``) of a certificate summary."""
    return df[df["kind"] == "all_abstract"] if "kind" in df.columns else df


def results_markdown(tables: Mapping[str, Mapping[str, pd.DataFrame]], variants: Sequence[str]) -> str:
    """The results page for ``variants`` (``paper`` and ``exact`` first; others are skipped).

    ``tables[variant]`` maps ``table1``, ``scaling``, ``table2`` (the Table 2 summary) and
    ``certificates`` to DataFrames; a missing table is left out (a subset run without SysAdmin has
    no scaling table)."""
    parts = [INTRO]
    for v in list(variants)[:2]:
        t = tables.get(v, {})
        parts.append(f"## `{v}` variant\n")
        if "table1" in t:
            parts.append("Table 1 (rates are fractions of the full pair set; adaptive = state x action):\n")
            parts.append(to_markdown(pick(t["table1"], TABLE1_COLUMNS)) + "\n")
        if "scaling" in t:
            parts.append(
                "SysAdmin scaling (`total/state/action_rate`: the nearest fixed integer-beta row, the published "
                "choice; `in_use_total_rate`: the adaptive rung in use):\n"
            )
            parts.append(to_markdown(pick(t["scaling"], SCALING_COLUMNS)) + "\n")
        if "table2" in t:
            parts.append("Table 2 (factor probes, bits and relevance averaged over the SysAdmin sizes):\n")
            parts.append(to_markdown(pick(t["table2"], TABLE2_COLUMNS)) + "\n")
        if "certificates" in t:
            parts.append(
                "Theorem 1 certificate over all abstract checkpoints (`max_ratio`: largest true error / bound; "
                "`informative_share`: checkpoints where the bound is below the trivial cap):\n"
            )
            parts.append(to_markdown(pick(certificate_rows(t["certificates"]), CERTIFICATE_COLUMNS)) + "\n")
    return "\n".join(parts)
