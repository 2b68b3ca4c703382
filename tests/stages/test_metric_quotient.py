"""The metric stage on a non-trivial quotient (docs/method.md#quotient-stage): what it stores at
quotient level, and that the lifted reader gives the full model's metric, checked against
:func:`rdabs.metric.compute_metric` on the full model (independent of the quotient)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from stage_models import GAMMA, planted_mdp, run_stages

from rdabs.metric import compute_metric, hausdorff_state_distance
from rdabs.quotient import canonical_labels
from rdabs.store import read_artifact, read_metric, read_metric_quotient

GROUND_COSTS = ("same_action", "matching", "hausdorff")
PICARD_ATOL = 1e-12
"""Lifted against full on the Picard paths (deterministic successors; exact OT stopped at max_iter):
every Picard iterate of the quotient lifts to the full model's iterate (docs/method.md#quotient-lifting),
so both runs stop at the same update (asserted) and differ only by the rounding of the transport
sums over a class's members (measured: 0 on the deterministic path, at most 7e-16 on the exact-OT
one). 1e-12 leaves three orders of magnitude for that rounding; a stop one update apart would show
as a difference of about tol (1e-9 or 1e-6 here) and fail."""


def full_metric(mdp, params):
    res = compute_metric(
        mdp.P,
        mdp.R,
        mdp.gamma,
        row_groups=mdp.row_groups,
        choice_action=mdp.choice_action,
        ground_cost=params["ground_cost"],
        wasserstein=params["wasserstein"],
        iteration=params["iteration"],
        tol=params["tol"],
        max_iter=params["max_iter"],
        certify=params["certify"],
    )
    return res, hausdorff_state_distance(res.d, mdp.row_groups)


def params_of(ground_cost, wasserstein="exact_ot", iteration="rho", tol=1e-12, max_iter=100_000, certify=False):
    return dict(
        ground_cost=ground_cost,
        wasserstein=wasserstein,
        iteration=iteration,
        tol=tol,
        max_iter=max_iter,
        certify=certify,
    )


def check_lift(tmp_path, mdp, base, params, atol):
    paths = run_stages(mdp, tmp_path, params)
    stored = read_metric_quotient(paths["metric"])
    q = read_artifact(paths["quotient"], "quotient")
    n_q = int(q.attrs["n_choices"])
    S_q = int(q.attrs["n_states"])
    # stored at quotient level, with the maps
    assert bool(stored.attrs["on_quotient"]) and S_q < mdp.n_states
    np.testing.assert_array_equal(stored["state_class"], canonical_labels(base))
    assert stored["d"].shape == (n_q, n_q) and stored["rho"].shape == (S_q, S_q)
    assert stored["state_hausdorff"].shape == (S_q, S_q)
    lifted = read_metric(paths["metric"])
    assert "choice_class" not in lifted.datasets
    full, D_H = full_metric(mdp, params)
    n, S = mdp.n_choices, mdp.n_states
    assert lifted["d"].shape == (n, n) and lifted["rho"].shape == (S, S)
    for name, want in (("d", full.d), ("rho", full.rho), ("rho_ground", full.rho_ground), ("state_hausdorff", D_H)):
        np.testing.assert_allclose(lifted[name], want, rtol=0, atol=atol, err_msg=name)
    return stored, full


@pytest.mark.parametrize("ground_cost", GROUND_COSTS)
@pytest.mark.parametrize("seed, p_enable", [(3, 1.0), (5, 0.6)])
def test_policy_iteration_lift_equals_the_full_metric(tmp_path, ground_cost, seed, p_enable):
    """Exact policy iteration on both (exact-OT path): the lifted d, rho, rho_ground and D_H equal the
    full model's to 1e-12, under every ground cost, also where states enable different labels."""
    mdp, base = planted_mdp(seed, S0=4, A=2, max_copies=3, p_enable=p_enable)
    stored, full = check_lift(tmp_path, mdp, base, params_of(ground_cost), atol=1e-12)
    info = json.loads(stored.attrs["info_json"])
    assert info["solver"] == "policy_iteration" and full.info["solver"] == "policy_iteration"


@pytest.mark.parametrize("ground_cost", GROUND_COSTS)
def test_truncated_picard_lift_equals_the_full_iterate(tmp_path, ground_cost):
    """Picard stopped after 7 updates (not converged, as the published SysAdmin truncation): every
    iterate of the quotient lifts to the full model's iterate, so the truncated metric lifts too."""
    mdp, base = planted_mdp(11, S0=4, A=2, max_copies=3)
    stored, full = check_lift(tmp_path, mdp, base, params_of(ground_cost, tol=1e-6, max_iter=7), atol=PICARD_ATOL)
    assert stored.attrs["iterations"] == full.iterations == 7 and not full.converged


@pytest.mark.parametrize("ground_cost", GROUND_COSTS)
@pytest.mark.parametrize("iteration", ["rho", "joint"])
def test_deterministic_picard_lift_equals_the_full_metric(tmp_path, ground_cost, iteration):
    """The deterministic path (successor lookup, Picard to tol): the lifted metric equals the full one
    within :data:`PICARD_ATOL`, and both stop at the same iteration."""
    mdp, base = planted_mdp(7, S0=5, A=2, max_copies=3, deterministic=True)
    params = params_of(ground_cost, wasserstein="deterministic", iteration=iteration, tol=1e-9)
    stored, full = check_lift(tmp_path, mdp, base, params, atol=PICARD_ATOL)
    assert stored.attrs["iterations"] == full.iterations


def test_bisimilar_pairs_are_at_distance_zero(tmp_path):
    mdp, base = planted_mdp(3, S0=4, A=2, max_copies=3)
    paths = run_stages(mdp, tmp_path, params_of("hausdorff"))
    met = read_metric(paths["metric"])
    same_state = base[:, None] == base[None, :]
    assert np.all(met["rho"][same_state] == 0.0) and np.any(met["rho"][~same_state] > 0)


def test_trivial_quotient_stores_the_full_metric_unchanged(tmp_path):
    """With the quotient disabled (identity partition) the artifact is the full model's metric with no
    quotient datasets or attributes, exactly as compute_metric gives it."""
    mdp, _ = planted_mdp(3, S0=4, A=2, max_copies=3)
    params = params_of("hausdorff")
    paths = run_stages(mdp, tmp_path, params, enabled=False)
    stored = read_metric_quotient(paths["metric"])
    assert "on_quotient" not in stored.attrs and "choice_class" not in stored.datasets
    full, D_H = full_metric(mdp, params)
    np.testing.assert_array_equal(stored["d"], full.d)
    np.testing.assert_array_equal(stored["state_hausdorff"], D_H)
    assert read_metric(paths["metric"]).datasets.keys() == stored.datasets.keys()
    assert GAMMA == mdp.gamma
