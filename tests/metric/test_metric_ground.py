"""Ground costs from a given pair metric: definitions, exact bottleneck matching, ordering."""

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from metric_reference import ground_ref, ground_ref_choices

from rdabs.conventions import full_layout, layout_from_mask
from rdabs.metric import bottleneck_assignment, hausdorff_state_distance, state_update
from rdabs.metric.ground import (
    compact_actions,
    hausdorff_selection_rows,
    hausdorff_values_rows,
    mirror_upper,
    pair_metric_from_table,
    pair_metric_from_values,
    row_major_pair,
    row_major_rows,
    row_major_rows_array,
    state_update_table,
    update_hausdorff_compact,
    update_selected_rows,
)


def _state_update(d, S, A, gc, **kw):
    return state_update(d, *full_layout(S, A), gc, **kw)


def _random_pair_metric(S, A, seed, ties=False):
    rng = np.random.default_rng(seed)
    X = rng.random((S * A, 2))
    if ties:
        X = np.round(X * 3) / 3
    return np.abs(X[:, None, :] - X[None, :, :]).sum(-1)


@settings(max_examples=200, deadline=None)
@given(
    arrays(
        np.float64,
        st.tuples(st.integers(1, 6), st.just(0)).map(lambda t: (t[0], t[0])),
        elements=st.sampled_from([0.0, 0.5, 1.0, 1.5, 2.0, 3.0]) | st.floats(0, 10),
    )
)
def test_bottleneck_equals_permutation_enumeration(B):
    A = B.shape[0]
    ref = min(max(B[a, ph[a]] for a in range(A)) for ph in itertools.permutations(range(A)))
    assert bottleneck_assignment(B) == ref


def test_bottleneck_eight_actions():
    rng = np.random.default_rng(3)
    for _ in range(5):
        B = rng.integers(0, 20, size=(8, 8)).astype(float)
        ref = min(max(B[a, ph[a]] for a in range(8)) for ph in itertools.permutations(range(8)))
        assert bottleneck_assignment(B) == ref


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("S,A", [(4, 1), (5, 3), (3, 4)])
def test_state_updates_match_definitions(S, A, seed):
    d = _random_pair_metric(S, A, seed, ties=seed % 2 == 1)
    for gc in ("same_action", "matching", "hausdorff"):
        np.testing.assert_allclose(_state_update(d, S, A, gc), ground_ref(d, S, A, gc), atol=0, rtol=0)
    d4 = d.reshape(S, A, S, A)
    DH = np.maximum(d4.min(axis=3).max(axis=1), d4.min(axis=1).max(axis=2))
    np.fill_diagonal(DH, 0.0)
    np.testing.assert_array_equal(hausdorff_state_distance(d, full_layout(S, A)[0]), DH)


@settings(max_examples=80, deadline=None)
@given(st.integers(2, 5), st.integers(1, 4), st.integers(0, 2**31 - 1))
def test_state_updates_on_different_label_sets_match_definitions(S, A, seed):
    """States enabling different label sets: same_action compares equal label sets and puts the
    others at the mismatch value, matching needs equal numbers of choices, hausdorff takes any sets."""
    rng = np.random.default_rng(seed)
    enabled = rng.random((S, A)) < 0.6
    enabled[np.arange(S), rng.integers(0, A, size=S)] = True
    rg, ca, _ = layout_from_mask(enabled)
    n = int(rg[-1])
    X = np.round(rng.random((n, 2)) * 3) / 3
    d = np.abs(X[:, None, :] - X[None, :, :]).sum(-1)
    per_state = [[(int(ca[x]), x) for x in range(rg[s], rg[s + 1])] for s in range(S)]
    for gc in ("same_action", "matching", "hausdorff"):
        got = state_update(d, rg, ca, gc, mismatch=7.5)
        np.testing.assert_array_equal(got, ground_ref_choices(d, per_state, gc, 7.5))
    np.testing.assert_array_equal(hausdorff_state_distance(d, rg), state_update(d, rg, ca, "hausdorff"))
    np.testing.assert_array_equal(
        state_update_table(
            np.abs(X[:, :1] - X[:, :1].T), np.arange(n), np.zeros(n), rg, ca, 1.0, "matching", mismatch=7.5
        ),
        ground_ref_choices(np.abs(X[:, :1] - X[:, :1].T), per_state, "matching", 7.5),
    )


def test_mismatch_needs_a_value():
    enabled = np.array([[True, True], [True, False]])
    rg, ca, _ = layout_from_mask(enabled)
    with pytest.raises(ValueError, match="give mismatch"):
        state_update(np.zeros((3, 3)), rg, ca, "same_action")
    assert state_update(np.zeros((3, 3)), rg, ca, "hausdorff").max() == 0.0


@settings(max_examples=60, deadline=None)
@given(st.integers(2, 6), st.integers(1, 5), st.integers(0, 2**31 - 1))
def test_ordering_hausdorff_matching_same_action(S, A, seed):
    d = _random_pair_metric(S, A, seed)
    h = _state_update(d, S, A, "hausdorff")
    m = _state_update(d, S, A, "matching")
    f = _state_update(d, S, A, "same_action")
    assert np.all(h <= m) and np.all(m <= f)


