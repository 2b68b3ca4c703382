"""Table 1 rows, assembly, the paper layout and the comparison with the published Table 1
(rdabs.analysis.table1)."""

import math

import numpy as np
import pytest

from analysis.table_inputs import rd_rows, trace
from rdabs.analysis import table1 as t1

FR_S, FR_A = 416, 4
FR_TRACE = trace(
    [
        (-1, 1.0, 0, 0.0, 0.1),
        (0, 1.0, 0, 0.0, 0.1),
        (1, 5.0, 1, 1664.0, 0.5),
        (2, 10.0, 2, 2000.0, 0.9),
        (3, 10.0, 2, 2600.0, 0.9),
        (4, 20.0, 3, 3200.0, 0.9),
    ]
)
FR_ADAPT = rd_rows(
    [1.0, 5.0, 10.0, 20.0], FR_S, FR_A, [0.1, 0.2, 0.368, 0.6], [0.3, 0.5, 0.864, 0.95], [0.5, 0.2, 0.0556, 0.01]
)


def test_table1_row_first_optimal():
    r = t1.table1_row(
        "four_rooms",
        n_states=FR_S,
        n_actions=FR_A,
        bisimulation=np.arange(FR_S),
        homomorphism=1584,
        adaptive_trace=FR_TRACE,
        optimal_return=0.9,
        adaptive_rd=FR_ADAPT,
    )
    assert r["n_pairs"] == 1664
    assert r["state_bisimulation_rate"] == 1.0
    assert r["homomorphism_rate"] == pytest.approx(0.952, abs=5e-4)
    assert r["adaptive_sweep"] == 2 and r["adaptive_beta"] == 10.0
    assert r["adaptive_state_rate"] == pytest.approx(0.368)
    assert r["adaptive_action_rate"] == pytest.approx(0.864)
    assert r["adaptive_rate"] == pytest.approx(0.368 * 0.864)
    assert r["note"] == ""


def test_table1_row_doorkey_beta9_nearest_fixed_goes_to_8():
    S, A = 233, 5
    t = trace([(-1, 6.0, 0, 0.0, 0.2), (0, 6.0, 0, 0.0, 0.2), (1, 8.0, 1, 59.0, 0.7), (8, 9.0, 2, 1000.0, 0.77364)])
    adaptive = rd_rows(
        [6.0, 8.0, 9.0, 10.0], S, A, [0.05, 0.376, 0.45, 0.514], [0.2, 0.349, 0.36, 0.363], [0.7, 0.23, 0.2, 0.1]
    )
    fixed = rd_rows(
        [6.0, 7.0, 8.0, 10.0], S, A, [0.05, 0.1, 0.373, 0.514], [0.2, 0.25, 0.357, 0.363], [0.7, 0.5, 0.23, 0.1]
    )
    kw = dict(
        n_states=S,
        n_actions=A,
        bisimulation=233,
        homomorphism=234,
        adaptive_trace=t,
        optimal_return=0.77364,
        adaptive_rd=adaptive,
        fixed_rd=fixed,
    )
    r = t1.table1_row("doorkey", **kw)
    assert r["adaptive_beta"] == 9.0 and r["source_beta"] == 9.0
    assert r["adaptive_state_rate"] == pytest.approx(0.45)
    r = t1.table1_row("doorkey", nearest_fixed=True, **kw)
    assert r["adaptive_beta"] == 9.0 and r["source_beta"] == 8.0
    assert r["adaptive_rate"] == pytest.approx(0.373 * 0.357)
    assert r["homomorphism_rate"] == pytest.approx(234 / 1165)


def test_table1_row_nearest_final_beta_rule_uses_raw_total():
    fixed = rd_rows([1.0, 5.0, 10.0], FR_S, FR_A, [0.1, 0.2, 0.368], [0.3, 0.5, 0.864], [0.5, 0.2, 0.05], raw_extra=0.5)
    t = FR_TRACE.copy()
    t.loc[t.sweep == 4, "beta"] = 12.0  # final beta 12 -> nearest fixed 10
    r = t1.table1_row(
        "four_rooms",
        n_states=FR_S,
        n_actions=FR_A,
        bisimulation=416,
        homomorphism=1584,
        adaptive_trace=t,
        optimal_return=0.9,
        fixed_rd=fixed,
        rule="nearest_final_beta",
    )
    assert r["source_beta"] == 10.0 and r["adaptive_beta"] == 12.0 and r["adaptive_sweep"] == 4
    assert r["adaptive_rate"] == pytest.approx(0.368 * 0.864 * 2**0.5)  # raw I(X;Z), not the projected sum
    assert r["adaptive_state_rate"] == pytest.approx(0.368)


def test_table1_row_no_optimal_checkpoint_is_nan_with_note():
    r = t1.table1_row(
        "taxi",
        n_states=501,
        n_actions=6,
        bisimulation=501,
        homomorphism=1002,
        adaptive_trace=FR_TRACE,
        optimal_return=1.5,
        adaptive_rd=FR_ADAPT,
    )
    assert math.isnan(r["adaptive_rate"]) and math.isnan(r["adaptive_sweep"])
    assert "no adaptive checkpoint" in r["note"]
    assert r["homomorphism_rate"] == pytest.approx(1 / 3)


def test_table1_assembly_layout_and_comparison():
    rows = [
        t1.table1_row(
            "four_rooms",
            n_states=FR_S,
            n_actions=FR_A,
            bisimulation=416,
            homomorphism=1584,
            adaptive_trace=FR_TRACE,
            optimal_return=0.9,
            adaptive_rd=FR_ADAPT,
        ),
        t1.table1_row(
            "taxi",
            n_states=501,
            n_actions=6,
            bisimulation=501,
            homomorphism=1002,
            adaptive_trace=FR_TRACE,
            optimal_return=1.5,
            adaptive_rd=FR_ADAPT,
        ),
    ]
    df = t1.table1_frame(rows)
    assert tuple(df.columns[:9]) == t1.TABLE1_COLUMNS
    lay = t1.table1_paper_layout(df)
    assert lay.loc[0, "Adaptive (state x action)"] == "0.318 = 0.368 x 0.864"
    assert lay.loc[0, "MDP homomorphism"] == "0.952"
    assert lay.loc[1, "Adaptive (state x action)"] == "n/a = n/a x n/a"
    cmp = t1.compare_table1_with_paper(df).set_index(["domain", "quantity"])
    assert cmp.loc[("four_rooms", "homomorphism_rate"), "ok"]
    assert cmp.loc[("four_rooms", "adaptive_rate"), "ok"]
    assert cmp.loc[("taxi", "homomorphism_rate"), "ok"]
    assert not cmp.loc[("taxi", "adaptive_rate"), "ok"]
