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


def check_mdp_arrays(P, R, gamma):
    """Return ``(P, R, gamma)`` as float64 arrays after shape checks (ValueError naming the argument)."""
    P = np.asarray(P, dtype=np.float64)
    R = np.asarray(R, dtype=np.float64)
    if P.ndim != 3 or P.shape[0] != P.shape[2]:
        raise ValueError(f"P must have shape (S, A, S), got {P.shape}")
    if R.shape != P.shape[:2]:
        raise ValueError(f"R must have shape (S, A) = {P.shape[:2]}, got {R.shape}")
    try:
        gamma = float(gamma)
    except (TypeError, ValueError):
        raise ValueError(f"gamma must be a number in [0, 1), got {gamma!r}") from None
    if not (0.0 <= gamma < 1.0):
        raise ValueError(f"gamma must be in [0, 1), got {gamma!r}")
    return P, R, gamma


def backup(P, R, gamma, V):
    """One-step backup ``(B V)(s, a) = r(s, a) + gamma E_{s'~P(.|s,a)} V(s')`` (paper eq. (1)).

    ``V`` ``(S,)`` -> ``(S, A)``.
    """
    P, R, gamma = check_mdp_arrays(P, R, gamma)
    S, A, _ = P.shape
    V = np.asarray(V, dtype=np.float64)
    if V.shape != (S,):
        raise ValueError(f"V must have shape (S,) = ({S},), got {V.shape}")
    return R + gamma * (P.reshape(S * A, S) @ V).reshape(S, A)


def bellman_optimality(P, R, gamma, V):
    """Bellman optimality operator ``(T V)(s) = max_a (B V)(s, a)`` (paper Sec. 3). ``(S,) -> (S,)``."""
    return backup(P, R, gamma, V).max(axis=1)


def concrete_update(P, R, gamma, Q):
    """Concrete optimality update on Q (App. G): ``(F Q)(s,a) = r(s,a) + gamma sum_s' P(s'|s,a) max_a' Q(s',a')``.

    ``Q`` may be ``(S, A)`` or flat ``(n,)``; the result has the same shape.
    """
    P, R, gamma = check_mdp_arrays(P, R, gamma)
    S, A, _ = P.shape
    Q = np.asarray(Q, dtype=np.float64)
    if Q.shape not in ((S, A), (S * A,)):
        raise ValueError(f"Q must have shape (S, A) = {(S, A)} or (n,) = ({S * A},), got {Q.shape}")
    out = backup(P, R, gamma, Q.reshape(S, A).max(axis=1))
    return out.reshape(Q.shape)


def value_iteration(P, R, gamma, tol=1e-12, max_iter=20000, *, log=None):
    """Optimal references by value iteration from ``V_0 = 0`` (docs/method.md#operators).

    ``V_{k+1} = T V_k``; stops at the first ``k`` with ``||V_{k+1} - V_k||_inf < tol`` (strict) and
    returns that last iterate ``V* = V_{k+1}`` and ``Q* = r + gamma P V*`` (``(S, A)``).
    Warns if ``max_iter`` sweeps do not reach the tolerance (the last iterate is returned).

    Returns ``(V_star (S,), Q_star (S, A))``.
    """
    P, R, gamma = check_mdp_arrays(P, R, gamma)
    if not (tol > 0):
        raise ValueError(f"tol must be > 0, got {tol!r}")
    if int(max_iter) < 1:
        raise ValueError(f"max_iter must be >= 1, got {max_iter!r}")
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
    if not np.isfinite(Q).all():
        raise ValueError("greedy_policy: Q contains NaN or infinite entries")
    tie_rtol = check_tie_rtol(tie_rtol)
    return greedy_actions(Q, tie_rtol)


def check_tie_rtol(tie_rtol) -> float:
    """``tie_rtol`` as a float after checking it is a finite number >= 0 (ValueError naming it)."""
    try:
        t = float(tie_rtol)
    except (TypeError, ValueError):
        raise ValueError(f"tie_rtol must be a number >= 0, got {tie_rtol!r}") from None
    if not (t >= 0 and np.isfinite(t)):
        raise ValueError(f"tie_rtol must be a finite number >= 0, got {tie_rtol!r}")
    return t


def greedy_actions(Q, tie_rtol=GREEDY_TIE_RTOL):
    """Unchecked core of :func:`greedy_policy` for a finite ``(S, A)`` array (lowest tied action)."""
    if tie_rtol == 0.0 or Q.size == 0:
        return np.argmax(Q, axis=1).astype(np.int64, copy=False)
    tau = tie_rtol * max(1.0, float(np.max(np.abs(Q))))
    mx = Q.max(axis=1, keepdims=True)
    return np.argmax(Q >= mx - tau, axis=1).astype(np.int64, copy=False)


def _check_encoder(nu, name="encoder"):
    nu = np.asarray(nu, dtype=np.float64)
    if nu.ndim != 2:
        raise ValueError(f"{name} must be a 2-D (rows, codes) array, got shape {nu.shape}")
    return nu


