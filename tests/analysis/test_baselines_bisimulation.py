"""State bisimulation by partition refinement (rdabs.analysis.baselines, docs/method.md#state-bisimulation)."""

import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rdabs.analysis import baselines as bl

# ---------------------------------------------------------------- independent references / generators


def naive_bisimulation(P, R, tol=1e-9):
    """O(S^2)-per-round reference: pairwise comparison with block representatives."""
    S, A, _ = P.shape
    labels = np.full(S, -1)
    reps = []
    for s in range(S):
        for b, t in enumerate(reps):
            if np.all(np.abs(R[s] - R[t]) <= tol):
                labels[s] = b
                break
        else:
            reps.append(s)
            labels[s] = len(reps) - 1
    while True:
        nb = labels.max() + 1
        M = np.stack([P[:, :, labels == b].sum(axis=2) for b in range(nb)], axis=2)  # (S, A, nb)
        new = np.full(S, -1)
        reps = []
        for s in range(S):
            for b, t in enumerate(reps):
                if labels[s] == labels[t] and np.all(np.abs(M[s] - M[t]) <= tol):
                    new[s] = b
                    break
            else:
                reps.append(s)
                new[s] = len(reps) - 1
        if new.max() == labels.max():
            return bl.canonical_labels(new)
        labels = new


def planted_copies(seed, S0, A, max_copies, reward_levels=None, deterministic=False):
    """Random base MDP, each base state duplicated 1..max_copies times with random splits of the
    incoming mass among the copies, states shuffled. Returns P, R, planted labels (base ids)."""
    rng = np.random.default_rng(seed)
    P0 = rng.dirichlet(np.full(S0, 0.7), size=(S0, A))
    if deterministic:
        P0 = np.eye(S0)[rng.integers(0, S0, size=(S0, A))]
    if reward_levels is None:
        R0 = rng.random((S0, A))
    else:
        R0 = rng.integers(0, reward_levels, size=(S0, A)).astype(float)
    counts = rng.integers(1, max_copies + 1, size=S0)
    k = np.repeat(np.arange(S0), counts)
    k = k[rng.permutation(k.size)]
    S = k.size
    members = [np.flatnonzero(k == j) for j in range(S0)]
    P = np.zeros((S, A, S))
    for s in range(S):
        for a in range(A):
            for j in range(S0):
                w = rng.dirichlet(np.ones(members[j].size))
                if deterministic:
                    w = np.eye(members[j].size)[rng.integers(0, members[j].size)]
                P[s, a, members[j]] = P0[k[s], a, j] * w
    R = R0[k]
    return P, R, k


def rational_mdp(seed, S, A, q=2, reward_levels=2):
    """Probabilities that are multiples of 1/q and few reward levels: many nontrivial bisimulations."""
    rng = np.random.default_rng(seed)
    P = np.zeros((S, A, S))
    for s in range(S):
        for a in range(A):
            targets = rng.integers(0, S, size=q)
            np.add.at(P[s, a], targets, 1.0 / q)
    R = rng.integers(0, reward_levels, size=(S, A)).astype(float)
    return P, R


# ---------------------------------------------------------------- tests


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("reward_levels", [None, 2])
def test_planted_copies_are_found_exactly(seed, reward_levels):
    P, R, k = planted_copies(seed, S0=7, A=3, max_copies=4, reward_levels=reward_levels)
    res = bl.state_bisimulation_result(P, R)
    np.testing.assert_array_equal(res.labels, bl.canonical_labels(k))
    assert res.n_blocks == 7
    assert res.rate == pytest.approx(7 / P.shape[0])
    if reward_levels == 2:  # rewards alone cannot separate all 7 base states
        assert bl.n_blocks(bl.canonical_labels(np.unique(R, axis=0, return_inverse=True)[1].ravel())) < 7
        assert res.rounds >= 2


@pytest.mark.parametrize("seed", range(4))
def test_result_is_stable_and_a_bisimulation(seed):
    P, R, _ = planted_copies(100 + seed, S0=9, A=2, max_copies=3, reward_levels=2)
    lab = bl.state_bisimulation(P, R)
    np.testing.assert_array_equal(bl.refine_once(P, lab), lab)  # one more round changes nothing
    assert bl.is_bisimulation(P, R, lab)
    # merging any two blocks breaks the bisimulation property or the reward condition... the coarsest
    # is checked against the naive reference instead:
    np.testing.assert_array_equal(lab, naive_bisimulation(P, R))


