"""User domains through the pipeline's mdp stage (snakemake): Gymnasium Taxi-v4 equals the paper's
Taxi, the PRISM SysAdmin ring equals sysadmin_n3, a file round trip is byte-identical; every bad
input stops with its named error before any job (a source file is built in full by the preflight);
a failed owner job leaves no dangling alias."""

import copy
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml

from rdabs.domains import from_file
from rdabs.store import file_sha256, load_mdp

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.workflow

METRIC = {"ground_cost": "hausdorff", "wasserstein": "auto", "iteration": "rho", "tol": 1e-9, "max_iter": 100000}
BLOCK = {
    "metric": {**METRIC, "certify": False},
    "rd": {"fixed_betas": [0, 1], "adaptive_betas": [0, 1], "max_outer": 20, "max_inner": 20},
    "plan": {"budget": 10},
}


def user_config(workdir: Path, entries: dict, selection=None) -> Path:
    """An overlay with user domains ``entries`` (name -> {source, mdp, ...}) selected (only them)."""
    doms = {name: {**copy.deepcopy(BLOCK), **e} for name, e in entries.items()}
    overlay = {"variants": ["paper"], "domains": list(selection or entries), "defaults": {"domains": doms}}
    path = workdir / "user.yaml"
    path.write_text(yaml.safe_dump(overlay, sort_keys=False))
    return path


def run(workdir, snakemake_run, *targets, check=True, extra=()):
    files = [str(workdir / "config.yaml"), str(workdir / "user.yaml")]
    return snakemake_run(workdir, *targets, *extra, "--configfile", *files, check=check)


@pytest.fixture
def examples(workdir):
    shutil.copytree(ROOT / "examples", workdir / "examples")
    return workdir


