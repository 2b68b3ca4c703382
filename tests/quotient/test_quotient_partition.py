"""The coarsest state bisimulation on the choice layout (rdabs.quotient.refine; docs/method.md#quotient).

References: every set partition checked against the definition in exact rationals (brute force,
S <= 7), plain signature rounds (a different algorithm), planted bisimilar copies, hand examples.
"""

import importlib

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st
from quotient_reference import (
    brute_force_partition,
    naive_partition,
    permute_states,
    planted_layout,
    random_layout,
)

from rdabs.quotient import DEFAULT_ATOL, bisimulation_partition, canonical_labels, check_layout


@pytest.fixture(autouse=True, params=["numpy", "compiled"], scope="module")
def refinement_path(request):
    """Every test of this module on both refinements: numpy rounds (the small models' path) and the
    compiled splitter refinement (larger models), forced through ``NUMPY_MAX_WORK``."""
    mod = importlib.import_module("rdabs.quotient.refine")
    saved = mod.NUMPY_MAX_WORK
    mod.NUMPY_MAX_WORK = (1 << 62) if request.param == "numpy" else -1
    yield request.param
    mod.NUMPY_MAX_WORK = saved


# ------------------------------------------------------------------------------------------------ helpers


def chain(succ, reward, labels=None):
    """A model given by successor lists: ``succ[s]`` = list of (label, {s2: p}) choices."""
    rows, ca, rg, R = [], [], [0], []
    S = len(succ)
    for s, choices in enumerate(succ):
        for a, law in choices:
            row = np.zeros(S)
            for s2, p in law.items():
                row[s2] += p
            rows.append(row)
            ca.append(a)
            R.append(reward[s] if np.ndim(reward[s]) == 0 else reward[s][a])
        rg.append(rg[-1] + len(choices))
    return check_layout(np.array(rg), np.array(ca), sp.csr_array(np.array(rows)), np.array(R, dtype=float))


def two_masses(m0, m1):
    """States 0, 1 with one choice each putting m0 / m1 on the rewarding absorbing state 2, the rest on 3."""
    return chain([[(0, {2: m0, 3: 1 - m0})], [(0, {2: m1, 3: 1 - m1})], [(0, {2: 1.0})], [(0, {3: 1.0})]], [0, 0, 1, 0])


# ------------------------------------------------------------------------------------------------ references


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    S=st.integers(1, 7),
    A=st.integers(1, 3),
    q=st.sampled_from([1, 2, 4]),
    with_initial=st.booleans(),
)
def test_brute_force_coarsest(seed, S, A, q, with_initial):
    lay = random_layout(seed, S, A, q=q, p_enable=0.6, reward_levels=2)
    initial = np.random.default_rng(seed).integers(0, 2, size=S) if with_initial else None
    ref = brute_force_partition(lay, initial)
    for kw in ({}, {"decimals": 9}, {"atol": 1e-9}):
        np.testing.assert_array_equal(bisimulation_partition(*lay, initial=initial, **kw).state_class, ref)


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    S=st.integers(1, 60),
    A=st.integers(1, 4),
    q=st.sampled_from([1, 2, 4]),
    levels=st.integers(1, 3),
)
def test_signature_rounds_reference(seed, S, A, q, levels):
    lay = random_layout(seed, S, A, q=q, p_enable=0.8, reward_levels=levels)
    part = bisimulation_partition(*lay)
    np.testing.assert_array_equal(part.state_class, naive_partition(lay))
    assert part.state_class.dtype == np.int64 and part.state_class[0] == 0


@pytest.mark.parametrize("seed", range(8))
@pytest.mark.parametrize("reward_levels", [None, 2])
def test_planted_copies_are_the_classes(seed, reward_levels):
    lay, k = planted_layout(seed, S0=8, A=3, max_copies=4, reward_levels=reward_levels)
    for kw in ({}, {"decimals": 9}):
        part = bisimulation_partition(*lay, **kw)
        np.testing.assert_array_equal(part.state_class, canonical_labels(k))
        assert part.n_classes == 8


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), S=st.integers(2, 30))
def test_permutation_equivariance(seed, S):
    """Renaming the states renames the classes and nothing else (the numbering is canonical)."""
    lay = random_layout(seed, S, 3, q=2, p_enable=0.7, reward_levels=2)
    perm = np.random.default_rng(seed).permutation(S)
    lab = bisimulation_partition(*lay).state_class
    labp = bisimulation_partition(*permute_states(lay, perm)).state_class
    np.testing.assert_array_equal(labp, canonical_labels(lab[perm]))


