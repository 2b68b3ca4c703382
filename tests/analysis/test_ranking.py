"""Ties in tables and figures (docs/method.md#table-ties): every ranking, sort and threshold decides
numbers tied within RANK_RTOL by its stated rule, so perturbing the numbers by 1e-13 relative (the
rounding of another summation order) changes no decision and no printed digit."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rdabs.analysis import comparison, factor_probes, selection
from rdabs.analysis.ranking import RANK_RTOL, below, order_asc, order_desc, reaches, stable_round, tied
from rdabs.figures.figure2 import sysadmin_frontier_xy
from rdabs.outputs import format_number
from rdabs.stages.tables import certificate_rows

EPS = 1e-13


def _perturb(x, rng, eps=EPS):
    x = np.asarray(x, dtype=np.float64)
    return x * (1.0 + eps * rng.uniform(-1.0, 1.0, size=x.shape))


def test_the_tie_helpers():
    assert tied(1.0, 1.0 + 5e-10) and not tied(1.0, 1.0 + 2e-9)
    assert tied(1e-12, 2e-12)  # relative to max(1, |a|, |b|): tiny numbers are tied with each other
    assert not tied(float("nan"), 1.0) and tied(float("inf"), float("inf"))
    assert reaches(0.99 - 1e-13, 0.99) and not reaches(0.98, 0.99)
    assert not below(1.0 - 1e-13, 1.0) and below(0.9, 1.0)
    assert order_desc([1.0, 3.0, 3.0 + 1e-13, 2.0]) == [1, 2, 3, 0]  # tied 3s: the lower index first
    assert order_desc([3.0 + 1e-13, 3.0]) == [0, 1] and order_desc([3.0, 3.0 + 1e-13]) == [0, 1]
    assert order_desc([float("nan"), 1.0]) == [1, 0]
    assert order_asc([2.0, 1.0, 1.0 - 1e-13]) == [1, 2, 0]


@settings(max_examples=200, deadline=None, derandomize=True)
@given(st.lists(st.integers(0, 20), min_size=1, max_size=30), st.integers(0, 2**32 - 1))
def test_order_is_unchanged_by_a_perturbation_of_1e_13(levels, seed):
    """Values on a grid of spacing 0.05 (many exact ties) perturbed by 1e-13 relative, in two ways."""
    rng = np.random.default_rng(seed)
    vals = np.array(levels, dtype=float) * 0.05
    a, b = _perturb(vals, rng), _perturb(vals, rng)
    assert order_desc(a) == order_desc(b) == order_desc(vals)
    # and the order is the stated rule: decreasing value, ties by index
    expected = sorted(range(len(vals)), key=lambda i: (-levels[i], i))
    assert order_desc(vals) == expected


def test_a_midpoint_prints_the_same_on_every_machine():
    """1/16 printed with three decimals: the exact midpoint 0.0625 and its neighbours within rounding."""
    for v in (0.0625, 0.0625 * (1 + 1e-15), 0.0625 * (1 - 1e-15), np.nextafter(0.0625, 1), np.nextafter(0.0625, 0)):
        assert format_number(v, 3) == format_number(0.0625, 3) == "0.062"
    assert stable_round(0.1234567890123456, 3) == 0.123456789012
    assert format_number(0.0626, 3) == "0.063" and format_number(float("nan")) == "n/a"


# ------------------------------------------------------------------------------------------------
# Table 2


def _per_N(seed=0):
    """Real probes of random decoder-projected joints for N = 2, 3, 4 (failed and alive counts are
    bijections of each other, so their bits are equal in exact arithmetic)."""
    rng = np.random.default_rng(seed)
    out = []
    for N in (2, 3, 4):
        S, A = 2**N, N + 1
        p = rng.random((S * A, S, A)) ** 4
        p /= p.sum()
        out.append(factor_probes.probe_abstraction(p, N))
    return pd.concat(out, ignore_index=True)


def test_bijective_factors_tie_and_go_in_catalogue_order():
    per_N = _per_N()
    ft = factor_probes.factor_table(per_N)
    bits = dict(zip(ft["factor"], ft["bits"]))
    assert tied(bits["failed_count"], bits["alive_count"])
    names = list(ft["factor"])
    assert names.index("failed_count") < names.index("alive_count")  # catalogue order
    # the last bit in either direction: still Failed count first, in the table and as its group's representative
    for sign in (+1, -1):
        moved = per_N.copy()
        moved.loc[moved["factor"] == "alive_count", "bits"] *= 1 + sign * 4e-13
        ft2 = factor_probes.factor_table(moved)
        names = list(ft2["factor"])
        assert names.index("failed_count") < names.index("alive_count")
        summary = factor_probes.table2_summary(ft2)
        reps = set(summary["state_id"])
        assert "alive_count" not in reps


@pytest.mark.parametrize("seed", range(5))
def test_table2_is_unchanged_by_a_perturbation_of_its_inputs(seed):
    per_N = _per_N()
    ref = factor_probes.table2_summary(factor_probes.factor_table(per_N))
    rng = np.random.default_rng(seed)
    moved = per_N.copy()
    moved["bits"] = _perturb(moved["bits"], rng)
    moved["relevance"] = _perturb(moved["relevance"], rng)
    got = factor_probes.table2_summary(factor_probes.factor_table(moved))
    for side in ("state", "action"):
        assert list(got[f"{side}_id"]) == list(ref[f"{side}_id"])
    assert factor_probes.table2_markdown(got) == factor_probes.table2_markdown(ref)


# ------------------------------------------------------------------------------------------------
# the other rankings and thresholds


def test_the_near_optimal_threshold_counts_a_tie_as_reaching():
    """The first checkpoint whose return reaches 0.99 of the reference: a return equal to it up to
    rounding reaches it, whichever way the rounding went."""
    trace = pd.DataFrame(
        {
            "sweep": [0, 1, 2, 3],
            "beta": [0.0] * 4,
            "rung": [0] * 4,
            "cost": [0, 5, 10, 15],
            "policy_return": [0.5, 0.98, 0.99, 1.0],
        }
    )
    for factor in (1 - EPS, 1.0, 1 + EPS):
        t = trace.copy()
        t.loc[2, "policy_return"] = 0.99 * factor
        pick = selection.near_optimal_checkpoint(t, 1.0, 0.99)
        assert int(pick["sweep"]) == 2
    t = trace.copy()
    t.loc[2, "policy_return"] = 0.99 * (1 - 1e-6)  # really below: the next one
    assert int(selection.near_optimal_checkpoint(t, 1.0, 0.99)["sweep"]) == 3


def test_the_informative_share_counts_a_bound_at_the_cap_as_not_informative():
    class Art:
        def __init__(self, bound, cap):
            n = len(bound)
            self.attrs = {"domain": "d", "kind": "fixed"}
            self.params = {"beta": 1.0}
            ones = np.ones(n)
            self.trace = {
                "bound": np.asarray(bound, float),
                "true_error": 0.5 * np.asarray(bound, float),
                "trivial_cap": np.asarray(cap, float),
                "bound_informative": (np.asarray(bound) < np.asarray(cap)).astype(float),
                "hypothesis_holds": ones,
                "lipschitz_holds": ones,
                "pair_hypothesis_holds": ones,
                "pair_bound_informative": ones,
                "pair_bound": np.asarray(bound, float),
                "pair_trivial_cap": np.asarray(cap, float) * 2,
                "q_error": 0.5 * np.asarray(bound, float),
                "learning_term": ones,
                "abstraction_term": ones,
                "pair_abstraction_term": ones,
            }

        def group(self, name):
            return self.trace

    shares = set()
    for factor in (1 - EPS, 1.0, 1 + EPS):
        rows = certificate_rows([Art([1.0 * factor, 0.5, 3.0], [1.0, 1.0, 1.0])])
        shares.add(float(rows.iloc[0]["informative_share"]))
    assert shares == {1 / 3}  # the tied checkpoint is not informative, whichever way it rounded
    # the certificate summary job hands the artifacts over one at a time (a generator): the same rows
    arts = [Art([1.0, 0.5, 3.0], [1.0, 1.0, 1.0]), Art([2.0, 0.25], [1.0, 3.0])]
    arts[1].attrs = {"domain": "d", "kind": "adaptive"}
    pd.testing.assert_frame_equal(certificate_rows(a for a in arts), certificate_rows(arts))
    assert certificate_rows(iter(arts)).shape[0] == 3  # two traces and the domain's aggregate row


def test_tied_gains_name_the_first_ablation_in_order():
    """Two ablations that reproduce the difference equally well (up to rounding): the first in the
    ablations' order is the cause, whichever of the two rounded up."""
    for factor in (1 - EPS, 1.0, 1 + EPS):
        res = comparison.attribute(0.4, 0.8, {"ablate_a": 0.79, "ablate_b": 0.79 * factor})
        assert res["kind"] == "single" and res["cause"] == "ablate_a" and res["also"] == ["ablate_b"]
    # a difference of exactly atol (in decimal) is 'none' on every machine
    for factor in (1 - EPS, 1.0, 1 + EPS):
        assert comparison.attribute(0.4185, 0.418 + (0.4185 - 0.418) * factor, {})["kind"] == "none"


def test_figure2_points_tied_in_size_are_joined_in_beta_order():
    rows = [(1, 0.3, 2.0), (2, 0.2, 1.0), (3, 0.1, 1.0)]  # beta, distortion, projected bits
    frontier = pd.DataFrame(
        [{"N": 2, "beta": b, "distortion": d, "projected_bits": pb, "n_pairs": 12, "max_d": 1.0} for b, d, pb in rows]
    )
    orders = set()
    for f in (1 - EPS, 1.0, 1 + EPS):
        fr = frontier.copy()
        fr.loc[2, "projected_bits"] *= f
        beta, _, _ = sysadmin_frontier_xy(fr, 2)
        orders.add(tuple(beta))
    assert orders == {(2.0, 3.0, 1.0)}


def test_rank_rtol_is_far_above_summation_rounding_and_below_the_printed_digits():
    assert 1e-13 < RANK_RTOL < 5e-4
