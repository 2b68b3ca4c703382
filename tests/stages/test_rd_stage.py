"""The rd stage on a metric at quotient level (docs/method.md#flat-ba-quotient): the artifact is in
original pairs and equals the artifact of the same stage on the full metric."""

from __future__ import annotations

import numpy as np
import pytest
from planted_models import planted_dense

from rdabs.domains import from_file
from rdabs.metric import compute_metric
from rdabs.model import MDP
from rdabs.quotient import from_dense, quotient
from rdabs.stages import mdp as mdp_stage
from rdabs.stages import rd
from rdabs.store import read_artifact, write_artifact

GAMMA = 0.9
PARAMS = {
    "family": "fixed",
    "max_outer": 30,
    "max_inner": 60,
    "tol": 1e-6,
    "prune_threshold": 1e-4,
    "q_floor": 1e-15,
    "tie_rtol": 1e-9,
    "outer_stop": "decoder",
    "objective_eps": 1e-6,
    "warm_start": False,
    "store_full_encoder": True,
}


def planted_model(seed=3, S0=4, A=2, max_copies=3):
    """A random MDP with bisimilar copies of its states (dense, every action enabled)."""
    return planted_dense(seed, S0, A, max_copies)


def write_inputs(root, P, R):
    """The mdp artifact (through the mdp stage) and two metric artifacts written by hand: the full
    one (the quotient's metric lifted) and the quotient-level one (``on_quotient``)."""
    S, A, _ = P.shape
    mdp = MDP("planted", P.reshape(S * A, S), R.reshape(-1), GAMMA, tuple(map(str, range(S))), ("a", "b")[:A])
    path = from_file.write_mdp_file(root / "m.npz", mdp)
    mdp_stage.run({}, {"h5": f"{root}/v/d/mdp.h5"}, {"kind": "file", "spec": {"path": str(path)}, "gamma": GAMMA},
                  variant="v", domain="d", log=lambda m: None, results_root=root)  # fmt: skip
    q = quotient(*from_dense(P, R))
    lay = q.layout
    res = compute_metric(lay.P, lay.R, GAMMA, row_groups=lay.row_groups, choice_action=lay.choice_action, tol=1e-12,
                         max_iter=100000)  # fmt: skip
    cc, sc = np.asarray(q.choice_class), np.asarray(q.state_class)
    common = dict(ground_cost="same_action", iterations=int(res.iterations), final_change=0.0, converged=True)
    for name, d, rho, extra in (
        ("full", res.d[np.ix_(cc, cc)], res.rho[np.ix_(sc, sc)], {}),
        ("quotient", res.d, res.rho, {"choice_class": cc, "state_class": sc}),
    ):
        datasets = {"d": d, "rho": rho, "rho_ground": rho, "state_hausdorff": rho, "changes": np.zeros(1), **extra}
        on_q = {"on_quotient": True, "n_quotient_states": q.n_states, "n_quotient_choices": q.n_choices}
        attrs = {**common, "max_d": float(d.max()), **(on_q if extra else {})}
        write_artifact(root / f"v/d/metric_{name}.h5", stage="metric", variant="v", domain="d", params={},
                       datasets=datasets, attrs=attrs, source_hash="hand-written", results_root=root)  # fmt: skip
    return cc


def run_rd(root, metric, beta, previous=None, name=None):
    inputs = {"mdp": str(root / "v/d/mdp.h5"), "metric": str(root / f"v/d/metric_{metric}.h5")}
    if previous is not None:
        inputs["previous"] = str(previous)
    out = root / f"v/d/rd/{name or metric}/beta={beta:g}.h5"
    rd.run(inputs, {"h5": str(out)}, {**PARAMS, "beta": beta}, variant="v", domain="d", log=lambda m: None,
           results_root=root)  # fmt: skip
    return read_artifact(out, "rd")


def assert_same_artifact(a, b):
    for k in ("decoder", "decoder_full"):
        np.testing.assert_array_equal(a[k], b[k])
    for k in ("encoder", "marginal", "objective"):
        np.testing.assert_allclose(a[k], b[k], rtol=1e-12, atol=1e-12)
    for k in rd.DIAGNOSTIC_ATTRS + ("outer_iterations", "inner_iterations", "converged", "n_choices"):
        np.testing.assert_allclose(a.attrs[k], b.attrs[k], rtol=1e-12, atol=1e-12)


@pytest.fixture(scope="module")
def root(tmp_path_factory):
    root = tmp_path_factory.mktemp("rdq")
    cc = write_inputs(root, *planted_model())
    assert cc.size > cc.max() + 1  # copies were planted
    return root


@pytest.mark.parametrize("beta", [0.0, 3.0, 30.0])
def test_rd_on_the_quotient_writes_the_full_fit_in_original_pairs(root, beta):
    full, quo = run_rd(root, "full", beta), run_rd(root, "quotient", beta)
    assert quo["encoder"].shape == full["encoder"].shape  # original pairs (n, K_active)
    assert_same_artifact(quo, full)
    n_q = int(read_artifact(root / "v/d/metric_quotient.h5")["d"].shape[0])
    assert quo["encoder_full"].shape[0] == n_q and quo.attrs["encoder_full_on_quotient"]
    assert quo["code_class"].shape == full["decoder_full"].shape
    assert "encoder_full_on_quotient" not in full.attrs


def test_rd_warm_start_on_the_quotient_follows_the_full_warm_start(root):
    prev_f, prev_q = run_rd(root, "full", 2.0, name="wf"), run_rd(root, "quotient", 2.0, name="wq")
    full = run_rd(root, "full", 20.0, previous=prev_f.path, name="wf")
    quo = run_rd(root, "quotient", 20.0, previous=prev_q.path, name="wq")
    assert_same_artifact(quo, full)
    with pytest.raises(ValueError, match="not on the quotient"):
        run_rd(root, "quotient", 40.0, previous=prev_f.path, name="x")
    with pytest.raises(ValueError, match="is on a quotient"):
        run_rd(root, "full", 40.0, previous=prev_q.path, name="y")
