"""results/comparison.{md,csv}: the measured attribution of each paper-vs-exact difference to a
single-choice ablation (rdabs.comparison), on tiny synthetic tables; the ablation variants of
config.yaml; the fallback without ablations; the stage runner."""

from pathlib import Path

import pandas as pd
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from rdabs.comparison import (
    ablation_table,
    attribute,
    cause_text,
    classify_ablation,
    compare,
    comparison_report,
    uncovered_choices,
)
from rdabs.config import load_schema, resolve_variant, validate_config

ROOT = Path(__file__).resolve().parents[1]
ABLATIONS = ["ablate_ground_cost", "ablate_convergence", "ablate_four_rooms_w", "ablate_selection", "ablate_warm"]
T1_Q = (
    "state_bisimulation_rate",
    "homomorphism_rate",
    "adaptive_rate",
    "adaptive_state_rate",
    "adaptive_action_rate",
    "adaptive_beta",
    "adaptive_sweep",
)


@pytest.fixture(scope="module")
def cfg():
    return yaml.safe_load(open(ROOT / "config.yaml"))


@pytest.fixture(scope="module")
def resolved(cfg):
    return {v: resolve_variant(cfg, v) for v in cfg["variant_overrides"]}


# ---------------------------------------------------------------------------------------------
# attribute(): one number


def test_number_moved_by_one_ablation_only_is_attributed_to_it():
    r = attribute(0.318, 0.132, {"a": 0.318, "b": 0.133, "c": 0.318})
    assert r["kind"] == "single" and r["cause"] == "b" and r["also"] == []
    assert r["shares"]["b"] == pytest.approx((0.133 - 0.318) / (0.132 - 0.318))
    assert r["shares"]["a"] == 0.0
    assert "[b]: 99% of the difference alone" in cause_text(r, {"b": "metric ground cost"})


def test_the_switch_moving_most_toward_exact_wins_and_overshoot_counts_as_distance():
    # a overshoots to 1.3 x the difference (distance 0.3), b reaches 0.9 of it (distance 0.1)
    r = attribute(0.0, 1.0, {"a": 1.3, "b": 0.9})
    assert r["kind"] == "single" and r["cause"] == "b" and r["also"] == []
    r = attribute(0.0, 1.0, {"a": 1.2, "b": 0.9})
    assert r["cause"] == "b" and r["also"] == ["a"]


def test_interaction_when_no_single_switch_accounts():
    r = attribute(1.0, 2.0, {"a": 1.5, "b": 1.5})
    assert r["kind"] == "interaction" and r["cause"] is None
    txt = cause_text(r, {"a": "ground cost", "b": "convergence"})
    assert txt.startswith("interaction") and "ground cost 50%" in txt and "sum 100%" in txt
    # neither switch moves it at all: a genuine interaction (sum 0%)
    r = attribute(1.0, 2.0, {"a": 1.0, "b": 1.0})
    assert r["kind"] == "interaction" and "sum 0%" in cause_text(r, {})


def test_none_when_paper_equals_exact_within_rounding():
    assert attribute(0.9519, 0.9522, {"a": 0.5})["kind"] == "none"
    assert attribute(7, 7, {"a": 12})["kind"] == "none"
    assert attribute(0.95, 0.952, {"a": 0.952})["kind"] == "single"  # 2e-3 is beyond rounding
    assert cause_text(attribute(1.0, 1.0, {}), {}).startswith("none")


def test_categorical_numbers_compare_by_equality():
    r = attribute("Target index", "Isolated target", {"a": "Target index", "b": "Isolated target"})
    assert r["kind"] == "single" and r["cause"] == "b"
    assert attribute("Target index", "Target up/down", {"a": "Isolated target"})["kind"] == "interaction"
    assert attribute("Pair hist.", "Pair hist.", {"a": "x"})["kind"] == "none"


def test_missing_values_are_not_attributed():
    assert attribute(float("nan"), 1.0, {"a": 1.0})["kind"] == "n/a"
    assert attribute(0.0, 1.0, {"a": float("nan")})["kind"] == "n/a"
    with pytest.raises(ValueError, match="atol"):
        attribute(0.0, 1.0, {}, atol=-1)


