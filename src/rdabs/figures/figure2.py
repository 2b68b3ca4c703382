"""Figure 2: adaptive abstractions on SysAdmin (paper Sec. 6.2, Fig. 2; docs/method.md#sysadmin-selection, docs/method.md#sysadmin-quantities,
docs/method.md#figures).

* (A) schematic ring of ``ring_n`` machines, the ``down`` ones (0-based; the paper's M3 and M6) failed.
* (B) one fixed-family RD frontier per N: x = eps / max D(N), y = 2^{I(S,A;Sbar)+I(S,A;Abar|Sbar)} / n,
  the points of each N joined in order of effective size (y), a star at the selected row of each N.
* (C) against N at the selected row: total 2^{projected bits}/n (black diamonds), state fraction
  2^{state bits}/2^N (blue dashed), action fraction 2^{action bits}/(N+1) (green dashed), normalised
  distortion eps/max D (red).
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from matplotlib import colormaps
from matplotlib.colors import to_hex
from matplotlib.lines import Line2D

from rdabs.analysis.ranking import order_asc

from .common import FS_LABEL, FS_LEGEND, FS_TITLE, check_df, is_empty, new_figure, no_data, style_axes
from .schematics import draw_sysadmin_ring

__all__ = ["figure2", "sysadmin_frontier_xy", "n_colours"]

_FRONTIER_COLS = ["N", "beta", "distortion", "max_d", "projected_bits", "n_pairs"]
_SELECTED_COLS = ["N", "x", "y"]
_SCALING_COLS = ["N", "total_rate", "state_rate", "action_rate", "normalised_distortion"]


def n_colours(ns) -> dict:
    """Colour per N (plasma ramp, small N dark)."""
    ns = sorted({int(n) for n in ns})
    cmap = colormaps["plasma"]
    if len(ns) == 1:
        return {ns[0]: to_hex(cmap(0.3))}
    return {n: to_hex(cmap(0.05 + 0.78 * i / (len(ns) - 1))) for i, n in enumerate(ns)}


def sysadmin_frontier_xy(frontier: pd.DataFrame, N: int):
    """Points of one N: ``(beta, x, y)`` with x = distortion / max_d, y = 2^{projected_bits} / n_pairs,
    ordered by effective size y, ties within :data:`rdabs.analysis.ranking.RANK_RTOL` by beta
    (docs/method.md#table-ties)."""
    check_df(frontier, _FRONTIER_COLS, "frontier")
    f = frontier[frontier["N"].astype(int) == int(N)]
    x = f["distortion"].to_numpy(float) / f["max_d"].to_numpy(float)
    y = np.exp2(f["projected_bits"].to_numpy(float)) / f["n_pairs"].to_numpy(float)
    beta = f["beta"].to_numpy(float)
    by_beta = np.argsort(beta, kind="mergesort")
    order = by_beta[order_asc(y[by_beta])]
    return beta[order], x[order], y[order]


def figure2(
    frontier: pd.DataFrame,
    selected: pd.DataFrame,
    scaling: pd.DataFrame,
    *,
    ring_n: int = 6,
    down=(2, 5),
    width: float = 7.0,
):
    """Build Figure 2 (see the module docstring) and return the :class:`matplotlib.figure.Figure`.

    ``frontier``: columns N, beta, distortion, max_d, projected_bits, n_pairs (one row per N and fixed
    beta). ``selected``: columns N, x, y (the star of each N, in the panel-B coordinates).
    ``scaling``: columns N, total_rate, state_rate, action_rate, normalised_distortion. Any of the three
    may be None or empty (the panel says "no data").

    Axes labels ``ring``, ``frontiers``, ``scaling``; line gids ``frontier:N=<N>``, ``star:N=<N>``,
    ``total_rate``, ``state_rate``, ``action_rate``, ``normalised_distortion``.
    """
    if not is_empty(frontier):
        check_df(frontier, _FRONTIER_COLS, "frontier")
    if not is_empty(selected):
        check_df(selected, _SELECTED_COLS, "selected")
    if not is_empty(scaling):
        check_df(scaling, _SCALING_COLS, "scaling")

    fig = new_figure(width, 3.0)
    gs = fig.add_gridspec(1, 3, width_ratios=[0.9, 1.05, 1.05])
    axA = fig.add_subplot(gs[0, 0], label="ring")
    draw_sysadmin_ring(axA, ring_n, down)
    axA.set_title(f"(A) SysAdmin ring (N = {int(ring_n)})", fontsize=FS_TITLE, pad=3)

    # ---- (B) frontiers
    axB = fig.add_subplot(gs[0, 1], label="frontiers")
    style_axes(axB)
    axB.set_title("(B) RD frontiers (fixed $\\beta$)", fontsize=FS_TITLE, pad=3)
    axB.set_xlabel("normalised distortion $\\varepsilon / \\max D$", fontsize=FS_LABEL, labelpad=1.5)
    axB.set_ylabel("effective size / n  ($2^{I(S,A;\\bar S)+I(S,A;\\bar A|\\bar S)}/n$)", fontsize=FS_LABEL, labelpad=2)
    colours = _colours_of(frontier, selected, scaling)
    handles = []
    if is_empty(frontier):
        no_data(axB, "no frontier")
    else:
        handles += _draw_frontiers(axB, frontier, colours)
    if not is_empty(selected):
        handles.append(_draw_stars(axB, selected, colours))
    axB.set_xlim(left=0)
    axB.set_ylim(0, 1.04)
    if handles:
        axB.legend(
            handles=handles,
            loc="upper center",
            bbox_to_anchor=(0.5, -0.17),
            ncol=4,
            fontsize=FS_LEGEND,
            frameon=False,
            handlelength=1.5,
            handletextpad=0.3,
            labelspacing=0.3,
            columnspacing=0.7,
            borderaxespad=0.0,
        )

    # ---- (C) scaling
    axC = fig.add_subplot(gs[0, 2], label="scaling")
    style_axes(axC)
    axC.set_title("(C) near-optimal rates vs N", fontsize=FS_TITLE, pad=3)
    axC.set_xlabel("number of machines N", fontsize=FS_LABEL, labelpad=1.5)
    axC.set_ylabel("normalised size, distortion", fontsize=FS_LABEL, labelpad=2)
    if is_empty(scaling):
        no_data(axC, "no scaling rows")
    else:
        _draw_scaling(axC, scaling)
    return fig


def _colours_of(frontier, selected, scaling) -> dict:
    """:func:`n_colours` of every N that any of the three tables holds ({} when all are empty)."""
    ns = []
    if not is_empty(frontier):
        ns += list(frontier["N"].astype(int))
    if not is_empty(selected):
        ns += list(selected["N"].astype(int))
    if not is_empty(scaling):
        ns += list(scaling["N"].astype(int))
    return n_colours(ns) if ns else {}


def _draw_frontiers(axB, frontier: pd.DataFrame, colours: dict) -> list:
    """Panel B: one fixed-family frontier per N, (eps / max D, 2^{projected bits} / n) in order of
    effective size; returns their legend handles."""
    handles = []
    for N in sorted(set(frontier["N"].astype(int))):
        _, x, y = sysadmin_frontier_xy(frontier, N)
        ok = np.isfinite(x) & np.isfinite(y)
        axB.plot(
            x[ok],
            y[ok],
            "-o",
            color=colours[N],
            markersize=2.6,
            linewidth=1.0,
            markeredgewidth=0,
            zorder=2,
            gid=f"frontier:N={N}",
        )
        handles.append(
            Line2D(
                [],
                [],
                color=colours[N],
                marker="o",
                markersize=2.6,
                linewidth=1.0,
                markeredgewidth=0,
                label=f"N = {N}",
            )
        )
    return handles


def _draw_stars(axB, selected: pd.DataFrame, colours: dict):
    """Panel B: the star at the selected row of each N; returns the stars' legend handle."""
    for _, row in selected.iterrows():
        N = int(row["N"])
        if np.isfinite(row["x"]) and np.isfinite(row["y"]):
            axB.plot(
                [row["x"]],
                [row["y"]],
                marker="*",
                markersize=9,
                color=colours.get(N, "black"),
                markeredgecolor="black",
                markeredgewidth=0.5,
                linestyle="none",
                zorder=4,
                gid=f"star:N={N}",
            )
    return Line2D(
        [],
        [],
        marker="*",
        markersize=8,
        color="white",
        markeredgecolor="black",
        markeredgewidth=0.5,
        linestyle="none",
        label="near-optimal",
    )


def _draw_scaling(axC, scaling: pd.DataFrame) -> None:
    """Panel C against N: total 2^{projected bits}/n, state 2^{state bits}/2^N, action
    2^{action bits}/(N+1) and eps / max D at the selected rows, with the legend."""
    s = scaling.sort_values("N")
    N = s["N"].to_numpy(int)
    axC.plot(
        N,
        s["total_rate"],
        linestyle="-",
        color="black",
        marker="D",
        markersize=3.5,
        linewidth=0.8,
        label="total size / n",
        zorder=4,
        gid="total_rate",
    )
    axC.plot(
        N,
        s["state_rate"],
        linestyle="--",
        color="#1f77b4",
        marker="o",
        markersize=2.5,
        linewidth=1.1,
        label="state size / $2^N$",
        zorder=3,
        gid="state_rate",
    )
    axC.plot(
        N,
        s["action_rate"],
        linestyle="--",
        color="#2ca02c",
        marker="s",
        markersize=2.5,
        linewidth=1.1,
        label="action size / $(N+1)$",
        zorder=3,
        gid="action_rate",
    )
    axC.plot(
        N,
        s["normalised_distortion"],
        linestyle="-",
        color="#d62728",
        marker="^",
        markersize=3,
        linewidth=1.1,
        label="distortion $\\varepsilon / \\max D$",
        zorder=3,
        gid="normalised_distortion",
    )
    axC.set_xticks(N)
    axC.set_ylim(0, 1.04)
    axC.legend(
        loc="upper center",
        bbox_to_anchor=(0.5, -0.17),
        ncol=2,
        fontsize=FS_LEGEND,
        frameon=False,
        handlelength=1.8,
        handletextpad=0.3,
        labelspacing=0.3,
        columnspacing=0.8,
        borderaxespad=0.0,
    )
