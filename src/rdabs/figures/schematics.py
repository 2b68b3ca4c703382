"""Domain schematics drawn from the MDP metadata (Figure 1 top row, Figure 2 panel A).

Every picture is derived from ``mdp.meta`` (docs/method.md#mdps), never hard-coded:

* Four Rooms (docs/method.md#four-rooms): ``meta["layout"]``, 11 text rows (a newline-joined string or a list of
  rows), ``#`` wall, ``H`` hallway, ``C`` goal centre, ``.`` floor; ``meta["goal_cells"]`` the
  row-major indices of the goal centres among the non-wall cells (goal index order).
* Taxi (docs/method.md#taxi): ``meta["map"]`` the Taxi-v3 text map (cell (r, c) at character 2c+1 of line 1+r,
  ``|`` at 2c+2 blocks east, at 2c blocks west); ``meta["depots"]`` the depot (row, col) list in
  location-index order.
* DoorKey (docs/method.md#doorkey): ``meta`` keys ``size``, ``walls`` (list of (x, y)), ``door``, ``key``, ``goal``,
  with (x, y) = (column, row), y down.
* SysAdmin ring (docs/method.md#sysadmin, docs/method.md#figures): ``ring_n`` machines on a cycle, the ``down`` ones (0-based) marked.

Drawing convention: one unit per grid cell, row 0 at the top (the y axis is inverted).
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, FancyArrowPatch, FancyBboxPatch, Patch, Rectangle

from .common import C_FLOOR, C_GRID, C_WALL, FS_ANNOT, FS_LABEL, FS_LEGEND

__all__ = [
    "DRAWERS",
    "draw_domain",
    "draw_schematic",
    "draw_four_rooms",
    "draw_taxi",
    "draw_doorkey",
    "draw_sysadmin_ring",
    "four_rooms_cells",
    "taxi_walls",
]

C_HALL = "#f4a259"
C_GOAL = "#e63946"
C_DEPOTS = ("#d62728", "#2ca02c", "#e0b000", "#1f77b4")  # R, G, Y, B
C_DOOR = "#8c564b"
C_KEY = "#e0b000"
C_DKGOAL = "#2ca02c"
C_UP = "#8fd19e"
C_DOWN = "#e66a6a"


def _grid_axes(ax, n_rows: int, n_cols: int) -> None:
    ax.set_xlim(-0.05, n_cols + 0.05)
    ax.set_ylim(n_rows + 0.05, -0.05)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    for s in ax.spines.values():
        s.set_visible(False)


def _cell(ax, col, row, colour, **kw):
    ax.add_patch(
        Rectangle(
            (col, row),
            1,
            1,
            facecolor=colour,
            edgecolor=kw.pop("edgecolor", C_GRID),
            linewidth=kw.pop("linewidth", 0.4),
            **kw,
        )
    )


def _legend_below(ax, handles, ncol=None):
    ax.legend(
        handles=handles,
        loc="upper center",
        bbox_to_anchor=(0.5, -0.02),
        ncol=ncol or len(handles),
        fontsize=FS_LEGEND,
        frameon=False,
        handlelength=1.0,
        handleheight=0.9,
        handletextpad=0.4,
        columnspacing=0.9,
        borderaxespad=0.2,
    )


# --------------------------------------------------------------------------- Four Rooms


def four_rooms_cells(meta: dict):
    """Parse the Four Rooms layout: returns ``(rows, walls, halls, goals)`` where ``rows`` is the list of
    text rows and walls / halls / goals are lists of (row, col); goals are in goal-index order when
    ``meta["goal_cells"]`` is given (row-major index among non-wall cells), else in reading order."""
    layout = meta.get("layout")
    if layout is None:
        raise ValueError("four_rooms mdp.meta has no 'layout'")
    rows = layout.split("\n") if isinstance(layout, str) else [str(r) for r in layout]
    rows = [r for r in rows if r != ""]
    if not rows or len({len(r) for r in rows}) != 1:
        raise ValueError(
            f"four_rooms meta['layout'] must be equal-length text rows, got lengths {[len(r) for r in rows]}"
        )
    walls, halls, centres, free = [], [], [], []
    for r, line in enumerate(rows):
        for c, ch in enumerate(line):
            if ch == "#":
                walls.append((r, c))
                continue
            free.append((r, c))
            if ch == "H":
                halls.append((r, c))
            elif ch == "C":
                centres.append((r, c))
            elif ch != ".":
                raise ValueError(f"four_rooms meta['layout'] has unknown character {ch!r} at ({r}, {c})")
    goal_cells = meta.get("goal_cells")
    if goal_cells is not None:
        try:
            goals = [free[int(i)] for i in goal_cells]
        except IndexError:
            raise ValueError(
                f"four_rooms meta['goal_cells'] {list(goal_cells)} out of range for {len(free)} free cells"
            ) from None
    else:
        goals = centres
    return rows, walls, halls, goals


def draw_four_rooms(ax, mdp, *, legend: bool = True) -> None:
    """Four Rooms grid: walls dark, hallways orange, the four goal centres red and numbered by goal index."""
    rows, walls, halls, goals = four_rooms_cells(mdp.meta)
    n_rows, n_cols = len(rows), len(rows[0])
    _grid_axes(ax, n_rows, n_cols)
    wall_set, hall_set = set(walls), set(halls)
    for r in range(n_rows):
        for c in range(n_cols):
            if (r, c) in wall_set:
                _cell(ax, c, r, C_WALL, edgecolor=C_WALL)
            elif (r, c) in hall_set:
                _cell(ax, c, r, C_HALL)
            else:
                _cell(ax, c, r, C_FLOOR)
    for g, (r, c) in enumerate(goals):
        _cell(ax, c, r, C_GOAL)
        ax.text(
            c + 0.5, r + 0.53, f"{g + 1}", ha="center", va="center", fontsize=FS_ANNOT, color="white", fontweight="bold"
        )
    ax.add_patch(Rectangle((0, 0), n_cols, n_rows, fill=False, edgecolor="black", linewidth=0.9))
    if legend:
        _legend_below(
            ax,
            [
                Patch(facecolor=C_WALL, label="wall"),
                Patch(facecolor=C_HALL, edgecolor=C_GRID, label="hallway"),
                Patch(facecolor=C_GOAL, label="goal 1-4"),
            ],
        )


# --------------------------------------------------------------------------- Taxi


def taxi_walls(meta: dict):
    """Parse the Taxi-v3 text map: returns ``(n_rows, n_cols, blocked, letters)``; ``blocked`` is the
    set of (row, col) whose **east** side is a wall (internal walls only), ``letters`` maps (row, col) to
    the depot letter printed in the map."""
    text = meta.get("map")
    if text is None:
        raise ValueError("taxi mdp.meta has no 'map'")
    lines = text.split("\n") if isinstance(text, str) else [str(l) for l in text]
    lines = [l for l in lines if l != ""]
    body = lines[1:-1]
    if not body:
        raise ValueError(f"taxi meta['map'] has no cell rows: {text!r}")
    n_rows = len(body)
    n_cols = (len(body[0]) - 1) // 2
    blocked, letters = set(), {}
    for r, line in enumerate(body):
        for c in range(n_cols):
            ch = line[2 * c + 1]
            if ch.strip() and ch not in ":|":
                letters[(r, c)] = ch
            if c < n_cols - 1 and line[2 * c + 2] == "|":
                blocked.add((r, c))
    return n_rows, n_cols, blocked, letters


def draw_taxi(ax, mdp, *, legend: bool = True) -> None:
    """Taxi 5x5 grid: internal walls as thick bars, the four depots (R, G, Y, B) coloured and lettered."""
    n_rows, n_cols, blocked, letters = taxi_walls(mdp.meta)
    _grid_axes(ax, n_rows, n_cols)
    for r in range(n_rows):
        for c in range(n_cols):
            _cell(ax, c, r, C_FLOOR)
    depots = [tuple(int(v) for v in d) for d in mdp.meta.get("depots", sorted(letters))]
    for k, (r, c) in enumerate(depots):
        colour = C_DEPOTS[k % len(C_DEPOTS)]
        _cell(ax, c, r, colour, alpha=0.85)
        ax.text(
            c + 0.5,
            r + 0.54,
            letters.get((r, c), str(k)),
            ha="center",
            va="center",
            fontsize=FS_LABEL,
            color="white",
            fontweight="bold",
        )
    for r, c in blocked:
        ax.add_line(Line2D([c + 1, c + 1], [r, r + 1], color=C_WALL, linewidth=2.6, solid_capstyle="butt"))
    ax.add_patch(Rectangle((0, 0), n_cols, n_rows, fill=False, edgecolor=C_WALL, linewidth=2.6))
    if legend:
        _legend_below(
            ax,
            [
                Line2D([], [], color=C_WALL, linewidth=2.6, label="wall"),
                Patch(facecolor=C_DEPOTS[0], alpha=0.85, label="depots R G Y B"),
            ],
        )


# --------------------------------------------------------------------------- DoorKey


def draw_doorkey(ax, mdp, *, legend: bool = True) -> None:
    """DoorKey 5x5 grid: wall column dark, door brown (D), key gold (K), goal green (G)."""
    m = mdp.meta
    for k in ("size", "walls", "door", "key", "goal"):
        if k not in m:
            raise ValueError(f"doorkey mdp.meta has no {k!r}")
    size = int(m["size"])
    _grid_axes(ax, size, size)
    walls = {tuple(int(v) for v in w) for w in m["walls"]}
    for y in range(size):
        for x in range(size):
            _cell(ax, x, y, C_WALL if (x, y) in walls else C_FLOOR, edgecolor=C_WALL if (x, y) in walls else C_GRID)
    for key, colour, letter in (("door", C_DOOR, "D"), ("key", C_KEY, "K"), ("goal", C_DKGOAL, "G")):
        x, y = (int(v) for v in m[key])
        if key == "key":
            ax.add_patch(Circle((x + 0.5, y + 0.5), 0.34, facecolor=colour, edgecolor="none"))
        else:
            _cell(ax, x, y, colour)
        ax.text(
            x + 0.5, y + 0.53, letter, ha="center", va="center", fontsize=FS_LABEL, color="white", fontweight="bold"
        )
    ax.add_patch(Rectangle((0, 0), size, size, fill=False, edgecolor="black", linewidth=0.9))
    if legend:
        _legend_below(
            ax,
            [
                Patch(facecolor=C_WALL, label="wall"),
                Patch(facecolor=C_DOOR, label="door"),
                Line2D(
                    [],
                    [],
                    marker="o",
                    linestyle="none",
                    markersize=5,
                    markerfacecolor=C_KEY,
                    markeredgecolor="none",
                    label="key",
                ),
                Patch(facecolor=C_DKGOAL, label="goal"),
            ],
        )


DRAWERS = {f.__name__: f for f in (draw_four_rooms, draw_taxi, draw_doorkey)}
"""The schematics of row 1 of Figure 1, by name; a domain kind names its drawer in the domain
registry (:attr:`rdabs.domains.registry.DomainKind.schematic`)."""


def draw_schematic(ax, drawer: str, mdp, *, legend: bool = True) -> None:
    """Draw ``mdp`` with the drawer named ``drawer`` (a key of :data:`DRAWERS`)."""
    if drawer not in DRAWERS:
        raise ValueError(f"no schematic drawer {drawer!r}; known: {sorted(DRAWERS)}")
    DRAWERS[drawer](ax, mdp, legend=legend)


def draw_domain(ax, kind: str, mdp, *, legend: bool = True) -> None:
    """Draw ``mdp`` with the schematic the domain registry gives its kind ``kind``."""
    from rdabs.domains.registry import KINDS

    drawer = KINDS[kind].schematic if kind in KINDS else None
    if drawer is None:
        raise ValueError(
            f"no schematic for domain kind {kind!r}; kinds with one: {sorted(k for k, v in KINDS.items() if v.schematic)}"
        )
    draw_schematic(ax, drawer, mdp, legend=legend)


# --------------------------------------------------------------------------- SysAdmin ring


def draw_sysadmin_ring(ax, ring_n: int = 6, down: Iterable[int] = (2, 5), *, legend: bool = True) -> None:
    """Ring of ``ring_n`` machines M1..MN (0-based ``down`` marked as failed), clockwise from the top,
    neighbour links as the ring edges, and the administrator in the centre rebooting one failed machine."""
    ring_n = int(ring_n)
    if ring_n < 2:
        raise ValueError(f"ring_n must be >= 2, got {ring_n}")
    down = sorted({int(d) for d in down})
    bad = [d for d in down if not 0 <= d < ring_n]
    if bad:
        raise ValueError(f"down machines {bad} outside 0..{ring_n - 1} (ring_n={ring_n})")
    ang = [math.pi / 2 - 2 * math.pi * i / ring_n for i in range(ring_n)]
    xy = np.array([[math.cos(a), math.sin(a)] for a in ang])
    rad = 0.27 if ring_n <= 8 else 1.6 / ring_n
    _draw_ring_machines(ax, xy, rad, down)
    _draw_ring_admin(ax, xy, rad, down)
    ax.set_xlim(-1.45, 1.45)
    ax.set_ylim(-1.45, 1.45)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    for s in ax.spines.values():
        s.set_visible(False)
    if legend:
        _legend_below(
            ax,
            [
                Patch(facecolor=C_UP, edgecolor="0.2", label="up"),
                Patch(facecolor=C_DOWN, edgecolor="0.2", label="down"),
                Line2D([], [], color="0.45", label="neighbours"),
            ],
        )


def _draw_ring_machines(ax, xy, rad: float, down: list[int]) -> None:
    """The ring's neighbour links and its machines M1..MN at ``xy`` (N, 2), the ``down`` ones failed."""
    ring_n = len(xy)
    for i in range(ring_n):
        j = (i + 1) % ring_n
        if ring_n == 2 and i == 1:
            break
        ax.add_line(Line2D([xy[i, 0], xy[j, 0]], [xy[i, 1], xy[j, 1]], color="0.45", linewidth=1.1, zorder=1))
    for i in range(ring_n):
        is_down = i in down
        ax.add_patch(
            FancyBboxPatch(
                (xy[i, 0] - rad, xy[i, 1] - rad * 0.8),
                2 * rad,
                1.6 * rad,
                boxstyle="round,pad=0.0,rounding_size=0.06",
                facecolor=C_DOWN if is_down else C_UP,
                edgecolor="0.2",
                linewidth=0.7,
                zorder=2,
            )
        )
        ax.text(
            xy[i, 0],
            xy[i, 1] + 0.01,
            f"M{i + 1}",
            ha="center",
            va="center",
            fontsize=FS_LABEL,
            fontweight="bold",
            color="black",
            zorder=3,
        )


