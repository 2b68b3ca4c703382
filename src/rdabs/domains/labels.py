"""State-label conventions shared by the built-in domains and the outside sources.

**Grid cells.** A state that sits on a cell of a grid carries, inside its label, exactly one token
``(r<row>,c<col>)`` with ``row`` and ``col`` non-negative decimal integers, row 0 at the top and
column 0 at the left (matrix order, the order of the map strings). The rest of the label is free
text. Examples: Taxi ``taxi(r2,c3)/pass=R/dest=G``, Four Rooms ``cell12(r2,c3)/goal0``, a Gymnasium
FrozenLake cell ``(r0,c1)/tile=F``, a PRISM state with ``row``/``col`` variables
``(r1,c2)/row=1,col=2,d=0``. A state that is not on the grid (an added absorbing terminal, Taxi's
``success``) has no token. A source whose states lie on a grid also records the grid shape as
``meta["grid_shape"] = [n_rows, n_cols]``. :func:`grid_cell` is the parser.

DoorKey's labels predate this convention and write ``(x<col>,y<row>)``; :func:`grid_cell` returns
``None`` for them.
"""

from __future__ import annotations

import re

GRID_TOKEN = re.compile(r"\(r(\d+),c(\d+)\)")


def grid_token(row: int, col: int) -> str:
    """The token ``(r<row>,c<col>)`` for a grid cell."""
    row, col = int(row), int(col)
    if row < 0 or col < 0:
        raise ValueError(f"grid_token: row and col must be non-negative, got ({row}, {col})")
    return f"(r{row},c{col})"


def grid_cell(label: str) -> tuple[int, int] | None:
    """``(row, col)`` of the grid token in ``label``, or ``None`` if the label has none.

    Raises ``ValueError`` if the label carries more than one token (ambiguous).
    """
    found = GRID_TOKEN.findall(str(label))
    if not found:
        return None
    if len(found) > 1:
        raise ValueError(f"state label {label!r} carries {len(found)} grid tokens (r<row>,c<col>); expected one")
    row, col = found[0]
    return int(row), int(col)