@settings(max_examples=200, deadline=None)
@given(
    p=st.floats(-10, 10),
    d=st.floats(0.01, 10),
    sign=st.sampled_from([-1, 1]),
    noise=st.lists(st.floats(-0.2, 0.2), min_size=0, max_size=3),
)
def test_property_a_switch_reproducing_exact_is_named_and_no_op_switches_never_are(p, d, sign, noise):
    e = p + sign * d
    abl = {"hit": e}
    abl.update({f"noop{i}": p + x * 1e-9 for i, x in enumerate(noise)})
    r = attribute(p, e, abl)
    assert r["kind"] == "single" and r["cause"] == "hit" and not r["also"]
    assert r["shares"]["hit"] == pytest.approx(1.0)


# ---------------------------------------------------------------------------------------------
# the ablation variants of config.yaml


def test_ablation_variants_validate_and_are_not_in_the_default_run(cfg):
    assert cfg["variants"] == ["paper", "exact"]
    c = dict(cfg, variants=["paper", "exact", *ABLATIONS])
    validate_config(c, load_schema(ROOT / "workflow" / "schemas" / "config.schema.yaml"))


def test_each_ablation_switches_one_group_of_choices_to_its_exact_value(resolved):
    kinds = ["four_rooms", "taxi", "doorkey", "sysadmin"]
    info = {n: classify_ablation(resolved, n, kinds) for n in ABLATIONS}
    assert {n: i["role"] for n, i in info.items()} == {
        "ablate_ground_cost": "candidate",
        "ablate_convergence": "candidate",
        "ablate_four_rooms_w": "candidate",
        "ablate_selection": "candidate",
        "ablate_warm": "sensitivity",
    }
    keys = {n: {(k, key) for k, key, _, _ in i["switched"]} for n, i in info.items()}
    assert keys["ablate_ground_cost"] == {(k, "metric.ground_cost") for k in kinds}
    assert keys["ablate_four_rooms_w"] == {("four_rooms", "metric.wasserstein")}
    assert keys["ablate_selection"] == {(None, "selection.sysadmin_star")}
    assert keys["ablate_warm"] == {(None, "rd.warm_start")}
    conv = keys["ablate_convergence"]
    assert {key for _, key in conv} == {"metric.tol", "metric.max_iter", "metric.certify"}
    assert ("sysadmin", "metric.max_iter") in conv and ("four_rooms", "metric.certify") not in conv
    # SysAdmin keeps the 40-iterate cap and Four Rooms the published W everywhere but in their ablation
    for n in ABLATIONS:
        sa, fr = resolved[n]["domains"]["sysadmin"]["metric"], resolved[n]["domains"]["four_rooms"]["metric"]
        assert (sa["max_iter"] == 40) == (n != "ablate_convergence")
        assert (fr["wasserstein"] == "four_rooms_published") == (n != "ablate_four_rooms_w")
        assert fr["iteration"] == "joint"
    # the ablations cover every paper-vs-exact choice but the Four Rooms joint -> rho stop test
    unc = uncovered_choices(resolved, ["paper", "exact", *ABLATIONS], kinds)
    assert unc == ["metric convergence (four_rooms: iteration joint -> rho)"]
    t = ablation_table(resolved, ["paper", "exact", *ABLATIONS], kinds)
    assert list(t["variant"]) == ABLATIONS
    assert (
        t.set_index("variant").loc["ablate_four_rooms_w", "switches"]
        == "four_rooms: wasserstein four_rooms_published -> four_rooms_exact"
    )


# ---------------------------------------------------------------------------------------------
# compare() on tiny synthetic tables


def _tables(t1, scaling=None, cert=None):
    """Synthetic per-variant tables: ``t1`` {domain: {quantity: value}} (unset quantities 0.5)."""
    out = {"table1": pd.DataFrame([{"domain": d, **{q: 0.5 for q in T1_Q}, **v} for d, v in t1.items()])}
    if scaling is not None:
        out["scaling"] = pd.DataFrame([{"N": 2, "max_d": 6.885, **scaling}])
        out["table2"] = pd.DataFrame(
            [
                {
                    "rank": 1,
                    "state_factor": "Pair hist.",
                    "state_bits": 1.1,
                    "state_relevance": 0.4,
                    "action_factor": "Target index",
                    "action_bits": 0.3,
                    "action_relevance": 0.1,
                }
            ]
        )
    doms = list(t1) + (["sysadmin_n2"] if scaling is not None else [])
    cert = cert or {}
    out["certificates"] = pd.DataFrame(
        [
            {
                "domain": d,
                "kind": "all_abstract",
                "max_ratio": cert.get(d, 0.1),
                "violations": 0,
                "hypothesis_share": 1.0,
            }
            for d in doms
        ]
    )
    return out


def _row(df, item, q):
    m = df[(df["item"] == item) & (df["quantity"] == q)]
    assert len(m) == 1, (item, q)
    return m.iloc[0]


