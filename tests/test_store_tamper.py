"""Rewriting any attribute of an artifact in place (h5py, the file stays a valid HDF5 file) is caught
on read by the content hash: every provenance attribute (``rdabs.store.PROVENANCE_ATTRS``) and every
attribute of every stage's schema (``rdabs.store.STAGE_SCHEMAS``), one at a time."""

import json
import shutil

import h5py
import numpy as np
import pytest

from rdabs import store
from rdabs.store import PROVENANCE_ATTRS, STAGE_SCHEMAS, ArtifactError, read_artifact, write_artifact


def _value_for(name: str, i: int):
    """A stage attribute value of the kinds the stages write (float, int, bool, string)."""
    return [0.25 + i, 3 + i, True, f"text-{i}"][i % 4]


def _artifact(tmp_path, stage: str):
    """A small artifact of ``stage`` with every required dataset and attribute of its schema."""
    schema = STAGE_SCHEMAS[stage]
    datasets = {}
    for name, ndim in schema["datasets"].items():
        arr = np.arange(2**ndim, dtype=np.float64).reshape((2,) * ndim) / 7.0
        node = datasets
        *groups, leaf = name.split("/")
        for g in groups:
            node = node.setdefault(g, {})
        node[leaf] = arr
    attrs = {a: _value_for(a, i) for i, a in enumerate(schema["attrs"])}
    path = tmp_path / "results" / "paper" / "toy" / f"{stage}.h5"
    write_artifact(
        path,
        stage=stage,
        variant="paper",
        domain="toy",
        params={"tol": 1e-4, "ladder": [0, 5, 10], "name": "toy"},
        datasets=datasets,
        attrs=attrs,
        source_hash="0" * 64,
    )
    read_artifact(path, stage)  # the untouched file reads back
    return path


def _tampered(v):
    """A different value of the same kind: a float moved by one ulp, an int by one, a bool flipped,
    a JSON document with one value changed, a string with one character changed."""
    if isinstance(v, bytes):
        v = v.decode()
    if isinstance(v, str):
        try:
            doc = json.loads(v)
        except json.JSONDecodeError:
            return v[:-1] + ("x" if v[-1:] != "x" else "y") if v else "x"
        if isinstance(doc, dict) and doc:
            k = sorted(doc)[0]
            doc[k] = [doc[k], "tampered"]
        else:
            doc = {"tampered": doc}
        return store.canonical_json(doc)
    if isinstance(v, np.uint8):  # bools are stored as uint8
        return np.uint8(1 - int(v))
    if isinstance(v, (np.floating, float)):
        return np.nextafter(np.float64(v), np.inf)
    if isinstance(v, (np.integer, int)):
        return np.int64(v) + 1
    raise AssertionError(f"unexpected attribute type {type(v)}")


@pytest.mark.parametrize("stage", sorted(STAGE_SCHEMAS))
def test_every_attribute_rewritten_in_place_is_detected(tmp_path, stage):
    path = _artifact(tmp_path, stage)
    with h5py.File(path, "r") as f:
        names = sorted(f.attrs.keys())
    assert set(PROVENANCE_ATTRS) | set(STAGE_SCHEMAS[stage]["attrs"]) <= set(names)
    for name in names:
        copy = tmp_path / f"tampered-{name}.h5"
        shutil.copyfile(path, copy)
        with h5py.File(copy, "r+") as f:
            old = f.attrs[name]
            f.attrs.modify(name, _tampered(old))
            assert repr(f.attrs[name]) != repr(old), name
        if name == "schema_version":
            # the version is checked before the content (an old file is told to be rebuilt); the
            # content hash covers it all the same
            with pytest.raises(ArtifactError, match="schema version"):
                read_artifact(copy)
            art = read_artifact(path)
            raw = {k: (np.uint8(v) if isinstance(v, bool) else v) for k, v in art.attrs.items()}
            raw[name] = raw[name] + 1
            assert store._content_hash(art.datasets, raw) != art.attrs["content_sha256"]
            continue
        with pytest.raises(ArtifactError, match=r"content hash mismatch"):
            read_artifact(copy)


def test_params_and_their_hash_rewritten_together_are_detected(tmp_path):
    """Rewriting the parameters and their hash consistently (the way a job with other parameters
    would have written them) still fails: the content hash covers both."""
    path = _artifact(tmp_path, "metric")
    params = {"tol": 1e-3, "ladder": [0, 5, 10], "name": "toy"}
    with h5py.File(path, "r+") as f:
        f.attrs.modify("params_json", store.canonical_json(params))
        f.attrs.modify("params_hash", store.params_hash(params))
    with pytest.raises(ArtifactError, match=r"metric\.h5: content hash mismatch"):
        read_artifact(path)
