"""Shared helpers of the figure builders: sizes, colours, figure creation, label placement.

All builders create a bare :class:`matplotlib.figure.Figure` (no pyplot, no global state, Agg
canvas), so they are pure functions of their inputs and never leak figures.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from matplotlib import colormaps
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import to_hex
from matplotlib.figure import Figure

#: Font sizes in points, tuned for a 7 in wide figure printed at 100 %.
FS_TITLE = 8.5
FS_LABEL = 7.5
FS_TICK = 6.5
FS_LEGEND = 6.2
FS_ANNOT = 6.0

#: Fixed colours.
C_BASE = "0.55"
C_ADAPTIVE = "black"
C_OPTIMAL = "#444444"
C_WALL = "#3b3b3b"
C_FLOOR = "white"
C_GRID = "#c8c8c8"

#: Two betas closer than this are the same beta (ladders are accumulated on a 0.1 grid).
BETA_ATOL = 1e-9


def new_figure(width: float, height: float) -> Figure:
    """A constrained-layout figure with an Agg canvas attached (no pyplot)."""
    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def style_axes(ax) -> None:
    """Tick sizes and spines used throughout."""
    ax.tick_params(labelsize=FS_TICK, length=2.5, width=0.6, pad=1.5)
    for side in ("top", "right"):
        ax.spines[side].set_visible(False)
    for side in ("left", "bottom"):
        ax.spines[side].set_linewidth(0.6)


def beta_colours(betas: Sequence[float]) -> dict:
    """Map each (sorted, distinct) beta to a colour of a truncated viridis ramp (low beta = purple)."""
    uniq = []
    for b in sorted(float(b) for b in betas):
        if not uniq or abs(b - uniq[-1]) > BETA_ATOL:
            uniq.append(b)
    cmap = colormaps["viridis"]
    if len(uniq) == 1:
        return {uniq[0]: to_hex(cmap(0.35))}
    return {b: to_hex(cmap(0.02 + 0.80 * i / (len(uniq) - 1))) for i, b in enumerate(uniq)}


def colour_for(beta: float, colours: dict, default: str = "0.5") -> str:
    for b, c in colours.items():
        if abs(b - float(beta)) <= BETA_ATOL:
            return c
    return default


def fmt_beta(beta: float) -> str:
    """Compact beta label: 5 -> '5', 7.5 -> '7.5', 0.02 -> '0.02'."""
    b = float(beta)
    if not math.isfinite(b):
        return str(b)
    return f"{b:.6g}"


def no_data(ax, text: str = "no data") -> None:
    """Write ``text`` in the middle of an empty axes and drop its meaningless y ticks."""
    ax.set_yticks([])
    ax.text(
        0.5, 0.5, text, transform=ax.transAxes, ha="center", va="center", fontsize=FS_LABEL, color="0.5", style="italic"
    )


def place_point_labels(
    fig, ax, xs, ys, labels, *, colours=None, fontsize=FS_ANNOT, pad_pt=2.5, avoid_xy=None, layout: bool = True
):
    """Annotate points ``(xs[i], ys[i])`` with ``labels[i]``, choosing per label the first of a few
    candidate offsets whose box does not overlap earlier labels, the markers, or the axes edges.

    Runs after a layout pass (``fig.draw_without_rendering()``) so the data-to-pixel transform is the
    final one; annotations are excluded from the layout so a later layout pass does not move the axes.
    ``avoid_xy``: extra data points (other curves) whose markers the labels should not cover.
    ``layout=False`` skips the layout pass (the caller has just run one).
    Returns the list of created annotation artists.
    """
    if len(xs) == 0:
        return []
    if layout:
        fig.draw_without_rendering()
    renderer = fig.canvas.get_renderer()
    px_per_pt = fig.dpi / 72.0
    axbox = ax.get_window_extent(renderer)
    pts = ax.transData.transform(np.column_stack([xs, ys]))
    markers = [pts]
    if avoid_xy is not None and len(avoid_xy):
        markers.append(ax.transData.transform(np.asarray(avoid_xy, float)))
    marker_pts = np.vstack(markers)
    r = 3.0 * px_per_pt  # marker half size in pixels
    taken = [(p[0] - r, p[1] - r, p[0] + r, p[1] + r) for p in marker_pts]

    out = []
    for i, (p, lab) in enumerate(zip(pts, labels)):
        colour = colours[i] if colours is not None else "black"
        t = ax.text(0, 0, lab, fontsize=fontsize)
        ext = t.get_window_extent(renderer)
        t.remove()
        w, h = ext.width, ext.height
        g = pad_pt * px_per_pt
        ox, oy, box = _best_label_offset(p, w, h, g, taken, axbox)
        taken.append(box)
        ann = ax.annotate(
            lab,
            xy=(xs[i], ys[i]),
            xytext=(ox / px_per_pt, oy / px_per_pt),
            textcoords="offset points",
            ha="left",
            va="bottom",
            fontsize=fontsize,
            color=colour,
            annotation_clip=False,
        )
        ann.set_in_layout(False)
        out.append(ann)
    return out


def _box_overlap(b1, b2) -> float:
    """Area shared by two boxes ``(x0, y0, x1, y1)`` (pixels)."""
    w = min(b1[2], b2[2]) - max(b1[0], b2[0])
    h = min(b1[3], b2[3]) - max(b1[1], b2[1])
    return max(w, 0.0) * max(h, 0.0)


def _best_label_offset(p, w: float, h: float, g: float, taken: list, axbox):
    """The first candidate offset of a ``w`` x ``h`` label at pixel ``p`` with the least overlap with
    the ``taken`` boxes plus 4 x its area outside ``axbox``: ``(ox, oy, box)`` in pixels."""
    cands = [
        (g, g),
        (g, -g - h),
        (-g - w, g),
        (-g - w, -g - h),
        (-w / 2, 1.6 * g),
        (-w / 2, -1.6 * g - h),
        (2 * g, -h / 2),
        (-2 * g - w, -h / 2),
        (3 * g, 3 * g),
        (3 * g, -3 * g - h),
        (-3 * g - w, 3 * g),
        (-3 * g - w, -3 * g - h),
    ]
    best, best_cost = None, None
    for ox, oy in cands:
        box = (p[0] + ox, p[1] + oy, p[0] + ox + w, p[1] + oy + h)
        cost = sum(_box_overlap(box, tb) for tb in taken)
        # leaving the axes is penalised strongly (text would hit spines or neighbours)
        out_w = max(axbox.x0 - box[0], 0) + max(box[2] - axbox.x1, 0)
        out_h = max(axbox.y0 - box[1], 0) + max(box[3] - axbox.y1, 0)
        cost += 4.0 * (out_w * h + out_h * w)
        if best_cost is None or cost < best_cost - 1e-9:
            best, best_cost = (ox, oy, box), cost
        if cost <= 0:
            break
    return best


def is_empty(df) -> bool:
    """No data: ``None`` or a DataFrame without rows."""
    return df is None or len(df) == 0


def check_df(df, cols, what):
    """``df`` must be a DataFrame with columns ``cols`` (ValueError naming ``what`` otherwise)."""
    import pandas as pd

    if not isinstance(df, pd.DataFrame):
        raise ValueError(f"{what} must be a pandas DataFrame or None, got {type(df).__name__}")
    missing = [c for c in cols if c not in df.columns]
    if missing:
        raise ValueError(f"{what} is missing column(s) {missing}; has {list(df.columns)}")
