"""Structured state-action Blahut-Arimoto solver (paper Sec. 5.1 eq. (18), App. F Algorithm 1).

Not used for any published number (docs/method.md#flat-ba-vs-algorithm-2); it is the paper's general method. For fixed
``beta, lam >= 0`` it minimises

    L = I_mu(Sbar; S) + lam * I_mu(Abar; S, A | Sbar) + beta * Delta_mu(nu, g)

over a state encoder ``nu_S(sbar | s)`` (S, Sb), a *tied* action encoder ``nu_A(abar | s, a)``
(n, Ab) shared across abstract states, and a block decoder ``g(sbar, abar)`` (Sb, Ab) of concrete
pair indices, with the joint law p(s, a, sbar, abar) = mu(s, a) nu_S(sbar|s) nu_A(abar|s,a) and
``mu`` uniform (so mu_S = 1/|S| and mu_A(a|s) = 1/|A|). Rates are in nats inside the objective
(as in the BA update exp(-beta d)); the fit also reports them in bits.

Marginals: pi(sbar) = sum_s mu_S(s) nu_S(sbar|s);
m(abar|sbar) = sum_{s,a} mu(s,a) nu_S(sbar|s) nu_A(abar|s,a) / pi(sbar) (uniform where pi = 0).

One iteration (Algorithm 1, in its order):

1. marginals pi, m of the current encoders;
2. state step: C_S(s, sbar) = E_{A ~ mu_A(.|s), Abar ~ nu_A(.|s,A)} [lam log(nu_A/m(Abar|sbar))
   + beta d((s,A), g(sbar,Abar))] and nu_S(sbar|s) ∝ pi(sbar) exp(-C_S(s, sbar)) (log domain);
   this is the exact minimiser of the variational upper bound of L with pi and m frozen;
3. action step (tied-parameter conditional RD update): for lam > 0, ``action_steps``
   majorise-minimise iterations, each the *exact* minimiser of the variational upper bound
   lam * sum p log(nu_A / m') + beta * Delta with m' the current conditional marginal frozen:

       nu_A(abar|s,a) ∝ exp( sum_sbar nu_S(sbar|s) [log m'(abar|sbar) - (beta/lam) d((s,a), g(sbar,abar))] ),

   followed by refreshing m'. (The bound is tight at m' = m, and the gap is a pi-weighted KL, so
   each iteration cannot increase lam I + beta Delta.) For lam = 0 (the lax variant) the exact
   minimiser is deterministic: nu_A(.|s,a) = the abar minimising sum_sbar nu_S(sbar|s) d((s,a),
   g(sbar,abar)) (lowest index within a relative ``tie_rtol``);
4. decoder step (blockwise medoid): for each abstract state with mass, the slice g(sbar, .) minimises
   sum_{s,a} sum_abar mu nu_S(sbar|s) nu_A(abar|s,a) d((s,a), g(sbar, abar)) over the admissible
   slices: ``decoder_slices="shared_state"`` (default, a reconstruction) requires all
   representatives of a block to share one concrete state u(sbar), g(sbar, abar) = (u(sbar),
   b(sbar, abar)); ``"free"`` lets every cell take any concrete pair (then the update is cellwise);
5. stop when the objective changes by at most ``tol``.

Every step minimises L or an upper bound that is tight at the current point, so the objective is
non-increasing (up to rounding and the relative tie tolerance of the argmins).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from rdabs import checks
from rdabs.rd.validation import check_beta, check_distortion, check_positive_int

M_FLOOR = 1e-300
LN2 = np.log(2.0)


@dataclass(frozen=True)
class StructuredFit:
    """Result of :func:`fit_structured`.

    nu_S (S, Sb), nu_A (n, Ab), decoder (Sb, Ab) int64 pair indices; ``state_rate_bits`` =
    I(Sbar;S), ``action_rate_bits`` = I(Abar;S,A|Sbar) (bits); ``distortion`` = Delta_mu;
    ``objective`` the history of L (nats: I_S + lam I_A + beta Delta) with entry 0 the initial
    point and entry k the value after iteration k; ``iterations``; ``converged``.
    """

    nu_S: np.ndarray
    nu_A: np.ndarray
    decoder: np.ndarray
    state_rate_bits: float
    action_rate_bits: float
    distortion: float
    objective: np.ndarray
    iterations: int
    converged: bool
    beta: float
    lam: float
    state_marginal: np.ndarray
    action_marginal: np.ndarray

    @property
    def rate_bits(self) -> float:
        """I(Sbar,Abar; S,A) = I(Sbar;S) + I(Abar;S,A|Sbar) in bits."""
        return self.state_rate_bits + self.action_rate_bits


def _softmax_rows(logits):
    mx = logits.max(axis=1, keepdims=True)
    mx = np.where(np.isfinite(mx), mx, 0.0)
    e = np.exp(logits - mx)
    e[~np.isfinite(e)] = 0.0
    return e / e.sum(axis=1, keepdims=True)


def _marginals(nu_S, nu_A, S, A):
    """pi (Sb,), joint M(sbar, abar) = pi m (Sb, Ab), m (Sb, Ab) (uniform on zero-mass rows)."""
    nA_s = nu_A.reshape(S, A, -1).mean(axis=1)  # (S, Ab): mean_a nu_A(abar|s,a)
    pi = nu_S.mean(axis=0)
    M = nu_S.T @ nA_s / S  # (Sb, Ab)
    m = np.empty_like(M)
    pos = pi > 0
    m[pos] = M[pos] / pi[pos, None]
    m[~pos] = 1.0 / M.shape[1]
    return pi, M, m, nA_s


def _xlogx_sum(p):
    p = p[p > 0]
    return float(np.sum(p * np.log(p)))


def structured_objective(nu_S, nu_A, decoder, D, n_states, n_actions, beta, lam) -> dict:
    """Evaluate L = I(Sbar;S) + lam I(Abar;S,A|Sbar) + beta Delta for given encoders and decoder.

    Returns a dict with ``state_rate`` and ``action_rate`` (nats), ``distortion`` and
    ``objective``. Shapes: nu_S (S, Sb), nu_A (n, Ab) (rows are conditional laws, summing to 1
    within :data:`rdabs.checks.ROW_SUM_ATOL`), decoder (Sb, Ab) pair indices, D (n, n) finite and
    non-negative; beta, lam finite and >= 0.
    """
    S = check_positive_int("n_states", n_states)
    A = check_positive_int("n_actions", n_actions)
    n = S * A
    nu_S = checks.stochastic_rows("nu_S", nu_S, shape=(S, None))
    nu_A = checks.stochastic_rows("nu_A", nu_A, shape=(n, None))
    g = checks.index_array("decoder", decoder, n, shape=(nu_S.shape[1], nu_A.shape[1]), kind="pair index")
    D = checks.array("D", D, shape=(n, n), nonnegative=True)
    beta = check_beta(beta)
    lam = checks.real("lam", lam, minimum=0.0)
    return _structured_objective(nu_S, nu_A, g, D, S, A, beta, lam)


def _structured_objective(nu_S, nu_A, g, D, S, A, beta, lam) -> dict:
    pi, M, m, _ = _marginals(nu_S, nu_A, S, A)
    # I(Sbar;S) = sum_s mu_S sum nu_S log nu_S - sum pi log pi
    i_s = _xlogx_sum(nu_S) / S - _xlogx_sum(pi)
    # I(Abar;S,A|Sbar) = sum_x mu sum nu_A log nu_A - sum_{sbar,abar} M log m
    pos = M > 0
    i_a = _xlogx_sum(nu_A) / (S * A) - float(np.sum(M[pos] * np.log(m[pos])))
    dist = _distortion(nu_S, nu_A, g, D, S, A)
    return {
        "state_rate": max(0.0, i_s),
        "action_rate": max(0.0, i_a),
        "distortion": dist,
        "objective": max(0.0, i_s) + lam * max(0.0, i_a) + beta * dist,
        "state_rate_raw": i_s,
        "action_rate_raw": i_a,
    }


def _gathered(D, g):
    """GD[x, sbar, abar] = D[x, g(sbar, abar)] (n, Sb, Ab)."""
    Sb, Ab = g.shape
    return D[:, g.reshape(-1)].reshape(D.shape[0], Sb, Ab)


def _distortion(nu_S, nu_A, g, D, S, A):
    GD = _gathered(D, g)
    T = np.einsum("xua,xa->xu", GD, nu_A)  # (n, Sb)
    nuS_x = np.repeat(nu_S, A, axis=0)  # (n, Sb): nu_S(sbar | s(x))
    return float(np.sum(nuS_x * T)) / (S * A)


def _tolerant_argmin_last(cost, rtol):
    """Lowest index along the last axis among entries within relative ``rtol`` of the minimum."""
    mn = cost.min(axis=-1, keepdims=True)
    return np.argmax(cost <= mn + rtol * np.abs(mn), axis=-1)


def _decoder_step(nu_S, nu_A, g, D, S, A, mode, rtol):
    n = S * A
    Sb, Ab = g.shape
    nuS_x = np.repeat(nu_S, A, axis=0)  # (n, Sb)
    W = (nuS_x[:, :, None] * nu_A[:, None, :]).reshape(n, Sb * Ab) / n  # w(x; sbar, abar)
    cost = (W.T @ D).reshape(Sb, Ab, n)  # cost[sbar, abar, y]
    mass_block = W.sum(axis=0).reshape(Sb, Ab)
    g_new = g.copy()
    for sb in range(Sb):
        if not mass_block[sb].sum() > 0:
            continue
        c = cost[sb]  # (Ab, n)
        if mode == "free":
            live = mass_block[sb] > 0
            best = _tolerant_argmin_last(c[live], rtol)
            g_new[sb, live] = best
        else:
            c4 = c.reshape(Ab, S, A)
            per_u = c4.min(axis=2).sum(axis=0)  # (S,): best slice cost with all reps at state u
            u = int(_tolerant_argmin_last(per_u, rtol))
            b = _tolerant_argmin_last(c4[:, u, :], rtol)  # (Ab,)
            g_new[sb] = u * A + b
    return g_new


def fit_structured(
    D,
    n_states: int,
    n_actions: int,
    beta,
    lam,
    *,
    n_abstract_states: int,
    n_abstract_actions: int,
    max_iter: int = 200,
    tol: float = 1e-9,
    seed: int | None = 0,
    init=None,
    action_steps: int = 5,
    decoder_slices: str = "shared_state",
    tie_rtol: float = 1e-9,
    log: Callable[[str], None] | None = None,
) -> StructuredFit:
    """Fit the structured abstraction (nu_S, nu_A, g) by Algorithm 1 (see the module docstring).

    Parameters
    ----------
    D : (n, n) pair distortion, n = n_states * n_actions, x = s * |A| + a.
    beta, lam : float >= 0. ``lam = 0`` is the lax variant (deterministic action matching).
    n_abstract_states, n_abstract_actions : alphabet sizes |Sbar|, |Abar|.
    max_iter, tol : at most ``max_iter`` iterations; stop when |L_k - L_{k-1}| <= tol.
    seed : random initial encoders from ``numpy.random.default_rng(seed)`` (used if ``init`` is None).
    init : optional (nu_S (S, Sb), nu_A (n, Ab), g (Sb, Ab)).
    action_steps : majorise-minimise iterations of the action step (lam > 0).
    decoder_slices : "shared_state" or "free" (admissible decoder slices, see module docstring).
    log : optional callable receiving one line per iteration.
    """
    t0 = time.perf_counter()
    D, beta, lam, S, A, Sb, Ab, max_iter, action_steps, tol, tie_rtol = _check_structured_args(
        D,
        n_states,
        n_actions,
        beta,
        lam,
        n_abstract_states,
        n_abstract_actions,
        max_iter,
        action_steps,
        decoder_slices,
        tol,
        tie_rtol,
    )
    n = S * A
    nu_S, nu_A, g = _initial_encoders(init, seed, S, A, Sb, Ab, n)

    def obj_of(nS, nA, gg):
        return _structured_objective(nS, nA, gg, D, S, A, beta, lam)

    history = [obj_of(nu_S, nu_A, g)["objective"]]
    converged = False
    it = 0
    for it in range(1, max_iter + 1):
        nu_S, GD = _state_step(nu_S, nu_A, g, D, S, A, beta, lam)  # 1. marginals, 2. state step
        nu_A = _action_step(nu_S, nu_A, GD, S, A, beta, lam, action_steps, tie_rtol)  # 3.
        # 4. decoder step
        g = _decoder_step(nu_S, nu_A, g, D, S, A, decoder_slices, tie_rtol)
        val = obj_of(nu_S, nu_A, g)
        history.append(val["objective"])
        if log is not None:
            log(
                f"rd.structured beta={beta:g} lam={lam:g} iter={it} objective={val['objective']:.9f} "
                f"I_S={val['state_rate'] / LN2:.4f}b I_A={val['action_rate'] / LN2:.4f}b "
                f"eps={val['distortion']:.5f} elapsed={time.perf_counter() - t0:.2f}s"
            )
        if abs(history[-1] - history[-2]) <= tol:
            converged = True
            break

    return _structured_result(nu_S, nu_A, g, obj_of(nu_S, nu_A, g), history, it, converged, S, A, beta, lam)


def _check_structured_args(
    D,
    n_states,
    n_actions,
    beta,
    lam,
    n_abstract_states,
    n_abstract_actions,
    max_iter,
    action_steps,
    decoder_slices,
    tol,
    tie_rtol,
):
    """Validated arguments of :func:`fit_structured` (docs/method.md#structured-ba), checked in order."""
    D = check_distortion(D)
    beta = check_beta(beta)
    lam = checks.real("lam", lam, minimum=0.0)
    S = check_positive_int("n_states", n_states)
    A = check_positive_int("n_actions", n_actions)
    n = S * A
    if D.shape[0] != n:
        raise ValueError(f"D is {D.shape} but n_states * n_actions = {n}")
    Sb = check_positive_int("n_abstract_states", n_abstract_states)
    Ab = check_positive_int("n_abstract_actions", n_abstract_actions)
    max_iter = check_positive_int("max_iter", max_iter)
    action_steps = check_positive_int("action_steps", action_steps)
    if decoder_slices not in ("shared_state", "free"):
        raise ValueError(f"decoder_slices must be 'shared_state' or 'free', got {decoder_slices!r}")
    tol = checks.real("tol", tol, minimum=0.0)
    tie_rtol = checks.real("tie_rtol", tie_rtol, minimum=0.0)
    d_max = float(D.max(initial=0.0))
    if not math.isfinite(beta * d_max):  # the objective I + beta * distortion would overflow
        raise ValueError(f"beta = {beta!r} times max D = {d_max!r} overflows; beta must be below {1.0e308 / d_max:.4g}")
    return D, beta, lam, S, A, Sb, Ab, max_iter, action_steps, tol, tie_rtol


def _initial_encoders(init, seed, S, A, Sb, Ab, n):
    """Initial ``(nu_S (S, Sb), nu_A (n, Ab), g (Sb, Ab))``: the given ``init`` or seeded random encoders (docs/method.md#structured-ba)."""
    if init is not None:
        try:
            nu_S, nu_A, g = init
        except (TypeError, ValueError):
            raise ValueError("init must be (nu_S, nu_A, g)") from None
        nu_S = checks.stochastic_rows("init nu_S", nu_S, shape=(S, Sb)).copy()
        nu_A = checks.stochastic_rows("init nu_A", nu_A, shape=(n, Ab)).copy()
        g = checks.index_array("init decoder", g, n, shape=(Sb, Ab), kind="pair index").copy()
    else:
        if seed is None:
            raise ValueError("give a seed or an init")
        rng = np.random.default_rng(seed)
        nu_S = rng.random((S, Sb)) + 0.5
        nu_S /= nu_S.sum(axis=1, keepdims=True)
        nu_A = rng.random((n, Ab)) + 0.5
        nu_A /= nu_A.sum(axis=1, keepdims=True)
        u = (np.arange(Sb) * (S - 1)) // max(Sb - 1, 1)
        g = (u[:, None] * A + (np.arange(Ab)[None, :] % A)).astype(np.int64)
    return nu_S, nu_A, g


def _state_step(nu_S, nu_A, g, D, S, A, beta, lam):
    """Steps 1-2 of docs/method.md#structured-ba: ``nu_S(sbar|s) ∝ pi(sbar) exp(-C_S(s, sbar))``.

    Returns ``(nu_S (S, Sb), GD (n, Sb, Ab))`` with ``GD[x, sbar, abar] = D[x, g(sbar, abar)]``."""
    # 1. marginals
    pi, M, m, nA_s = _marginals(nu_S, nu_A, S, A)
    # 2. state step
    GD = _gathered(D, g)  # (n, Sb, Ab)
    T = np.einsum("xua,xa->xu", GD, nu_A)  # (n, Sb): E_{abar} d
    Sb = g.shape[0]
    dist_s = T.reshape(S, A, Sb).mean(axis=1)  # (S, Sb)
    C = beta * dist_s
    if lam > 0:
        logm = np.log(np.maximum(m, M_FLOOR))
        # lam * (E nu_A log nu_A - E nu_A log m); the first term is constant in sbar
        C = C - lam * (nA_s @ logm.T)
    with np.errstate(divide="ignore"):
        logpi = np.log(pi)
    return _softmax_rows(logpi[None, :] - C), GD


def _action_step(nu_S, nu_A, GD, S, A, beta, lam, action_steps, tie_rtol):
    """Step 3 of docs/method.md#structured-ba: the tied action encoder ``nu_A (n, Ab)`` (MM steps, or argmin for lam = 0)."""
    n = S * A
    Ab = nu_A.shape[1]
    nuS_x = np.repeat(nu_S, A, axis=0)  # (n, Sb)
    dist_a = np.einsum("xu,xua->xa", nuS_x, GD)  # (n, Ab): sum_sbar nu_S d
    if lam > 0:
        for _ in range(action_steps):
            pi, M, m, nA_s = _marginals(nu_S, nu_A, S, A)
            logm = np.log(np.maximum(m, M_FLOOR))
            # (beta / lam) dist_a, shifted per row (a softmax ignores it) so that the row minimum
            # stays finite when beta / lam overflows
            shifted = dist_a - dist_a.min(axis=1, keepdims=True)
            with np.errstate(over="ignore"):
                logits = nuS_x @ logm - (shifted * beta) / lam
            nu_A = _softmax_rows(logits)
    else:
        best = _tolerant_argmin_last(dist_a, tie_rtol)
        nu_A = np.zeros((n, Ab))
        nu_A[np.arange(n), best] = 1.0
    return nu_A


def _structured_result(nu_S, nu_A, g, val, history, it, converged, S, A, beta, lam):
    """The fit as a :class:`StructuredFit`, rates in bits, marginals ``pi``, ``m`` of the final encoders (docs/method.md#structured-ba)."""
    pi, M, m, _ = _marginals(nu_S, nu_A, S, A)
    return StructuredFit(
        nu_S=nu_S,
        nu_A=nu_A,
        decoder=g,
        state_rate_bits=val["state_rate"] / LN2,
        action_rate_bits=val["action_rate"] / LN2,
        distortion=val["distortion"],
        objective=np.asarray(history),
        iterations=it,
        converged=converged,
        beta=beta,
        lam=lam,
        state_marginal=pi,
        action_marginal=m,
    )
