"""Table 1, SysAdmin scaling rows, RD frontier rows and Markdown rendering (rdabs.tables)."""

import math

import numpy as np
import pandas as pd
import pytest

from rdabs import tables as tb


def trace(rows):
    return pd.DataFrame(rows, columns=["sweep", "beta", "stage", "cost", "policy_return"])


def rd_rows(betas, S, A, state_frac, action_frac, distortion, raw_extra=0.0):
    """RD rows whose projected split gives the requested fractions."""
    out = []
    for b, fs, fa, d in zip(betas, state_frac, action_frac, distortion):
        sb, ab = math.log2(fs * S), math.log2(fa * A)
        out.append(
            dict(
                beta=b,
                distortion=d,
                rate_bits=sb + ab + raw_extra,
                state_bits_projected=sb,
                action_bits_projected=ab,
                n_active=int(2 ** (sb + ab)),
            )
        )
    return pd.DataFrame(out)


# ---- Table 1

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
    r = tb.table1_row(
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
    r = tb.table1_row("doorkey", **kw)
    assert r["adaptive_beta"] == 9.0 and r["source_beta"] == 9.0
    assert r["adaptive_state_rate"] == pytest.approx(0.45)
    r = tb.table1_row("doorkey", stage_source="nearest_fixed", **kw)
    assert r["adaptive_beta"] == 9.0 and r["source_beta"] == 8.0
    assert r["adaptive_rate"] == pytest.approx(0.373 * 0.357)
    assert r["homomorphism_rate"] == pytest.approx(234 / 1165)


def test_table1_row_final_beta_rule_uses_raw_total():
    fixed = rd_rows([1.0, 5.0, 10.0], FR_S, FR_A, [0.1, 0.2, 0.368], [0.3, 0.5, 0.864], [0.5, 0.2, 0.05], raw_extra=0.5)
    t = FR_TRACE.copy()
    t.loc[t.sweep == 4, "beta"] = 12.0  # final beta 12 -> nearest fixed 10
    r = tb.table1_row(
        "four_rooms",
        n_states=FR_S,
        n_actions=FR_A,
        bisimulation=416,
        homomorphism=1584,
        adaptive_trace=t,
        optimal_return=0.9,
        fixed_rd=fixed,
        rule="final_beta",
    )
    assert r["source_beta"] == 10.0 and r["adaptive_beta"] == 12.0 and r["adaptive_sweep"] == 4
    assert r["adaptive_rate"] == pytest.approx(0.368 * 0.864 * 2**0.5)  # raw I(X;Z), not the projected sum
    assert r["adaptive_state_rate"] == pytest.approx(0.368)


def test_table1_row_no_optimal_checkpoint_is_nan_with_note():
    r = tb.table1_row(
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
        tb.table1_row(
            "four_rooms",
            n_states=FR_S,
            n_actions=FR_A,
            bisimulation=416,
            homomorphism=1584,
            adaptive_trace=FR_TRACE,
            optimal_return=0.9,
            adaptive_rd=FR_ADAPT,
        ),
        tb.table1_row(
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
    df = tb.table1(rows)
    assert tuple(df.columns[:9]) == tb.TABLE1_COLUMNS
    assert tuple(tb.table1(rows, extras=False).columns) == tb.TABLE1_COLUMNS
    lay = tb.table1_paper_layout(df)
    assert lay.loc[0, "Adaptive (state x action)"] == "0.318 = 0.368 x 0.864"
    assert lay.loc[0, "MDP homomorphism"] == "0.952"
    assert lay.loc[1, "Adaptive (state x action)"] == "n/a = n/a x n/a"
    cmp = tb.compare_table1_with_paper(df).set_index(["domain", "quantity"])
    assert cmp.loc[("four_rooms", "homomorphism_rate"), "ok"]
    assert cmp.loc[("four_rooms", "adaptive_rate"), "ok"]
    assert cmp.loc[("taxi", "homomorphism_rate"), "ok"]
    assert not cmp.loc[("taxi", "adaptive_rate"), "ok"]


# ---- SysAdmin scaling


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
    r = tb.sysadmin_scaling_row(
        4, adaptive_trace=adaptive, base_trace=base, fixed_rd=fixed, adaptive_rd=adaptive_rd, max_d=4.0
    )
    assert (r["N"], r["n_states"], r["n_actions"], r["n_pairs"]) == (4, 16, 5, 80)
    assert r["reference_return"] == pytest.approx(0.8)
    assert r["selected_sweep"] == 2 and r["selected_beta"] == 3.5
    assert r["fixed_beta"] == 3.0  # 3.5 is a tie -> lower
    assert r["state_rate"] == pytest.approx(0.5) and r["action_rate"] == pytest.approx(0.6)
    assert r["total_rate"] == pytest.approx(0.3)
    assert r["rate_bits"] == pytest.approx(r["state_bits"] + r["action_bits"])
    assert r["rate_bits"] == pytest.approx(math.log2(0.3 * 80))
    assert r["normalised_distortion"] == pytest.approx(0.4 / 4.0)
    k = int(np.flatnonzero(np.isclose(adaptive_rd.beta, 3.5))[0])
    assert r["in_use_state_rate"] == pytest.approx(2 ** adaptive_rd.loc[k, "state_bits_projected"] / 16)
    assert r["in_use_state_rate"] != pytest.approx(r["state_rate"])  # the rung in use differs from the fixed row
    assert r["in_use_normalised_distortion"] == pytest.approx(adaptive_rd.loc[k, "distortion"] / 4.0)
    assert r["in_use_total_rate"] == pytest.approx(r["in_use_state_rate"] * r["in_use_action_rate"])
    # explicit reference overrides the base trace
    r2 = tb.sysadmin_scaling_row(
        4, adaptive_trace=adaptive, reference_return=0.7, fixed_rd=fixed, adaptive_rd=None, max_d=4.0
    )
    assert r2["selected_sweep"] == 1 and r2["fixed_beta"] == 2.0
    assert math.isnan(r2["in_use_total_rate"])


def test_sysadmin_scaling_no_selection_and_table():
    base, adaptive, fixed, adaptive_rd = sysadmin_inputs()
    r_none = tb.sysadmin_scaling_row(
        4, adaptive_trace=adaptive, reference_return=2.0, fixed_rd=fixed, adaptive_rd=adaptive_rd, max_d=4.0
    )
    assert math.isnan(r_none["total_rate"]) and "no adaptive checkpoint" in r_none["note"]
    r = tb.sysadmin_scaling_row(
        4, adaptive_trace=adaptive, base_trace=base, fixed_rd=fixed, adaptive_rd=adaptive_rd, max_d=4.0
    )
    df = tb.sysadmin_scaling_table([r, {**r_none, "N": 3}])
    assert tuple(df.columns[:16]) == tb.SCALING_COLUMNS
    assert tuple(df.columns[16:23]) == tb.IN_USE_COLUMNS
    assert list(df["N"]) == [3, 4]
    with pytest.raises(ValueError, match="max_d"):
        tb.sysadmin_scaling_row(4, adaptive_trace=adaptive, base_trace=base, fixed_rd=fixed, adaptive_rd=None, max_d=0)


def test_rd_frontier_rows():
    _, _, fixed, _ = sysadmin_inputs()
    fr = tb.rd_frontier_rows(4, fixed, 4.0, selected_fixed_beta=3.0)
    assert len(fr) == 5 and fr["selected"].sum() == 1 and fr.loc[fr.selected, "beta"].item() == 3.0
    assert fr.loc[0, "total_rate"] == pytest.approx(1 / 80)
    assert fr["effective_size"].tolist() == pytest.approx((fr["total_rate"] * 80).tolist())
    assert fr["normalised_distortion"].tolist() == pytest.approx((fr["distortion"] / 4.0).tolist())
    assert not tb.rd_frontier_rows(4, fixed, 4.0)["selected"].any()


# ---- Markdown


def test_to_markdown_exact():
    df = pd.DataFrame(
        {"domain": ["four_rooms", "a|b"], "n": [1664, 12], "rate": [0.95192, np.nan], "ok": [True, False]}
    )
    md = tb.to_markdown(df)
    expect = (
        "| domain     | n    | rate  | ok    |\n"
        "| ---------- | ---: | ----: | ----- |\n"
        "| four_rooms | 1664 | 0.952 | true  |\n"
        "| a\\|b       |   12 |   n/a | false |\n"
    )
    assert md == expect
    md = tb.to_markdown(df, formats={"rate": "{:.1%}"}, na="-")
    assert "95.2%" in md and "|     - |" in md


def test_table2_markdown_and_comparison():
    summ = pd.DataFrame(
        {
            "rank": [1, 2],
            "state_factor": ["Triplet hist.", "Pair hist."],
            "state_id": ["triplet_hist", "pair_hist"],
            "state_group": ["t", "p"],
            "state_bits": [1.2, 1.1],
            "state_relevance": [0.44, 0.45],
            "action_factor": ["Target 5-bit", np.nan],
            "action_id": ["target_5bit", np.nan],
            "action_group": ["tp", np.nan],
            "action_bits": [0.43, np.nan],
            "action_relevance": [0.156, np.nan],
        }
    )
    md = tb.table2_markdown(summ)
    lines = md.splitlines()
    assert lines[0].startswith("| Factor") and lines[0].count("Relevance") == 2
    assert "| Triplet hist. | State " in lines[2] and "Target 5-bit" in lines[2]
    cmp = tb.compare_table2_with_paper(summ)
    assert len(cmp) == 8
    row = cmp[(cmp.side == "state") & (cmp["rank"] == 1)].iloc[0]
    assert row["same_factor"] and row["bits_diff"] == pytest.approx(1.2 - 1.196)
    assert not cmp[(cmp.side == "action") & (cmp["rank"] == 2)].iloc[0]["same_factor"]
