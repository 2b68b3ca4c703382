"""The ladder stage on a metric at quotient level (docs/method.md#auto-ladder-quotient): the rule on
the quotient's metric weighted by its class sizes gives the ladders of the rule on the full metric."""

from __future__ import annotations

import numpy as np
import pytest
from test_rd_stage import planted_model, write_inputs

from rdabs.stages import ladder
from rdabs.store import read_artifact

PARAMS = {"fixed": "auto", "adaptive": "auto", "fixed_points": 11, "adaptive_points": 21, "distortion_fraction": 0.01}


@pytest.fixture(scope="module")
def root(tmp_path_factory):
    root = tmp_path_factory.mktemp("ladderq")
    cc = write_inputs(root, *planted_model(seed=5, S0=5, A=2, max_copies=4))
    assert np.bincount(cc).max() > 1 and len(set(np.bincount(cc))) > 1  # classes of different sizes
    return root


def run_ladder(root, metric, lines):
    inputs = {"mdp": str(root / "v/d/mdp.h5"), "metric": str(root / f"v/d/metric_{metric}.h5")}
    out = root / f"v/d/ladder_{metric}.h5"
    ladder.run(inputs, {"h5": str(out)}, PARAMS, variant="v", domain="d", log=lines.append, results_root=root)
    return read_artifact(out, "ladder")


def test_ladder_on_the_quotient_equals_the_ladder_on_the_full_metric(root):
    full_log, quo_log = [], []
    full, quo = run_ladder(root, "full", full_log), run_ladder(root, "quotient", quo_log)
    assert full.attrs["beta_max"] > 0
    for fam in ladder.FAMILIES:
        np.testing.assert_array_equal(quo[f"{fam}_betas"], full[f"{fam}_betas"])
    assert quo.attrs["beta_max"] == full.attrs["beta_max"]
    for k in ("beta_star", "mean_d", "max_d", "soft_distortion_at_beta_max"):
        assert quo.attrs[k] == pytest.approx(full.attrs[k], rel=1e-9)
    assert any("on the quotient" in line for line in quo_log)
    assert not any("on the quotient" in line for line in full_log)