def test_taxi_v4_and_the_prism_ring_equal_the_paper_domains(examples, snakemake_run):
    w = examples
    user_config(
        w,
        {
            "taxi_gym": {"source": "gymnasium", "mdp": {"id": "Taxi-v4"}},
            "ring": {"source": "prism", "mdp": {"path": "examples/prism/sysadmin_ring_n3.nm"}},
        },
    )
    run(
        w,
        snakemake_run,
        "results/paper/taxi/mdp.h5",
        "results/paper/taxi_gym/mdp.h5",
        "results/paper/sysadmin_n3/mdp.h5",
        "results/paper/ring/mdp.h5",
    )
    res = w / "results" / "paper"
    taxi, gym = load_mdp(res / "taxi" / "mdp.h5"), load_mdp(res / "taxi_gym" / "mdp.h5")
    assert gym.P.shape == taxi.P.shape == (501 * 6, 501) and gym.is_full
    assert (gym.P != taxi.P).nnz == 0
    np.testing.assert_array_equal(gym.R, taxi.R)
    assert gym.state_labels[:500] == taxi.state_labels[:500] and gym.meta["source"] == "gymnasium"

    ref, ring = load_mdp(res / "sysadmin_n3" / "mdp.h5"), load_mdp(res / "ring" / "mdp.h5")
    # stormpy's state order -> the builder's: valuation x0=..,x1=..,x2=.. against the bit string x_0 x_1 x_2
    order = [ref.state_labels.index("".join(kv.split("=")[1] for kv in lab.split(","))) for lab in ring.state_labels]
    assert sorted(order) == list(range(8))
    acts = [ref.action_names.index(a) for a in ring.action_names]
    S, A = ref.n_states, ref.n_actions
    P_ref = ref.dense_P().reshape(S, A, S)[np.ix_(order, acts, order)]
    np.testing.assert_allclose(ring.dense_P().reshape(S, A, S), P_ref, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(ring.R.reshape(S, A), ref.R.reshape(S, A)[np.ix_(order, acts)])
    assert ring.meta["source"] == "prism" and ring.is_full


def test_a_file_domain_round_trips_byte_identically(workdir, snakemake_run):
    m = from_file.random_sparse_mdp(15, 3, n_successors=3, seed=4, gamma=0.9)
    from_file.write_mdp_file(workdir / "mine.npz", m, layout="triplets")
    user_config(workdir, {"mine": {"source": "file", "gamma": None, "mdp": {"path": "mine.npz"}}})
    target = "results/paper/mine/mdp.h5"
    run(workdir, snakemake_run, target)
    first = file_sha256(workdir / target)
    got = load_mdp(workdir / target)
    assert (got.P != m.P).nnz == 0
    np.testing.assert_array_equal(got.R, m.R)
    assert got.gamma == 0.9 and got.meta["gamma_from"] == "the file"
    run(workdir, snakemake_run, target, extra=("--forcerun", "mdp"))
    assert file_sha256(workdir / target) == first


def _bad_file(workdir, change):
    m = from_file.random_sparse_mdp(6, 2, n_successors=2, seed=0)
    S, A = m.n_states, m.n_actions
    arrays = {"P": m.dense_P().reshape(S, A, S), "R": m.R.reshape(S, A).copy(), "gamma": np.asarray(0.9)}
    change(arrays)
    np.savez(workdir / "bad.npz", **arrays)
    return {"source": "file", "mdp": {"path": "bad.npz"}}


PREFLIGHT = {
    "unknown source": (
        lambda w: {"mine": {"source": "gym", "mdp": {"id": "Taxi-v4"}}},
        "defaults.domains.mine.source: 'gym' is not allowed; allowed values: ['four_rooms'",
    ),
    "unknown gymnasium id": (
        lambda w: {"mine": {"source": "gymnasium", "mdp": {"id": "Taxy-v4"}}},
        "domain 'mine' (gymnasium source, config key defaults.domains.mine.mdp): unknown or deprecated gymnasium id 'Taxy-v4'",
    ),
    "environment without a transition table": (
        lambda w: {"mine": {"source": "gymnasium", "mdp": {"id": "MountainCar-v0"}}},
        "gymnasium id 'MountainCar-v0': MountainCarEnv has no toy-text transition table env.unwrapped.P",
    ),
    "missing file": (
        lambda w: {"mine": {"source": "file", "mdp": {"path": "nowhere/mine.npz"}}},
        "domain 'mine' (file source, config key defaults.domains.mine.mdp): file 'nowhere/mine.npz': does not exist",
    ),
    "missing constant": (
        lambda w: {"mine": {"source": "prism", "mdp": {"path": "stormpy-examples:coin2.nm"}}},
        "undefined constant(s) ['K'] must be given under 'constants'",
    ),
    "prism syntax error": (
        lambda w: (
            (w / "broken.nm").write_text("mdp\nmodule m\n  x : [0..1] init 0;\n  [a] x=0 -> (x'=1)\nendmodule\n")
            and {"mine": {"source": "prism", "mdp": {"path": "broken.nm"}}}
        ),
        "file 'broken.nm': PRISM parse error",
    ),
    "unknown domain in domains": (
        lambda w: ({"mine": {"source": "gymnasium", "mdp": {"id": "Taxi-v4"}}}, ["mine", "lake"]),
        "config key domains[1]: unknown domain 'lake'; the config defines",
    ),
}


@pytest.mark.parametrize("case", sorted(PREFLIGHT))
def test_bad_input_stops_before_any_job(workdir, snakemake_run, case):
    make, message = PREFLIGHT[case]
    made = make(workdir)
    entries, selection = made if isinstance(made, tuple) else (made, None)
    user_config(workdir, entries, selection)
    proc = run(workdir, snakemake_run, "-n", check=False)
    assert proc.returncode != 0
    assert message in proc.stderr + proc.stdout
    assert not (workdir / "results").exists()


def test_a_domain_given_twice_in_a_config_file_is_named(workdir, snakemake_run):
    user_config(workdir, {"mine": {"source": "gymnasium", "mdp": {"id": "Taxi-v4"}}})
    lines = (workdir / "user.yaml").read_text().splitlines()
    entry = lines[lines.index("    mine:") :]  # the last entry of defaults.domains, to the end of the file
    (workdir / "user.yaml").write_text("\n".join(lines + entry) + "\n")  # declared a second time
    proc = run(workdir, snakemake_run, "-n", check=False)
    assert proc.returncode != 0
    assert "key 'mine' given twice in one mapping" in proc.stderr + proc.stdout


MDP_JOB = {
    "wrong shape": (lambda a: a.update(R=a["R"][:, :1]), "array 'R' must have shape (S, A) = (6, 2)"),
    "NaN": (lambda a: a["P"].__setitem__((1, 0, 0), np.nan), "P[1, 0, 0] is not finite: nan"),
    "negative": (lambda a: a["P"].__setitem__((2, 1, 3), -0.25), "negative probability P[2, 1, 3] = -0.25"),
    "not stochastic": (lambda a: a["P"].__setitem__((4, 0), a["P"][4, 0] * 0.5), "row (s, a) = (4, 0) of P sums to"),
}


@pytest.mark.parametrize("case", sorted(MDP_JOB))
def test_bad_arrays_stop_before_any_job_touching_nothing(workdir, snakemake_run, case):
    """Problems only a build finds are found by the preflight's full build of the file
    (docs/pipeline.md#sources), before any job: no mdp job runs, nothing is removed."""
    change, message = MDP_JOB[case]
    entries = {"bad": _bad_file(workdir, change), "good": {"source": "gymnasium", "mdp": {"id": "FrozenLake-v1"}}}
    user_config(workdir, entries, selection=["good"])
    good = workdir / "results/paper/good/mdp.h5"
    run(workdir, snakemake_run, str(good.relative_to(workdir)))
    before = good.read_bytes()
    user_config(workdir, entries)
    proc = run(workdir, snakemake_run, "results/paper/bad/mdp.h5", "results/paper/good/metric.h5", check=False)
    assert proc.returncode != 0
    assert "domain 'bad' (config key defaults.domains.bad.mdp): domain 'bad', file 'bad.npz'" in proc.stderr
    assert message in proc.stderr and "the artifacts already computed are kept" in proc.stderr
    assert not (workdir / "logs/paper/bad").exists() and not (workdir / "results/paper/bad").exists()
    assert not (workdir / "results/paper/good/metric.h5").exists()
    assert good.read_bytes() == before


def test_a_bad_replacement_of_a_source_file_stops_at_validation_and_keeps_the_good_artifacts(workdir, snakemake_run):
    """The file of a built domain replaced by one with a row summing to 0.9: the mdp job once failed after
    Snakemake had removed the good mdp.h5, leaving the other variant's alias dangling."""
    m = from_file.random_sparse_mdp(8, 2, n_successors=2, seed=1, gamma=0.9)
    from_file.write_mdp_file(workdir / "mine.npz", m)
    user_config(workdir, {"mine": {"source": "file", "gamma": None, "mdp": {"path": "mine.npz"}}})
    target = "results/exact/mine/mdp.h5"  # exact's MDP is an alias of paper's
    extra = ("--config", "variants=[paper,exact]")
    run(workdir, snakemake_run, target, extra=extra)
    owner, alias = workdir / "results/paper/mine/mdp.h5", workdir / target
    assert alias.is_symlink() and alias.exists()
    before = owner.read_bytes()
    P = m.dense_P().reshape(m.n_states, m.n_actions, m.n_states)  # the dense file layout
    P[3, 1] *= 0.9
    np.savez(workdir / "mine.npz", P=P, R=m.R.reshape(m.n_states, m.n_actions), gamma=np.asarray(0.9))
    proc = run(workdir, snakemake_run, target, check=False, extra=extra)
    assert proc.returncode != 0
    assert "row (s, a) = (3, 1) of P sums to 0.899999" in proc.stderr and "nothing was run" in proc.stderr
    assert owner.read_bytes() == before and alias.is_symlink() and alias.exists()
    assert not (workdir / "logs/paper/mine/mdp.log").read_text().count("FAILED")


def test_a_failed_owner_job_leaves_no_dangling_alias(workdir, snakemake_run):
    """`ablate_selection` shares every artifact with `paper`: its metric is an alias of paper's. When the
    job of paper's metric fails (its input quotient was damaged), Snakemake has removed the metric; the
    alias is removed too, and `check --fix` with one run restores both."""
    import os
    import subprocess
    import sys

    m = from_file.random_sparse_mdp(8, 2, n_successors=2, seed=2, gamma=0.9)
    from_file.write_mdp_file(workdir / "mine.npz", m)
    user_config(workdir, {"mine": {"source": "file", "gamma": None, "mdp": {"path": "mine.npz"}}})
    extra = ("--config", "variants=[paper,ablate_selection]")
    alias = workdir / "results/ablate_selection/mine/metric.h5"
    run(workdir, snakemake_run, str(alias.relative_to(workdir)), extra=extra)
    assert alias.is_symlink() and alias.exists()
    quot = workdir / "results/paper/mine/quotient.h5"  # read by the metric job only
    data = quot.read_bytes()
    quot.write_bytes(data[: len(data) // 2])  # truncated: unreadable
    proc = run(
        workdir,
        snakemake_run,
        str(alias.relative_to(workdir)),
        check=False,
        extra=(*extra, "--forcerun", "results/paper/mine/metric.h5"),
    )
    assert proc.returncode != 0
    assert not (workdir / "results/paper/mine/metric.h5").exists()
    assert not os.path.lexists(alias), "a dangling alias was left behind"
    assert "removed the alias results/ablate_selection/mine/metric.h5: its owner's job failed" in proc.stderr
    files = [str(workdir / "config.yaml"), str(workdir / "user.yaml")]
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    chk = [sys.executable, "-m", "rdabs", "check", "results", "--configfile", *files, "--fix"]
    assert subprocess.run(chk, cwd=workdir, env=env, capture_output=True, text=True).returncode == 0
    run(workdir, snakemake_run, str(alias.relative_to(workdir)), extra=extra)
    assert alias.is_symlink() and alias.exists()


def test_a_target_outside_the_config_is_refused(workdir, snakemake_run):
    proc = snakemake_run(workdir, "-n", "results/paper/sysadmin_n30/mdp.h5", check=False)
    text = proc.stdout + proc.stderr
    assert proc.returncode != 0
    assert "'sysadmin_n30' is not in the config: sysadmin_n lists [2, 3, 4, 5, 6, 7]; add 30" in text, text[-3000:]
    assert not (workdir / "results").exists()
