"""The grid-cell label convention (rdabs.domains.labels)."""

import pytest
from hypothesis import given
from hypothesis import strategies as st

from rdabs.domains import build, four_rooms, taxi
from rdabs.domains.labels import grid_cell, grid_token


@given(st.integers(0, 10**6), st.integers(0, 10**6), st.text(alphabet="abc/=_x,", max_size=8))
def test_round_trip(row, col, text):
    assert grid_cell(text + grid_token(row, col) + text) == (row, col)


@pytest.mark.parametrize("label", ["success", "terminal", "x=1,y=2", "(x3,y2)/N", "r1,c2", "(r-1,c2)"])
def test_no_token(label):
    assert grid_cell(label) is None


def test_two_tokens_are_ambiguous():
    with pytest.raises(ValueError, match="carries 2 grid tokens"):
        grid_cell("(r1,c2)->(r1,c3)")
    with pytest.raises(ValueError, match="non-negative"):
        grid_token(-1, 0)


def test_builders_follow_the_convention():
    m = build("taxi")
    assert [grid_cell(lab) for lab in m.state_labels[:500]] == [taxi.decode(s)[:2] for s in range(500)]
    assert grid_cell(m.state_labels[500]) is None
    m = build("four_rooms")
    assert [grid_cell(lab) for lab in m.state_labels] == [rc for rc in four_rooms.cells() for _ in range(4)]