def _draw_ring_admin(ax, xy, rad: float, down: list[int]) -> None:
    """The administrator in the centre and, if a machine is down, its reboot arrow to the first one."""
    ax.add_patch(Circle((0, 0), 0.26, facecolor="white", edgecolor="0.2", linewidth=0.7, zorder=2))
    ax.text(0, 0, "admin", ha="center", va="center", fontsize=FS_ANNOT, zorder=3)
    if down:
        t = xy[down[0]]
        ax.add_patch(
            FancyArrowPatch(
                (0.26 * t[0] / np.hypot(*t), 0.26 * t[1] / np.hypot(*t)),
                (t[0] * (1 - rad * 1.05), t[1] * (1 - rad * 1.05)),
                arrowstyle="-|>",
                mutation_scale=7,
                color="#1f4e9c",
                linewidth=0.9,
                linestyle="--",
                zorder=1.5,
            )
        )
        mid = 0.58 * t
        perp = np.array([-t[1], t[0]]) / np.hypot(*t)
        rot = float(np.degrees(np.arctan2(t[1], t[0])))
        rot = rot - 180 if rot > 90 else (rot + 180 if rot < -90 else rot)  # keep the text upright
        ax.text(
            *(mid + 0.13 * perp),
            "reboot",
            fontsize=FS_ANNOT,
            color="#1f4e9c",
            ha="center",
            va="center",
            rotation=rot,
            rotation_mode="anchor",
            zorder=3,
        )
