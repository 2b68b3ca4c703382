"""The auto ladder rule (docs/method.md#auto-ladder): the soft-assignment distortion against a brute
force, its monotonicity, beta_max's defining property, its scaling with the metric, and the
Blahut-Arimoto distortion at beta_max."""

import math

import numpy as np
import pytest
from choice_layout import layout
from hypothesis import given, settings
from hypothesis import strategies as st

from rdabs.rd import fit_flat, information_diagnostics
from rdabs.rd.ladder import auto_beta_max, auto_ladder, soft_distortion


def random_metric(n, seed, scale=1.0):
    """A pseudometric on n points: Euclidean distances of random points (zero diagonal)."""
    x = np.random.default_rng(seed).uniform(0, 1, (n, 3))
    return scale * np.sqrt(((x[:, None, :] - x[None, :, :]) ** 2).sum(-1))


def brute_soft_distortion(d, beta):
    n = d.shape[0]
    total = 0.0
    for x in range(n):
        w = [math.exp(-beta * d[x, z]) for z in range(n)]
        total += sum(wz * d[x, z] for wz, z in zip(w, range(n))) / sum(w)
    return total / n


@pytest.mark.parametrize("beta", [0.0, 0.3, 2.0, 17.0])
def test_soft_distortion_against_a_brute_force(beta):
    d = random_metric(23, 1)
    assert soft_distortion(d, beta, chunk=5) == pytest.approx(brute_soft_distortion(d, beta), rel=1e-12)
    assert soft_distortion(d, 0.0) == pytest.approx(d.mean(), rel=1e-14)


@settings(max_examples=40, deadline=None)
@given(st.integers(2, 30), st.integers(0, 10**6), st.floats(0, 50), st.floats(0, 50))
def test_soft_distortion_decreases_in_beta(n, seed, b1, b2):
    d = random_metric(n, seed)
    lo, hi = sorted((b1, b2))
    assert soft_distortion(d, hi) <= soft_distortion(d, lo) + 1e-12


@settings(max_examples=25, deadline=None)
@given(st.integers(3, 25), st.integers(0, 10**6), st.sampled_from([0.003, 0.01, 0.05]))
def test_beta_max_is_the_first_beta_with_small_distortion_rounded_up(n, seed, f):
    d = random_metric(n, seed)
    beta_max, info = auto_beta_max(d, f)
    target = f * d.mean()
    star = info["beta_star"]
    assert soft_distortion(d, star) <= target < soft_distortion(d, star * (1 - 1e-6))
    assert star * (1 - 1e-6) <= beta_max <= 1.1 * star  # two significant digits, rounded up
    mantissa = f"{beta_max:.1e}"  # e.g. "2.1e+01": two digits say it all
    assert float(mantissa) == beta_max
    if beta_max >= star:
        assert soft_distortion(d, beta_max) <= target


@settings(max_examples=25, deadline=None)
@given(st.integers(3, 20), st.integers(0, 10**6), st.sampled_from([1e-3, 0.37, 1.0, 250.0]))
def test_beta_star_scales_inversely_with_the_metric(n, seed, c):
    d = random_metric(n, seed)
    _, a = auto_beta_max(d)
    _, b = auto_beta_max(c * d)
    assert b["beta_star"] == pytest.approx(a["beta_star"] / c, rel=1e-6)


def test_zero_metric_gives_the_single_beta_zero():
    beta_max, info = auto_beta_max(np.zeros((4, 4)))
    assert beta_max == 0.0 and info["mean_d"] == 0.0
    assert auto_ladder(beta_max, 11) == [0.0]


def test_ladders_are_evenly_spaced_and_nested():
    fixed, adaptive = auto_ladder(21.0, 11), auto_ladder(21.0, 21)
    assert fixed == [0.0, 2.1, 4.2, 6.3, 8.4, 10.5, 12.6, 14.7, 16.8, 18.9, 21.0]
    assert len(adaptive) == 21 and adaptive[0] == 0.0 and adaptive[-1] == 21.0
    assert set(fixed) <= set(adaptive)
    assert set(auto_ladder(0.16, 11)) <= set(auto_ladder(0.16, 21))
    with pytest.raises(ValueError, match="points must be an integer >= 2"):
        auto_ladder(1.0, 1)


@pytest.mark.parametrize("case", ["frozenlake4", "random_sparse"])
def test_blahut_arimoto_distortion_at_beta_max_is_near_zero(case):
    """The rule's promise, checked with the solver itself: at beta_max the fitted distortion is a
    small fraction of its beta = 0 value (measured 1.1 % to 1.8 % on the example domains, f = 1 %)."""
    from rdabs.domains import from_file, from_gymnasium
    from rdabs.metric import compute_metric

    if case == "frozenlake4":
        m = from_gymnasium.build({"id": "FrozenLake-v1", "kwargs": {"map_name": "4x4"}}, name="x", gamma=0.95)
    else:
        m = from_file.random_sparse_mdp(30, 3, n_successors=3, seed=2)
    d = compute_metric(
        m.P, m.R, m.gamma, **layout(m), ground_cost="hausdorff", wasserstein="auto", tol=1e-9, max_iter=10**5
    ).d
    beta_max, _ = auto_beta_max(d, 0.01)

    def ba_distortion(beta):
        fit = fit_flat(d, beta, max_outer=200, max_inner=50)
        return information_diagnostics(fit.encoder, fit.decoder, d, m.row_groups)["distortion"]

    assert ba_distortion(beta_max) <= 0.025 * ba_distortion(0.0)


