"""The optional ``enabled`` mask of :class:`rdabs.domains.MDP` and its ``mdp.h5`` dataset."""

import numpy as np
import pytest

from rdabs.domains import MDP, build
from rdabs.stages import mdp as mdp_stage
from rdabs.store import ArtifactError, load_mdp, read_artifact, write_artifact


def _toy(enabled=None):
    P = np.zeros((2, 2, 2))
    P[:, :, 0] = 1.0
    return MDP("toy", P, np.array([[1.0, 0.0], [0.0, 0.0]]), 0.9, ("s0", "s1"), ("a", "b"), enabled=enabled)


def test_default_is_all_true():
    m = _toy()
    assert m.enabled.dtype == bool and m.enabled.shape == (2, 2) and m.enabled.all()


@pytest.mark.parametrize(
    "enabled,match",
    [
        (np.ones((2, 2), dtype=np.uint8), "bool array"),
        (np.ones((2, 3), dtype=bool), r"shape \(S, A\)"),
        (np.array([[True, False], [False, False]]), "state 1 .'s1'. enables no action"),
    ],
)
def test_bad_masks(enabled, match):
    with pytest.raises(ValueError, match=match):
        _toy(enabled)


def test_stage_writes_mask_and_load_reads_it(tmp_path):
    out = tmp_path / "results" / "paper" / "sysadmin_n2" / "mdp.h5"
    mdp_stage.run(
        {},
        {"h5": out},
        {"kind": "sysadmin", "build": {"n": 2, "gamma": 0.95}},
        variant="paper",
        domain="sysadmin_n2",
        log=lambda msg: None,
        results_root=tmp_path / "results",
    )
    art = read_artifact(out, "mdp")
    np.testing.assert_array_equal(art["enabled"], np.ones((4, 3), dtype=np.uint8))
    m = load_mdp(out)
    assert m.enabled.dtype == bool and m.enabled.all()
    np.testing.assert_array_equal(m.P, build("sysadmin", n=2).P)


def _artifact(path, **extra):
    datasets = {
        "P": np.full((2, 1, 2), 0.5),
        "R": np.array([[1.0], [0.0]]),
        "state_labels": ["a", "b"],
        "action_names": ["go"],
        **extra,
    }
    return write_artifact(
        path,
        stage="mdp",
        variant="v",
        domain="toy",
        params={},
        datasets=datasets,
        attrs={"gamma": 0.9, "n_states": 2, "n_actions": 1},
        source_hash="x",
    )


def test_mask_is_optional_on_read(tmp_path):
    m = load_mdp(_artifact(tmp_path / "old.h5"))
    assert m.enabled.all()


def test_partial_mask_round_trip(tmp_path):
    p = _artifact(tmp_path / "m.h5", enabled=np.array([[True], [True]]))
    assert load_mdp(p).enabled.tolist() == [[True], [True]]
    p = _artifact(tmp_path / "bad.h5", enabled=np.array([[True], [False]]))
    with pytest.raises(ArtifactError, match="state 1 .'b'. enables no action"):
        load_mdp(p)


def test_mask_ndim_checked(tmp_path):
    with pytest.raises(ArtifactError, match="dataset 'enabled' has ndim 1, expected 2"):
        _artifact(tmp_path / "m.h5", enabled=np.array([True, True]))
