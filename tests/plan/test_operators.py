"""Operators, value iteration, exact evaluation and the soft abstract MDP (paper Secs. 3-4, App. A, G)."""

from __future__ import annotations

import itertools
from fractions import Fraction

import numpy as np
import pytest
from conftest import choice_of, flat, random_mdp, rg, sysadmin3
from hypothesis import given, settings
from hypothesis import strategies as st

from rdabs.plan import (
    PolicyEvaluator,
    abstract_bellman_optimality,
    abstract_update,
    bellman_optimality,
    concrete_update,
    deformed_operator,
    deterministic_abstraction,
    greedy_policy,
    ground,
    ground_value,
    lift,
    lift_value,
    soft_abstract_mdp,
    value_iteration,
)

# ------------------------------------------------------------------ value iteration / evaluation


@pytest.mark.parametrize("sparse", [False, True])
@pytest.mark.parametrize("case", ["random_a", "random_b", "sysadmin3"])
def test_value_iteration_reaches_optimal_linear_system(case, sparse, monkeypatch):
    """Both product paths: the dense (n, S) block (the default domains) and, above
    DENSE_VALUE_ITERATION_MAX_ENTRIES (forced here by a limit of 0), the CSR matrix."""
    if case == "sysadmin3":
        P, R, gamma = sysadmin3()
    else:
        P, R, gamma = random_mdp(7, 3, seed={"random_a": 1, "random_b": 2}[case], gamma=0.95)
    args = flat(P, R)
    if sparse:
        from rdabs.plan import operators

        monkeypatch.setattr(operators, "DENSE_VALUE_ITERATION_MAX_ENTRIES", 0)
        monkeypatch.setattr(operators.cv, "dense_transitions", lambda P: pytest.fail("formed the dense (n, S) block"))
    V, Q = value_iteration(*args, gamma, row_groups=rg(P))
    monkeypatch.undo()
    S, A, _ = P.shape
    pi = greedy_policy(Q, rg(P)) - rg(P)[:-1]  # the chosen choice's action (full layout)
    # direct solve of the optimal policy's linear system (independent of the iteration)
    idx = np.arange(S)
    v_pi = np.linalg.solve(np.eye(S) - gamma * P[idx, pi], R[idx, pi])
    assert np.max(np.abs(V - v_pi)) < 1e-9
    # v_pi is optimal: no single-action improvement anywhere (Bellman optimality equation)
    q_pi = R + gamma * np.einsum("sat,t->sa", P, v_pi)
    assert np.max(q_pi.max(axis=1) - v_pi) < 1e-10
    assert np.max(np.abs(Q.reshape(S, A) - (R + gamma * P @ V))) < 1e-12  # Q* = r + gamma P V*


def test_value_iteration_against_policy_enumeration():
    P, R, gamma = random_mdp(4, 3, seed=11, gamma=0.9)
    V, _ = value_iteration(*flat(P, R), gamma, row_groups=rg(P))
    best = np.full(4, -np.inf)
    for pi in itertools.product(range(3), repeat=4):
        pi = np.array(pi)
        v = np.linalg.solve(np.eye(4) - gamma * P[np.arange(4), pi], R[np.arange(4), pi])
        best = np.maximum(best, v)
    assert np.max(np.abs(best - V)) < 1e-9


