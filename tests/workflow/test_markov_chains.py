"""A Markov chain through every stage (snakemake): the PRISM DTMC of Knuth's die (one choice per
state), with `auto` ladders; an MDP whose states enable different label sets (Knuth's die with coin
selection), whose planning traces an independent evaluation reproduces; and a degenerate
abstraction problem (slipgrid's step-count cost, no absorbing target: constant rewards, a zero
metric) that runs too but is named in its logs and report (docs/method.md#outside-models,
docs/method.md#degenerate)."""

import copy
import shutil
import sys
from pathlib import Path

import pandas as pd
import pytest
import yaml

from rdabs.analysis.degenerate import DEGENERATE
from rdabs.store import load_mdp, read_artifact, read_metric

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests"))

from independent_evaluation import check_traces, plan_paths  # noqa: E402

pytestmark = pytest.mark.workflow

METRIC = {"ground_cost": "hausdorff", "wasserstein": "auto", "iteration": "rho", "tol": 1.0e-9}
BLOCK = {
    "source": "prism",
    "metric": {**METRIC, "max_iter": 100000, "certify": False},
    "rd": {"fixed_betas": "auto", "adaptive_betas": "auto", "max_outer": 30, "max_inner": 20},
    "plan": {"budget": 20},
}
ENTRIES = {
    "die_chain": {"mdp": {"path": "stormpy-examples:dtmc/die.pm", "sense": "cost"}, "title": "Die (DTMC)"},
    "slip": {"mdp": {"path": "stormpy-examples:slipgrid.nm", "sense": "cost"}, "title": "Slipgrid"},
    "die_sel": {"mdp": {"path": "stormpy-examples:die_selection.nm", "sense": "cost"}, "title": "Die selection"},
}


@pytest.fixture(scope="module")
def chains(tmp_path_factory):
    from conftest import run_snakemake

    w = tmp_path_factory.mktemp("chains")
    shutil.copy(ROOT / "config.yaml", w / "config.yaml")
    shutil.copy(ROOT / "config.quick.yaml", w / "config.quick.yaml")
    doms = {name: {**copy.deepcopy(BLOCK), **e} for name, e in ENTRIES.items()}
    over = {
        "variants": ["exact"],
        "domains": list(ENTRIES),
        "defaults": {"domains": doms, "rd": {"auto_ladder": {"fixed_points": 3, "adaptive_points": 5}}},
    }
    (w / "chains.yaml").write_text(yaml.safe_dump(over, sort_keys=False))
    files = [str(w / n) for n in ("config.yaml", "config.quick.yaml", "chains.yaml")]
    run_snakemake(w, "--configfile", *files)
    return w


def _owner(w, domain, name):
    """The artifact's file (``exact`` may link to the ``paper`` owner of the same recipe)."""
    return (w / "results/exact" / domain / name).resolve()


def test_a_dtmc_runs_through_every_stage(chains):
    w = chains
    dom = w / "results/exact/die_chain"
    mdp = load_mdp(_owner(w, "die_chain", "mdp.h5"))
    assert mdp.is_chain and mdp.n_states == mdp.n_choices == 13 and mdp.action_names == ("[]",)
    assert mdp.meta["model_type"] == "dtmc"
    for name in ("metric", "ladder", "baselines", "plan/base", "plan/adaptive"):
        assert (dom / f"{name}.h5").exists(), name
    d = read_metric(_owner(w, "die_chain", "metric.h5"))["d"]  # in original pairs
    assert d.shape == (13, 13) and d.max() > 0
    assert any((dom / "plan/fixed").iterdir())
    fits = [p for fam in ("fixed", "adaptive") if (dom / "rd" / fam).is_dir() for p in (dom / "rd" / fam).iterdir()]
    assert fits and read_artifact(fits[0].resolve(), "rd")["encoder"].shape[0] == 13
    rep = dom / "report"
    for f in ("row.csv", "row.md", "frontier.csv", "traces.pdf"):
        assert (rep / f).stat().st_size > 0, f
    row = pd.read_csv(rep / "row.csv").iloc[0]
    assert row["n_pairs"] == 13 and row["n_actions"] == 1
    assert DEGENERATE not in (rep / "row.md").read_text()
    logs = "".join(p.read_text() for p in w.glob("logs/*/die_chain/*.log"))
    assert "stage metric finished" in logs and DEGENERATE not in logs


def test_a_degenerate_problem_is_named_in_its_logs_and_report(chains):
    w = chains
    logs = "".join(p.read_text() for p in w.glob("logs/*/slip/*.log"))
    assert f"WARNING: {DEGENERATE}: domain 'slip': the rewards are constant" in logs
    assert f"WARNING: {DEGENERATE}: domain 'slip': the state-action metric is identically zero" in logs
    md = (w / "results/exact/slip/report/row.md").read_text()
    assert md.count(f"**Warning: {DEGENERATE}.**") == 2
    assert read_artifact(_owner(w, "slip", "ladder.h5"), "ladder")["fixed_betas"].tolist() == [0.0]
    m = load_mdp(_owner(w, "slip", "mdp.h5"))
    assert m.n_choices == 48 and not m.is_full  # stormpy's choices, no filler


def test_the_traces_on_choices_match_an_independent_evaluation(chains):
    """Every recorded policy_return of the chain and of the MDP with fewer labels in some states,
    replayed from the definitions (tests/independent_evaluation.py: its own grounding, greedy rule on
    each state's own choices and linear solve)."""
    w = chains
    m = load_mdp(_owner(w, "die_sel", "mdp.h5"))
    assert (m.n_states, m.n_choices) == (13, 25) and not m.is_full
    rows = sum(check_traces(plan_paths(w / "results", "exact", d), w / "results") for d in ("die_chain", "die_sel"))
    assert rows > 40