def test_ladder_stage_writes_the_rule_s_ladders(tmp_path):
    from rdabs.stages import ladder, mdp, metric

    root = tmp_path / "results"
    base = root / "v" / "lake"
    log = lambda m: None  # noqa: E731
    spec = {"kind": "gymnasium", "spec": {"id": "FrozenLake-v1", "kwargs": {"map_name": "4x4"}}, "gamma": 0.95}
    mdp.run({}, {"h5": str(base / "mdp.h5")}, spec, variant="v", domain="lake", log=log, results_root=str(root))
    mp = {
        "ground_cost": "hausdorff",
        "wasserstein": "auto",
        "iteration": "rho",
        "tol": 1e-9,
        "max_iter": 10**5,
        "certify": False,
    }
    metric.run(
        {"mdp": str(base / "mdp.h5")},
        {"h5": str(base / "metric.h5")},
        mp,
        variant="v",
        domain="lake",
        log=log,
        results_root=str(root),
    )
    params = {
        "fixed": "auto",
        "adaptive": [0, 7.5],
        "fixed_points": 5,
        "adaptive_points": 9,
        "distortion_fraction": 0.01,
    }
    inputs = {"mdp": str(base / "mdp.h5"), "metric": str(base / "metric.h5")}
    out = ladder.run(
        inputs, {"h5": str(base / "ladder.h5")}, params, variant="v", domain="lake", log=log, results_root=str(root)
    )
    from rdabs.store import read_artifact, read_metric

    beta_max, _ = auto_beta_max(read_metric(base / "metric.h5")["d"], 0.01)
    assert ladder.read_ladders(out) == {"fixed": auto_ladder(beta_max, 5), "adaptive": [0.0, 7.5]}
    assert read_artifact(out, "ladder").attrs["beta_max"] == beta_max == 95.0
    with pytest.raises(ValueError, match="unknown ladder rule 'automatic'"):
        ladder.expand("automatic", 1.0, 3)


def lifted(seed, n_q, max_size):
    """A quotient metric ``(n_q, n_q)``, class sizes ``w`` and the ``(n, n)`` lift ``d[x, z] =
    d_q[c(x), c(z)]`` with the pairs of the classes shuffled."""
    rng = np.random.default_rng(seed)
    d_q = random_metric(n_q, seed)
    w = rng.integers(1, max_size + 1, size=n_q)
    cc = rng.permutation(np.repeat(np.arange(n_q), w))
    return d_q, w, d_q[np.ix_(cc, cc)]


@settings(max_examples=30, deadline=None)
@given(st.integers(1, 12), st.integers(1, 5), st.integers(0, 10**6), st.floats(0, 40), st.integers(1, 7))
def test_weighted_soft_distortion_is_the_soft_distortion_of_the_lift(n_q, max_size, seed, beta, chunk):
    d_q, w, d = lifted(seed, n_q, max_size)
    want = soft_distortion(d, beta)
    assert soft_distortion(d_q, beta, weights=w, chunk=chunk) == pytest.approx(want, rel=1e-12, abs=1e-300)
    assert soft_distortion(d_q, beta, weights=np.ones(n_q)) == pytest.approx(soft_distortion(d_q, beta), rel=1e-12)


@settings(max_examples=20, deadline=None)
@given(st.integers(2, 10), st.integers(2, 5), st.integers(0, 10**6), st.sampled_from([0.003, 0.01, 0.05]))
def test_auto_beta_max_on_a_quotient_is_the_rule_on_its_lift(n_q, max_size, seed, f):
    d_q, w, d = lifted(seed, n_q, max_size)
    beta_max, info = auto_beta_max(d, f)
    beta_max_q, info_q = auto_beta_max(d_q, f, weights=w)
    assert beta_max_q == beta_max
    assert info_q["beta_star"] == pytest.approx(info["beta_star"], rel=1e-6)
    assert info_q["mean_d"] == pytest.approx(d.mean(), rel=1e-12)
    assert info_q["max_d"] == info["max_d"]


def test_weights_are_checked():
    d = random_metric(4, 0)
    with pytest.raises(ValueError, match="one entry per row"):
        soft_distortion(d, 1.0, weights=np.ones(3))
    with pytest.raises(ValueError, match="class sizes >= 1"):
        auto_beta_max(d, weights=[1.0, 0.0, 2.0, 1.0])