def test_compare_attributes_single_interaction_and_none(resolved):
    tables = {
        # adaptive_rate: moved by ground cost only; adaptive_beta: half by ground cost, half by convergence
        # (interaction); homomorphism_rate: paper = exact; adaptive_sweep: warm (sensitivity) reaches
        # exact but is never a cause; four_rooms W reaches exact on taxi, a domain it does not touch
        "paper": _tables(
            {"taxi": {"adaptive_rate": 0.159, "adaptive_beta": 0.08, "adaptive_sweep": 19}}, scaling={"max_d": 6.885}
        ),
        "exact": _tables(
            {"taxi": {"adaptive_rate": 0.118, "adaptive_beta": 0.10, "adaptive_sweep": 12}}, scaling={"max_d": 5.717}
        ),
        "ablate_ground_cost": _tables(
            {"taxi": {"adaptive_rate": 0.118, "adaptive_beta": 0.09, "adaptive_sweep": 19}}, scaling={"max_d": 6.6}
        ),
        "ablate_convergence": _tables(
            {"taxi": {"adaptive_rate": 0.159, "adaptive_beta": 0.09, "adaptive_sweep": 19}}, scaling={"max_d": 5.8}
        ),
        "ablate_four_rooms_w": _tables(
            {"taxi": {"adaptive_rate": 0.159, "adaptive_beta": 0.10, "adaptive_sweep": 19}}, scaling={"max_d": 6.885}
        ),
        "ablate_warm": _tables(
            {"taxi": {"adaptive_rate": 0.159, "adaptive_beta": 0.08, "adaptive_sweep": 12}}, scaling={"max_d": 6.885}
        ),
    }
    variants = ["paper", "exact", "ablate_ground_cost", "ablate_convergence", "ablate_four_rooms_w", "ablate_warm"]
    df = compare(tables, resolved, variants)
    for c in ("published", "paper_variant", "exact_variant", "difference", *variants[2:], "cause", "choices"):
        assert c in df.columns
    r = _row(df, "taxi", "adaptive_rate")
    assert r["cause_variant"] == "ablate_ground_cost" and r["ablate_ground_cost"] == 0.118
    assert r["cause"].startswith("metric ground cost [ablate_ground_cost]: 100%")
    assert r["difference"] == pytest.approx(0.118 - 0.159)
    r = _row(df, "taxi", "adaptive_beta")
    assert r["cause_variant"] == "interaction", r["cause"]
    assert "metric ground cost 50%" in r["cause"] and "metric convergence 50%" in r["cause"]
    assert "Four Rooms" not in r["cause"]  # the Four Rooms W ablation does not enter a Taxi number
    assert _row(df, "taxi", "homomorphism_rate")["cause_variant"] == "none"
    r = _row(df, "taxi", "adaptive_sweep")
    assert r["cause_variant"] == "interaction" and "warm" not in r["cause"] and r["ablate_warm"] == 12
    r = _row(df, "N=2", "max_d")
    assert r["cause_variant"] == "ablate_convergence"
    assert r["cause"].startswith("the SysAdmin 40-iterate truncation [ablate_convergence]")
    assert _row(df, "state #1", "factor")["cause_variant"] == "none"
    assert set(df["section"]) == {"Table 1", "SysAdmin scaling", "Table 2", "Theorem 1 certificate"}

    _, md = comparison_report(tables, resolved, variants)
    assert "## How the causes are measured" in md and "## Causes at a glance" in md
    assert "## Theorem 1 certificate" in md and "Not attributed" not in md
    assert "| ablate_warm " in md and "sensitivity" in md
    # the choice no candidate in this run covers is named (Four Rooms is not in these tables)
    assert "SysAdmin selection rule (selection.sysadmin_star nearest_fixed -> in_use)" in md
    assert "joint -> rho" not in md


def test_fallback_without_ablations_lists_the_choices_and_says_not_attributed(resolved):
    tables = {
        "paper": _tables({"taxi": {"adaptive_rate": 0.159}}),
        "exact": _tables({"taxi": {"adaptive_rate": 0.118}}),
    }
    df, md = comparison_report(tables, resolved, ["paper", "exact"], defined_ablations=ABLATIONS)
    assert (df["cause"] == "not attributed").all()
    r = _row(df, "taxi", "adaptive_rate")
    assert "metric ground cost (same_action -> hausdorff)" in r["choices"]
    assert "not attributed" in md.lower()
    assert f"--config variants=[paper,exact,{','.join(ABLATIONS)}]" in md
    header = md.split("## Table 1")[1].strip().splitlines()[0]
    assert "| choices" in header and "cause" not in header
    assert "## How the causes are measured" not in md and "## Theorem 1 certificate" in md
    # only a sensitivity ablation in the run: still not attributed, its values are shown
    tables["ablate_warm"] = tables["paper"]
    df, md = comparison_report(tables, resolved, ["paper", "exact", "ablate_warm"])
    assert (df["cause"] == "not attributed").all() and "ablate_warm" in df.columns
    assert "Not attributed" in md and "none switches a paper-vs-exact choice" in md