def test_exact_evaluation_three_state_by_hand():
    """3 states, 2 actions, gamma = 1/2. Policy pi = (1, 0, 1):
    s0 --a1--> s1 (r = 1);  s1 --a0--> 1/2 s0 + 1/2 s2 (r = 0);  s2 --a1--> s2 (r = 2).
    By hand: v2 = 2 / (1 - 1/2) = 4; v1 = 0 + 1/2 (1/2 v0 + 1/2 v2) = v0/4 + 1;
    v0 = 1 + 1/2 v1 = 1 + v0/8 + 1/2  =>  v0 = 12/7, v1 = 10/7; mean = (12/7 + 10/7 + 4)/3 = 50/21."""
    gamma = 0.5
    P = np.zeros((3, 2, 3))
    R = np.zeros((3, 2))
    P[0, 0, 0] = 1.0
    R[0, 0] = 0.0  # noqa: E702  (unused by pi)
    P[0, 1, 1] = 1.0
    R[0, 1] = 1.0  # noqa: E702
    P[1, 0, 0] = 0.5
    P[1, 0, 2] = 0.5  # noqa: E702
    P[1, 1, 1] = 1.0
    R[1, 1] = 5.0  # noqa: E702  (unused by pi)
    P[2, 0, 0] = 1.0
    R[2, 0] = -3.0  # noqa: E702  (unused by pi)
    P[2, 1, 2] = 1.0
    R[2, 1] = 2.0  # noqa: E702
    ev = PolicyEvaluator(*flat(P, R), gamma, row_groups=rg(P))
    pi = choice_of([1, 0, 1], 2)
    v = ev.value(pi)
    hand = [Fraction(12, 7), Fraction(10, 7), Fraction(4)]
    assert np.allclose(v, [float(h) for h in hand], rtol=0, atol=1e-14)
    assert abs(ev.mean_return(pi) - float(Fraction(50, 21))) < 1e-14
    assert ev.n_solves == 1  # the second request came from the cache
    # a second policy (all action 0), checked against the truncated Neumann series
    a0 = np.array([0, 0, 0])
    series = np.zeros(3)
    Ppi, rpi = P[np.arange(3), a0], R[np.arange(3), a0]
    term = rpi.copy()
    for _ in range(200):  # Monte-Carlo-free Neumann series sum_t gamma^t P^t r
        series += term
        term = gamma * Ppi @ term
    assert np.allclose(ev.value(choice_of(a0, 2)), series, atol=1e-13)
    assert ev.n_solves == 2 and ev.n_calls == 3


def test_evaluator_rejects_bad_policies():
    P, R, gamma = random_mdp(3, 2, seed=0)
    ev = PolicyEvaluator(*flat(P, R), gamma, row_groups=rg(P))
    with pytest.raises(ValueError, match="shape"):
        ev.value(np.zeros(4, dtype=int))
    with pytest.raises(ValueError, match=r"pi\[1\] = 1 is not a choice of state 1 \(its choices are 2..3\)"):
        ev.value(np.array([0, 1, 4]))
    with pytest.raises(ValueError, match="integer"):
        ev.value(np.zeros(3))


def test_evaluator_on_states_with_different_numbers_of_choices():
    """State 0 has two choices, state 1 one: a policy picks one of each state's own choices."""
    import scipy.sparse as sp

    P = sp.csr_array(np.array([[0.0, 1.0], [1.0, 0.0], [0.5, 0.5]]))
    R = np.array([1.0, 0.0, 2.0])
    ev = PolicyEvaluator(P, R, 0.5, row_groups=np.array([0, 2, 3]))
    v = ev.value(np.array([0, 2]))  # s0 -> s1 (r = 1); s1 -> 1/2 s0 + 1/2 s1 (r = 2)
    ref = np.linalg.solve(np.eye(2) - 0.5 * np.array([[0.0, 1.0], [0.5, 0.5]]), np.array([1.0, 2.0]))
    assert np.allclose(v, ref, atol=1e-14)
    with pytest.raises(ValueError, match=r"pi\[1\] = 1 is not a choice of state 1"):
        ev.value(np.array([0, 1]))


def _greedy(Q, **kw):
    """greedy_policy on an (S, A) table (full layout), as the chosen actions."""
    S, A = Q.shape
    groups = np.arange(0, S * A + 1, A)
    return greedy_policy(Q.ravel(), groups, **kw) - groups[:-1]


def test_greedy_ties_to_lowest_action():
    Q = np.array([[1.0, 1.0, 0.0], [0.0, 2.0, 2.0], [3.0, 3.0, 3.0], [0.0, 0.0, 0.5]])
    assert _greedy(Q).tolist() == [0, 1, 0, 2]
    assert greedy_policy(Q.ravel(), np.arange(0, 13, 3)).tolist() == [0, 4, 6, 11]  # choice indices
    assert _greedy(np.zeros((5, 4))).tolist() == [0] * 5
    # states with different numbers of choices: the lowest tied choice of each state's own choices
    assert greedy_policy(np.array([1.0, 1.0, 5.0, 0.0, 2.0, 2.0]), np.array([0, 2, 3, 6])).tolist() == [0, 2, 4]
    with pytest.raises(ValueError, match="row_groups"):
        greedy_policy(Q.ravel(), np.array([0, 3, 6]))
    with pytest.raises(ValueError, match="tie_rtol"):
        _greedy(Q, tie_rtol=-1.0)
    with pytest.raises(ValueError, match="not finite"):
        _greedy(np.array([[np.nan, 0.0]]))