@pytest.mark.parametrize("seed", range(3))
def test_table_update_and_compact_hausdorff(seed):
    rng = np.random.default_rng(seed)
    S, A, D = 6, 4, 5
    X = rng.random((D, 2))
    T = np.abs(X[:, None] - X[None]).sum(-1)
    idx = rng.integers(0, D, size=(S, A))
    R = rng.integers(0, 2, size=(S, A)).astype(float)
    idx[:, 1] = idx[:, 0]  # duplicated options
    R[:, 1] = R[:, 0]
    n = S * A
    d = np.abs(R.ravel()[:, None] - R.ravel()[None]) + 0.9 * T[idx.ravel()][:, idx.ravel()]
    np.fill_diagonal(d, 0)
    rg, ca = full_layout(S, A)
    for gc in ("same_action", "matching", "hausdorff"):
        np.testing.assert_allclose(
            state_update_table(T, idx.ravel(), R.ravel(), rg, ca, 0.9, gc), _state_update(d, S, A, gc), atol=1e-15
        )
    cnt, oidx, orew = compact_actions(idx.ravel(), R.ravel(), rg)
    assert cnt.max() < A
    np.testing.assert_allclose(
        update_hausdorff_compact(T, cnt, oidx, orew, 0.9), _state_update(d, S, A, "hausdorff"), atol=1e-15
    )
    assert n == d.shape[0]