def test_hand_example_distance_to_goal():
    # one action: 0,1 -> 2 -> 5; 3 -> 4 -> 5; 5 absorbing with reward 1
    P = np.zeros((6, 1, 6))
    for s, t in [(0, 2), (1, 2), (2, 5), (3, 4), (4, 5), (5, 5)]:
        P[s, 0, t] = 1.0
    R = np.zeros((6, 1))
    R[5, 0] = 1.0
    np.testing.assert_array_equal(bl.state_bisimulation(P, R), [0, 0, 1, 0, 1, 2])


def test_uniform_rewards_collapse_to_one_block():
    rng = np.random.default_rng(3)
    P = rng.dirichlet(np.ones(10), size=(10, 3))
    R = np.full((10, 3), 0.25)
    np.testing.assert_array_equal(bl.state_bisimulation(P, R), np.zeros(10))


def test_not_bisimilar_when_block_masses_differ():
    # states 0 and 1 have the same reward but 0 goes to the rewarding state 2 with mass 0.5, 1 with 0.4
    P = np.zeros((4, 1, 4))
    P[0, 0, [2, 3]] = [0.5, 0.5]
    P[1, 0, [2, 3]] = [0.4, 0.6]
    P[2, 0, 2] = 1.0
    P[3, 0, 3] = 1.0
    R = np.array([[0.0], [0.0], [1.0], [0.0]])
    lab = bl.state_bisimulation(P, R)
    assert lab[0] != lab[1]
    assert lab[0] != lab[3] and lab[1] != lab[3]


def test_rounding_decimals():
    # masses 0.3 vs 0.3 + 1e-12 are equal at 9 decimals; 0.3 vs 0.3 + 1e-6 are not
    def mdp(eps):
        P = np.zeros((4, 1, 4))
        P[0, 0, [2, 3]] = [0.3, 0.7]
        P[1, 0, [2, 3]] = [0.3 + eps, 0.7 - eps]
        P[2, 0, 2] = 1.0
        P[3, 0, 3] = 1.0
        R = np.array([[0.0], [0.0], [1.0], [0.0]])
        return P, R

    lab = bl.state_bisimulation(*mdp(1e-12))
    assert lab[0] == lab[1]
    lab = bl.state_bisimulation(*mdp(1e-6))
    assert lab[0] != lab[1]
    lab = bl.state_bisimulation(*mdp(1e-6), decimals=4)
    assert lab[0] == lab[1]


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), S=st.integers(1, 10), A=st.integers(1, 3), q=st.sampled_from([1, 2, 4]))
def test_agrees_with_naive_reference_on_rational_mdps(seed, S, A, q):
    P, R = rational_mdp(seed, S, A, q=q)
    lab = bl.state_bisimulation(P, R)
    np.testing.assert_array_equal(lab, naive_bisimulation(P, R))
    np.testing.assert_array_equal(bl.refine_once(P, lab), lab)
    assert bl.is_bisimulation(P, R, lab)
    assert lab.dtype == np.int64 and lab[0] == 0


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_permutation_equivariance(seed):
    P, R = rational_mdp(seed, 8, 2, q=2)
    perm = np.random.default_rng(seed).permutation(8)
    Pp = P[perm][:, :, perm]
    Rp = R[perm]
    lab = bl.state_bisimulation(P, R)
    labp = bl.state_bisimulation(Pp, Rp)
    np.testing.assert_array_equal(labp, bl.canonical_labels(lab[perm]))


def test_canonical_labels():
    np.testing.assert_array_equal(bl.canonical_labels([5, 5, 2, 9, 2]), [0, 0, 1, 2, 1])
    with pytest.raises(ValueError, match="1-D"):
        bl.canonical_labels(np.zeros((2, 2)))


def test_is_bisimulation_rejects_a_bad_partition():
    P, R, k = planted_copies(7, S0=5, A=2, max_copies=3)
    assert bl.is_bisimulation(P, R, k)
    bad = k.copy()
    bad[bad == 1] = 0  # merge two distinct base states
    assert not bl.is_bisimulation(P, R, bad)


