"""A domain with a non-trivial quotient through every stage (snakemake; docs/method.md#quotient-stage):
a file MDP with planted bisimilar copies of its states, run twice in one workflow, under variant
``exact`` (the quotient on) and a variant ``full`` that differs only by ``quotient: {enabled: false}``.
The quotient run computes the metric on the quotient; everything a user reads is in original pairs
and equals the full run's: the lifted metric to 1e-12 (exact policy iteration on both), and every
fit, plan, baseline and report from it."""

import copy
import json
import shutil
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

from rdabs.domains.from_file import write_mdp_file
from rdabs.store import PROVENANCE_ATTRS, read_artifact, read_metric, read_metric_quotient

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests" / "stages"))

from stage_models import planted_mdp  # noqa: E402

pytestmark = pytest.mark.workflow

ENTRY = {
    "source": "file",
    "title": "Planted copies",
    "gamma": None,
    "mdp": {"path": "models/planted.npz"},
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
ARTIFACTS = ("ladder.h5", "baselines.h5", "plan/base.h5", "plan/adaptive.h5")


@pytest.fixture(scope="module")
def planted_run(tmp_path_factory):
    from conftest import run_snakemake

    w = tmp_path_factory.mktemp("quotient_e2e")
    shutil.copy(ROOT / "config.yaml", w / "config.yaml")
    shutil.copy(ROOT / "config.quick.yaml", w / "config.quick.yaml")
    (w / "models").mkdir()
    mdp, base = planted_mdp(3, S0=5, A=2, max_copies=3, p_enable=0.8)
    write_mdp_file(w / "models/planted.npz", mdp)
    over = {
        "variants": ["exact", "full"],
        "domains": ["planted"],
        "defaults": {
            "domains": {"planted": copy.deepcopy(ENTRY)},
            "rd": {"auto_ladder": {"fixed_points": 3, "adaptive_points": 5}},
        },
        "variant_overrides": {"full": {"quotient": {"enabled": False}}},
    }
    (w / "planted.yaml").write_text(yaml.safe_dump(over, sort_keys=False))
    run_snakemake(w, "--configfile", *(str(w / n) for n in ("config.yaml", "config.quick.yaml", "planted.yaml")))
    return w, mdp, base


def _file(w, variant, name):
    return (w / "results" / variant / "planted" / name).resolve()


def test_the_quotient_run_computes_on_the_quotient_and_lifts_exactly(planted_run):
    w, mdp, base = planted_run
    q = read_artifact(_file(w, "exact", "quotient.h5"), "quotient")
    assert not q.attrs["trivial"] and q.attrs["n_states"] == np.unique(base).size < mdp.n_states
    assert read_artifact(_file(w, "full", "quotient.h5"), "quotient").attrs["trivial"]
    stored = read_metric_quotient(_file(w, "exact", "metric.h5"))
    n_q, S_q = int(q.attrs["n_choices"]), int(q.attrs["n_states"])
    assert stored.attrs["on_quotient"] and stored["d"].shape == (n_q, n_q) and stored["rho"].shape == (S_q, S_q)
    full = read_metric_quotient(_file(w, "full", "metric.h5"))
    assert "on_quotient" not in full.attrs and full["d"].shape == (mdp.n_choices, mdp.n_choices)
    lifted = read_metric(_file(w, "exact", "metric.h5"))
    for name in ("d", "rho", "rho_ground", "state_hausdorff"):
        np.testing.assert_allclose(lifted[name], full[name], rtol=0, atol=1e-12, err_msg=name)


def same_values(path_a, path_b, atol=1e-12):
    """Every dataset and non-provenance attribute of two artifacts agrees: integers, strings and flags
    exactly, floats within ``atol`` (the lifted metric differs from the full one by rounding, ~1e-16,
    and so do quantities computed from it, some of which are themselves rounding-sized)."""
    a, b = read_artifact(path_a), read_artifact(path_b)
    assert a.datasets.keys() == b.datasets.keys(), path_a
    for k in a.datasets:
        x, y = np.asarray(a[k]), np.asarray(b[k])
        if np.issubdtype(x.dtype, np.floating):
            np.testing.assert_allclose(x, y, rtol=0, atol=atol, err_msg=f"{path_a}: {k}")
        else:
            np.testing.assert_array_equal(x, y, err_msg=f"{path_a}: {k}")
    keys = set(a.attrs) - set(PROVENANCE_ATTRS)
    assert keys == set(b.attrs) - set(PROVENANCE_ATTRS), path_a
    for k in sorted(keys):
        x, y = a.attrs[k], b.attrs[k]
        if k.endswith("_json"):
            x, y = json.loads(x), json.loads(y)
        assert close(x, y, atol), (path_a, k, x, y)


def close(x, y, atol) -> bool:
    """``x == y`` with floats (also inside lists and dicts, as JSON attributes hold them) within ``atol``."""
    if isinstance(x, dict):
        return isinstance(y, dict) and x.keys() == y.keys() and all(close(x[k], y[k], atol) for k in x)
    if isinstance(x, list):
        return isinstance(y, list) and len(x) == len(y) and all(close(u, v, atol) for u, v in zip(x, y))
    if isinstance(x, float) and isinstance(y, float):
        return abs(x - y) <= atol
    return x == y


def test_every_later_artifact_equals_the_full_runs(planted_run):
    w, _, _ = planted_run
    for name in ARTIFACTS + tuple(
        p.relative_to(_file(w, "full", "")).as_posix() for p in sorted(_file(w, "full", "rd").rglob("*.h5"))
    ):
        same_values(_file(w, "exact", name), _file(w, "full", name))
    for name in ("report/row.csv", "report/frontier.csv"):
        a = pd.read_csv(w / "results/exact/planted" / name)
        b = pd.read_csv(w / "results/full/planted" / name)
        pd.testing.assert_frame_equal(a, b, rtol=1e-9, check_exact=False)
