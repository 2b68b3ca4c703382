"""SysAdmin scaling rows (nearest fixed row, rung in use, the star), the table and the RD frontier
(rdabs.analysis.scaling)."""

import math

import numpy as np
import pytest

from analysis.table_inputs import rd_rows, trace
from rdabs.analysis import scaling as sc


def sysadmin_inputs(N=4):
    S, A = 2**N, N + 1
    base = trace([(k, np.nan, 0, 80.0 * k, 0.70 + 0.001 * k) for k in range(101)])  # reference 0.8
    adaptive = trace(
        [
            (-1, 0.0, 0, 0.0, 0.0),
            (0, 0.0, 0, 0.0, 0.0),
            (1, 2.4, 24, 10.0, 0.70),
            (2, 3.5, 35, 30.0, 0.795),
            (3, 3.5, 35, 50.0, 0.80),
        ]
    )
    fixed = rd_rows(
        [0.0, 1.0, 2.0, 3.0, 4.0],
        S,
        A,
        [1 / S, 0.2, 0.4, 0.5, 0.7],
        [1 / A, 0.3, 0.5, 0.6, 0.8],
        [2.0, 1.0, 0.6, 0.4, 0.2],
    )
    betas = np.round(np.arange(0, 4.01, 0.1), 10)
    adaptive_rd = rd_rows(
        betas,
        S,
        A,
        np.linspace(1 / S, 0.7, betas.size),
        np.linspace(1 / A, 0.8, betas.size),
        np.linspace(2.0, 0.2, betas.size),
    )
    return base, adaptive, fixed, adaptive_rd


def test_sysadmin_scaling_row_published_and_in_use():
    base, adaptive, fixed, adaptive_rd = sysadmin_inputs()
    r = sc.sysadmin_scaling_row(
        4,
        n_states=16,
        n_actions=5,
        adaptive_trace=adaptive,
        base_trace=base,
        fixed_rd=fixed,
        adaptive_rd=adaptive_rd,
        max_d=4.0,
    )
    assert (r["N"], r["n_states"], r["n_actions"], r["n_pairs"]) == (4, 16, 5, 80)
    assert r["reference_return"] == pytest.approx(0.8)
    assert r["selected_sweep"] == 2 and r["selected_beta"] == 3.5
    assert r["fixed_beta"] == 3.0  # 3.5 is a tie -> lower
    assert r["state_rate"] == pytest.approx(0.5) and r["action_rate"] == pytest.approx(0.6)
    assert r["total_rate"] == pytest.approx(0.3)
    assert r["projected_bits"] == pytest.approx(r["state_bits"] + r["action_bits"])
    assert r["projected_bits"] == pytest.approx(math.log2(0.3 * 80))
    assert r["rate_bits"] == pytest.approx(r["projected_bits"])  # raw I(X;Z): equal here (rd_rows, raw_extra 0)
    assert r["normalised_distortion"] == pytest.approx(0.4 / 4.0)
    k = int(np.flatnonzero(np.isclose(adaptive_rd.beta, 3.5))[0])
    assert r["in_use_state_rate"] == pytest.approx(2 ** adaptive_rd.loc[k, "state_bits_projected"] / 16)
    assert r["in_use_state_rate"] != pytest.approx(r["state_rate"])  # the rung in use differs from the fixed row
    assert r["in_use_normalised_distortion"] == pytest.approx(adaptive_rd.loc[k, "distortion"] / 4.0)
    assert r["in_use_total_rate"] == pytest.approx(r["in_use_state_rate"] * r["in_use_action_rate"])
    # explicit reference overrides the base trace
    r2 = sc.sysadmin_scaling_row(
        4,
        n_states=16,
        n_actions=5,
        adaptive_trace=adaptive,
        reference_return=0.7,
        fixed_rd=fixed,
        adaptive_rd=None,
        max_d=4.0,
    )
    assert r2["selected_sweep"] == 1 and r2["fixed_beta"] == 2.0
    assert math.isnan(r2["in_use_total_rate"])


