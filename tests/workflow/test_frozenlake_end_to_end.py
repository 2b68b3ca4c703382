"""A user domain through every stage (snakemake): Gymnasium FrozenLake 4x4 (slippery) with `auto`
ladders on the quick config. The ladders come from the domain's metric through the ladder
checkpoint (docs/method.md#auto-ladder), the fits and plans exist for exactly those betas, the
per-domain report is made from the artifacts, a second run has nothing to do, and the quick config's
own domains (explicit ladders) never go through the checkpoint."""

import copy
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

from rdabs.rd.ladder import auto_beta_max, auto_ladder
from rdabs.store import load_mdp, read_artifact, read_metric

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.workflow

ENTRY = {
    "source": "gymnasium",
    "title": "FrozenLake 4x4",
    "mdp": {"id": "FrozenLake-v1", "kwargs": {"map_name": "4x4", "is_slippery": True}},
    "metric": {
        "ground_cost": "hausdorff",
        "wasserstein": "auto",
        "iteration": "rho",
        "tol": 1.0e-9,
        "max_iter": 100000,
        "certify": False,
    },
    "rd": {"fixed_betas": "auto", "adaptive_betas": "auto", "max_outer": 30, "max_inner": 20},
    "plan": {"budget": 20},
}
POINTS = {"fixed_points": 3, "adaptive_points": 5, "distortion_fraction": 0.01}


def overlay(workdir: Path) -> list[str]:
    over = {
        "variants": ["exact"],
        "domains": ["frozenlake4"],
        "defaults": {"domains": {"frozenlake4": copy.deepcopy(ENTRY)}, "rd": {"auto_ladder": POINTS}},
    }
    (workdir / "frozen.yaml").write_text(yaml.safe_dump(over, sort_keys=False))
    return ["--configfile", *(str(workdir / n) for n in ("config.yaml", "config.quick.yaml", "frozen.yaml"))]


@pytest.fixture(scope="module")
def frozen(tmp_path_factory):
    import shutil

    from conftest import run_snakemake

    w = tmp_path_factory.mktemp("frozen")
    shutil.copy(ROOT / "config.yaml", w / "config.yaml")
    shutil.copy(ROOT / "config.quick.yaml", w / "config.quick.yaml")
    args = overlay(w)
    proc = run_snakemake(w, *args)
    return w, args, proc


def test_every_stage_runs_on_the_ladders_learnt_from_the_metric(frozen):
    w, _, _ = frozen
    dom = w / "results/exact/frozenlake4"
    # owner variant: `paper` (the first defined variant with the same recipe); `exact` links to it
    owner = next(
        p
        for p in (w / "results/paper/frozenlake4", dom)
        if (p / "metric.h5").is_file() and not (p / "metric.h5").is_symlink()
    )
    d = read_metric(owner / "metric.h5")["d"]  # in original pairs
    lad = read_artifact(owner / "ladder.h5", "ladder")
    beta_max, _ = auto_beta_max(d, POINTS["distortion_fraction"])
    assert float(lad.attrs["beta_max"]) == beta_max > 0
    fixed = [float(b) for b in lad["fixed_betas"]]
    adaptive = [float(b) for b in lad["adaptive_betas"]]
    assert fixed == auto_ladder(beta_max, 3) and adaptive == auto_ladder(beta_max, 5)
    # the fits and fixed-beta plans are those of the learnt betas, nothing else
    from rdabs.paths import format_beta

    assert sorted(p.name for p in (dom / "plan/fixed").iterdir()) == sorted(f"beta={format_beta(b)}.h5" for b in fixed)
    fitted = {
        p.name for fam in ("fixed", "adaptive") if (dom / "rd" / fam).is_dir() for p in (dom / "rd" / fam).iterdir()
    }
    assert fitted >= {f"beta={format_beta(b)}.h5" for b in fixed}
    adaptive_plan = read_artifact(dom / "plan/adaptive.h5", "plan")
    assert set(np.unique(adaptive_plan["trace/beta"])) <= set(adaptive)
    for name in ("mdp", "metric", "ladder", "baselines", "plan/base", "plan/adaptive"):
        assert (dom / f"{name}.h5").exists(), name
    mdp = load_mdp(dom / "mdp.h5")
    assert (mdp.n_states, mdp.n_actions) == (17, 4)  # 16 cells + the absorbing end state


def test_the_report_is_made_from_the_artifacts(frozen):
    w, _, _ = frozen
    rep = w / "results/exact/frozenlake4/report"
    for f in ("row.csv", "row.md", "frontier.csv", "traces.pdf", "traces.png", "grid_map.pdf", "grid_map.png"):
        assert (rep / f).stat().st_size > 0, f
    row = pd.read_csv(rep / "row.csv").iloc[0]
    base = read_artifact(w / "results/exact/frozenlake4/baselines.h5", "baselines").attrs
    assert row["n_pairs"] == 17 * 4
    assert row["state_bisimulation_rate"] == pytest.approx(float(base["state_bisimulation_rate"]), abs=5e-4)
    assert row["homomorphism_rate"] == pytest.approx(float(base["homomorphism_rate"]), abs=5e-4)
    lad = read_artifact(w / "results/exact/frozenlake4/ladder.h5", "ladder")
    frontier = pd.read_csv(rep / "frontier.csv")
    assert list(frontier["beta"]) == pytest.approx([float(b) for b in lad["fixed_betas"]])


def test_a_second_run_has_nothing_to_do(frozen):
    from conftest import run_snakemake

    w, args, _ = frozen
    out = run_snakemake(w, "-n", *args).stdout
    assert "Nothing to be done" in out, out[-3000:]


def test_explicit_ladders_never_go_through_the_checkpoint(frozen):
    from conftest import run_snakemake

    w, _, proc = frozen
    assert "checkpoint ladder" in proc.stdout + proc.stderr  # the auto domain did
    quick = run_snakemake(w, "-n", "--configfile", str(w / "config.yaml"), str(w / "config.quick.yaml")).stdout
    assert "rule " in quick and "checkpoint ladder" not in quick and "ladder.h5" not in quick
    assert "rd_auto" not in quick and "plan_fixed_auto" not in quick


def test_check_finds_the_tree_clean_and_a_wrong_ladder_misplaced(frozen):
    import os
    import subprocess
    import sys

    w, _, _ = frozen
    files = ["config.yaml", "config.quick.yaml", "frozen.yaml"]
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")

    def check():
        cmd = [sys.executable, "-m", "rdabs", "check", "results", "--configfile", *files]
        return subprocess.run(cmd, cwd=w, env=env, capture_output=True, text=True, timeout=300)

    proc = check()
    assert proc.returncode == 0 and "every artifact is where it belongs" in proc.stdout, proc.stdout + proc.stderr
    # a ladder artifact of other parameters: the check names it (its recipe is not the config's)
    over = yaml.safe_load((w / "frozen.yaml").read_text())
    over["defaults"]["rd"]["auto_ladder"]["fixed_points"] = 4
    (w / "frozen.yaml").write_text(yaml.safe_dump(over, sort_keys=False))
    try:
        proc = check()
        assert proc.returncode == 1 and "misplaced results/paper/frozenlake4/ladder.h5" in proc.stdout, proc.stdout
    finally:
        over["defaults"]["rd"]["auto_ladder"]["fixed_points"] = POINTS["fixed_points"]
        (w / "frozen.yaml").write_text(yaml.safe_dump(over, sort_keys=False))