@pytest.mark.parametrize("seed", range(4))
def test_hausdorff_selection_attains_the_update_and_the_frozen_update_repeats_it(seed):
    """The option pair :func:`hausdorff_selection_rows` selects is an option pair of the two states
    and gives the value of :func:`update_hausdorff_compact` bit for bit (integer tables: many ties),
    for any split of the rows; :func:`update_selected_rows` with the selected plans' CSR rows
    reproduces the update at the rho the table was formed from, bit for bit, and is linear in rho."""
    rng = np.random.default_rng(seed)
    S, A, D, g = 7, 3, 6, 0.9
    idx = rng.integers(0, D, size=(S, A))
    R = rng.integers(0, 3, size=(S, A)).astype(float)
    rg, _ = full_layout(S, A)
    cnt, oidx, orew = compact_actions(idx.ravel(), R.ravel(), rg)
    # a random plan per law pair i < j: sparse nonnegative weights over the raveled (S, S) rho
    plans = {}
    for i, j in zip(*np.triu_indices(D, 1)):
        e = rng.choice(S * S, size=4, replace=False)
        plans[i, j] = (e, rng.dirichlet(np.ones(4)))
    X = rng.integers(0, 4, size=(S, 2)).astype(float)
    rho = np.abs(X[:, None] - X[None]).sum(-1)

    def table(r):
        T = np.zeros((D, D))
        for (i, j), (e, w) in plans.items():
            acc = 0.0
            for c, v in zip(e, w):
                acc += v * r.ravel()[c]
            T[i, j] = T[j, i] = acc
        return T

    T = table(rho)
    ref = update_hausdorff_compact(T, cnt, oidx, orew, g)
    n = S * (S - 1) // 2
    sel = [np.empty(n, np.int64), np.empty(n, np.int64), np.empty(n)]
    for lo, hi in ((0, S), (0, 2), (2, 5), (5, S)):  # the whole range, then a split
        hausdorff_selection_rows(T, cnt, oidx, orew, g, lo, hi, *sel)
    si, sj, sc = sel
    s_of, u_of = np.triu_indices(S, 1)
    for p in range(n):
        s, u = s_of[p], u_of[p]
        assert si[p] in oidx[s, : cnt[s]] and sj[p] in oidx[u, : cnt[u]]
        assert sc[p] + g * T[si[p], sj[p]] == ref[s, u]
    ptr, col, val = [0], [], []
    for p in range(n):
        i, j = min(si[p], sj[p]), max(si[p], sj[p])
        if i != j:
            e = plans[i, j][0]
            col += list(np.minimum(e // S, e % S) * S + np.maximum(e // S, e % S))  # into the upper triangle
            val += list(plans[i, j][1])
        ptr.append(len(col))
    csr = (np.array(ptr), np.array(col, np.int32), np.array(val))
    out, change = np.full((S, S), np.nan), np.full(S, np.nan)
    update_selected_rows(rho, sc, *csr, g, 0, 3, out, change)
    update_selected_rows(rho, sc, *csr, g, 3, S, out, change)
    iu = np.triu_indices(S)
    np.testing.assert_array_equal(out[iu], ref[iu])  # upper triangle and diagonal, bit for bit
    assert np.all(np.isnan(out[np.tril_indices(S, -1)]))  # the lower triangle is never written
    np.testing.assert_array_equal(change, np.max(np.triu(np.abs(ref - rho), 1), axis=1))
    mirror_upper(out)
    np.testing.assert_array_equal(out, ref)
    rho2 = rng.random((S, S))
    rho2 = rho2 + rho2.T
    a, b, c = (np.zeros((S, S)) for _ in range(3))
    for r, o in ((rho, a), (rho2, b), (rho + 2.0 * rho2, c)):
        update_selected_rows(r, sc, *csr, g, 0, S, o, change)
        mirror_upper(o)
    off = ~np.eye(S, dtype=bool)
    K = _constant_part(sc, S)
    np.testing.assert_allclose((c - K)[off], ((a - K) + 2.0 * (b - K))[off], atol=1e-12)


def _constant_part(sc, S):
    """The constant part of the frozen update as an (S, S) symmetric matrix, zero diagonal."""
    M = np.zeros((S, S))
    M[np.triu_indices(S, 1)] = sc
    return M + M.T


def test_ground_errors():
    d = np.zeros((6, 6))
    with pytest.raises(ValueError, match="ground_cost must be one of"):
        _state_update(d, 3, 2, "manhattan")
    with pytest.raises(ValueError, match=r"row_groups\[S\] = 8 must equal the number of choices 6"):
        _state_update(d, 4, 2, "hausdorff")
    bad = d.copy()
    bad[0, 1] = np.nan
    with pytest.raises(ValueError, match=r"d\[0, 1\] is not finite: nan"):
        hausdorff_state_distance(bad, full_layout(3, 2)[0])


@pytest.mark.parametrize("D", [2, 3, 17, 4001, 16001, 200_003])
def test_row_major_rows_inverts_row_major_pair(D):
    """:func:`row_major_rows` (kernel) and the position :func:`row_major_pair` are inverse on the
    first and last pair, the first and last pair of rows spread over the range and of random rows,
    and random pairs, up to 2 * 10^10 pairs."""
    rng = np.random.default_rng(D)
    i = np.concatenate([[0, D - 2], np.arange(0, D - 1, max(1, (D - 1) // 50)), rng.integers(0, D - 1, 200)])
    i = np.minimum(i, D - 2)
    first, last = i + 1, np.full_like(i, D - 1)  # a row's first and last pair
    mid = np.minimum(i + 1 + rng.integers(0, D, len(i)) % (D - 1 - i), D - 1)
    for j in (first, last, mid):
        q = row_major_pair(i, j, D)
        assert q.min() >= 0 and q.max() < D * (D - 1) // 2
        for a, b, p in zip(i, j, q):
            assert row_major_rows(int(p), D) == (a, b)
        got = row_major_rows_array(q.astype(np.int64), D)  # the array version, the same pairs
        assert got[0].dtype == got[1].dtype == np.int64
        np.testing.assert_array_equal(got[0], i)
        np.testing.assert_array_equal(got[1], j)
    if D <= 17:  # every pair: the order of numpy.triu_indices
        I, J = np.triu_indices(D, 1)
        np.testing.assert_array_equal(row_major_pair(I, J, D), np.arange(len(I)))
        for a, b in zip(row_major_rows_array(np.arange(len(I), dtype=np.int64), D), (I, J)):
            np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("seed", range(4))
def test_updates_from_pair_values_equal_the_updates_on_their_table(seed):
    """:func:`hausdorff_values_rows` and :func:`pair_metric_from_values` read the law-pair values in
    row-major order without the (D, D) table and give the bits of the updates on the table
    (:func:`update_hausdorff_compact`, the general table update of the ``hausdorff`` cost, and
    :func:`pair_metric_from_table`), for any split of the rows; with duplicated options, equal
    laws in two states and integer values (ties)."""
    rng = np.random.default_rng(seed)
    S, A, D, g = 8, 3, 7, 0.9
    idx = rng.integers(0, D, size=(S, A))
    R = rng.integers(0, 3, size=(S, A)).astype(float)
    if seed % 2:  # a duplicated option per state: the compact update differs from the general one in form
        idx[:, 1], R[:, 1] = idx[:, 0], R[:, 0]
    vals = rng.integers(0, 5, size=D * (D - 1) // 2).astype(float) * 0.3
    T = np.zeros((D, D))
    T[np.triu_indices(D, 1)] = vals
    T = T + T.T
    rg, ca = full_layout(S, A)
    cnt, oidx, orew = compact_actions(idx.ravel(), R.ravel(), rg)
    ref = update_hausdorff_compact(T, cnt, oidx, orew, g)
    assert ref.tobytes() == state_update_table(T, idx.ravel(), R.ravel(), rg, ca, g, "hausdorff").tobytes()
    out = np.full((S, S), np.nan)
    for lo, hi in ((0, 3), (3, 4), (4, S)):
        hausdorff_values_rows(vals, D, cnt, oidx, orew, g, lo, hi, out)
    assert out.tobytes() == ref.tobytes()
    d = pair_metric_from_values(vals, D, idx.ravel(), R.ravel(), g)
    assert d.tobytes() == pair_metric_from_table(T, idx.ravel(), R.ravel(), g).tobytes()
    with pytest.raises(ValueError, match="D \\(D - 1\\) / 2 = 21"):
        pair_metric_from_values(vals[:-1], D, idx.ravel(), R.ravel(), g)
    bad = idx.ravel().copy()
    bad[0] = D
    with pytest.raises(ValueError, match="idx"):
        pair_metric_from_values(vals, D, bad, R.ravel(), g)
