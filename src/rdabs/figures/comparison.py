"""The comparison figure: every number the paper publishes next to its value under the `paper` and
the `exact` variant (results/comparison.png / .pdf).

One panel per published table: Table 1 (the baseline and adaptive rates, paper Sec. 6.1), Table 2
(bits and relevance of the eight representatives, rank by rank, paper Sec. 6.2) and the SysAdmin
``max d`` that normalises Figure 2's distortion axis. Each row is one published number: a black
bar at the published value, a circle at the `paper` variant's value and a square at the `exact`
variant's; the x-axis is the number's own scale (rates and relevances in [0, 1], bits, distance).
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
from matplotlib.lines import Line2D

from rdabs.analysis.paper_values import PAPER_TABLE1_LABELS

from .common import FS_LABEL, FS_LEGEND, FS_TICK, FS_TITLE, check_df, new_figure, no_data, style_axes

__all__ = ["comparison_figure", "published_rows", "PANELS"]

#: (panel title, section, quantities) in drawing order.
PANELS = (
    (
        "Table 1",
        "Table 1",
        (
            "state_bisimulation_rate",
            "homomorphism_rate",
            "adaptive_rate",
            "adaptive_state_rate",
            "adaptive_action_rate",
        ),
    ),
    ("Table 2", "Table 2", ("bits", "relevance")),
    ("SysAdmin max d", "SysAdmin scaling", ("max_d",)),
)

_SHORT = {
    "state_bisimulation_rate": "bisim.",
    "homomorphism_rate": "homom.",
    "adaptive_rate": "adaptive",
    "adaptive_state_rate": "adapt. state",
    "adaptive_action_rate": "adapt. action",
    "bits": "bits",
    "relevance": "rel.",
    "max_d": "max d",
}
_COLS = ["section", "item", "quantity", "published", "paper", "exact"]
C_PAPER = "#1f77b4"
C_EXACT = "#d95f02"


def _num(v) -> float:
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def published_rows(df: pd.DataFrame, section: str, quantities) -> pd.DataFrame:
    """The rows of ``df`` (:func:`rdabs.analysis.comparison.compare` output) of ``section`` with a
    quantity in ``quantities`` and a finite published number, in input order, with numeric
    ``published, paper, exact`` and a ``label`` for the axis."""
    check_df(df, _COLS, "comparison table")
    g = df[(df["section"] == section) & df["quantity"].isin(list(quantities))].copy()
    for c in ("published", "paper", "exact"):
        g[c] = [_num(v) for v in g[c]]
    g = g[np.isfinite(g["published"].to_numpy(float))]
    # Table 2 items are ranks: label them with the published factor of that rank
    factor = {
        r["item"]: r["published"] for _, r in df[(df["section"] == section) & (df["quantity"] == "factor")].iterrows()
    }
    g["label"] = [
        f"{factor.get(i) or PAPER_TABLE1_LABELS.get(str(i), str(i))} {_SHORT.get(q, q)}"
        for i, q in zip(g["item"], g["quantity"])
    ]
    return g.reset_index(drop=True)


def comparison_figure(df: pd.DataFrame, *, width: float = 7.0):
    """Build the comparison figure (module docstring) from :func:`rdabs.analysis.comparison.compare`
    output and return the :class:`matplotlib.figure.Figure`. Axes labels are the panel titles;
    marker gids ``published:<panel>``, ``paper:<panel>``, ``exact:<panel>``."""
    panels = [(title, published_rows(df, section, qs)) for title, section, qs in PANELS]
    heights = [max(1, len(rows)) for _, rows in panels]
    fig = new_figure(width, 0.55 + 0.13 * max(heights))
    gs = fig.add_gridspec(1, len(panels), width_ratios=[1.0, 1.0, 0.8])
    for j, (title, rows) in enumerate(panels):
        ax = fig.add_subplot(gs[0, j], label=title)
        style_axes(ax)
        ax.set_title(title, fontsize=FS_TITLE, pad=3)
        if rows.empty:
            no_data(ax, "no published numbers")
            continue
        y = np.arange(len(rows))[::-1].astype(float)
        ax.plot(
            rows["published"],
            y,
            linestyle="none",
            marker="|",
            markersize=9,
            markeredgewidth=1.4,
            color="black",
            zorder=3,
            gid=f"published:{title}",
        )
        ax.plot(
            rows["paper"],
            y + 0.12,
            linestyle="none",
            marker="o",
            markersize=3.2,
            color=C_PAPER,
            markeredgewidth=0,
            zorder=4,
            gid=f"paper:{title}",
        )
        ax.plot(
            rows["exact"],
            y - 0.12,
            linestyle="none",
            marker="s",
            markersize=3.0,
            color=C_EXACT,
            markeredgewidth=0,
            zorder=4,
            gid=f"exact:{title}",
        )
        ax.set_yticks(y)
        ax.set_yticklabels(rows["label"], fontsize=FS_TICK - 0.5)
        ax.set_ylim(-0.7, len(rows) - 0.3)
        ax.grid(axis="y", color="0.92", linewidth=0.5, zorder=0)
        ax.set_xlabel("value", fontsize=FS_LABEL, labelpad=1.5)
    handles = [
        Line2D(
            [], [], linestyle="none", marker="|", markersize=8, markeredgewidth=1.4, color="black", label="published"
        ),
        Line2D([], [], linestyle="none", marker="o", markersize=3.5, color=C_PAPER, label="paper variant"),
        Line2D([], [], linestyle="none", marker="s", markersize=3.3, color=C_EXACT, label="exact variant"),
    ]
    fig.legend(handles=handles, loc="outside lower center", ncol=3, fontsize=FS_LEGEND, frameon=False)
    return fig