def test_canonical_numbering_and_determinism():
    lay, _ = planted_layout(3, S0=10, A=2, max_copies=3)
    a = bisimulation_partition(*lay)
    b = bisimulation_partition(*lay)
    np.testing.assert_array_equal(a.state_class, b.state_class)
    first = np.unique(a.state_class, return_index=True)[1]
    assert np.all(np.diff(first) > 0) and a.state_class[0] == 0  # class c first appears before c+1


# ------------------------------------------------------------------------------------------------ hand examples


def test_markov_chain_distance_to_goal():
    # one label: 0,1 -> 2 -> 5; 3 -> 4 -> 5; 5 absorbing with reward 1 (states at equal distance merge)
    succ = [[(0, {t: 1.0})] for t in (2, 2, 5, 4, 5, 5)]
    lay = chain(succ, [0, 0, 0, 0, 0, 1])
    np.testing.assert_array_equal(bisimulation_partition(*lay).state_class, [0, 0, 1, 0, 1, 2])


def test_labels_are_respected():
    # 0 and 1 have the same two laws under swapped labels; 2 enables only label 0; 3 and 4 absorbing
    d3, d4 = {3: 1.0}, {4: 1.0}
    succ = [[(0, d3), (1, d4)], [(0, d4), (1, d3)], [(0, d3)], [(0, d3)], [(0, d4)]]
    lab = bisimulation_partition(*chain(succ, [0, 0, 0, 1, 0])).state_class
    assert len({lab[0], lab[1], lab[2]}) == 3
    # with the labels in the same order 0 and 1 merge
    succ[1] = [(0, d3), (1, d4)]
    lab = bisimulation_partition(*chain(succ, [0, 0, 0, 1, 0])).state_class
    assert lab[0] == lab[1] != lab[2]


def test_rewards_per_label_are_respected():
    d = {2: 1.0}
    succ = [[(0, d), (1, d)], [(0, d), (1, d)], [(0, d)]]
    same = bisimulation_partition(*chain(succ, [[1.0, 2.0], [1.0, 2.0], 0.0])).state_class
    swapped = bisimulation_partition(*chain(succ, [[1.0, 2.0], [2.0, 1.0], 0.0])).state_class
    assert same[0] == same[1] and swapped[0] != swapped[1]


def test_initial_partition_propagates_to_predecessors():
    # a ring 0 -> 1 -> 2 -> 3 -> 0, no rewards: one class; labelling state 0 apart separates all four
    lay = chain([[(0, {(s + 1) % 4: 1.0})] for s in range(4)], [0, 0, 0, 0])
    np.testing.assert_array_equal(bisimulation_partition(*lay).state_class, [0, 0, 0, 0])
    np.testing.assert_array_equal(bisimulation_partition(*lay, initial=[1, 0, 0, 0]).state_class, [0, 1, 2, 3])
    np.testing.assert_array_equal(bisimulation_partition(*lay, initial=[7, 3, 7, 3]).state_class, [0, 1, 0, 1])


# ------------------------------------------------------------------------------------------------ equality rule


def test_default_tolerance_merges_rounding_noise_only():
    assert DEFAULT_ATOL == 1e-12
    m = 0.1 + 0.2  # 0.30000000000000004: the float sum of two exact masses
    lab = bisimulation_partition(*two_masses(0.3, m)).state_class
    assert lab[0] == lab[1]
    for eps in (1e-11, 1e-9, 1e-6):
        lab = bisimulation_partition(*two_masses(0.3, 0.3 + eps)).state_class
        assert lab[0] != lab[1], eps
    lab = bisimulation_partition(*two_masses(0.3, 0.3 + 1e-10), atol=1e-9).state_class
    assert lab[0] == lab[1]