def test_compare_rejects_bad_variant_lists(resolved):
    t = {"paper": _tables({"taxi": {}}), "exact": _tables({"taxi": {}})}
    with pytest.raises(ValueError, match="must start with"):
        compare(t, resolved, ["exact", "paper"])
    with pytest.raises(ValueError, match="ablate_warm"):
        compare(t, resolved, ["paper", "exact", "ablate_warm"])


# ---------------------------------------------------------------------------------------------
# the stage runner


def test_stage_reads_variant_names_with_underscores(tmp_path, resolved):
    from rdabs.stages.comparison import run, split_key

    assert split_key("table1_ablate_four_rooms_w") == ("table1", "ablate_four_rooms_w")
    with pytest.raises(ValueError, match="table_paper"):
        split_key("table_paper")
    variants = ["paper", "exact", "ablate_ground_cost"]
    vals = {"paper": 0.159, "exact": 0.118, "ablate_ground_cost": 0.118}
    inputs = {}
    for v in variants:
        for name, df in _tables({"taxi": {"adaptive_rate": vals[v]}}).items():
            key = {"table1": "table1", "certificates": "certificates"}[name]
            path = tmp_path / f"{key}_{v}.csv"
            df.to_csv(path, index=False)
            inputs[f"{key}_{v}"] = str(path)
    outputs = {"md": str(tmp_path / "comparison.md"), "csv": str(tmp_path / "comparison.csv")}
    lines = []
    run(
        inputs,
        outputs,
        {"variants": variants, "resolved": {v: resolved[v] for v in variants}},
        variant=None,
        domain="",
        log=lines.append,
        results_root=str(tmp_path),
    )
    df = pd.read_csv(outputs["csv"])
    assert _row(df, "taxi", "adaptive_rate")["cause_variant"] == "ablate_ground_cost"
    assert "ablate_ground_cost" in Path(outputs["md"]).read_text()
    assert lines and "attributed to a single switch" in lines[-1]


def test_star_numbers_follow_each_variants_selection_rule(resolved):
    sc = {"total_rate": 0.23, "in_use_total_rate": 0.21}
    tables = {
        "paper": _tables({"taxi": {}}, scaling=sc),
        "exact": _tables({"taxi": {}}, scaling={"total_rate": 0.15, "in_use_total_rate": 0.14}),
        "ablate_selection": _tables({"taxi": {}}, scaling=sc),
    }
    df = compare(tables, resolved, ["paper", "exact", "ablate_selection"])
    r = _row(df, "N=2", "star_total_rate")
    assert (r["paper_variant"], r["exact_variant"], r["ablate_selection"]) == (0.23, 0.14, 0.21)
    assert r["cause_variant"] == "interaction" and "SysAdmin selection rule 22%" in r["cause"]
    # the plain columns do not depend on the star rule: the selection ablation moves nothing there
    r = _row(df, "N=2", "total_rate")
    assert r["ablate_selection"] == 0.23 and "SysAdmin selection" not in r["choices"]
    assert "SysAdmin selection" in _row(df, "N=2", "star_total_rate")["choices"]


def test_an_ablation_missing_a_table_gives_nan_values_not_a_missing_section(resolved):
    tables = {
        "paper": _tables({"taxi": {"adaptive_rate": 0.159}}, scaling={}),
        "exact": _tables({"taxi": {"adaptive_rate": 0.118}}, scaling={"max_d": 5.7}),
        "ablate_ground_cost": _tables({"taxi": {"adaptive_rate": 0.118}}),
    }  # no SysAdmin tables
    df = compare(tables, resolved, ["paper", "exact", "ablate_ground_cost"])
    r = _row(df, "N=2", "max_d")
    assert pd.isna(r["ablate_ground_cost"]) and r["cause_variant"] == "n/a"
    assert _row(df, "taxi", "adaptive_rate")["cause_variant"] == "ablate_ground_cost"