def ground(nu, Qbar):
    """Grounding through a soft encoder: ``Q_gr(x) = sum_z nu(z|x) Qbar(z)`` (App. G; eq. (7) for values).

    ``nu`` ``(n, K)`` (or ``(S, Sbar)`` for values), ``Qbar`` ``(K,)`` -> ``(n,)``.
    """
    nu = _check_encoder(nu)
    Qbar = np.asarray(Qbar, dtype=np.float64)
    if Qbar.shape != (nu.shape[1],):
        raise ValueError(f"Qbar must have shape (K,) = ({nu.shape[1]},) to match the encoder, got {Qbar.shape}")
    return nu @ Qbar


def lift(decoder, Q):
    """Lifting concrete values to codes.

    * ``decoder`` an integer array ``(K,)`` of pair (or state) indices: decoder read-out
      ``(L Q)(z) = Q(g(z))`` (docs/method.md#operators; used at adaptive switches).
    * ``decoder`` a float matrix ``eta`` ``(K, n)`` with rows summing to 1: posterior average
      ``(L Q)(z) = sum_x eta(x|z) Q(x)`` (paper eq. (7)).
    """
    Q = np.asarray(Q, dtype=np.float64).ravel()
    dec = np.asarray(decoder)
    if dec.ndim == 1 and np.issubdtype(dec.dtype, np.integer):
        if dec.size and (dec.min() < 0 or dec.max() >= Q.size):
            raise ValueError(f"decoder indices must lie in [0, {Q.size}), got range [{dec.min()}, {dec.max()}]")
        return Q[dec]
    if dec.ndim == 2:
        dec = dec.astype(np.float64)
        if dec.shape[1] != Q.size:
            raise ValueError(f"decoder matrix must have shape (K, {Q.size}), got {dec.shape}")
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
    P, R, gamma = check_mdp_arrays(P, R, gamma)
    S, A, _ = P.shape
    nu = _check_encoder(nu)
    if nu.shape[0] != S * A:
        raise ValueError(f"encoder must have n = S*A = {S * A} rows, got {nu.shape}")
    g = np.asarray(g)
    if g.shape != (nu.shape[1],) or not np.issubdtype(g.dtype, np.integer):
        raise ValueError(f"decoder must be an integer array of shape ({nu.shape[1]},), got {g.dtype} {g.shape}")
    V = ground(nu, Qbar).reshape(S, A).max(axis=1)
    P2 = P.reshape(S * A, S)
    return R.reshape(-1)[g] + gamma * (P2[g] @ V)


def lift_value(V, eta_S):
    """Value lifting (paper eq. (7)): ``(L V)(sbar) = sum_s eta_S(s|sbar) V(s)``; ``eta_S`` ``(Sbar, S)``."""
    eta_S = np.asarray(eta_S, dtype=np.float64)
    V = np.asarray(V, dtype=np.float64)
    if eta_S.ndim != 2 or V.shape != (eta_S.shape[1],):
        raise ValueError(f"eta_S must be (Sbar, S) and V (S,), got {eta_S.shape} and {V.shape}")
    return eta_S @ V


def ground_value(Vbar, nu_S):
    """Value grounding (paper eq. (7)): ``(Gamma Vbar)(s) = sum_sbar nu_S(sbar|s) Vbar(sbar)``; ``nu_S`` ``(S, Sbar)``."""
    nu_S = np.asarray(nu_S, dtype=np.float64)
    Vbar = np.asarray(Vbar, dtype=np.float64)
    if nu_S.ndim != 2 or Vbar.shape != (nu_S.shape[1],):
        raise ValueError(f"nu_S must be (S, Sbar) and Vbar (Sbar,), got {nu_S.shape} and {Vbar.shape}")
    return nu_S @ Vbar


def deformed_operator(P, R, gamma, nu_S, eta_S, Vbar):
    """Deformed Bellman operator (paper Def. 3): ``Tdag Vbar = L T Gamma Vbar``.

    ``(Tdag Vbar)(sbar) = sum_s eta_S(s|sbar) (T Gamma Vbar)(s)``. ``nu_S`` ``(S, Sbar)``,
    ``eta_S`` ``(Sbar, S)``, ``Vbar`` ``(Sbar,)`` -> ``(Sbar,)``. A gamma-contraction in sup norm
    (Lemma 1) for any stochastic ``nu_S`` and ``eta_S``.
    """
    P, R, gamma = check_mdp_arrays(P, R, gamma)
    S = P.shape[0]
    nu_S = np.asarray(nu_S, dtype=np.float64)
    eta_S = np.asarray(eta_S, dtype=np.float64)
    if nu_S.ndim != 2 or nu_S.shape[0] != S:
        raise ValueError(f"nu_S must have shape (S, Sbar) with S = {S}, got {nu_S.shape}")
    if eta_S.shape != (nu_S.shape[1], S):
        raise ValueError(f"eta_S must have shape (Sbar, S) = {(nu_S.shape[1], S)}, got {eta_S.shape}")
    W = ground_value(Vbar, nu_S)
    return lift_value(bellman_optimality(P, R, gamma, W), eta_S)
