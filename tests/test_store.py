"""The HDF5 artifact store: round trip, atomicity, corruption detection, byte identity."""

import os

import h5py
import numpy as np
import pytest

from rdabs.store import ArtifactError, file_sha256, load_mdp, read_artifact, write_artifact


def _write(path, **kw):
    args = dict(
        stage="mdp",
        variant="paper",
        domain="toy",
        params={"kind": "toy", "x": [1, 2.5]},
        datasets={
            "P": np.full((2, 1, 2), 0.5),
            "R": np.array([[1.0], [0.0]]),
            "state_labels": ["a", "b"],
            "action_names": ["go"],
        },
        attrs={"gamma": 0.9, "n_states": 2, "n_actions": 1},
        source_hash="abc",
    )
    args.update(kw)
    return write_artifact(path, **args)


def test_round_trip(tmp_path):
    p = _write(tmp_path / "results" / "paper" / "toy" / "mdp.h5")
    art = read_artifact(p, "mdp")
    assert art.attrs["artifact_id"] == "paper/toy/mdp.h5"
    assert art.params == {"kind": "toy", "x": [1, 2.5]}
    np.testing.assert_array_equal(art["P"], np.full((2, 1, 2), 0.5))
    assert art.strings("state_labels") == ["a", "b"]
    assert art.attrs["gamma"] == 0.9 and art.attrs["source_hash"] == "abc"
    assert load_mdp(p).n_pairs == 2


def test_groups_and_bools(tmp_path):
    p = write_artifact(
        tmp_path / "x.h5",
        stage="plan",
        variant="v",
        domain="d",
        params={},
        datasets={
            "trace": {
                c: np.arange(3.0)
                for c in (
                    "sweep",
                    "beta",
                    "rung",
                    "active_codes",
                    "cost",
                    "residual",
                    "abstraction_error",
                    "policy_return",
                    "q_error",
                    "value_error",
                    "switch",
                    "learning_term",
                    "abstraction_term",
                    "bound",
                    "true_error",
                    "hypothesis_holds",
                )
            }
        },
        attrs={"optimal_return": 1.0, "gamma": 0.9, "kind": "base", "flag": True},
        source_hash="s",
        results_root=tmp_path,
    )
    art = read_artifact(p, "plan")
    assert set(art.group("trace")) >= {"sweep", "bound"}
    assert art.attrs["flag"] == 1


def test_input_hashes_recorded(tmp_path):
    a = _write(tmp_path / "results" / "paper" / "toy" / "mdp.h5")
    b = _write(tmp_path / "results" / "paper" / "toy" / "mdp2.h5", inputs={"mdp": str(a)})
    rec = read_artifact(b).inputs
    assert rec == {"mdp": {"artifact": "paper/toy/mdp.h5", "sha256": file_sha256(a)}}


def test_byte_identical_rewrites(tmp_path):
    a = _write(tmp_path / "results" / "paper" / "toy" / "a.h5")
    h = file_sha256(a)
    os.remove(a)
    _write(tmp_path / "results" / "paper" / "toy" / "a.h5")
    assert file_sha256(a) == h


def test_interrupted_write_leaves_no_file_and_keeps_old(tmp_path):
    target = tmp_path / "results" / "paper" / "toy" / "mdp.h5"
    _write(target)
    before = file_sha256(target)

    bad = {
        "P": np.full((2, 1, 2), 0.5),
        "R": np.array([[1.0], [0.0]]),
        "state_labels": ["a", "b"],
        "action_names": ["go"],
        "oops": np.array([object()], dtype=object),
    }
    with pytest.raises(ArtifactError):
        _write(target, datasets=bad)
    assert file_sha256(target) == before
    # an exception while the temporary file is open (after data were written) leaves no stray file
    orig = h5py.File.flush

    def failing_flush(self):
        raise KeyboardInterrupt("killed mid-write")

    h5py.File.flush = failing_flush
    try:
        with pytest.raises(KeyboardInterrupt):
            _write(target, params={"kind": "other"})
    finally:
        h5py.File.flush = orig
    assert file_sha256(target) == before
    assert sorted(p.name for p in target.parent.iterdir()) == ["mdp.h5"]
    new = tmp_path / "results" / "paper" / "toy" / "new.h5"
    h5py.File.flush = failing_flush
    try:
        with pytest.raises(KeyboardInterrupt):
            _write(new)
    finally:
        h5py.File.flush = orig
    assert not new.exists()


def test_truncated_file_named_error(tmp_path):
    p = _write(tmp_path / "results" / "paper" / "toy" / "mdp.h5")
    data = p.read_bytes()
    p.write_bytes(data[: len(data) // 2])
    with pytest.raises(ArtifactError, match=r"mdp\.h5.*(truncated or corrupt)"):
        read_artifact(p)


def test_corrupt_data_detected_by_content_hash(tmp_path):
    p = _write(tmp_path / "results" / "paper" / "toy" / "mdp.h5")
    with h5py.File(p, "r+") as f:
        f["R"][0, 0] = 123.0
    with pytest.raises(ArtifactError, match=r"mdp\.h5: content hash mismatch"):
        read_artifact(p)


def test_garbage_and_missing_files(tmp_path):
    g = tmp_path / "garbage.h5"
    g.write_bytes(b"not an hdf5 file at all" * 10)
    with pytest.raises(ArtifactError, match="garbage.h5: not a readable HDF5 file"):
        read_artifact(g)
    with pytest.raises(ArtifactError, match="does not exist"):
        read_artifact(tmp_path / "nope.h5")
    with h5py.File(tmp_path / "foreign.h5", "w") as f:
        f["x"] = 1
    with pytest.raises(ArtifactError, match="foreign.h5: missing provenance"):
        read_artifact(tmp_path / "foreign.h5")


def test_wrong_stage_and_schema(tmp_path):
    p = _write(tmp_path / "results" / "paper" / "toy" / "mdp.h5")
    with pytest.raises(ArtifactError, match="is a 'mdp' artifact, expected 'metric'"):
        read_artifact(p, "metric")
    with pytest.raises(ArtifactError, match="missing dataset 'R'"):
        _write(tmp_path / "bad.h5", datasets={"P": np.ones((1, 1, 1)), "state_labels": ["a"], "action_names": ["b"]})
    with h5py.File(p, "r+") as f:
        f.attrs["schema_version"] = 99
    with pytest.raises(ArtifactError, match="schema version 99"):
        read_artifact(p)


def test_load_mdp_validates(tmp_path):
    p = _write(
        tmp_path / "results" / "paper" / "toy" / "mdp.h5",
        datasets={
            "P": np.full((2, 1, 2), 0.6),
            "R": np.array([[1.0], [0.0]]),
            "state_labels": ["a", "b"],
            "action_names": ["go"],
        },
    )
    with pytest.raises(ArtifactError, match=r"mdp\.h5: P is not row-stochastic"):
        load_mdp(p)
