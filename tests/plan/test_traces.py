"""Base, fixed and adaptive traces against naive transcriptions of docs/method.md#base-trace, docs/method.md#fixed-traces, docs/method.md#adaptive-controller and exact identities."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import flat, metric_case, random_mdp, rg, soft_rung_arrays

from rdabs.plan import (
    EXTRA_COLUMNS,
    TRACE_COLUMNS,
    CertificateInputs,
    PolicyEvaluator,
    Rung,
    adaptive_trace,
    base_trace,
    fixed_sweeps,
    fixed_trace,
    trace_to_dataframe,
    value_iteration,
)

COMPARED = (
    "sweep",
    "cost",
    "residual",
    "policy_return",
    "q_error",
    "value_error",
    "active_codes",
    "abstraction_error",
    "learning_term",
    "abstraction_term",
    "bound",
    "true_error",
    "hypothesis_holds",
    "lipschitz_excess",
    "bound_holds",
)


def _identity_rung(n, perm=None):
    perm = np.arange(n) if perm is None else np.asarray(perm)
    enc = np.zeros((n, n))
    enc[perm, np.arange(n)] = 1.0  # code z represents pair perm[z]
    return Rung(beta=np.inf, encoder=enc, decoder=perm.astype(np.int64), error=0.0)


def _assert_same(a, b, cols=COMPARED, rows=None):
    for c in cols:
        x, y = np.asarray(a[c]), np.asarray(b[c])
        if rows is not None:
            x, y = x[rows[0]], y[rows[1]]
        assert x.shape == y.shape, c
        assert np.array_equal(x, y, equal_nan=True), (c, x[:5], y[:5])


@pytest.mark.parametrize("case", ["random", "sysadmin3"])
def test_identity_fixed_trace_equals_base_exactly(case):
    P, R, gamma, d, rho, D_H = metric_case(case)
    S, A, _ = P.shape
    n = S * A
    V, Q = value_iteration(*flat(P, R), gamma, row_groups=rg(P))
    ci = CertificateInputs(D_H=D_H, rho=rho, d=d)
    base = base_trace(*flat(P, R), gamma, 40, V_star=V, Q_star=Q, certificate_inputs=ci, row_groups=rg(P))
    fixed = fixed_trace(
        *flat(P, R), gamma, _identity_rung(n), 40, V_star=V, Q_star=Q, certificate_inputs=ci, row_groups=rg(P)
    )
    assert len(base["sweep"]) == 41
    _assert_same(base, fixed)
    # also with the codes in a random order (decoder a permutation)
    perm = np.random.default_rng(0).permutation(n)
    fixed_p = fixed_trace(
        *flat(P, R), gamma, _identity_rung(n, perm), 40, V_star=V, Q_star=Q, certificate_inputs=ci, row_groups=rg(P)
    )
    _assert_same(base, fixed_p)
    assert np.all(base["abstraction_term"] == 0.0)
    assert base.attrs["optimal_return"] == np.mean(V)


def test_identity_adaptive_one_rung_equals_fixed():
    P, R, gamma, d, rho, D_H = metric_case("random")
    n = P.shape[0] * P.shape[1]
    V, Q = value_iteration(*flat(P, R), gamma, row_groups=rg(P))
    ci = CertificateInputs(D_H=D_H, rho=rho, d=d)
    for rung in (_identity_rung(n), Rung(3.0, *soft_rung_arrays(d, 5, 3.0))):
        fixed = fixed_trace(*flat(P, R), gamma, rung, 12, V_star=V, Q_star=Q, certificate_inputs=ci, row_groups=rg(P))
        ad = adaptive_trace(*flat(P, R), gamma, [rung], 12, V_star=V, Q_star=Q, certificate_inputs=ci, row_groups=rg(P))
        S_beta = fixed_sweeps(12, n, rung.n_codes)
        assert len(fixed["sweep"]) == S_beta + 1
        # adaptive: sweep -1 snapshot + sweeps 0..S_beta-1 (the last update is never evaluated)
        assert ad["sweep"].tolist() == list(range(-1, S_beta))
        _assert_same(fixed, ad, rows=(slice(0, S_beta), slice(1, None)), cols=COMPARED + ("real_cost",))
        _assert_same(fixed, ad, rows=(slice(0, 1), slice(0, 1)), cols=("cost", "policy_return", "q_error"))
        assert np.isnan(ad["residual"][0])
        assert ad["switch"].sum() == 0 and ad.events == []


# ------------------------------------------------------------------ naive references


def _naive_F(P, R, gamma, Q):
    S, A, _ = P.shape
    V = Q.reshape(S, A).max(axis=1)
    return (R + gamma * np.einsum("sat,t->sa", P, V)).reshape(-1)


def _naive_eval(P, R, gamma, Q):
    S, A, _ = P.shape
    pi = np.argmax(Q.reshape(S, A), axis=1)
    v = np.linalg.solve(np.eye(S) - gamma * P[np.arange(S), pi], R[np.arange(S), pi])
    return v.mean()


def naive_fixed(P, R, gamma, enc, dec, budget, V, Q):
    S, A, _ = P.shape
    n, K = enc.shape
    sweeps = math.ceil(budget * n / K)
    qbar = np.zeros(K)
    rows = []
    for k in range(sweeps + 1):
        Qg = enc @ qbar
        nxt = _naive_F(P, R, gamma, Qg)[dec]
        e = np.max(np.abs((enc @ nxt).reshape(S, A).max(1) - Qg.reshape(S, A).max(1)))
        rows.append(
            (
                k,
                k * K,
                e,
                _naive_eval(P, R, gamma, Qg),
                np.max(np.abs(Qg - Q.ravel())),
                np.max(np.abs(Qg.reshape(S, A).max(1) - V)),
            )
        )
        qbar = nxt
    return np.array(rows)


def naive_adaptive(P, R, gamma, rungs, budget, V, Q):
    """Direct transcription of docs/method.md#adaptive-controller (per-code Qbar, F on all n pairs)."""
    S, A, _ = P.shape
    n = S * A
    L = len(rungs)
    vmax = lambda Qg: Qg.reshape(S, A).max(1)  # noqa: E731
    max_sweeps = math.ceil(budget * n / min(st.encoder.shape[1] for st in rungs))
    i, qbar, c = 0, np.zeros(rungs[0].encoder.shape[1]), 0
    rows = [(-1, 0, 0, np.nan, _naive_eval(P, R, gamma, rungs[0].encoder @ qbar), 0)]
    switch_next = 0
    switches = []
    for k in range(max_sweeps):
        nu, g, eps = rungs[i].encoder, rungs[i].decoder, rungs[i].error
        Qg = nu @ qbar
        qplus = _naive_F(P, R, gamma, Qg)[g]
        Qgp = nu @ qplus
        e = np.max(np.abs(vmax(Qgp) - vmax(Qg)))
        rows.append((k, i, c, e, _naive_eval(P, R, gamma, Qg), switch_next))
        switch_next = 0
        Ki = nu.shape[1]
        if i < L - 1 and e <= eps:
            QT = Qgp
            for j in range(i + 1, L):
                qj = QT[rungs[j].decoder]
                nuj = rungs[j].encoder
                ej = np.max(np.abs(vmax(nuj @ _naive_F(P, R, gamma, nuj @ qj)[rungs[j].decoder]) - vmax(nuj @ qj)))
                if ej > rungs[j].error:
                    break
            i, qbar = j, qj  # j == L-1 with its lifted Q when no candidate is accepted
            switch_next = 1
            switches.append(k + 1)
        else:
            qbar = qplus
        c += Ki
        if c >= budget * n - 1e-12:
            break
    return np.array(rows, dtype=float), switches


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_fixed_trace_matches_naive_reference(seed):
    P, R, gamma = random_mdp(8, 3, seed=seed, gamma=0.9)
    V, Q = value_iteration(*flat(P, R), gamma, row_groups=rg(P))
    rng = np.random.default_rng(seed)
    d = np.abs(rng.normal(size=(24, 24)))
    d = d + d.T
    np.fill_diagonal(d, 0)
    enc, dec, eps = soft_rung_arrays(d, 6, 2.0, duplicate=2)  # 8 codes, 2 duplicated representatives
    tr = fixed_trace(*flat(P, R), gamma, Rung(2.0, enc, dec, eps), 5, V_star=V, Q_star=Q, row_groups=rg(P))
    ref = naive_fixed(P, R, gamma, enc, dec, 5, V, Q)
    assert len(tr["sweep"]) == len(ref) == math.ceil(5 * 24 / 8) + 1
    for col, j in (
        ("sweep", 0),
        ("cost", 1),
        ("residual", 2),
        ("policy_return", 3),
        ("q_error", 4),
        ("value_error", 5),
    ):
        assert np.allclose(tr[col], ref[:, j], rtol=0, atol=1e-11), col
    assert np.all(tr["active_codes"] == 8) and np.all(tr["distinct_representatives"] == 6)
    assert np.all(np.isnan(tr["bound"]))  # no certificate inputs


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_adaptive_trace_matches_naive_reference(seed):
    P, R, gamma, d, rho, D_H = metric_case("sysadmin3" if seed % 2 else "random")
    V, Q = value_iteration(*flat(P, R), gamma, row_groups=rg(P))
    n = d.shape[0]
    rng = np.random.default_rng(seed)
    betas = [0.5, 1.0, 2.0, 4.0, 8.0]
    rungs = []
    for b in betas:
        K = int(rng.integers(2, n // 2))
        rungs.append(Rung(b, *soft_rung_arrays(d, K, b, duplicate=int(rng.integers(0, 3)))))
    tr = adaptive_trace(*flat(P, R), gamma, rungs, 6, V_star=V, Q_star=Q, row_groups=rg(P))
    ref, switches = naive_adaptive(P, R, gamma, rungs, 6, V, Q)
    assert len(tr["sweep"]) == len(ref)
    assert tr["sweep"].tolist() == ref[:, 0].astype(int).tolist()
    assert tr["rung"].tolist() == ref[:, 1].astype(int).tolist()
    assert tr["cost"].tolist() == ref[:, 2].tolist()
    assert np.allclose(tr["residual"], ref[:, 3], atol=1e-11, equal_nan=True)
    assert np.allclose(tr["policy_return"], ref[:, 4], atol=1e-11)
    assert tr["switch"].tolist() == ref[:, 5].astype(int).tolist()
    assert tr.attrs["switch_updates"] == switches
    assert len(switches) >= 1


def test_trace_columns_dataframe_and_cache():
    P, R, gamma = random_mdp(8, 4, seed=21, gamma=0.95)  # no exact symmetries, so no rounding-broken ties
    V, Q = value_iteration(*flat(P, R), gamma, row_groups=rg(P))
    ev = PolicyEvaluator(*flat(P, R), gamma, row_groups=rg(P))
    tr = base_trace(*flat(P, R), gamma, 30, V_star=V, Q_star=Q, evaluator=ev, row_groups=rg(P))
    assert set(TRACE_COLUMNS + EXTRA_COLUMNS) == set(tr)
    df = trace_to_dataframe(tr)
    assert list(df.columns[: len(TRACE_COLUMNS)]) == list(TRACE_COLUMNS)
    assert df.attrs["optimal_return"] == pytest.approx(V.mean())
    # never evaluate the same policy twice: one solve per distinct greedy policy
    pis = {np.argmax(q.reshape(8, 4), 1).tobytes() for q in _base_qs(P, R, gamma, 30)}
    assert ev.n_solves == len(pis) and ev.n_calls == 31
    # the base reaches the optimum and its notional cost equals its real cost
    assert tr["policy_return"][-1] == pytest.approx(V.mean(), abs=1e-9)
    assert np.array_equal(tr["real_cost"], tr["cost"])
    assert np.array_equal(tr["cost"], np.arange(31) * 32.0)


def _base_qs(P, R, gamma, B):
    Qk = np.zeros(P.shape[0] * P.shape[1])
    out = []
    for _ in range(B + 1):
        out.append(Qk)
        Qk = _naive_F(P, R, gamma, Qk)
    return out


def test_fixed_sweep_rule_and_real_cost_of_duplicates():
    P, R, gamma = random_mdp(10, 4, seed=4)
    n = 40
    V, Q = value_iteration(*flat(P, R), gamma, row_groups=rg(P))
    # docs/method.md#fixed-traces DoorKey
    assert fixed_sweeps(100, 1165, 59) == 1975 and fixed_sweeps(100, 1165, 233) == 500
    # beta = 0 rung: all n codes on one representative; costs n notionally, ~2n really
    enc = np.full((n, n), 1.0 / n)
    tr = fixed_trace(*flat(P, R), gamma, Rung(0.0, enc, np.full(n, 7), 1.0), 3, V_star=V, Q_star=Q, row_groups=rg(P))
    assert len(tr["sweep"]) == 4 and tr["cost"][-1] == 3 * n
    assert tr["real_cost"][-1] < 0.5 * tr["cost"][-1]
    assert np.all(tr["distinct_representatives"] == 1)
    # Q_gr is constant, so every row's greedy policy is "action 0 everywhere"
    assert np.allclose(
        tr["policy_return"], PolicyEvaluator(*flat(P, R), gamma, row_groups=rg(P)).mean_return(rg(P)[:-1])
    )


def test_frozen_fixed_point_rows_are_exact():
    """A long trace on a 1-code rung reaches a floating-point fixed point; the later rows (filled
    without recomputation) must equal a recomputation."""
    P, R, gamma = random_mdp(5, 2, seed=8, gamma=0.9)
    V, Q = value_iteration(*flat(P, R), gamma, row_groups=rg(P))
    enc = np.ones((10, 1))
    tr = fixed_trace(*flat(P, R), gamma, Rung(0.0, enc, np.array([3]), 0.5), 60, V_star=V, Q_star=Q, row_groups=rg(P))
    assert len(tr["sweep"]) == 601 and tr.attrs["frozen_at_sweep"] > 0
    ref = naive_fixed(P, R, gamma, enc, np.array([3]), 60, V, Q)
    assert np.allclose(tr["residual"], ref[:, 2], atol=1e-12)
    assert np.allclose(tr["q_error"], ref[:, 4], atol=1e-12)


def test_trace_arguments_are_checked():
    P, R, gamma = random_mdp(4, 2, seed=1)
    V, Q = value_iteration(*flat(P, R), gamma, row_groups=rg(P))
    good = Rung(1.0, np.full((8, 2), 0.5), np.array([0, 5]), 0.1)
    with pytest.raises(ValueError, match="budget"):
        fixed_trace(*flat(P, R), gamma, good, 0, V_star=V, Q_star=Q, row_groups=rg(P))
    with pytest.raises(ValueError, match="encoder row 0"):
        fixed_trace(
            *flat(P, R),
            gamma,
            Rung(1.0, np.ones((8, 2)), np.array([0, 5]), 0.1),
            2,
            V_star=V,
            Q_star=Q,
            row_groups=rg(P),
        )
    with pytest.raises(ValueError, match=r"decoder\[1\] = 8 is not a valid choice index"):
        fixed_trace(
            *flat(P, R),
            gamma,
            Rung(1.0, np.full((8, 2), 0.5), np.array([0, 8]), 0.1),
            2,
            V_star=V,
            Q_star=Q,
            row_groups=rg(P),
        )
    with pytest.raises(ValueError, match="increasing beta"):
        adaptive_trace(
            *flat(P, R),
            gamma,
            [good, Rung(0.5, good.encoder, good.decoder, 0.1)],
            2,
            V_star=V,
            Q_star=Q,
            row_groups=rg(P),
        )
    with pytest.raises(ValueError, match="residual"):
        adaptive_trace(*flat(P, R), gamma, [good], 2, V_star=V, Q_star=Q, residual="bogus", row_groups=rg(P))
    with pytest.raises(ValueError, match="worst_case"):
        adaptive_trace(*flat(P, R), gamma, [good], 2, V_star=V, Q_star=Q, switch_error="worst_case", row_groups=rg(P))
    with pytest.raises(ValueError, match="V_star"):
        base_trace(*flat(P, R), gamma, 2, V_star=V[:2], Q_star=Q, row_groups=rg(P))
    with pytest.raises(ValueError, match="D_H"):
        base_trace(
            *flat(P, R),
            gamma,
            2,
            row_groups=rg(P),
            V_star=V,
            Q_star=Q,
            certificate_inputs={"D_H": np.zeros((3, 3)), "rho": np.zeros((4, 4)), "d": np.zeros((12, 12))},
        )


def test_abstract_value_iteration_fixed_point():
    from rdabs.plan import abstract_value_iteration

    P, R, gamma = random_mdp(6, 3, seed=12, gamma=0.9)
    rng = np.random.default_rng(1)
    d = np.abs(rng.normal(size=(18, 18)))
    d = d + d.T
    enc, dec, eps = soft_rung_arrays(d, 5, 1.0, duplicate=2)
    qbar, sweeps, ok = abstract_value_iteration(*flat(P, R), gamma, Rung(1.0, enc, dec, eps), row_groups=rg(P))
    assert ok and qbar.shape == (7,)
    Vg = (enc @ qbar).reshape(6, 3).max(1)
    assert np.max(np.abs((R.reshape(-1) + gamma * P.reshape(18, 6) @ Vg)[dec] - qbar)) < 1e-11
    assert qbar[5] == qbar[0] and qbar[6] == qbar[1]  # duplicated representatives share their value


@pytest.mark.parametrize("error", [1e9, None])
def test_the_adaptive_controller_holds_at_most_two_compiled_rungs(monkeypatch, error):
    """A probe the controller skips is dropped before the next is compiled (docs/pipeline.md#plan-memory):
    with every probe skipped (thresholds of 1e9: the fallback to the last rung) and with the rungs'
    own errors, at most the current rung and one probe are alive at once, and the trace is the one
    made when skipped probes are kept (as before), which holds every rung at the fallback."""
    import weakref

    from rdabs.plan import adaptive

    P, R, gamma, d, rho, D_H = metric_case("random")
    V, Q = value_iteration(*flat(P, R), gamma, row_groups=rg(P))
    n = d.shape[0]
    rungs = []
    for b in (0.5, 1.0, 2.0, 4.0, 8.0, 16.0):
        enc, dec, eps = soft_rung_arrays(d, n // 2, b)
        rungs.append(Rung(b, enc, dec, eps if error is None else error))
    alive, most = weakref.WeakSet(), [0]

    class Counted(adaptive.CompiledRung):
        def __init__(self, *args, **kw):
            super().__init__(*args, **kw)
            alive.add(self)
            most[0] = max(most[0], len(alive))

    monkeypatch.setattr(adaptive, "CompiledRung", Counted)

    def trace():
        most[0] = 0
        return adaptive_trace(*flat(P, R), gamma, rungs, 6, V_star=V, Q_star=Q, row_groups=rg(P))

    tr = trace()
    held = most[0]
    assert tr.attrs["switch_updates"]
    monkeypatch.setattr(adaptive._RungCache, "release", lambda self, j: None)
    kept = trace()
    assert held <= 2
    if error is not None:  # every probe skipped: kept probes are all alive at the fallback
        assert [e["to_rung"] for e in tr.events] == [len(rungs) - 1] and most[0] == len(rungs)
    assert sorted(tr) == sorted(kept)
    for col in tr:
        assert np.array_equal(tr[col], kept[col], equal_nan=True), col
    assert tr.events == kept.events