def test_greedy_tie_rule_is_relative_to_the_sup_norm_of_q():
    """docs/method.md#greedy-ties: ties within 1e-9 * max(1, ||Q||_inf) go to the lowest action."""
    Q = np.array([[20.0, 20.0 + 1e-8], [0.0, 1e-10], [-5.0, -5.0 + 3e-8]])
    # tau = 1e-9 * 20 = 2e-8: rows 0 and 1 tie, row 2's gap 3e-8 is a real difference
    assert _greedy(Q).tolist() == [0, 0, 1]
    assert _greedy(Q, tie_rtol=0.0).tolist() == [1, 1, 1]  # plain argmax
    assert _greedy(Q[1:2]).tolist() == [0]  # scale max(1, 1e-10) = 1: tau = 1e-9
    assert _greedy(Q, tie_rtol=1e-12).tolist() == [1, 1, 1]


@settings(max_examples=200, deadline=None)
@given(
    values=st.lists(st.integers(-6, 6), min_size=2, max_size=24),
    A=st.integers(1, 4),
    scale=st.sampled_from([1e-3, 1.0, 7.3, 250.0]),
    seed=st.integers(0, 2**16),
)
def test_greedy_policy_is_unchanged_by_relative_1e13_perturbations(values, A, scale, seed):
    """Exactly tied actions (many repeated values) and perturbations of relative size 1e-13 of ||Q||:
    the policy with the default tie rule never changes, and it is the lowest exact maximiser."""
    rows = len(values) // A
    if rows == 0:
        return
    Q = np.array(values[: rows * A], dtype=np.float64).reshape(rows, A) * scale
    rng = np.random.default_rng(seed)
    norm = max(1.0, np.abs(Q).max())
    pi = _greedy(Q)
    exact = np.array([next(a for a in range(A) if Q[s, a] == Q[s].max()) for s in range(rows)])
    assert np.array_equal(pi, exact)
    for _ in range(5):
        noisy = Q + rng.uniform(-1e-13, 1e-13, size=Q.shape) * norm
        assert np.array_equal(_greedy(noisy), pi)


# ------------------------------------------------------------------ abstract update / grounding


def test_abstract_update_equals_full_update_read_out():
    P, R, gamma = random_mdp(6, 3, seed=3)
    rng = np.random.default_rng(0)
    n, K = 18, 5
    nu = rng.random((n, K))
    nu /= nu.sum(axis=1, keepdims=True)
    g = rng.integers(0, n, size=K)
    Qbar = rng.normal(size=K)
    full = concrete_update(*flat(P, R), gamma, ground(nu, Qbar), row_groups=rg(P))  # F on all n pairs
    assert np.allclose(abstract_update(*flat(P, R), gamma, nu, g, Qbar, row_groups=rg(P)), full[g], atol=1e-13)
    # lifting by decoder read-out and by a one-hot posterior agree
    eta = np.zeros((K, n))
    eta[np.arange(K), g] = 1.0
    assert np.array_equal(lift(g, full), full[g])
    assert np.allclose(lift(eta, full), full[g], atol=0)


def test_operators_name_bad_arguments():
    P, R, gamma = random_mdp(3, 2, seed=0)
    with pytest.raises(ValueError, match="gamma"):
        value_iteration(*flat(P, R), 1.0, row_groups=rg(P))
    with pytest.raises(ValueError, match="R must have shape"):
        concrete_update(flat(P, R)[0], R[:, :1].ravel(), gamma, np.zeros(6), row_groups=rg(P))
    with pytest.raises(ValueError, match="Qbar"):
        ground(np.ones((6, 2)) / 2, np.zeros(3))
    with pytest.raises(ValueError, match=r"decoder\[1\] = 9 is not a valid index"):
        lift(np.array([0, 9]), np.zeros(6))


