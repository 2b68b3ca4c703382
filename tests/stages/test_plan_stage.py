"""The plan stage's adaptive ladder keeps each rung's encoder in its fit until the controller compiles
the rung (docs/pipeline.md#plan-memory): the rungs it builds are the rungs read whole, its artifact is
the one made from rungs read whole, and a fit whose encoder changed under a running job is named."""

from __future__ import annotations

import h5py
import numpy as np
import pytest
from runner_tree import DOMAIN, make, make_tree

from rdabs.stages import plan as plan_stage
from rdabs.store import read_artifact

VARIANT = "paper"


@pytest.fixture(scope="module")
def tree(tmp_path_factory):
    """The quick config's SysAdmin N = 2 under ``paper`` (five adaptive rungs), written by the stage runners."""
    return make_tree(tmp_path_factory.mktemp("tree"), variant=VARIANT)


def _adaptive(tree):
    return tree.artifact(VARIANT, "plan_adaptive", DOMAIN)


@pytest.mark.parametrize("merge", [False, True])
def test_stored_rungs_are_the_rungs_read_whole(tree, merge):
    fits = [a.path for a in _adaptive(tree).inputs["fits"]]
    assert len(fits) == 5
    merged_some = False
    for path in fits:
        whole = plan_stage.load_rung(path, merge_duplicates=merge)
        stored = plan_stage.load_rung(path, merge_duplicates=merge, stored=True)
        assert isinstance(stored.encoder, plan_stage.StoredEncoder)
        assert (stored.beta, stored.error, stored.n_codes) == (whole.beta, whole.error, whole.n_codes)
        assert np.array_equal(stored.decoder, whole.decoder) and stored.decoder.dtype == whole.decoder.dtype
        got = np.asarray(stored.encoder)
        assert got.dtype == whole.encoder.dtype and got.tobytes() == whole.encoder.tobytes()
        assert np.asarray(stored.encoder) is not got  # read again, never kept
        merged_some |= whole.n_codes < read_artifact(path, "rd")["encoder"].shape[1]
    assert merged_some == merge  # the ladder has codes that share a representative


def test_the_adaptive_plan_is_the_one_made_from_rungs_read_whole(tree, tmp_path, monkeypatch):
    art = _adaptive(tree)
    made = read_artifact(art.path, "plan")
    whole = plan_stage.load_rung

    def read_whole(path, *, merge_duplicates=False, stored=False):
        return whole(path, merge_duplicates=merge_duplicates)

    monkeypatch.setattr(plan_stage, "load_rung", read_whole)
    monkeypatch.setattr(art, "owner_path", str(tmp_path / "adaptive.h5"))
    other = read_artifact(make(tree, art), "plan")
    assert sorted(made.datasets) == sorted(other.datasets) and any(k.startswith("trace/") for k in made.datasets)
    for name, v in made.datasets.items():
        assert np.array_equal(v, other[name], equal_nan=True), name
    assert len(made.attrs["events_json"]) >= 1  # the ladder switches
    assert made.attrs["events_json"] == other.attrs["events_json"]


def test_a_fit_changed_under_the_job_is_named(tree, tmp_path):
    src = _adaptive(tree).inputs["fits"][-1].path
    rung = plan_stage.load_rung(src, stored=True)
    rung.encoder.path = str(tmp_path / "fit.h5")
    with h5py.File(rung.encoder.path, "w") as f:
        f["encoder"] = np.full((rung.encoder.shape[0], rung.n_codes + 1), 1.0 / (rung.n_codes + 1))
    with pytest.raises(ValueError, match=r"fit\.h5: encoder has shape .* when the job started"):
        np.asarray(rung.encoder)
