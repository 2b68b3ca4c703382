"""SysAdmin factor definitions (rdabs.analysis.factor_probes, docs/method.md#factor-probes). States are written x_0 x_1 ... x_{N-1}."""

import itertools

import numpy as np
import pytest

from rdabs.analysis import factor_probes as pr


def sval(name, w):
    return pr.state_factor_values(len(w))[name][pr.state_index(w)]


def aval(name, w, a):
    N = len(w)
    return pr.action_factor_values(N)[name][pr.state_index(w) * (N + 1) + a]


def test_state_index_convention():
    assert pr.state_index("10110") == 1 + 4 + 8
    assert pr.state_string(13, 5) == "10110"
    assert pr.state_index([0, 1]) == 2
    X = pr.machine_bits(3)
    np.testing.assert_array_equal(X[6], [0, 1, 1])
    with pytest.raises(ValueError, match="N"):
        pr.machine_bits(1)
    with pytest.raises(ValueError, match="'0'/'1'"):
        pr.state_index("10a")


def test_hand_computed_N5_state_factors():
    # 10110: x0=1 x1=0 x2=1 x3=1 x4=0
    # triplets (x_{i-1}, x_i, x_{i+1}): i=0 010, i=1 101, i=2 011, i=3 110, i=4 101
    np.testing.assert_array_equal(sval("triplet_hist", "10110"), [0, 0, 1, 1, 0, 2, 1, 0])
    # pairs (x_i, x_{i+1}): 10, 01, 11, 10, 01
    np.testing.assert_array_equal(sval("pair_hist", "10110"), [0, 2, 2, 1])
    assert sval("failed_count", "10110") == 2
    assert sval("alive_count", "10110") == 3
    assert sval("max_fail_run", "10110") == 1
    assert sval("n_failure_runs", "10110") == 2
    assert sval("isolated_failure_count", "10110") == 2  # x1 and x4 (x4's neighbours x3, x0 are up)
    assert sval("has_isolated_failure", "10110") == 1
    assert sval("vulnerable_alive_count", "10110") == 3  # x0 (2 failed nbrs), x2, x3
    assert sval("critical_alive_count", "10110") == 1  # x0
    np.testing.assert_array_equal(sval("down_triplet_hist", "10110"), [0, 0, 0, 2])  # both failures are 101
    # 00100: the failed run x3 x4 x0 x1 wraps around
    assert sval("max_fail_run", "00100") == 4
    assert sval("n_failure_runs", "00100") == 1
    assert sval("isolated_failure_count", "00100") == 0
    assert sval("critical_alive_count", "00100") == 1
    np.testing.assert_array_equal(sval("triplet_hist", "00100"), [2, 1, 1, 0, 1, 0, 0, 0])
    # extremes
    assert sval("max_fail_run", "11111") == 0 and sval("n_failure_runs", "11111") == 0
    assert sval("max_fail_run", "00000") == 5 and sval("n_failure_runs", "00000") == 1
    np.testing.assert_array_equal(sval("triplet_hist", "00000"), [5, 0, 0, 0, 0, 0, 0, 0])
    assert sval("max_fail_run", "01001") == 2  # failed runs {x0} and {x2, x3}
    assert sval("n_failure_runs", "01001") == 2


def test_hand_computed_N5_action_factors():
    w = "10110"
    noop, r = 0, lambda i: 1 + i
    # noop has its own symbol
    for name in (
        "target_index",
        "target_up",
        "target_failed_neighbours",
        "target_run_size",
        "target_alive_run_size",
        "isolated_target",
    ):
        assert aval(name, w, noop) == -1, name
    np.testing.assert_array_equal(aval("target_5bit", w, noop), [-1] * 5)
    assert aval("is_reboot", w, noop) == 0 and aval("wasted_reboot", w, noop) == 0
    # reboot x4 (down, neighbours x3 = x0 = 1): isolated target
    assert aval("isolated_target", w, r(4)) == 1
    assert aval("target_run_size", w, r(4)) == 1
    assert aval("target_alive_run_size", w, r(4)) == 0
    assert aval("target_failed_neighbours", w, r(4)) == 0
    np.testing.assert_array_equal(aval("target_triplet", w, r(4)), [1, 0, 1])
    np.testing.assert_array_equal(aval("target_5bit", w, r(4)), [1, 1, 0, 1, 0])  # x2 x3 x4 x0 x1
    assert aval("target_index", w, r(4)) == 4
    assert aval("wasted_reboot", w, r(4)) == 0
    # reboot x2 (up): wasted, alive run {x2, x3}
    assert aval("wasted_reboot", w, r(2)) == 1 and aval("target_up", w, r(2)) == 1
    assert aval("target_alive_run_size", w, r(2)) == 2
    assert aval("target_run_size", w, r(2)) == 0
    assert aval("isolated_target", w, r(2)) == 0
    np.testing.assert_array_equal(aval("target_5bit", w, r(2)), [1, 0, 1, 1, 0])
    # reboot x0 (up, both neighbours down)
    assert aval("target_failed_neighbours", w, r(0)) == 2
    assert aval("target_alive_run_size", w, r(0)) == 1
    np.testing.assert_array_equal(aval("target_5bit", w, r(0)), [1, 0, 1, 0, 1])  # x3 x4 x0 x1 x2
    # failed run across the wrap
    assert aval("target_run_size", "00100", r(0)) == 4
    assert aval("target_run_size", "00100", r(3)) == 4
    assert aval("isolated_target", "00100", r(0)) == 0
    assert aval("target_alive_run_size", "11111", r(2)) == 5
    assert aval("target_run_size", "00000", r(2)) == 5