# ------------------------------------------------------------------ Lemma 1 and Lemma 2


def _random_kernel(rng, rows, cols, sparsity=0.3):
    M = rng.random((rows, cols)) * (rng.random((rows, cols)) > sparsity)
    M[np.arange(rows), rng.integers(0, cols, rows)] += 0.1
    return M / M.sum(axis=1, keepdims=True)


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 10**6),
    S=st.integers(2, 7),
    A=st.integers(1, 4),
    Sb=st.integers(1, 6),
    gamma=st.floats(0.0, 0.99),
)
def test_deformed_operator_is_gamma_contraction(seed, S, A, Sb, gamma):
    """Lemma 1: ||Tdag V1 - Tdag V2|| <= gamma ||V1 - V2|| for random soft nu_S, eta_S (and Lemma 2
    for L and Gamma)."""
    rng = np.random.default_rng(seed)
    P, R, _ = random_mdp(S, A, seed=seed % 1000)
    nu_S = _random_kernel(rng, S, Sb)
    eta_S = _random_kernel(rng, Sb, S)
    V1, V2 = rng.normal(scale=5, size=Sb), rng.normal(scale=5, size=Sb)
    lhs = np.max(
        np.abs(
            deformed_operator(*flat(P, R), gamma, nu_S, eta_S, V1, row_groups=rg(P))
            - deformed_operator(*flat(P, R), gamma, nu_S, eta_S, V2, row_groups=rg(P))
        )
    )
    assert lhs <= gamma * np.max(np.abs(V1 - V2)) + 1e-12
    W1, W2 = rng.normal(size=S), rng.normal(size=S)
    assert np.max(np.abs(lift_value(W1, eta_S) - lift_value(W2, eta_S))) <= np.max(np.abs(W1 - W2)) + 1e-12
    assert np.max(np.abs(ground_value(V1, nu_S) - ground_value(V2, nu_S))) <= np.max(np.abs(V1 - V2)) + 1e-12


def test_deformed_operator_fixed_point_unique():
    rng = np.random.default_rng(5)
    P, R, gamma = random_mdp(6, 3, seed=5, gamma=0.8)
    nu_S, eta_S = _random_kernel(rng, 6, 3), _random_kernel(rng, 3, 6)
    fixed = []
    for start in (np.zeros(3), rng.normal(scale=50, size=3)):
        V = start
        for _ in range(400):
            V = deformed_operator(*flat(P, R), gamma, nu_S, eta_S, V, row_groups=rg(P))
        fixed.append(V)
    assert np.allclose(fixed[0], fixed[1], atol=1e-10)
    assert np.allclose(
        deformed_operator(*flat(P, R), gamma, nu_S, eta_S, fixed[0], row_groups=rg(P)), fixed[0], atol=1e-10
    )


def test_deformed_operator_identity_is_T():
    P, R, gamma = random_mdp(5, 2, seed=9)
    V = np.arange(5.0)
    assert np.allclose(
        deformed_operator(*flat(P, R), gamma, np.eye(5), np.eye(5), V, row_groups=rg(P)),
        bellman_optimality(*flat(P, R), gamma, V, row_groups=rg(P)),
    )


# ------------------------------------------------------------------ Definition 1 and homomorphisms


def _symmetric_chain():
    """A 5-state line 0-1-2-3-4 with reflection symmetry s -> 4 - s. Actions: 0 = left, 1 = right,
    2 = stay; slip 0.2 to 'stay'. Reward 1 at the ends (s = 0, 4), 0.3 in the middle.
    Homomorphism: f_S(s) = min(s, 4 - s) in {0, 1, 2}; the action map swaps left/right on the
    right half (s > 2): 'towards the centre' / 'outwards' / 'stay'. Representatives: the left half."""
    S, A = 5, 3
    P = np.zeros((S, A, S))
    for s in range(S):
        for a, step in ((0, -1), (1, +1), (2, 0)):
            t = min(max(s + step, 0), S - 1)
            P[s, a, t] += 0.8
            P[s, a, s] += 0.2
    R = np.tile(np.array([1.0, 0.0, 0.3, 0.0, 1.0])[:, None], (1, A))
    R[:, 2] -= 0.1
    f_S = np.array([0, 1, 2, 1, 0])
    # abstract actions: 0 = outwards (towards the nearer end), 1 = inwards, 2 = stay
    f_A = np.array([[0, 1, 2], [0, 1, 2], [0, 1, 2], [1, 0, 2], [1, 0, 2]])
    g_S = np.array([0, 1, 2])
    g_A = np.array([[0, 1, 2], [0, 1, 2], [0, 1, 2]])
    return P, R, 0.9, f_S, f_A, g_S, g_A