def test_sysadmin_scaling_no_selection_and_table():
    base, adaptive, fixed, adaptive_rd = sysadmin_inputs()
    r_none = sc.sysadmin_scaling_row(
        4,
        n_states=16,
        n_actions=5,
        adaptive_trace=adaptive,
        reference_return=2.0,
        fixed_rd=fixed,
        adaptive_rd=adaptive_rd,
        max_d=4.0,
    )
    assert math.isnan(r_none["total_rate"]) and "no adaptive checkpoint" in r_none["note"]
    r = sc.sysadmin_scaling_row(
        4,
        n_states=16,
        n_actions=5,
        adaptive_trace=adaptive,
        base_trace=base,
        fixed_rd=fixed,
        adaptive_rd=adaptive_rd,
        max_d=4.0,
    )
    df = sc.sysadmin_scaling_table([r, {**r_none, "N": 3}])
    assert tuple(df.columns[:16]) == sc.SCALING_COLUMNS
    assert tuple(df.columns[16:23]) == sc.IN_USE_COLUMNS
    assert tuple(df.columns[23:29]) == sc.STAR_COLUMNS
    assert list(df["N"]) == [3, 4]
    with pytest.raises(ValueError, match="max_d"):
        sc.sysadmin_scaling_row(
            4,
            n_states=16,
            n_actions=5,
            adaptive_trace=adaptive,
            base_trace=base,
            fixed_rd=fixed,
            adaptive_rd=None,
            max_d=0,
        )


def test_rd_frontier_rows():
    _, _, fixed, _ = sysadmin_inputs()
    fr = sc.rd_frontier_rows(4, fixed, 4.0, n_states=16, n_actions=5, selected_fixed_beta=3.0)
    assert len(fr) == 5 and fr["selected"].sum() == 1 and fr.loc[fr.selected, "beta"].item() == 3.0
    assert fr.loc[0, "total_rate"] == pytest.approx(1 / 80)
    assert fr["effective_size"].tolist() == pytest.approx((fr["total_rate"] * 80).tolist())
    assert fr["normalised_distortion"].tolist() == pytest.approx((fr["distortion"] / 4.0).tolist())
    assert not sc.rd_frontier_rows(4, fixed, 4.0, n_states=16, n_actions=5)["selected"].any()
    # the size is the artifact's, never 2^N (N + 1): a ring built with other sizes keeps them
    other = sc.rd_frontier_rows(4, fixed, 4.0, n_states=20, n_actions=5)
    assert other.loc[0, "total_rate"] == pytest.approx(1 / 100)


def test_star_is_the_nearest_fixed_row_or_the_rung_in_use():
    base, adaptive, fixed, adaptive_rd = sysadmin_inputs()
    kw = dict(adaptive_trace=adaptive, base_trace=base, fixed_rd=fixed, adaptive_rd=adaptive_rd, max_d=4.0)
    near = sc.sysadmin_scaling_row(4, n_states=16, n_actions=5, **kw)
    in_use = sc.sysadmin_scaling_row(4, n_states=16, n_actions=5, star="in_use", **kw)
    assert near["star"] == "nearest_fixed" and near["star_beta"] == 3.0
    assert in_use["star"] == "in_use" and in_use["star_beta"] == 3.5
    for q in sc.STAR_QUANTITIES:
        assert near[f"star_{q}"] == near[q]
        assert in_use[f"star_{q}"] == in_use[f"in_use_{q}"]
        assert in_use[q] == near[q]  # the other columns do not depend on the rule
    assert near["star_total_rate"] != pytest.approx(in_use["star_total_rate"])
    none = sc.sysadmin_scaling_row(
        4, n_states=16, n_actions=5, star="in_use", **{**kw, "base_trace": None}, reference_return=2.0
    )
    assert none["star"] == "in_use" and math.isnan(none["star_total_rate"]) and math.isnan(none["star_beta"])
    with pytest.raises(ValueError, match="star must be one of"):
        sc.sysadmin_scaling_row(4, n_states=16, n_actions=5, star="nearest", **kw)
    with pytest.raises(ValueError, match="needs adaptive_rd"):
        sc.sysadmin_scaling_row(4, n_states=16, n_actions=5, star="in_use", **{**kw, "adaptive_rd": None})


def test_frontier_vocabulary_raw_and_projected_bits():
    _, _, fixed, _ = sysadmin_inputs()
    raw = fixed.assign(rate_bits=fixed["rate_bits"] + 0.25)  # raw I(X;Z) above the projected sum
    fr = sc.rd_frontier_rows(4, raw, 4.0, n_states=16, n_actions=5)
    assert fr["rate_bits"].tolist() == pytest.approx((fr["projected_bits"] + 0.25).tolist())
    assert fr["total_rate"].tolist() == pytest.approx((2 ** fr["projected_bits"] / 80).tolist())
    assert (fr["max_d"] == 4.0).all()
