"""Model files through every stage (snakemake): a Storm DRN Markov chain (Knuth's die, exported by
stormpy, its coin-flip structure read as a cost) and a PRISM explicit MDP with a label reward and an
absorbing target (Knuth's die with coin selection, written by rdabs.formats: a cost of one per step
until 'done'), whose planning traces an independent evaluation reproduces; and a malformed DRN file
stopped before any job with its line named (docs/usage.md#model-files, docs/method.md#model-files)."""

import copy
import shutil
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

from rdabs.store import load_mdp, read_metric

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests"))

from independent_evaluation import check_traces, plan_paths  # noqa: E402

pytestmark = pytest.mark.workflow

METRIC = {"ground_cost": "hausdorff", "wasserstein": "auto", "iteration": "rho", "tol": 1.0e-9}
BLOCK = {
    "metric": {**METRIC, "max_iter": 100000, "certify": False},
    "rd": {"fixed_betas": "auto", "adaptive_betas": "auto", "max_outer": 30, "max_inner": 20},
    "plan": {"budget": 20},
}
ENTRIES = {
    "die_drn": {
        "source": "drn",
        "title": "Die (DRN)",
        "mdp": {"path": "models/die.drn", "reward": "coin_flips", "sense": "cost"},
    },
    "die_sel_explicit": {
        "source": "explicit",
        "title": "Die selection (explicit)",
        "mdp": {
            "tra": "models/die_sel.tra",
            "lab": "models/die_sel.lab",
            "sta": "models/die_sel.sta",
            "reward": {"label": "done", "value": 0, "outside": -1},
            "absorbing": "done",
        },
    },
}


def _storm_drn(path: str, out: Path) -> None:
    import stormpy
    import stormpy.io

    from rdabs.domains import from_prism

    prog = stormpy.parse_prism_program(str(from_prism.resolve_path(path)))
    o = stormpy.BuilderOptions()
    for opt in ("choice_labels", "all_reward_models", "all_labels", "state_valuations"):
        getattr(o, f"set_build_{opt}")(True)
    stormpy.io.export_to_drn(stormpy.build_model[stormpy.Rational](prog, options=o), str(out))


def _workdir(tmp_path_factory, name, entries):
    w = tmp_path_factory.mktemp(name)
    shutil.copy(ROOT / "config.yaml", w / "config.yaml")
    shutil.copy(ROOT / "config.quick.yaml", w / "config.quick.yaml")
    (w / "models").mkdir()
    doms = {n: {**copy.deepcopy(BLOCK), **e} for n, e in entries.items()}
    over = {
        "variants": ["exact"],
        "domains": list(entries),
        "defaults": {"domains": doms, "rd": {"auto_ladder": {"fixed_points": 3, "adaptive_points": 5}}},
    }
    (w / "files.yaml").write_text(yaml.safe_dump(over, sort_keys=False))
    return w, [str(w / n) for n in ("config.yaml", "config.quick.yaml", "files.yaml")]


@pytest.fixture(scope="module")
def model_files_run(tmp_path_factory):
    from conftest import run_snakemake

    from rdabs.formats import read_drn, write_explicit

    w, files = _workdir(tmp_path_factory, "model_files", ENTRIES)
    _storm_drn("stormpy-examples:dtmc/die.pm", w / "models/die.drn")
    _storm_drn("stormpy-examples:die_selection.nm", w / "models/sel.drn")
    write_explicit(read_drn(w / "models/sel.drn"), w / "models/die_sel")
    run_snakemake(w, "--configfile", *files)
    return w


def _owner(w, domain, name):
    return (w / "results/exact" / domain / name).resolve()


def test_a_drn_markov_chain_runs_through_every_stage(model_files_run):
    w = model_files_run
    dom = w / "results/exact/die_drn"
    mdp = load_mdp(_owner(w, "die_drn", "mdp.h5"))
    assert mdp.is_chain and mdp.n_states == mdp.n_choices == 13 and mdp.action_names == ("[]",)
    assert mdp.meta["source"] == "drn" and mdp.meta["model_type"] == "dtmc"
    assert mdp.state_labels[0] == "s=0,d=0"  # stormpy's valuation comments
    for name in ("metric", "ladder", "baselines", "plan/base", "plan/adaptive"):
        assert (dom / f"{name}.h5").exists(), name
    d = read_metric(_owner(w, "die_drn", "metric.h5"))["d"]  # in original pairs
    assert d.shape == (13, 13) and d.max() > 0
    row = pd.read_csv(dom / "report/row.csv").iloc[0]
    assert row["n_pairs"] == 13 and row["n_actions"] == 1
    logs = "".join(p.read_text() for p in w.glob("logs/*/die_drn/mdp*.log"))
    assert "|S| = 13, 13 choices, 20 transitions" in logs  # the guard saw the header counts before reading


def test_an_explicit_mdp_with_a_label_reward_runs_and_its_traces_are_reproduced(model_files_run):
    w = model_files_run
    m = load_mdp(_owner(w, "die_sel_explicit", "mdp.h5"))
    assert m.meta["source"] == "explicit" and m.meta["model_type"] == "mdp"
    from rdabs.formats import read_drn

    lm = read_drn(w / "models/sel.drn")  # the same model as read by the DRN reader
    done = lm.labels["done"] | lm.labels["deadlock"]
    sizes = np.diff(m.row_groups)
    assert np.array_equal(sizes, np.where(done, 1, np.diff(lm.row_groups)))
    assert set(m.R[np.repeat(done, sizes)]) == {0.0} and set(m.R[np.repeat(~done, sizes)]) == {-1.0}
    assert m.state_labels == lm.state_names
    dom = w / "results/exact/die_sel_explicit"
    for f in ("row.csv", "row.md", "frontier.csv", "traces.pdf"):
        assert (dom / "report" / f).stat().st_size > 0, f
    rows = sum(check_traces(plan_paths(w / "results", "exact", d), w / "results") for d in ENTRIES)
    assert rows > 40


def test_a_malformed_file_is_stopped_before_any_job_with_its_line(tmp_path_factory):
    from conftest import run_snakemake

    entries = {"bad": ENTRIES["die_drn"]}
    w, files = _workdir(tmp_path_factory, "bad_model_file", entries)
    _storm_drn("stormpy-examples:dtmc/die.pm", w / "models/die.drn")
    lines = (w / "models/die.drn").read_text().splitlines()
    k = next(i for i, line in enumerate(lines) if " : " in line)
    lines[k] = lines[k].split(":")[0] + ": 1/0"
    (w / "models/die.drn").write_text("\n".join(lines) + "\n")
    proc = run_snakemake(w, "--configfile", *files, check=False)
    out = proc.stdout + proc.stderr
    assert proc.returncode != 0
    assert "a source file is not a valid MDP (nothing was run" in out
    assert (
        f"domain 'bad' (config key defaults.domains.bad.mdp): domain 'bad': file 'models/die.drn', line {k + 1}: "
        in out
    )
    assert "divides by zero" in out
    assert not (w / "results").exists() or not any((w / "results").rglob("*.h5"))
