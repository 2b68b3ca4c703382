"""Helpers of the investigations (rdabs.analysis.investigations.common): the classes of exactly tied
medoid candidates and the relabelling inside them. The investigations themselves run end to end on
the quick workflow run (tests/workflow/test_quick_run.py)."""

import numpy as np
import pytest

from rdabs.analysis.investigations.common import Report, RunArtifacts, identical_column_classes, relabel
from rdabs.analysis.investigations.table1_split_ties import action_first_split, split


def tied_metric():
    # pairs 0,1 coincide; 2 alone; 3,4,5 coincide (identical columns of D)
    pts = np.array([0.0, 0.0, 1.0, 3.0, 3.0, 3.0])
    return np.abs(pts[:, None] - pts[None, :])


def test_identical_column_classes_are_the_zero_distance_groups():
    cls = identical_column_classes(tied_metric())
    assert cls[0] == cls[1] and cls[3] == cls[4] == cls[5]
    assert len({cls[0], cls[2], cls[3]}) == 3


def test_relabel_stays_inside_the_class():
    D = tied_metric()
    cls = identical_column_classes(D)
    members = [np.flatnonzero(cls == c) for c in range(cls.max() + 1)]
    g = np.array([1, 2, 4, 4])
    assert relabel(g, cls, members, "lowest").tolist() == [0, 2, 3, 3]
    assert relabel(g, cls, members, "highest").tolist() == [1, 2, 5, 5]
    # pairs x = s * 2 + a (A = 2): action-major order prefers a = 0 -> pair 4 in {3, 4, 5}
    assert relabel(g, cls, members, "action_major", n_actions=2).tolist() == [0, 2, 4, 4]
    rng = np.random.default_rng(0)
    rep = relabel(g, cls, members, "random_rep", rng)
    assert rep[2] == rep[3] and all(cls[a] == cls[b] for a, b in zip(rep, g))
    code = relabel(np.repeat(4, 200), cls, members, "random_code", np.random.default_rng(1))
    assert set(code) == {3, 4, 5}
    with pytest.raises(ValueError, match="needs rng"):
        relabel(g, cls, members, "random_code")
    with pytest.raises(ValueError, match="how must be one of"):
        relabel(g, cls, members, "median")


def test_both_chain_rules_give_the_same_total():
    rng = np.random.default_rng(3)
    S, A = 4, 3
    nu = rng.random((S * A, 5))
    nu /= nu.sum(axis=1, keepdims=True)
    g = np.array([0, 4, 7, 7, 11])
    a, b = split(nu, g, S, A), action_first_split(nu, g, S, A)
    assert a["total"] == pytest.approx(b["total"], rel=1e-12)
    assert a["state_frac"] * a["action_frac"] == pytest.approx(a["total"], rel=1e-12)


def test_report_is_markdown_without_timings(tmp_path):
    rep = Report("T")
    rep.section("S", [{"a": 1, "b": 0.5}], note="n")
    text = rep.text()
    assert text.startswith("# T\n") and "## S" in text and "| a " in text and "elapsed" not in text
    assert rep.save(tmp_path / "x.md").read_text() == text
    with pytest.raises(FileNotFoundError, match="run the pipeline first"):
        RunArtifacts(tmp_path / "missing")
