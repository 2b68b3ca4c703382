"""MDP homomorphism baseline: zero-distance components of the pair metric (rdabs.analysis.baselines, docs/method.md#homomorphism)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rdabs.analysis import baselines as bl


def test_planted_blocks_threshold_and_chains():
    rng = np.random.default_rng(0)
    n = 12
    planted = np.array([0, 1, 0, 2, 1, 3, 3, 0, 4, 5, 5, 2])
    D = rng.uniform(1.0, 5.0, size=(n, n))
    D = (D + D.T) / 2
    same = planted[:, None] == planted[None, :]
    D[same] = 0.0
    dmax = D.max()
    thr = 1e-8 * dmax
    # near-zero noise inside a block is below the threshold -> still merged
    D[0, 2] = D[2, 0] = 0.5 * thr
    # a chain 8 - 9 that is exactly at the threshold merges blocks 4 and 5 (<=, non-strict)
    D[8, 9] = D[9, 8] = thr
    labels, count = bl.homomorphism_components(D)
    expect = planted.copy()
    expect[expect == 5] = 4
    np.testing.assert_array_equal(labels, bl.canonical_labels(expect))
    assert count == 5
    # slightly above the threshold: no merge
    D[8, 9] = D[9, 8] = thr * 1.5
    labels, count = bl.homomorphism_components(D)
    np.testing.assert_array_equal(labels, bl.canonical_labels(planted))
    assert count == 6


def test_transitive_closure_and_asymmetric_D():
    # x0 ~ x1 and x1 ~ x2 (only one orientation given), x0 - x2 far: one component
    D = np.full((4, 4), 3.0)
    np.fill_diagonal(D, 0.0)
    D[0, 1] = 0.0
    D[2, 1] = 0.0
    labels, count = bl.homomorphism_components(D)
    np.testing.assert_array_equal(labels, [0, 0, 0, 1])
    assert count == 2


def test_threshold_uses_max_one():
    # max D < 1 -> threshold is rel_tol itself
    D = np.array([[0.0, 5e-9], [5e-9, 0.0]])
    assert bl.homomorphism_threshold(D) == 1e-8
    assert bl.homomorphism_components(D)[1] == 1
    D = np.array([[0.0, 5e-9, 1.0], [5e-9, 0.0, 1.0], [1.0, 1.0, 0.0]]) * 100  # max 100, thr 1e-6
    assert bl.homomorphism_components(D)[1] == 2


# ---------------------------------------------------------------- mirror-symmetric grid

UP, RIGHT, DOWN, LEFT = range(4)
MOVES = {UP: (-1, 0), RIGHT: (0, 1), DOWN: (1, 0), LEFT: (0, -1)}


def mirror_grid(H=4, W=5, goal=(0, 2), walls=((2, 1), (2, 3))):
    """Deterministic grid, mirror-symmetric about the centre column (W odd, walls mirrored). Entering
    the goal pays 1; the goal is absorbing. Returns P, R, nxt (pair -> next state), mirror maps."""
    cells = [(r, c) for r in range(H) for c in range(W) if (r, c) not in walls]
    idx = {rc: i for i, rc in enumerate(cells)}
    S, A = len(cells), 4
    g = idx[goal]
    P = np.zeros((S, A, S))
    R = np.zeros((S, A))
    nxt = np.zeros(S * A, dtype=int)
    for s, (r, c) in enumerate(cells):
        for a, (dr, dc) in MOVES.items():
            t = (r + dr, c + dc)
            s2 = idx.get(t, s) if s != g else g
            P[s, a, s2] = 1.0
            R[s, a] = 1.0 if (s2 == g and s != g) else 0.0
            nxt[s * A + a] = s2
    sigma = np.array([idx[(r, W - 1 - c)] for (r, c) in cells])
    tau = np.array([UP, LEFT, DOWN, RIGHT])
    return P, R, nxt, sigma, tau


def lax_metric(P, R, nxt, gamma=0.9, tol=1e-14):
    """Deterministic lax-bisimulation pair metric d = |r_x - r_y| + gamma * rho(s'_x, s'_y), rho the
    Hausdorff distance between the action sets (Picard iteration from 0)."""
    S, A, _ = P.shape
    r = R.reshape(-1)
    dr = np.abs(r[:, None] - r[None, :])
    d = np.zeros((S * A, S * A))
    for _ in range(5000):
        D4 = d.reshape(S, A, S, A)
        h = D4.min(axis=3).max(axis=1)  # max_a min_b d((s,a),(t,b))  -> (S, S)
        rho = np.maximum(h, h.T)
        new = dr + gamma * rho[np.ix_(nxt, nxt)]
        if np.max(np.abs(new - d)) < tol:
            return new
        d = new
    raise AssertionError("metric did not converge")


def exact_lax_partition(R, nxt, S, A):
    """Combinatorial coarsest lax bisimulation on pairs (independent of the metric)."""
    r = R.reshape(-1)
    pl = bl.canonical_labels(np.unique(r, return_inverse=True)[1].ravel())
    while True:
        sig = {}
        sl = np.array([sig.setdefault(frozenset(pl[s * A : (s + 1) * A].tolist()), len(sig)) for s in range(S)])
        sig2 = {}
        new = np.array([sig2.setdefault((pl[x], sl[nxt[x]]), len(sig2)) for x in range(S * A)])
        new = bl.canonical_labels(new)
        if new.max() == pl.max():
            return new
        pl = new


def test_mirror_grid_components_contain_orbits_and_match_exact_partition():
    P, R, nxt, sigma, tau = mirror_grid()
    S, A, _ = P.shape
    D = lax_metric(P, R, nxt)
    labels, count = bl.homomorphism_components(D)
    # the planted symmetry: (s, a) and (sigma(s), tau(a)) are in the same component
    mirror = sigma[:, None] * A + tau[None, :]
    np.testing.assert_array_equal(labels.reshape(S, A), labels[mirror])
    n_orbits = len({frozenset((x, int(mirror.reshape(-1)[x]))) for x in range(S * A)})
    assert count <= n_orbits < S * A
    # and exactly the coarsest zero-distance relation
    ref = exact_lax_partition(R, nxt, S, A)
    np.testing.assert_array_equal(labels, ref)
    assert count == ref.max() + 1


def test_asymmetric_grid_breaks_the_mirror():
    P, R, nxt, sigma, tau = mirror_grid(goal=(0, 1))  # off-centre goal: no mirror symmetry
    S, A, _ = P.shape
    labels, _ = bl.homomorphism_components(lax_metric(P, R, nxt))
    mirror = sigma[:, None] * A + tau[None, :]
    assert not np.array_equal(labels.reshape(S, A), labels[mirror])
    np.testing.assert_array_equal(labels, exact_lax_partition(R, nxt, S, A))


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 15), k=st.integers(1, 6))
def test_planted_random_partitions(seed, n, k):
    rng = np.random.default_rng(seed)
    planted = rng.integers(0, k, size=n)
    D = rng.uniform(0.1, 10.0, size=(n, n))
    D = np.minimum(D, D.T)
    D[planted[:, None] == planted[None, :]] = 0.0
    labels, count = bl.homomorphism_components(D)
    np.testing.assert_array_equal(labels, bl.canonical_labels(planted))
    assert count == np.unique(planted).size
    assert bl.homomorphism_rate(count, n) == count / n


def test_counts_over_tolerances_are_monotone():
    rng = np.random.default_rng(5)
    x = rng.random(30)
    D = np.abs(x[:, None] - x[None, :])
    counts = np.array([bl.homomorphism_components(D, t)[1] for t in (1e-12, 1e-6, 1e-3, 1e-2, 1e-1, 1.0)])
    assert np.all(np.diff(counts) <= 0)
    assert counts[0] == 30 and counts[-1] == 1


def test_validation():
    with pytest.raises(ValueError, match="square"):
        bl.homomorphism_components(np.zeros((3, 4)))
    D = np.zeros((3, 3))
    D[1, 2] = np.nan
    with pytest.raises(ValueError, match=r"D\[1, 2\] is not finite"):
        bl.homomorphism_components(D)
    with pytest.raises(ValueError, match="rel_tol"):
        bl.homomorphism_components(np.zeros((2, 2)), rel_tol=-1.0)
