"""The ``quotient`` stage (docs/method.md#quotient-stage): its artifact's map and model against
:func:`rdabs.quotient.quotient` and against the planted classes, the attributes, the identity
partition when disabled, and :func:`rdabs.store.load_quotient`."""

from __future__ import annotations

import numpy as np
import pytest
from stage_models import planted_mdp, write_mdp

from rdabs.quotient import DEFAULT_ATOL, canonical_labels, quotient
from rdabs.stages import quotient as quotient_stage
from rdabs.store import load_quotient, read_artifact

MAPS = ("state_class", "choice_class", "representative_state", "representative_choice", "class_sizes")


def run(tmp_path, mdp, *, enabled=True, atol=DEFAULT_ATOL):
    root = tmp_path / "results"
    mdp_path = write_mdp(mdp, root / "v" / "d" / "mdp.h5")
    out = root / "v" / "d" / "quotient.h5"
    quotient_stage.run(
        {"mdp": mdp_path},
        {"h5": str(out)},
        {"enabled": enabled, "atol": atol},
        variant="v",
        domain="d",
        log=lambda m: None,
        results_root=str(root),
    )
    return read_artifact(out, "quotient"), out


@pytest.mark.parametrize("seed, p_enable", [(1, 1.0), (2, 0.6), (4, 0.8)])
def test_artifact_holds_the_quotient_map_and_model(tmp_path, seed, p_enable):
    mdp, base = planted_mdp(seed, S0=5, A=3, max_copies=3, p_enable=p_enable)
    art, _ = run(tmp_path, mdp)
    # the planted classes (independent of the refinement)
    np.testing.assert_array_equal(art["state_class"], canonical_labels(base))
    # everything against rdabs.quotient.quotient on the same model
    q = quotient(mdp.row_groups, mdp.choice_action, mdp.P, mdp.R, atol=DEFAULT_ATOL)
    for name in MAPS + ("row_groups", "choice_action", "R", "choice_weights"):
        np.testing.assert_array_equal(art[name], getattr(q, name), err_msg=name)
    np.testing.assert_array_equal(art["P_indptr"], q.P.indptr)
    np.testing.assert_array_equal(art["P_indices"], q.P.indices)
    np.testing.assert_array_equal(art["P_data"], q.P.data)
    np.testing.assert_array_equal(art["original_row_groups"], mdp.row_groups)
    a = art.attrs
    assert (a["n_states"], a["n_choices"]) == (q.n_states, q.n_choices)
    assert (a["n_original_states"], a["n_original_choices"]) == (mdp.n_states, mdp.n_choices)
    assert a["n_states"] == np.unique(base).size < mdp.n_states and not a["trivial"]
    assert a["defect_reward"] == q.defect_reward and a["defect_mass"] == q.defect_mass <= 1e-15
    assert a["atol"] == DEFAULT_ATOL and a["enabled"] and a["gamma"] == mdp.gamma
    assert art["choice_weights"].sum() == mdp.n_choices


def test_load_quotient_rebuilds_the_quotient(tmp_path):
    mdp, _ = planted_mdp(2, S0=5, A=3, max_copies=3, p_enable=0.6)
    _, path = run(tmp_path, mdp)
    got, attrs = load_quotient(path)
    q = quotient(mdp.row_groups, mdp.choice_action, mdp.P, mdp.R)
    for name in MAPS + ("class_ptr", "class_members", "original_row_groups", "choice_weights"):
        np.testing.assert_array_equal(getattr(got, name), getattr(q, name), err_msg=name)
    assert (got.P != q.P).nnz == 0 and not attrs["trivial"]


def test_disabled_is_the_identity_partition(tmp_path):
    mdp, _ = planted_mdp(1, S0=5, A=3, max_copies=3)
    art, _ = run(tmp_path, mdp, enabled=False)
    np.testing.assert_array_equal(art["state_class"], np.arange(mdp.n_states))
    np.testing.assert_array_equal(art["choice_class"], np.arange(mdp.n_choices))
    assert art.attrs["trivial"] and not art.attrs["enabled"] and art.attrs["n_states"] == mdp.n_states


def test_a_model_without_bisimilar_states_has_a_trivial_quotient(tmp_path):
    mdp, _ = planted_mdp(6, S0=6, A=2, max_copies=1)
    art, _ = run(tmp_path, mdp)
    assert art.attrs["trivial"] and art.attrs["n_states"] == mdp.n_states
    np.testing.assert_array_equal(art["class_sizes"], np.ones(mdp.n_states, dtype=np.int64))


def test_the_tolerance_reaches_the_refinement(tmp_path):
    """A wide atol (0.3 here) merges base states the planted model keeps apart: the stage's partition is
    that of rdabs.quotient.quotient with the same atol, coarser than the planted one, with its defects."""
    mdp, base = planted_mdp(1, S0=5, A=3, max_copies=3)
    art, _ = run(tmp_path, mdp, atol=0.3)
    q = quotient(mdp.row_groups, mdp.choice_action, mdp.P, mdp.R, atol=0.3)
    np.testing.assert_array_equal(art["state_class"], q.state_class)
    assert art.attrs["n_states"] < np.unique(base).size and art.attrs["atol"] == 0.3
    assert art.attrs["defect_reward"] == q.defect_reward > 0.0
