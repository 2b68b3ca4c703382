"""The size guard inside the metric and rd jobs follows the quotient (docs/usage.md#size-guard): on a
model whose quotient is much smaller, the job's estimate is the quotient's, so a limit between the
quotient's estimate and the model's admits the job that the model's sizes would refuse, and a limit
below the quotient's estimate refuses it with a message naming the model, n before and after the
quotient, the stage and the estimate. The estimates are rdabs.sizing's own, computed here on the two
sets of sizes."""

from __future__ import annotations

import numpy as np
import pytest
from stage_models import planted_mdp, run_stages

from rdabs import sizing
from rdabs.stages import metric as metric_stage
from rdabs.stages import rd as rd_stage
from rdabs.store import read_artifact

METRIC = dict(
    ground_cost="hausdorff", wasserstein="exact_ot", iteration="rho", tol=1e-9, max_iter=100_000, certify=False
)
RD = dict(
    family="fixed",
    max_outer=5,
    max_inner=20,
    tol=1e-6,
    outer_stop="decoder",
    objective_eps=1e-6,
    prune_threshold=1e-4,
    q_floor=1e-15,
    tie_rtol=1e-9,
    store_full_encoder=False,
    beta=2.0,
)


@pytest.fixture(scope="module")
def model():
    mdp, _ = planted_mdp(5, S0=3, A=2, max_copies=2000, p_enable=1.0, deterministic=True)
    return mdp


def estimates(stage, mdp, S_q, n_q, counts):
    full = sizing.estimate_mb(stage, mdp.n_states, mdp.n_choices, mdp.n_transitions, counts=counts)
    quo = sizing.estimate_mb(stage, S_q, n_q, n_q, counts=counts)  # one successor per choice: m_q = n_q
    return full, quo


def test_the_metric_job_is_guarded_on_the_quotient(tmp_path, model, monkeypatch):
    counts = {"metric_iterations": METRIC["max_iter"]}
    full, quo = estimates("metric", model, 3, 6, counts)
    assert quo < full / 2, (quo, full)  # the model's estimate would refuse a limit the quotient's passes
    limit = (quo + full) / 2
    monkeypatch.setenv(sizing.LIMIT_ENV, f"{limit:.0f}")
    paths = run_stages(model, tmp_path / "ok", METRIC)  # passes on the quotient's sizes
    assert read_artifact(paths["metric"], "metric").attrs["on_quotient"]
    with pytest.raises(sizing.SizeError, match="too large"):
        sizing.check_domain(
            "d", model.n_states, model.n_choices, model.n_transitions, limit, stages=("metric",), counts=counts
        )
    monkeypatch.setenv(sizing.LIMIT_ENV, f"{quo / 2:.0f}")
    kw = dict(variant="v", domain="d", log=lambda m: None, results_root=str(tmp_path / "ok" / "results"))
    inputs = {"mdp": paths["mdp"], "quotient": paths["quotient"]}
    with pytest.raises(sizing.SizeError) as e:
        metric_stage.run(inputs, {"h5": str(tmp_path / "refused.h5")}, METRIC, **kw)
    msg = str(e.value)
    for part in (
        "'d'",
        f"|S| = {model.n_states} states",
        f"n_q = 6 of n = {model.n_choices}",
        "metric stage on the quotient",
    ):
        assert part in msg, (part, msg)


def test_the_rd_job_is_guarded_on_the_quotient(tmp_path, model, monkeypatch):
    paths = run_stages(model, tmp_path, METRIC)
    counts = {"fit_iterations": RD["max_outer"]}
    full, quo = estimates("rd", model, 3, 6, counts)
    assert quo < full / 2, (quo, full)
    kw = dict(variant="v", domain="d", log=lambda m: None, results_root=str(tmp_path / "results"))
    inputs = {"mdp": paths["mdp"], "metric": paths["metric"]}
    monkeypatch.setenv(sizing.LIMIT_ENV, f"{(quo + full) / 2:.0f}")
    out = tmp_path / "results" / "v" / "d" / "rd.h5"
    rd_stage.run(inputs, {"h5": str(out)}, RD, **kw)
    assert read_artifact(out, "rd")["encoder"].shape[0] == model.n_choices
    monkeypatch.setenv(sizing.LIMIT_ENV, f"{quo / 2:.0f}")
    with pytest.raises(sizing.SizeError, match=f"n_q = 6 of n = {model.n_choices}"):
        rd_stage.run(inputs, {"h5": str(tmp_path / "refused.h5")}, RD, **kw)
    assert np.isfinite(full)