def test_input_validation():
    with pytest.raises(ValueError, match=r"shape \(S, A, S\)"):
        bl.state_bisimulation(np.zeros((3, 2, 4)), np.zeros((3, 2)))
    with pytest.raises(ValueError, match="R must have shape"):
        bl.state_bisimulation(np.ones((3, 1, 3)) / 3, np.zeros((3, 2)))
    with pytest.raises(ValueError, match="decimals"):
        bl.state_bisimulation(np.ones((3, 1, 3)) / 3, np.zeros((3, 1)), decimals=-1)
    P = np.ones((3, 1, 3)) / 3
    P[0, 0, 0] = np.nan
    with pytest.raises(ValueError, match=r"state_bisimulation: P\[0, 0, 0\] is not finite: nan"):
        bl.state_bisimulation(P, np.zeros((3, 1)))


def test_log_lines_and_speed_taxi_sized():
    # deterministic random MDP of Taxi's size (501 states, 6 actions); generically no bisimilar pairs
    rng = np.random.default_rng(11)
    S, A = 501, 6
    P = np.zeros((S, A, S))
    P[np.arange(S)[:, None], np.arange(A)[None, :], rng.integers(0, S, size=(S, A))] = 1.0
    R = rng.integers(0, 3, size=(S, A)).astype(float)
    lines = []
    t0 = time.perf_counter()
    lab = bl.state_bisimulation(P, R, log=lines.append)
    dt = time.perf_counter() - t0
    assert dt < 5.0
    assert lines and "blocks" in lines[-1]
    np.testing.assert_array_equal(lab, naive_bisimulation(P, R))


def test_rates():
    assert bl.state_bisimulation_rate(np.arange(416), 416) == 1.0
    assert bl.state_bisimulation_rate(208, 416) == 0.5
    assert bl.homomorphism_rate(1584, 1664) == pytest.approx(0.9519, abs=1e-4)
    assert bl.state_bisimulation_rate(np.array([0, 0, 1]), 3) == pytest.approx(2 / 3)
    with pytest.raises(ValueError, match="n_pairs"):
        bl.homomorphism_rate(3, 0)


# ---------------------------------------------------------------- agreement with the same-action metric


def ferns_same_action_rho(P, R, gamma=0.9, tol=1e-12, max_iter=2000):
    """Same-action Ferns state metric rho(s,u) = max_a |r(s,a) - r(u,a)| + gamma W_rho(P_sa, P_ua)
    (variant (a) of docs/method.md#ground-costs), Picard iteration from 0; W by exact network simplex (POT)."""
    import ot

    S, A, _ = P.shape
    rho = np.zeros((S, S))
    det = np.all(np.isclose(P.max(axis=2), 1.0))
    succ = P.argmax(axis=2) if det else None
    for _ in range(max_iter):
        new = np.zeros((S, S))
        for s in range(S):
            for u in range(s + 1, S):
                best = 0.0
                for a in range(A):
                    if det:
                        w = rho[succ[s, a], succ[u, a]]
                    else:
                        w = ot.emd2(P[s, a], P[u, a], rho)
                    best = max(best, abs(R[s, a] - R[u, a]) + gamma * w)
                new[s, u] = new[u, s] = best
        if np.max(np.abs(new - rho)) < tol:
            return new
        rho = new
    return rho


@pytest.mark.parametrize("seed", range(5))
def test_zero_set_of_same_action_metric_deterministic(seed):
    P, R, k = planted_copies(1000 + seed, S0=6, A=2, max_copies=3, reward_levels=2, deterministic=True)
    rho = ferns_same_action_rho(P, R)
    zero_labels, _ = bl.homomorphism_components(rho)  # components of {rho <= 1e-8 max(1, max rho)}
    lab = bl.state_bisimulation(P, R)
    np.testing.assert_array_equal(lab, zero_labels)
    # the planted copies are bisimilar (the base MDP may collapse further): k refines lab
    assert all(np.unique(lab[k == j]).size == 1 for j in np.unique(k))
    assert 1 < lab.max() + 1 < P.shape[0]


