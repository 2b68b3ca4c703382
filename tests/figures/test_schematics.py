"""Schematics are drawn from the MDP metadata (docs/method.md#mdps), checked against the documented lists (docs/method.md#mdps)."""

import numpy as np
import pytest
from matplotlib.colors import to_rgba
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from rdabs.figures import draw_domain
from rdabs.figures.schematics import C_DOOR, C_HALL, C_WALL, four_rooms_cells, taxi_walls


def _cells(ax, colour):
    """(row, col) of unit Rectangles filled with ``colour`` (x = col, y = row in the drawing)."""
    target = to_rgba(colour)
    out = set()
    for p in ax.patches:
        if isinstance(p, Rectangle) and p.get_width() == 1 and np.allclose(p.get_facecolor()[:3], target[:3]):
            out.add((int(p.get_y()), int(p.get_x())))
    return out


def test_four_rooms_layout_matches_spec(mdps):
    rows, walls, halls, goals = four_rooms_cells(mdps["four_rooms"].meta)
    spec_walls = (
        {(r, 5) for r in (0, 1, 3, 4, 5, 6, 7, 8, 10)}
        | {(5, c) for c in (0, 2, 3, 4)}
        | {(6, c) for c in (6, 7, 9, 10)}
    )
    assert len(rows) == 11 and set(walls) == spec_walls and len(walls) == 17
    assert set(halls) == {(2, 5), (5, 1), (6, 8), (9, 5)}
    assert goals == [(2, 2), (3, 8), (8, 2), (8, 8)]  # goal-index order from meta["goal_cells"]
    ax = Figure().add_subplot()
    draw_domain(ax, "four_rooms", mdps["four_rooms"])
    assert _cells(ax, C_WALL) == spec_walls
    assert _cells(ax, C_HALL) == set(halls)
    assert [t.get_text() for t in ax.texts] == ["1", "2", "3", "4"]


def test_four_rooms_accepts_list_layout_and_rejects_garbage(mdps):
    meta = dict(mdps["four_rooms"].meta)
    meta["layout"] = meta["layout"].split("\n")
    assert four_rooms_cells(meta)[1] == four_rooms_cells(mdps["four_rooms"].meta)[1]
    with pytest.raises(ValueError, match="unknown character"):
        four_rooms_cells({"layout": "..X\n..."})
    with pytest.raises(ValueError, match="layout"):
        four_rooms_cells({})


def test_taxi_walls_match_spec(mdps):
    n_rows, n_cols, blocked, letters = taxi_walls(mdps["taxi"].meta)
    assert (n_rows, n_cols) == (5, 5)
    # docs/method.md#taxi: blocked boundaries (0,1)|(0,2), (1,1)|(1,2), (3,0)|(3,1), (3,2)|(3,3), (4,0)|(4,1), (4,2)|(4,3)
    assert blocked == {(0, 1), (1, 1), (3, 0), (3, 2), (4, 0), (4, 2)}
    assert letters == {(0, 0): "R", (0, 4): "G", (4, 0): "Y", (4, 3): "B"}
    ax = Figure().add_subplot()
    draw_domain(ax, "taxi", mdps["taxi"])
    assert [t.get_text() for t in ax.texts] == ["R", "G", "Y", "B"]
    wall_lines = [l for l in ax.lines if l.get_linewidth() > 2]
    assert len(wall_lines) == 6


def test_doorkey_objects_match_meta(mdps):
    m = mdps["doorkey"].meta
    ax = Figure().add_subplot()
    draw_domain(ax, "doorkey", mdps["doorkey"])
    # cells are drawn as (x, y) = (col, row)
    assert _cells(ax, C_WALL) == {(y, x) for x, y in m["walls"]}
    assert _cells(ax, C_DOOR) == {(m["door"][1], m["door"][0])}
    assert [t.get_text() for t in ax.texts] == ["D", "K", "G"]
    key_text = ax.texts[1]
    assert key_text.get_position() == pytest.approx((m["key"][0] + 0.5, m["key"][1] + 0.53))


def test_unknown_domain_rejected(mdps):
    with pytest.raises(ValueError, match="no schematic"):
        draw_domain(Figure().add_subplot(), "sysadmin", mdps["taxi"])