def test_rounding_mode_and_its_boundary_straddle():
    lab = bisimulation_partition(*two_masses(0.3, 0.3 + 1e-12), decimals=9).state_class
    assert lab[0] == lab[1]
    lab = bisimulation_partition(*two_masses(0.3, 0.3 + 1e-6), decimals=9).state_class
    assert lab[0] != lab[1]
    lab = bisimulation_partition(*two_masses(0.3, 0.3 + 1e-6), decimals=4).state_class
    assert lab[0] == lab[1]
    # 2^-10 has a 5 in the tenth decimal: one ulp decides its rounding at 9 places (a documented limit)
    m = 2.0**-10
    lay = two_masses(m, np.nextafter(m, 1.0))
    lab = bisimulation_partition(*lay, decimals=9).state_class
    assert lab[0] != lab[1]
    lab = bisimulation_partition(*lay).state_class
    assert lab[0] == lab[1]


def test_reward_equality_modes():
    d = {1: 1.0}
    lay = chain([[(0, d)], [(0, d)]], [0.0, 0.0])
    lay = lay._replace(R=np.array([0.5, 0.5 + 1e-13]))
    assert bisimulation_partition(*lay).n_classes == 1
    lay = lay._replace(R=np.array([0.5, 0.5 + 1e-10]))
    assert bisimulation_partition(*lay).n_classes == 2
    assert bisimulation_partition(*lay, decimals=9).n_classes == 1
    lay = lay._replace(R=np.array([-0.0, 0.0]))
    assert bisimulation_partition(*lay, decimals=3).n_classes == 1


def test_mode_arguments():
    lay = two_masses(0.3, 0.3)
    with pytest.raises(ValueError, match="not both"):
        bisimulation_partition(*lay, atol=1e-9, decimals=9)
    for bad in (0.0, -1.0, float("nan"), float("inf"), True, "x"):
        with pytest.raises(ValueError, match="atol"):
            bisimulation_partition(*lay, atol=bad)
    for bad in (-1, 16, 2.5, True):
        with pytest.raises(ValueError, match="decimals"):
            bisimulation_partition(*lay, decimals=bad)
    part = bisimulation_partition(*lay, decimals=7)
    assert part.decimals == 7 and part.atol is None
    part = bisimulation_partition(*lay)
    assert part.atol == DEFAULT_ATOL and part.decimals is None


# ------------------------------------------------------------------------------------------------ cost


def test_work_grows_like_m_log_n_on_a_path(refinement_path):
    """On a path 0 -> 1 -> ... -> L-1 (reward at the end) plain signature rounds need L rounds of L
    states (L^2 work: the numpy path, hence its size limit); splitter refinement that never re-splits
    by the largest piece stays within a small multiple of (m + n) log2 n."""
    counts = {}
    for L in (1024, 4096) if refinement_path == "compiled" else (64, 256):
        succ = [[(0, {min(s + 1, L - 1): 1.0})] for s in range(L)]
        reward = np.zeros(L)
        reward[-1] = 1.0
        part = bisimulation_partition(*chain(succ, reward))
        assert part.n_classes == L
        m = n = L
        if refinement_path == "numpy":
            assert part.rounds == L and part.state_splitters == 0  # one class more per round
            continue
        assert part.rounds == 0
        assert part.work <= 4 * (m + n) * np.log2(L), (L, part.work)
        counts[L] = part.work
    if counts:
        assert counts[4096] < 5 * counts[1024]  # quadrupling L: about 4.8x for L log L, 16x for L^2


def test_progress_lines(refinement_path):
    lines = []
    lay, _ = planted_layout(0, S0=6, A=2, max_copies=3)
    part = bisimulation_partition(*lay, log=lines.append)
    assert len(lines) >= 2 and "classes" in lines[-1] and f"{part.n_classes} classes" in lines[-1]
    assert ("splitters" if refinement_path == "compiled" else f"{part.rounds} rounds") in lines[-1]
    assert ("splitter refinement" if refinement_path == "compiled" else "signature refinement in numpy") in lines[0]
    assert "s)" in lines[-1]


# ------------------------------------------------------------------------------------------------ bad input


