"""Figure 1: adaptive abstractions on the tabular benchmarks (paper Sec. 6.1, Fig. 1;
docs/method.md#figures, docs/method.md#choice-compute-axis, docs/method.md#choice-frontier-rate).

One column per domain. Rows:

1. schematic of the domain, drawn from ``mdp.meta`` (:mod:`rdabs.figures.schematics`);
2. the fixed-family compression-distortion frontier: x = mu-average distortion
   eps = sum_x mu(x) sum_z nu(z|x) D[x, g(z)] in raw metric units, y = effective pairs / n, with
   y = 2^{I(X;Z)} / n (``frontier_rate="raw"``, published-numbers choice, docs/method.md#choice-frontier-rate) or
   y = 2^{I(S,A;Sbar) + I(S,A;Abar|Sbar)} / n (``"projected"``); one point per fixed beta, labelled;
3. the adaptive controller's beta (step plot of the current rung's beta);
4. exact returns (1/|S|) sum_s v^pi(s) of the greedy policies: base (grey), one colour per fixed beta,
   adaptive (bold black), dashed optimal line (1/|S|) sum_s V*(s).

Rows 3-4 share the x axis: ``compute_axis="updates"`` uses the number of Bellman updates applied in
that trace, max(sweep, 0) (published-numbers choice, docs/method.md#choice-compute-axis; the adaptive ``sweep = -1`` row
has Q = 0 like the sweep-0 row); ``"equivalent_sweeps"`` uses cumulative cost / n. On either axis the
y values of rows that share an x are averaged (docs/method.md#figures). Only x <= ``max_sweep`` is shown.
Fixed-beta colours are the same in rows 2 and 4.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import pandas as pd
from matplotlib.lines import Line2D

from .common import (
    C_ADAPTIVE,
    C_BASE,
    C_OPTIMAL,
    FS_LABEL,
    FS_LEGEND,
    FS_TITLE,
    beta_colours,
    check_df,
    colour_for,
    fmt_beta,
    is_empty,
    new_figure,
    no_data,
    place_point_labels,
    style_axes,
)
from .schematics import DRAWERS, draw_schematic

__all__ = ["PLOTTED_TRACE_COLUMNS", "figure1", "frontier_xy", "plotted_trace", "trace_xy"]
COMPUTE_AXES = ("updates", "equivalent_sweeps")
FRONTIER_RATES = ("raw", "projected")
_FRONTIER_COLS = {"raw": "rate_bits", "projected": "projected_bits"}
PLOTTED_TRACE_COLUMNS = ("sweep", "beta", "cost", "policy_return")
"""The trace columns Figure 1 reads: every trace it is given must have them, and it reads no other."""


def plotted_trace(trace: Mapping) -> pd.DataFrame:
    """The columns :data:`PLOTTED_TRACE_COLUMNS` of ``trace`` (a plan artifact's ``trace`` group)
    as a DataFrame: what a figure of a trace needs to hold, not the whole trace (a fixed-beta trace
    of a large model has a row per ``K`` updates)."""
    return pd.DataFrame({c: np.asarray(trace[c]) for c in PLOTTED_TRACE_COLUMNS if c in trace})


def frontier_xy(frontier: pd.DataFrame, frontier_rate: str = "raw"):
    """Frontier points sorted by beta: ``(beta, x, y)`` arrays with x = distortion (raw units) and
    y = 2^{bits} / n_pairs, bits = ``rate_bits`` ("raw") or ``projected_bits`` ("projected")."""
    if frontier_rate not in FRONTIER_RATES:
        raise ValueError(f"frontier_rate must be one of {FRONTIER_RATES}, got {frontier_rate!r}")
    col = _FRONTIER_COLS[frontier_rate]
    check_df(frontier, ["beta", "distortion", col, "n_pairs"], "frontier")
    f = frontier.sort_values("beta", kind="mergesort")
    beta = f["beta"].to_numpy(float)
    x = f["distortion"].to_numpy(float)
    y = np.exp2(f[col].to_numpy(float)) / f["n_pairs"].to_numpy(float)
    return beta, x, y


def trace_xy(
    trace: pd.DataFrame,
    compute_axis: str,
    n_pairs: float | None,
    column: str = "policy_return",
    *,
    reduce: str = "mean",
):
    """x and y of a trace on the chosen compute axis, rows sharing an x reduced (mean, or ``"last"``).

    x = max(sweep, 0) for ``"updates"``, cost / n_pairs for ``"equivalent_sweeps"``. Sorted by x.
    """
    if compute_axis not in COMPUTE_AXES:
        raise ValueError(f"compute_axis must be one of {COMPUTE_AXES}, got {compute_axis!r}")
    if compute_axis == "updates":
        x = np.maximum(trace["sweep"].to_numpy(float), 0.0)
    else:
        if n_pairs is None or not np.isfinite(n_pairs) or n_pairs <= 0:
            raise ValueError(f"compute_axis='equivalent_sweeps' needs a positive n_pairs, got {n_pairs!r}")
        x = trace["cost"].to_numpy(float) / float(n_pairs)
    df = pd.DataFrame({"x": x, "y": trace[column].to_numpy(float), "order": np.arange(len(x))})
    df = df.sort_values(["x", "order"], kind="mergesort")
    g = df.groupby("x", sort=True)["y"]
    out = g.mean() if reduce == "mean" else g.last()
    return out.index.to_numpy(float), out.to_numpy(float)


def _n_pairs(panel) -> float | None:
    mdp = panel.get("mdp")
    if mdp is not None:
        return float(mdp.n_pairs)
    if panel.get("n_pairs") is not None:
        return float(panel["n_pairs"])
    fr = panel.get("frontier")
    if not is_empty(fr) and "n_pairs" in fr.columns:
        return float(fr["n_pairs"].iloc[0])
    return None


def _kind(name):
    from rdabs.domains.registry import KINDS

    return KINDS.get(name)


def _schematic_of(panel) -> str | None:
    """The panel's drawer: its ``schematic``, else that of the kind the panel is named after."""
    if "schematic" in panel:
        return panel["schematic"]
    k = _kind(panel.get("name"))
    return k.schematic if k is not None else None


def _title_of(panel) -> str:
    k = _kind(panel["name"])
    return panel.get("title") or (k.display_name if k is not None else str(panel["name"]))


def _validate_panel(i, panel, schematic: bool):
    if not isinstance(panel, Mapping):
        raise ValueError(f"panels[{i}] must be a dict, got {type(panel).__name__}")
    name = panel.get("name")
    if not isinstance(name, str) or not name:
        raise ValueError(f"panels[{i}]['name'] must be a non-empty domain id, got {name!r}")
    drawer = _schematic_of(panel)
    if schematic and drawer not in DRAWERS:
        raise ValueError(
            f"panels[{i}]['name'] {name!r}: no schematic to draw (panels[{i}]['schematic'] = {drawer!r}; "
            f"known: {sorted(DRAWERS)}); draw the figure with schematic=False"
        )
    traces = panel.get("traces") or {}
    if not isinstance(traces, Mapping):
        raise ValueError(f"panels[{i}]['traces'] must be a dict, got {type(traces).__name__}")
    for key in ("base", "adaptive"):
        if not is_empty(traces.get(key)):
            check_df(traces[key], PLOTTED_TRACE_COLUMNS, f"panels[{i}]['traces'][{key!r}]")
    fixed = traces.get("fixed") or {}
    if not isinstance(fixed, Mapping):
        raise ValueError(f"panels[{i}]['traces']['fixed'] must be a dict beta -> DataFrame, got {type(fixed).__name__}")
    for b, df in fixed.items():
        if not is_empty(df):
            check_df(df, PLOTTED_TRACE_COLUMNS, f"panels[{i}]['traces']['fixed'][{b!r}]")
    if not is_empty(panel.get("frontier")):
        check_df(panel["frontier"], ["beta", "distortion", "n_pairs"], f"panels[{i}]['frontier']")


def _clip(x, y, max_sweep):
    keep = x <= max_sweep + 1e-12
    return x[keep], y[keep]


def figure1(
    panels: Sequence[Mapping],
    *,
    compute_axis: str = "updates",
    frontier_rate: str = "raw",
    max_sweep: float = 30,
    width: float = 7.0,
    schematic: bool = True,
):
    """Build Figure 1 (see the module docstring) and return the :class:`matplotlib.figure.Figure`.

    ``panels``: one dict per domain column, plotted in the given order, with keys ``name`` (the
    domain id), ``title`` (optional display name; default the kind's display name when ``name`` is
    a kind), ``schematic`` (optional: the drawer of :data:`rdabs.figures.schematics.DRAWERS`; default
    the registry's for the kind ``name``), ``mdp`` (an
    :class:`rdabs.domains.MDP`; its ``meta`` gives the schematic and ``n_pairs`` the compute axis),
    ``frontier`` (DataFrame: beta, distortion, rate_bits, projected_bits, n_pairs), ``traces``
    (``{"base": df, "fixed": {beta: df}, "adaptive": df}``, columns sweep, beta, cost, policy_return),
    ``optimal_return`` (float), optional ``return_ylim`` ((lo, hi) for the return axis, e.g. to zoom
    on the approach to the optimum). Missing or empty items are drawn as "no data" / skipped.
    ``schematic=False`` leaves out row 1: the lower three panels of each column (the per-domain
    planning-trace figure of a domain without a schematic).

    Axes carry labels ``schematic:<name>``, ``frontier:<name>``, ``beta:<name>``, ``returns:<name>`` and
    the data artists gids (``frontier_points``, ``base``, ``fixed:<beta>``, ``adaptive``, ``optimal``,
    ``beta_schedule``) so callers and tests can find them.
    """
    if compute_axis not in COMPUTE_AXES:
        raise ValueError(f"compute_axis must be one of {COMPUTE_AXES}, got {compute_axis!r}")
    if frontier_rate not in FRONTIER_RATES:
        raise ValueError(f"frontier_rate must be one of {FRONTIER_RATES}, got {frontier_rate!r}")
    if not np.isfinite(max_sweep) or max_sweep <= 0:
        raise ValueError(f"max_sweep must be a positive number, got {max_sweep!r}")
    panels = list(panels)
    if not panels:
        raise ValueError("panels is empty: give at least one domain")
    for i, p in enumerate(panels):
        _validate_panel(i, p, schematic)

    ncol = len(panels)
    col_w = width / 3.0
    if schematic:
        fig = new_figure(max(col_w * ncol, 2.6), 7.0)
        gs = fig.add_gridspec(4, ncol, height_ratios=[1.12, 1.0, 0.36, 1.0])
    else:
        fig = new_figure(max(col_w * ncol, 2.6), 5.0)
        gs = fig.add_gridspec(3, ncol, height_ratios=[1.0, 0.36, 1.0])
    r0 = 1 if schematic else 0  # grid row of the frontier
    frontier_axes = []
    for j, panel in enumerate(panels):
        name = panel["name"]
        n = _n_pairs(panel)
        traces = panel.get("traces") or {}
        fixed = {float(b): df for b, df in (traces.get("fixed") or {}).items()}
        frontier = panel.get("frontier")
        betas = list(fixed)
        if not is_empty(frontier):
            betas += list(frontier["beta"].to_numpy(float))
        colours = beta_colours(betas) if betas else {}
        ax1 = _draw_heading(fig, gs, j, r0, panel, schematic)
        labelled = _draw_frontier(ax1, j, frontier, frontier_rate, colours)
        if labelled is not None:
            frontier_axes.append(labelled)
        # ---- rows 3-4: beta schedule and returns
        axb = fig.add_subplot(gs[r0 + 1, j], label=f"beta:{name}")
        axr = fig.add_subplot(gs[r0 + 2, j], sharex=axb, label=f"returns:{name}")
        _style_trace_axes(axb, axr, j, compute_axis)
        handles, plotted = _draw_fixed_returns(axr, traces.get("base"), fixed, colours, compute_axis, n, max_sweep)
        ada = traces.get("adaptive")
        if not is_empty(ada):
            plotted = _draw_adaptive(axr, axb, ada, colours, compute_axis, n, max_sweep, handles) or plotted
        else:
            no_data(axb, "no adaptive trace")
        _finish_returns(axr, axb, panel, handles, plotted, max_sweep)

    if frontier_axes:
        fig.draw_without_rendering()  # one layout pass, then place the beta labels in final pixel coordinates
    for ax, xs, ys, labels in frontier_axes:
        place_point_labels(fig, ax, xs, ys, labels, layout=False)
    return fig


def _draw_heading(fig, gs, j: int, r0: int, panel, schematic: bool):
    """Row 1 (the schematic, when drawn) and the frontier axes of column j, the column's title and
    |S|, |A|, n on the top one; returns the frontier axes."""
    name = panel["name"]
    title = _title_of(panel)
    mdp = panel.get("mdp")
    sub = f"|S|={mdp.n_states}, |A|={mdp.n_actions}, n={mdp.n_pairs}" if mdp is not None else ""
    if schematic:
        ax0 = fig.add_subplot(gs[0, j], label=f"schematic:{name}")
        if mdp is not None:
            draw_schematic(ax0, _schematic_of(panel), mdp)
        else:
            ax0.set_xticks([]), ax0.set_yticks([])
            no_data(ax0, "no MDP")
        head = ax0
    ax1 = fig.add_subplot(gs[r0, j], label=f"frontier:{name}")
    if not schematic:
        head = ax1
    head.set_title(title, fontsize=FS_TITLE, fontweight="bold", pad=9 if sub else 3)
    if sub:
        head.text(0.5, 1.01, sub, transform=head.transAxes, ha="center", va="bottom", fontsize=FS_LEGEND, color="0.25")
    return ax1


def _draw_frontier(ax1, j: int, frontier, frontier_rate: str, colours: dict):
    """Row 2: the fixed-family frontier (eps, 2^{bits} / n), one point per fixed beta; returns
    ``(ax, x, y, labels)`` of the points to label, or None."""
    style_axes(ax1)
    ax1.set_xlabel("abstraction error $\\varepsilon$ (raw metric units)", fontsize=FS_LABEL, labelpad=1.5)
    if j == 0:
        ylab = "effective pairs / n\n" + (
            "$2^{I(X;Z)}/n$" if frontier_rate == "raw" else "$2^{I(S,A;\\bar S)+I(S,A;\\bar A|\\bar S)}/n$"
        )
        ax1.set_ylabel(ylab, fontsize=FS_LABEL, labelpad=2)
    if is_empty(frontier):
        no_data(ax1, "no frontier")
        return None
    fb, fx, fy = frontier_xy(frontier, frontier_rate)
    ok = np.isfinite(fx) & np.isfinite(fy)
    ax1.plot(fx[ok], fy[ok], color="0.7", linewidth=0.8, zorder=1, gid="frontier_line")
    ax1.scatter(
        fx[ok],
        fy[ok],
        s=18,
        c=[colour_for(b, colours) for b in fb[ok]],
        edgecolors="black",
        linewidths=0.4,
        zorder=3,
        gid="frontier_points",
    )
    if ok.any():
        xr = max(fx[ok].max() - fx[ok].min(), 1e-12)
        ax1.set_xlim(fx[ok].min() - 0.08 * xr, fx[ok].max() + 0.14 * xr)
        ax1.set_ylim(0, min(1.05, max(fy[ok].max() * 1.18, 0.05)))
    labels = [f"$\\beta$={fmt_beta(b)}" if k == 0 else fmt_beta(b) for k, b in enumerate(fb[ok])]
    return ax1, fx[ok], fy[ok], labels


def _style_trace_axes(axb, axr, j: int, compute_axis: str) -> None:
    """Axes style and labels of rows 3-4 (the beta schedule above, the returns below on the compute axis)."""
    style_axes(axb)
    style_axes(axr)
    axb.tick_params(labelbottom=False)
    if j == 0:
        axb.set_ylabel("adaptive $\\beta$", fontsize=FS_LABEL, labelpad=2)
        axr.set_ylabel("mean return $\\frac{1}{|S|}\\sum_s v^\\pi(s)$", fontsize=FS_LABEL, labelpad=2)
    axr.set_xlabel(
        "Bellman updates (sweeps)" if compute_axis == "updates" else "equivalent full sweeps (cost / n)",
        fontsize=FS_LABEL,
        labelpad=1.5,
    )


def _draw_fixed_returns(axr, base, fixed: dict, colours: dict, compute_axis: str, n, max_sweep):
    """Row 4: the base trace's and each fixed beta's returns (1/|S|) sum_s v^pi(s); returns the legend
    handles and whether any point was drawn."""
    handles = []
    plotted = False
    if not is_empty(base):
        x, y = _clip(*trace_xy(base, compute_axis, n), max_sweep)
        axr.plot(x, y, color=C_BASE, linewidth=1.2, zorder=2, gid="base")
        handles.append(Line2D([], [], color=C_BASE, linewidth=1.2, label="base (no abstraction)"))
        plotted = plotted or len(x) > 0
    for b in sorted(fixed):
        df = fixed[b]
        if is_empty(df):
            continue
        c = colour_for(b, colours)
        x, y = _clip(*trace_xy(df, compute_axis, n), max_sweep)
        axr.plot(x, y, color=c, linewidth=0.9, zorder=3, gid=f"fixed:{fmt_beta(b)}")
        handles.append(Line2D([], [], color=c, linewidth=0.9, label=f"fixed $\\beta$={fmt_beta(b)}"))
        plotted = plotted or len(x) > 0
    return handles, plotted


def _draw_adaptive(axr, axb, ada, colours: dict, compute_axis: str, n, max_sweep, handles: list) -> bool:
    """Rows 3-4 of the adaptive trace: its returns (bold) and the step plot of its rung's beta over
    the fixed ladder (dotted); appends its legend handle, returns whether a return was drawn."""
    x, y = _clip(*trace_xy(ada, compute_axis, n), max_sweep)
    axr.plot(x, y, color=C_ADAPTIVE, linewidth=2.0, zorder=5, gid="adaptive")
    handles.append(Line2D([], [], color=C_ADAPTIVE, linewidth=2.0, label="adaptive"))
    bx_all, by_all = trace_xy(ada, compute_axis, n, "beta", reduce="last")
    bx, by = _clip(bx_all, by_all, max_sweep)
    if len(bx):
        if len(bx_all) > len(bx):  # the trace goes on: hold the last rung up to the right edge
            bx, by = np.append(bx, max_sweep), np.append(by, by[-1])
        axb.plot(bx, by, drawstyle="steps-post", color=C_ADAPTIVE, linewidth=1.4, zorder=3, gid="beta_schedule")
        for fbeta, fc in colours.items():  # the fixed ladder, dotted, in the fixed-trace colours
            axb.axhline(fbeta, color=fc, linewidth=0.6, linestyle=":", zorder=1)
        all_b = np.array(list(colours) + list(by[np.isfinite(by)]), float)
        if len(all_b):
            pad = max(0.08 * (all_b.max() - all_b.min()), 1e-3 + 0.05 * abs(all_b.max()))
            axb.set_ylim(all_b.min() - pad, all_b.max() + pad)
    return len(x) > 0


def _finish_returns(axr, axb, panel, handles: list, plotted: bool, max_sweep) -> None:
    """Row 4's dashed optimal line (1/|S|) sum_s V*(s), its limits and legend; row 3's y ticks."""
    opt = panel.get("optimal_return")
    if opt is not None and np.isfinite(opt):
        axr.axhline(float(opt), color=C_OPTIMAL, linestyle="--", linewidth=0.9, zorder=4, gid="optimal")
        handles.append(Line2D([], [], color=C_OPTIMAL, linestyle="--", linewidth=0.9, label="optimal"))
    if not plotted:
        no_data(axr, "no traces")
    axr.set_xlim(0, max_sweep)
    if panel.get("return_ylim") is not None:
        axr.set_ylim(*panel["return_ylim"])
    axb.locator_params(axis="y", nbins=3)
    if handles:
        axr.legend(
            handles=handles,
            loc="upper center",
            bbox_to_anchor=(0.5, -0.24),
            ncol=2,
            fontsize=FS_LEGEND,
            frameon=False,
            handlelength=1.6,
            columnspacing=0.8,
            handletextpad=0.4,
            labelspacing=0.25,
            borderaxespad=0.0,
        )