def test_N2_conventions():
    # N = 2: i +- 1 is the other machine and i +- 2 is i itself
    # "01": x0 = 0, x1 = 1
    np.testing.assert_array_equal(sval("triplet_hist", "01"), [0, 0, 1, 0, 0, 1, 0, 0])  # 101 (i=0), 010 (i=1)
    np.testing.assert_array_equal(sval("pair_hist", "01"), [0, 1, 1, 0])
    assert sval("isolated_failure_count", "01") == 1
    assert sval("critical_alive_count", "01") == 1  # x1 is up and both ring positions hold x0 = 0
    assert sval("max_fail_run", "00") == 2
    np.testing.assert_array_equal(aval("target_5bit", "01", 1), [0, 1, 0, 1, 0])  # x0 x1 x0 x1 x0
    assert aval("target_failed_neighbours", "01", 2) == 2  # target x1, neighbour x0 down (counted twice)
    assert aval("isolated_target", "01", 1) == 1


# ---------------------------------------------------------------- independent string-based reference


def ref_state(w):
    N = len(w)
    x = [int(c) for c in w]
    trip = [0] * 8
    pair = [0] * 4
    for i in range(N):
        trip[4 * x[(i - 1) % N] + 2 * x[i] + x[(i + 1) % N]] += 1
        pair[2 * x[i] + x[(i + 1) % N]] += 1
    if "1" not in w:
        mfr, nruns = N, 1
    else:
        mfr = max(len(r) for r in (w + w).split("1"))
        nruns = sum(1 for i in range(N) if x[i] == 0 and x[(i - 1) % N] == 1)
    iso = sum(1 for i in range(N) if x[i] == 0 and x[(i - 1) % N] == 1 and x[(i + 1) % N] == 1)
    nb = [(1 - x[(i - 1) % N]) + (1 - x[(i + 1) % N]) for i in range(N)]
    return {
        "failed_count": w.count("0"),
        "alive_count": w.count("1"),
        "pair_hist": pair,
        "triplet_hist": trip,
        "max_fail_run": mfr,
        "n_failure_runs": nruns,
        "isolated_failure_count": iso,
        "vulnerable_alive_count": sum(1 for i in range(N) if x[i] == 1 and nb[i] >= 1),
        "critical_alive_count": sum(1 for i in range(N) if x[i] == 1 and nb[i] == 2),
    }


def ref_run(x, i, v):
    """Length of the cyclic run of value v containing i, by walking left and right."""
    N = len(x)
    if x[i] != v:
        return 0
    if all(b == v for b in x):
        return N
    L = 1
    j = (i - 1) % N
    while x[j] == v:
        L += 1
        j = (j - 1) % N
    j = (i + 1) % N
    while x[j] == v:
        L += 1
        j = (j + 1) % N
    return L


@pytest.mark.parametrize("N", [2, 3, 4, 5, 6, 7])
def test_all_states_against_string_reference(N):
    sv = pr.state_factor_values(N)
    av = pr.action_factor_values(N)
    A = N + 1
    for bits in itertools.product("01", repeat=N):
        w = "".join(bits)
        s = pr.state_index(w)
        ref = ref_state(w)
        for k, v in ref.items():
            np.testing.assert_array_equal(sv[k][s], v, err_msg=f"{k} at {w}")
        x = [int(c) for c in w]
        for i in range(N):
            xa = s * A + 1 + i
            assert av["target_index"][xa] == i
            assert av["target_run_size"][xa] == ref_run(x, i, 0), (w, i)
            assert av["target_alive_run_size"][xa] == ref_run(x, i, 1), (w, i)
            np.testing.assert_array_equal(av["target_5bit"][xa], [x[(i + o) % N] for o in (-2, -1, 0, 1, 2)])
            assert av["isolated_target"][xa] == int(x[i] == 0 and x[(i - 1) % N] == 1 and x[(i + 1) % N] == 1)


def test_catalogue_and_groups():
    names = [s[0] for s in pr.FACTOR_SPECS]
    assert len(names) == len(set(names))
    assert sum(len(v) for v in pr.FACTOR_GROUPS.values()) == len(names)
    assert set(pr.GROUP_DESCRIPTIONS) == set(pr.FACTOR_GROUPS)
    for f in pr.sysadmin_factors(4):
        assert f.codes.shape == ((16,) if f.side == "state" else (80,))
        assert f.codes.dtype == np.int64 and f.codes.min() == 0
        # codes induce the same partition as the raw values
        v = f.values.reshape(f.values.shape[0], -1)
        same_v = (v[:, None, :] == v[None, :, :]).all(axis=2)
        np.testing.assert_array_equal(same_v, f.codes[:, None] == f.codes[None, :])
    # each group is on one side
    side = {s[0]: s[2] for s in pr.FACTOR_SPECS}
    for g, members in pr.FACTOR_GROUPS.items():
        assert len({side[m] for m in members}) == 1, g
    # the paper's Table 2 factors sit in distinct groups
    group = {s[0]: s[3] for s in pr.FACTOR_SPECS}
    paper = [
        "triplet_hist",
        "pair_hist",
        "failed_count",
        "max_fail_run",
        "target_5bit",
        "target_run_size",
        "target_index",
        "isolated_target",
    ]
    assert len({group[p] for p in paper}) == 8
    with pytest.raises(ValueError, match="unknown factor"):
        pr.sysadmin_factors(3, names=["nope"])


def test_state_side_groups():
    assert {g for _, _, side, g, _ in pr.FACTOR_SPECS if side == "state"} == {
        "global_load",
        "pair_histogram",
        "triplet_histogram",
        "failure_runs",
        "isolated_failures",
        "alive_at_risk",
    }
