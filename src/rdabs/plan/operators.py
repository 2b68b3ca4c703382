"""Planning operators on arrays (paper Sections 3-4 and App. G "Planning and grounding"; docs/method.md#operators).

Notation (paper / docs/method.md#conventions, one convention for the package, see :mod:`rdabs.conventions`):

* ``P`` ``(S, A, S)``, ``R`` ``(S, A)``, pairs ``x = s * A + a``, ``n = S * A``.
* Flat joint code (the solver of App. F / docs/method.md#flat-ba): encoder ``nu`` ``(n, K)`` with rows summing to 1,
  decoder ``g`` ``(K,)`` of concrete pair indices (the representative ``g(z) = (u(z), b(z))`` with
  ``u(z) = g(z) // A``).
* Concrete update (App. G):       ``(F Q)(s, a) = r(s, a) + gamma sum_s' P(s'|s,a) max_a' Q(s', a')``.
* Backup of a value (eq. (1)):      ``(B V)(s, a) = r(s, a) + gamma sum_s' P(s'|s,a) V(s')``.
* Bellman optimality (Sec. 3):    ``(T V)(s) = max_a (B V)(s, a)``.
* Grounding (App. G):             ``Q_gr(x) = sum_z nu(z|x) Qbar(z)``  (``ground(nu, Qbar)``).
* Abstract update (App. G):       ``(Fbar Qbar)(z) = (F Q_gr)(g(z))``  -- F evaluated at the
  representatives only (identical numbers to computing F on all n pairs and reading out).
* Lifting by decoder read-out:    ``(L Q)(z) = Q(g(z))`` (docs/method.md#operators; the deterministic-decoder lift).
* Value-level lifting / grounding (eq. (7)): ``(L V)(sbar) = sum_s eta_S(s|sbar) V(s)``,
  ``(Gamma Vbar)(s) = sum_sbar nu_S(sbar|s) Vbar(sbar)``.
* Deformed Bellman operator (Def. 3): ``Tdag = L T Gamma``.

Greedy policies take the lowest action index among the actions within ``tie_rtol * max(1, ||Q||_inf)``
of the maximum (:func:`greedy_policy`, docs/method.md#greedy-ties).
"""

from __future__ import annotations

import time
import warnings

import numpy as np

from rdabs import checks
from rdabs.conventions import validate_mdp

__all__ = [
    "check_mdp_arrays",
    "backup",
    "bellman_optimality",
    "concrete_update",
    "value_iteration",
    "greedy_policy",
    "greedy_actions",
    "check_tie_rtol",
    "GREEDY_TIE_RTOL",
    "ground",
    "lift",
    "abstract_update",
    "lift_value",
    "ground_value",
    "deformed_operator",
]