def test_soft_mdp_reduces_to_homomorphism_quotient():
    P, R, gamma, f_S, f_A, g_S, g_A = _symmetric_chain()
    S, A = R.shape
    nu_S, nu_A, eta_S, eta_A = deterministic_abstraction(f_S, f_A, g_S, g_A, S, A, 3, 3)
    soft = soft_abstract_mdp(*flat(P, R), gamma, nu_S=nu_S, nu_A=nu_A, eta_S=eta_S, eta_A=eta_A, row_groups=rg(P))
    # the quotient of Sec. 3, written directly
    rbar = np.array([[R[g_S[u], g_A[u, v]] for v in range(3)] for u in range(3)])
    Pbar = np.zeros((3, 3, 3))
    for u in range(3):
        for v in range(3):
            for s2 in range(S):
                Pbar[u, v, f_S[s2]] += P[g_S[u], g_A[u, v], s2]
    assert np.array_equal(soft.rbar, rbar)
    assert np.allclose(soft.Pbar, Pbar, atol=1e-15)
    assert soft.admissible.all()
    # it is a homomorphism: the abstract optimal value grounded through f_S equals V*
    V_star, _ = value_iteration(*flat(P, R), gamma, row_groups=rg(P))
    Vbar = np.zeros(3)
    for _ in range(2000):
        Vbar = abstract_bellman_optimality(soft, Vbar)
    assert np.allclose(Vbar[f_S], V_star, atol=1e-10)
    # and Lift/Gamma reduce to V(g_S(sbar)) and Vbar(f_S(s))
    assert np.array_equal(lift_value(V_star, eta_S), V_star[g_S])
    assert np.array_equal(ground_value(Vbar, nu_S), Vbar[f_S])


def test_soft_mdp_admissible_actions_and_stochasticity():
    rng = np.random.default_rng(2)
    P, R, gamma = random_mdp(5, 3, seed=2)
    nu_S = _random_kernel(rng, 5, 2, sparsity=0.0)
    nu_A = np.zeros((5, 3, 4))
    nu_A[..., :3] = _random_kernel(rng, 15, 3).reshape(5, 3, 3)  # abstract action 3 is never used
    eta_S = _random_kernel(rng, 2, 5)
    eta_A = _random_kernel(rng, 8, 3).reshape(2, 4, 3)
    soft = soft_abstract_mdp(*flat(P, R), gamma, nu_S=nu_S, nu_A=nu_A, eta_S=eta_S, eta_A=eta_A, row_groups=rg(P))
    assert soft.rbar.shape == (2, 4) and soft.Pbar.shape == (2, 4, 2)
    assert np.allclose(soft.Pbar.sum(axis=2), 1.0)
    assert (soft.rbar >= R.min() - 1e-12).all() and (soft.rbar <= R.max() + 1e-12).all()
    assert soft.admissible[:, :3].all() and not soft.admissible[:, 3].any()
    # brute force of eq. (4) at one entry
    u, v = 1, 2
    ref = sum(R[s, a] * eta_S[u, s] * eta_A[u, v, a] for s in range(5) for a in range(3))
    assert abs(soft.rbar[u, v] - ref) < 1e-14
    with pytest.raises(ValueError, match="eta_A"):
        soft_abstract_mdp(*flat(P, R), gamma, nu_S=nu_S, nu_A=nu_A, eta_S=eta_S, eta_A=eta_A[:, :3], row_groups=rg(P))