def test_zero_set_of_same_action_metric_stochastic_planted():
    pytest.importorskip("ot")
    P, R, k = planted_copies(21, S0=4, A=2, max_copies=2, reward_levels=2)
    rho = ferns_same_action_rho(P, R, gamma=0.8, tol=1e-10, max_iter=300)
    zero_labels, _ = bl.homomorphism_components(rho)
    lab = bl.state_bisimulation(P, R)
    np.testing.assert_array_equal(lab, zero_labels)
    np.testing.assert_array_equal(lab, bl.canonical_labels(k))


def _compute_metric():
    try:
        from rdabs.metric import compute_metric
    except Exception as exc:  # the metric helper's module may not exist yet
        pytest.skip(f"rdabs.metric.compute_metric unavailable: {exc}")
    return compute_metric


@pytest.mark.parametrize("deterministic, seed", [(True, 0), (True, 1), (False, 2)])
def test_zero_set_of_package_same_action_metric(deterministic, seed):
    compute_metric = _compute_metric()
    S0 = 6 if deterministic else 4
    P, R, k = planted_copies(
        2000 + seed, S0=S0, A=2, max_copies=3 if deterministic else 2, reward_levels=2, deterministic=deterministic
    )
    res = compute_metric(P, R, 0.9, ground_cost="same_action", tol=1e-12, max_iter=5000)
    zero_labels, _ = bl.homomorphism_components(res.rho)
    np.testing.assert_array_equal(bl.state_bisimulation(P, R), zero_labels)


@pytest.mark.parametrize(
    "name, kw", [("four_rooms", {}), ("taxi", {}), ("doorkey", {})] + [("sysadmin", {"n": N}) for N in range(2, 8)]
)
@pytest.mark.parametrize("atol", [None, 1e-9])
def test_paper_domains_have_no_bisimilar_states(name, kw, atol):
    """Table 1 / docs/method.md#state-bisimulation: 416/416, 501/501, 233/233 (and every SysAdmin ring): rate 1.0."""
    try:
        from rdabs import domains

        mdp = domains.build(name, **kw)
    except Exception as exc:
        pytest.skip(f"rdabs.domains.build({name!r}) unavailable: {exc}")
    res = bl.state_bisimulation_result(mdp.P, mdp.R, atol=atol)
    assert res.n_blocks == mdp.P.shape[0] and res.rate == 1.0


def _two_state_mdp(m0, m1):
    P = np.zeros((4, 1, 4))
    P[0, 0, [2, 3]] = [m0, 1 - m0]
    P[1, 0, [2, 3]] = [m1, 1 - m1]
    P[2, 0, 2] = 1.0
    P[3, 0, 3] = 1.0
    R = np.array([[0.0], [0.0], [1.0], [0.0]])
    return P, R


def test_rounding_boundary_straddle_and_atol_mode():
    # 2^-10 = 0.0009765625 has a 5 in the 10th decimal: one ulp decides the rounding at 9 decimals
    m = 2.0**-10
    P, R = _two_state_mdp(m, np.nextafter(m, 1.0))
    lab = bl.state_bisimulation(P, R)
    assert lab[0] != lab[1]  # documented limitation of the published rounding rule
    lab = bl.state_bisimulation(P, R, atol=1e-9)
    assert lab[0] == lab[1]
    assert bl.is_bisimulation(P, R, lab)
    # atol mode still separates genuinely different masses
    P, R = _two_state_mdp(0.3, 0.3 + 1e-6)
    assert len(set(bl.state_bisimulation(P, R, atol=1e-9)[:2])) == 2
    with pytest.raises(ValueError, match="atol"):
        bl.state_bisimulation(P, R, atol=0.0)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), S=st.integers(1, 10), A=st.integers(1, 3), q=st.sampled_from([1, 2, 4]))
def test_atol_mode_agrees_with_naive_reference(seed, S, A, q):
    P, R = rational_mdp(seed, S, A, q=q)
    lab = bl.state_bisimulation(P, R, atol=1e-9)
    np.testing.assert_array_equal(lab, naive_bisimulation(P, R))
    np.testing.assert_array_equal(bl.refine_once(P, lab, atol=1e-9), lab)


@pytest.mark.parametrize("seed", range(3))
def test_atol_mode_planted_copies(seed):
    P, R, k = planted_copies(300 + seed, S0=7, A=3, max_copies=4, reward_levels=2)
    np.testing.assert_array_equal(bl.state_bisimulation(P, R, atol=1e-9), bl.canonical_labels(k))
