"""``w1`` equals a direct exact transport solve (scipy ``linprog`` on the transport polytope) for any
non-negative cost, including costs that are not pseudometrics, where the Kantorovich-Rubinstein
shortcut (transporting only ``p - q``) is wrong; the default ``reduce=None`` must detect that."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog

from rdabs.metric import is_pseudometric, w1


def transport_lp(p, q, C) -> float:
    """``min <zeta, C>`` over couplings ``zeta >= 0`` with row sums ``p`` and column sums ``q`` (HiGHS)."""
    m, k = C.shape
    A_eq = np.zeros((m + k, m * k))
    for i in range(m):
        A_eq[i, i * k : (i + 1) * k] = 1.0  # sum_j zeta[i, j] = p[i]
    for j in range(k):
        A_eq[m + j, j::k] = 1.0  # sum_i zeta[i, j] = q[j]
    res = linprog(C.ravel(), A_eq=A_eq, b_eq=np.concatenate([p, q]), bounds=(0, None), method="highs")
    assert res.status == 0, res.message
    return float(res.fun)


def test_non_metric_cost_example():
    p, q, rho = np.array([1.0, 0.0]), np.array([0.5, 0.5]), np.eye(2)  # rho(s, s) = 1: not a metric
    assert not is_pseudometric(rho)
    assert transport_lp(p, q, rho) == pytest.approx(0.5)
    assert w1(p, q, rho) == pytest.approx(0.5, abs=1e-12)  # the shortcut would give 0.0
    assert w1(p, q, rho, reduce=False) == pytest.approx(0.5, abs=1e-12)


@st.composite
def laws_and_cost(draw, metric: bool):
    S = draw(st.integers(2, 5))
    weights = st.lists(st.integers(0, 8), min_size=S, max_size=S).filter(lambda w: sum(w) > 0)
    p = np.array(draw(weights), dtype=float)
    q = np.array(draw(weights), dtype=float)
    p, q = p / p.sum(), q / q.sum()
    if metric:  # distances between points on a line: a metric
        x = np.array(draw(st.lists(st.integers(0, 20), min_size=S, max_size=S)), dtype=float)
        C = np.abs(x[:, None] - x[None, :])
    else:  # an arbitrary non-negative cost, generally asymmetric with a non-zero diagonal
        C = np.array(draw(st.lists(st.integers(0, 9), min_size=S * S, max_size=S * S)), dtype=float).reshape(S, S)
    return p, q, C


@settings(max_examples=150, deadline=None, derandomize=True)
@given(laws_and_cost(metric=False))
def test_w1_equals_the_transport_lp_for_any_cost(case):
    p, q, C = case
    ref = transport_lp(p, q, C)
    assert w1(p, q, C) == pytest.approx(ref, rel=1e-9, abs=1e-12)
    assert w1(p, q, C, reduce=False) == pytest.approx(ref, rel=1e-9, abs=1e-12)


@settings(max_examples=100, deadline=None, derandomize=True)
@given(laws_and_cost(metric=True))
def test_w1_equals_the_transport_lp_for_a_metric_cost(case):
    p, q, C = case
    assert is_pseudometric(C)
    ref = transport_lp(p, q, C)
    for reduce in (None, True, False):  # the shortcut is exact for a pseudometric
        assert w1(p, q, C, reduce=reduce) == pytest.approx(ref, rel=1e-9, abs=1e-12)