def check_mdp_arrays(P, R, gamma, *, where: str = "MDP"):
    """Return ``(P, R, gamma)`` as float64 arrays and a float after the full MDP check of
    :func:`rdabs.conventions.validate_mdp` (shapes, finite entries, ``P >= 0``, rows of ``P``
    summing to 1, ``gamma`` in [0, 1)); the ``ValueError`` names ``where``, the array, the index and
    the value."""
    try:
        P = np.ascontiguousarray(P, dtype=np.float64)
        R = np.ascontiguousarray(R, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{where}: P and R must be numeric arrays: {e}") from None
    validate_mdp(P, R, gamma, where=where)
    return P, R, float(gamma)


def _values(name, x, shapes):
    """A finite float64 array of one of ``shapes`` (``ValueError`` naming ``name`` otherwise)."""
    a = checks.array(name, x)
    if a.shape not in shapes:
        raise ValueError(f"{name} must have shape {' or '.join(map(str, shapes))}, got {a.shape}")
    return a


def backup(P, R, gamma, V):
    """One-step backup ``(B V)(s, a) = r(s, a) + gamma E_{s'~P(.|s,a)} V(s')`` (paper eq. (1)).

    ``V`` ``(S,)`` -> ``(S, A)``.
    """
    P, R, gamma = check_mdp_arrays(P, R, gamma, where="backup")
    S, A, _ = P.shape
    V = _values("V", V, [(S,)])
    return R + gamma * (P.reshape(S * A, S) @ V).reshape(S, A)


def bellman_optimality(P, R, gamma, V):
    """Bellman optimality operator ``(T V)(s) = max_a (B V)(s, a)`` (paper Sec. 3). ``(S,) -> (S,)``."""
    return backup(P, R, gamma, V).max(axis=1)


def concrete_update(P, R, gamma, Q):
    """Concrete optimality update on Q (App. G): ``(F Q)(s,a) = r(s,a) + gamma sum_s' P(s'|s,a) max_a' Q(s',a')``.

    ``Q`` may be ``(S, A)`` or flat ``(n,)``; the result has the same shape.
    """
    P, R, gamma = check_mdp_arrays(P, R, gamma, where="concrete_update")
    S, A, _ = P.shape
    Q = _values("Q", Q, [(S, A), (S * A,)])
    out = R + gamma * (P.reshape(S * A, S) @ Q.reshape(S, A).max(axis=1)).reshape(S, A)
    return out.reshape(Q.shape)


def value_iteration(P, R, gamma, tol=1e-12, max_iter=20000, *, log=None):
    """Optimal references by value iteration from ``V_0 = 0`` (docs/method.md#operators).

    ``V_{k+1} = T V_k``; stops at the first ``k`` with ``||V_{k+1} - V_k||_inf < tol`` (strict) and
    returns that last iterate ``V* = V_{k+1}`` and ``Q* = r + gamma P V*`` (``(S, A)``).
    Warns if ``max_iter`` sweeps do not reach the tolerance (the last iterate is returned).

    Returns ``(V_star (S,), Q_star (S, A))``.
    """
    P, R, gamma = check_mdp_arrays(P, R, gamma, where="value_iteration")
    tol = checks.real("tol", tol, minimum=0.0, exclusive_minimum=True)
    max_iter = checks.count("max_iter", max_iter)
    S, A, _ = P.shape
    P2 = P.reshape(S * A, S)
    V = np.zeros(S)
    t0 = time.perf_counter()
    converged = False
    change = np.inf
    for it in range(int(max_iter)):
        V_new = (R + gamma * (P2 @ V).reshape(S, A)).max(axis=1)
        change = float(np.max(np.abs(V_new - V)))
        V = V_new
        if log is not None and (it % 500 == 0):
            log(f"value iteration {it}: sup change {change:.3e} ({time.perf_counter() - t0:.1f}s)")
        if change < tol:
            converged = True
            break
    if log is not None:
        log(
            f"value iteration stopped after {it + 1} sweeps: sup change {change:.3e} "
            f"converged={converged} ({time.perf_counter() - t0:.1f}s)"
        )
    if not converged:
        warnings.warn(
            f"value_iteration: sup change {change:.3e} >= tol {tol:g} after {max_iter} sweeps",
            RuntimeWarning,
            stacklevel=2,
        )
    Q = R + gamma * (P2 @ V).reshape(S, A)
    return V, Q


GREEDY_TIE_RTOL = 1e-9
"""Default relative tie tolerance of the greedy policy (docs/method.md#greedy-ties)."""


def greedy_policy(Q, n_actions=None, tie_rtol=GREEDY_TIE_RTOL):
    """Deterministic greedy policy ``pi(s) = min { a : Q(s, a) >= max_b Q(s, b) - tau }`` (docs/method.md#greedy-ties).

    The tie rule: every action within ``tau = tie_rtol * max(1, max_{s,a} |Q(s, a)|)`` of the state's
    maximum counts as tied, and the **lowest** tied action index is taken. The scale is the sup norm
    of the whole Q (not of the state's row) because a Q computed by another summation order (another
    grounding ``nu @ Qbar``, another BLAS) differs from this one by a few ulps of that scale in every
    entry; with ``tie_rtol = 1e-9`` (the default, :data:`GREEDY_TIE_RTOL`) such a Q gives the same
    policy unless an action gap lies within ~1e-14 relative of ``tau`` itself. ``tie_rtol = 0`` is the
    plain argmax (only bit-identical values tie, so actions that tie in exact arithmetic are decided
    by rounding).

    ``Q`` is ``(S, A)``, or flat ``(n,)`` together with ``n_actions``. Returns int64 ``(S,)``.
    """
    Q = np.asarray(Q, dtype=np.float64)
    if Q.ndim == 1:
        if n_actions is None:
            raise ValueError("greedy_policy: a flat Q needs n_actions")
        A = int(n_actions)
        if A < 1 or Q.size % A:
            raise ValueError(f"greedy_policy: flat Q of length {Q.size} is not a multiple of n_actions={n_actions}")
        Q = Q.reshape(-1, A)
    elif Q.ndim != 2:
        raise ValueError(f"greedy_policy: Q must be (S, A) or (n,), got shape {Q.shape}")
    Q = checks.array("greedy_policy: Q", Q)
    if Q.shape[1] < 1:
        raise ValueError(f"greedy_policy: Q must have at least one action, got shape {Q.shape}")
    tie_rtol = check_tie_rtol(tie_rtol)
    return greedy_actions(Q, tie_rtol)


def check_tie_rtol(tie_rtol) -> float:
    """``tie_rtol`` as a float after checking it is a finite number >= 0 (ValueError naming it)."""
    return checks.real("tie_rtol", tie_rtol, minimum=0.0)


def greedy_actions(Q, tie_rtol=GREEDY_TIE_RTOL):
    """Unchecked core of :func:`greedy_policy` for a finite ``(S, A)`` array (lowest tied action)."""
    if tie_rtol == 0.0 or Q.size == 0:
        return np.argmax(Q, axis=1).astype(np.int64, copy=False)
    tau = tie_rtol * max(1.0, float(np.max(np.abs(Q))))
    mx = Q.max(axis=1, keepdims=True)
    return np.argmax(Q >= mx - tau, axis=1).astype(np.int64, copy=False)


def _check_encoder(nu, name="encoder"):
    """A soft encoder: (rows, codes), every row a conditional law (finite, >= 0, summing to 1
    within :data:`rdabs.checks.ROW_SUM_ATOL`)."""
    return checks.stochastic_rows(name, nu)


def ground(nu, Qbar):
    """Grounding through a soft encoder: ``Q_gr(x) = sum_z nu(z|x) Qbar(z)`` (App. G; eq. (7) for values).

    ``nu`` ``(n, K)`` (or ``(S, Sbar)`` for values), ``Qbar`` ``(K,)`` -> ``(n,)``.
    """
    nu = _check_encoder(nu)
    Qbar = _values("Qbar", Qbar, [(nu.shape[1],)])
    return nu @ Qbar


def lift(decoder, Q):
    """Lifting concrete values to codes.

    * ``decoder`` an integer array ``(K,)`` of pair (or state) indices: decoder read-out
      ``(L Q)(z) = Q(g(z))`` (docs/method.md#operators; used at adaptive switches).
    * ``decoder`` a float matrix ``eta`` ``(K, n)`` with rows summing to 1: posterior average
      ``(L Q)(z) = sum_x eta(x|z) Q(x)`` (paper eq. (7)).
    """
    Q = checks.array("Q", Q).ravel()
    dec = np.asarray(decoder)
    if dec.ndim == 1 and np.issubdtype(dec.dtype, np.integer):
        return Q[checks.index_array("decoder", dec, Q.size)]
    if dec.ndim == 2:
        dec = checks.stochastic_rows("decoder", dec, shape=(None, Q.size))
        return dec @ Q
    raise ValueError(
        f"decoder must be an integer (K,) array or a (K, n) matrix, got dtype {dec.dtype} shape {dec.shape}"
    )


def abstract_update(P, R, gamma, nu, g, Qbar):
    """Abstract update by decoder read-out: ``(Fbar Qbar)(z) = (F Gamma Qbar)(g(z))`` (App. G).

    Only the grounded *greedy values* ``max_a (nu Qbar)(s, a)`` and the backup at the ``K``
    representative pairs are needed; F is never computed on all ``n`` pairs.
    ``nu`` ``(n, K)``, ``g`` ``(K,)`` int, ``Qbar`` ``(K,)`` -> ``(K,)``.
    """
    P, R, gamma = check_mdp_arrays(P, R, gamma, where="abstract_update")
    S, A, _ = P.shape
    nu = _check_encoder(nu)
    if nu.shape[0] != S * A:
        raise ValueError(f"encoder must have n = S*A = {S * A} rows, got {nu.shape}")
    g = checks.index_array("decoder", g, S * A, shape=(nu.shape[1],), kind="pair index")
    V = (nu @ _values("Qbar", Qbar, [(nu.shape[1],)])).reshape(S, A).max(axis=1)
    P2 = P.reshape(S * A, S)
    return R.reshape(-1)[g] + gamma * (P2[g] @ V)


def lift_value(V, eta_S):
    """Value lifting (paper eq. (7)): ``(L V)(sbar) = sum_s eta_S(s|sbar) V(s)``; ``eta_S`` ``(Sbar, S)``."""
    eta_S = checks.stochastic_rows("eta_S", eta_S)
    V = _values("V", V, [(eta_S.shape[1],)])
    return eta_S @ V


def ground_value(Vbar, nu_S):
    """Value grounding (paper eq. (7)): ``(Gamma Vbar)(s) = sum_sbar nu_S(sbar|s) Vbar(sbar)``; ``nu_S`` ``(S, Sbar)``."""
    nu_S = checks.stochastic_rows("nu_S", nu_S)
    Vbar = _values("Vbar", Vbar, [(nu_S.shape[1],)])
    return nu_S @ Vbar


def deformed_operator(P, R, gamma, nu_S, eta_S, Vbar):
    """Deformed Bellman operator (paper Def. 3): ``Tdag Vbar = L T Gamma Vbar``.

    ``(Tdag Vbar)(sbar) = sum_s eta_S(s|sbar) (T Gamma Vbar)(s)``. ``nu_S`` ``(S, Sbar)``,
    ``eta_S`` ``(Sbar, S)``, ``Vbar`` ``(Sbar,)`` -> ``(Sbar,)``. A gamma-contraction in sup norm
    (Lemma 1) for any stochastic ``nu_S`` and ``eta_S``.
    """
    P, R, gamma = check_mdp_arrays(P, R, gamma, where="deformed_operator")
    S, A, _ = P.shape
    nu_S = checks.stochastic_rows("nu_S", nu_S, shape=(S, None))
    eta_S = checks.stochastic_rows("eta_S", eta_S, shape=(nu_S.shape[1], S))
    W = nu_S @ _values("Vbar", Vbar, [(nu_S.shape[1],)])
    TW = (R + gamma * (P.reshape(S * A, S) @ W).reshape(S, A)).max(axis=1)
    return eta_S @ TW
