"""Checkpoint selection rules (rdabs.analysis.selection, docs/method.md#table1-selection, docs/method.md#sysadmin-selection)."""

import numpy as np
import pandas as pd
import pytest

from rdabs.analysis import selection as sel


def trace(rows):
    """rows: (sweep, beta, rung, cost, policy_return)."""
    df = pd.DataFrame(rows, columns=["sweep", "beta", "rung", "cost", "policy_return"])
    for c in ("active_codes", "residual", "abstraction_error", "q_error", "value_error", "switch"):
        df[c] = 0.0
    return df


ADAPTIVE = trace(
    [
        (-1, 6.0, 0, 0.0, 0.10),
        (0, 6.0, 0, 0.0, 0.10),
        (1, 8.0, 1, 59.0, 0.50),
        (2, 8.0, 1, 292.0, 0.77),
        (3, 9.0, 2, 525.0, 0.7736),  # first optimal
        (4, 9.0, 2, 758.0, 0.7730),  # drops again
        (5, 10.0, 3, 991.0, 0.7736),
    ]
)
OPT = 0.7736


def test_first_optimal_picks_first_in_cost_sweep_order():
    row = sel.first_optimal_checkpoint(ADAPTIVE, OPT)
    assert row is not None and row["sweep"] == 3 and row["beta"] == 9.0
    assert row.name == 4  # index label of the original trace


def test_order_is_independent_of_row_order():
    shuffled = ADAPTIVE.sample(frac=1.0, random_state=3)
    row = sel.first_optimal_checkpoint(shuffled, OPT)
    assert row["sweep"] == 3


def test_tolerance():
    assert sel.first_optimal_checkpoint(ADAPTIVE, OPT + 5e-10)["sweep"] == 3  # within 1e-9
    assert sel.first_optimal_checkpoint(ADAPTIVE, OPT + 2e-9) is None
    assert sel.first_optimal_checkpoint(ADAPTIVE, OPT + 2e-9, tol=1e-8)["sweep"] == 3


def test_sweep_minus_one_precedes_sweep_zero():
    t = trace([(0, 6.0, 0, 0.0, 0.9), (-1, 6.0, 0, 0.0, 0.9), (1, 6.0, 0, 10.0, 0.9)])
    row = sel.first_optimal_checkpoint(t, 0.9)
    assert row["sweep"] == -1
    assert row.name == 1


def test_cost_before_sweep():
    # a later sweep label with lower cost wins (cost is the primary key)
    t = trace([(1, 6.0, 0, 50.0, 1.0), (7, 6.0, 0, 20.0, 1.0)])
    assert sel.first_optimal_checkpoint(t, 1.0)["sweep"] == 7


def test_ties_on_cost_and_sweep_keep_input_order():
    t = trace([(2, 6.0, 0, 20.0, 1.0), (2, 7.0, 1, 20.0, 1.0)])
    assert sel.first_optimal_checkpoint(t, 1.0)["beta"] == 6.0


def test_nan_returns_never_qualify_and_none_when_nothing_does():
    t = trace([(-1, 1.0, 0, 0.0, np.nan), (0, 1.0, 0, 0.0, 0.2)])
    assert sel.first_optimal_checkpoint(t, 0.5) is None
    assert sel.first_optimal_checkpoint(t, 0.2)["sweep"] == 0


def test_near_optimal_fraction():
    base = trace([(k, np.nan, 0, 100.0 * k, 0.5 + 0.003 * k) for k in range(101)])
    ref = sel.reference_return(base)
    assert ref == pytest.approx(0.8)
    t = trace(
        [
            (-1, 0.0, 0, 0.0, 0.0),
            (0, 0.0, 0, 0.0, 0.0),
            (1, 0.1, 1, 12.0, 0.79),
            (2, 0.5, 5, 30.0, 0.792),
            (3, 0.5, 5, 45.0, 0.8),
        ]
    )
    row = sel.near_optimal_checkpoint(t, ref)  # 0.99 * 0.8 = 0.792 (non-strict)
    assert row["sweep"] == 2
    assert sel.near_optimal_checkpoint(t, ref, fraction=1.0)["sweep"] == 3
    assert sel.near_optimal_checkpoint(t, 2 * ref) is None
    with pytest.raises(ValueError, match="fraction"):
        sel.near_optimal_checkpoint(t, ref, fraction=1.5)


def test_final_checkpoint_ties_to_later_row():
    t = trace([(0, 1.0, 0, 0.0, 0.1), (5, 2.0, 1, 100.0, 0.2), (6, 3.0, 2, 100.0, 0.3), (4, 9.0, 3, 90.0, 0.4)])
    last = sel.final_checkpoint(t)
    assert last["sweep"] == 6 and last["beta"] == 3.0


@pytest.mark.parametrize(
    "beta, ladder, expect",
    [
        (9.0, [6, 7, 8, 10], 8.0),  # DoorKey: |9-8| = |9-10| -> lower
        (8.5, range(11), 8.0),  # tie -> lower
        (8.500000000000002, range(11), 8.0),  # 0.1-grid accumulation noise is still a tie
        (8.6, range(11), 9.0),
        (8.4, range(11), 8.0),
        (3.0, range(11), 3.0),
        (12.3, range(11), 10.0),
        (-1.0, range(11), 0.0),
        (0.05, [0.0, 0.1], 0.0),
        (2.0, [5.0, 1.0, 3.0], 1.0),  # unsorted ladder
    ],
)
def test_nearest_fixed_beta(beta, ladder, expect):
    assert sel.nearest_fixed_beta(beta, ladder) == expect


def test_nearest_fixed_beta_validation():
    with pytest.raises(ValueError, match="empty"):
        sel.nearest_fixed_beta(1.0, [])
    with pytest.raises(ValueError, match="beta"):
        sel.nearest_fixed_beta(np.nan, [1.0])


def test_rd_row_for_beta():
    rd = pd.DataFrame({"beta": np.round(np.arange(0, 1.01, 0.1), 12), "x": range(11)})
    rd.loc[3, "beta"] = 0.30000000000000004
    assert sel.rd_row_for_beta(rd, 0.3)["x"] == 3
    with pytest.raises(ValueError, match="exactly one row with beta=0.35"):
        sel.rd_row_for_beta(rd, 0.35)


def test_nearest_final_beta_rule():
    fixed = pd.DataFrame({"beta": [6.0, 7.0, 8.0, 10.0], "rate_bits": [1.0, 2.0, 3.0, 4.0]})
    out = sel.nearest_final_beta_rule(ADAPTIVE, fixed)
    assert out["final_beta"] == 10.0 and out["final_sweep"] == 5 and out["fixed_beta"] == 10.0
    t = ADAPTIVE.copy()
    t.loc[t["sweep"] == 5, "beta"] = 9.0
    out = sel.nearest_final_beta_rule(t, fixed)
    assert out["fixed_beta"] == 8.0 and out["rd_row"]["rate_bits"] == 3.0


def test_missing_columns_are_named():
    with pytest.raises(ValueError, match="policy_return"):
        sel.first_optimal_checkpoint(ADAPTIVE.drop(columns=["policy_return"]), OPT)
    with pytest.raises(ValueError, match="DataFrame"):
        sel.first_optimal_checkpoint(ADAPTIVE.to_dict(), OPT)
    with pytest.raises(ValueError, match="optimal_return"):
        sel.first_optimal_checkpoint(ADAPTIVE, np.nan)