def test_bad_input_is_named():
    lay = two_masses(0.3, 0.3)
    rg, ca, P, R = lay
    with pytest.raises(ValueError, match="state 1 owns no choice"):
        bisimulation_partition(np.array([0, 1, 1, 2, 3]), ca[:3], P[:3], R[:3])
    with pytest.raises(ValueError, match=r"row 1 of P \(state 1, action label 0\) sums to"):
        Pb = P.toarray()
        Pb[1, 2] = 0.5
        bisimulation_partition(rg, ca, Pb, R)
    with pytest.raises(ValueError, match=r"P\[0, 3\] is negative"):
        Pb = P.toarray()
        Pb[0, 3] = -0.7
        Pb[0, 2] = 1.7
        bisimulation_partition(rg, ca, Pb, R)
    with pytest.raises(ValueError, match=r"R\[2\] is not finite"):
        bisimulation_partition(rg, ca, P, np.array([0, 0, np.nan, 0]))
    with pytest.raises(ValueError, match="not ordered by action label or repeat one"):
        bisimulation_partition(np.array([0, 2, 3, 4]), np.array([1, 0, 0, 0]), P, R)
    with pytest.raises(ValueError, match=r"P must have shape \(n, S\) = \(4, 4\)"):
        bisimulation_partition(rg, ca, P[:, :3], R)
    with pytest.raises(ValueError, match=r"initial must have shape \(S,\) = \(4,\)"):
        bisimulation_partition(*lay, initial=[0, 1])
    with pytest.raises(ValueError, match=r"choice_action must have shape \(n,\)"):
        bisimulation_partition(rg, ca[:2], P, R)


# ------------------------------------------------------------------------------------------------ the two paths


def test_the_path_follows_the_size_and_small_models_need_no_numba():
    """Within NUMPY_MAX_WORK the refinement runs in numpy rounds and a fresh process refining a small
    model never imports numba; a model whose rounds would take more (a long path: L rounds of L
    states) stops them at the limit and takes the compiled splitter refinement. Both give the
    partition of the domains' models (the default run's quotients) and of a planted model."""
    import subprocess
    import sys

    mod = importlib.import_module("rdabs.quotient.refine")
    saved = mod.NUMPY_MAX_WORK
    try:
        mod.NUMPY_MAX_WORK = 1 << 22  # the default
        L = 3000  # 3000 rounds of 9000: the rounds stop after 466
        succ = [[(0, {min(s + 1, L - 1): 1.0})] for s in range(L)]
        reward = np.zeros(L)
        reward[-1] = 1.0
        lines = []
        big = bisimulation_partition(*chain(succ, reward), log=lines.append)
        assert big.rounds == 0 and big.state_splitters > 0 and big.n_classes == L
        assert any("466 numpy rounds reach the work limit" in ln for ln in lines)
        lay, _ = planted_layout(3, S0=8, A=3, max_copies=4)
        small = bisimulation_partition(*lay)
        assert small.rounds > 0 and small.state_splitters == 0
        from rdabs.domains import build

        for name, kw in (("taxi", {}), ("doorkey", {}), ("sysadmin", {"n": 5})):
            m = build(name, **kw)
            parts = []
            for limit in (1 << 62, -1):
                mod.NUMPY_MAX_WORK = limit
                parts.append(bisimulation_partition(m.row_groups, m.choice_action, m.P, m.R))
            a, b = parts
            assert a.rounds > 0 and b.rounds == 0
            assert np.array_equal(a.state_class, b.state_class) and np.array_equal(a.choice_class, b.choice_class)
            assert a.n_choice_blocks == b.n_choice_blocks
    finally:
        mod.NUMPY_MAX_WORK = saved
    code = (
        "import sys, numpy as np\n"
        "from rdabs.quotient import bisimulation_partition\n"
        "import scipy.sparse as sp\n"
        "P = sp.csr_matrix(np.array([[0.5, 0.5], [0.5, 0.5]]))\n"
        "p = bisimulation_partition(np.array([0, 1, 2]), np.array([0, 0]), P, np.zeros(2))\n"
        "print(p.n_classes, 'numba' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["1", "False"]


def test_a_wide_tolerance_always_takes_the_compiled_path():
    """Gap grouping wider than NUMPY_MAX_ATOL depends on the order of the splits: such a model is never
    refined in numpy, whatever its size, so one model and one atol give one partition."""
    mod = importlib.import_module("rdabs.quotient.refine")
    saved = mod.NUMPY_MAX_WORK
    try:
        mod.NUMPY_MAX_WORK = 1 << 62
        lay, _ = planted_layout(1, S0=5, A=3, max_copies=3)
        assert bisimulation_partition(*lay, atol=0.3).rounds == 0
        assert bisimulation_partition(*lay, atol=1e-9).rounds > 0
        assert bisimulation_partition(*lay, decimals=2).rounds > 0
    finally:
        mod.NUMPY_MAX_WORK = saved
