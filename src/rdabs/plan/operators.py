"""Planning operators on arrays (paper Sections 3-4 and App. G "Planning and grounding"; docs/method.md#operators).

Notation (paper / docs/method.md#conventions, one convention for the package, see :mod:`rdabs.conventions`):

* ``P`` the ``(n, S)`` choice-by-state matrix (canonical CSR), ``R`` ``(n,)``, pairs are the enabled
  choices ``x``; state ``s`` owns choices ``row_groups[s]:row_groups[s+1]`` (``x = s * A + a`` in the
  full layout).
* Flat joint code (the solver of App. F / docs/method.md#flat-ba): encoder ``nu`` ``(n, K)`` with rows summing to 1,
  decoder ``g`` ``(K,)`` of concrete choice indices (the representative ``g(z) = (u(z), b(z))``
  with ``u(z)`` the state of choice ``g(z)``).
* Concrete update (App. G):       ``(F Q)(x) = r(x) + gamma sum_s' P(s'|x) max_{x' in s'} Q(x')``.
* Backup of a value (eq. (1)):      ``(B V)(x) = r(x) + gamma sum_s' P(s'|x) V(s')``.
* Bellman optimality (Sec. 3):    ``(T V)(s) = max_{x in s} (B V)(x)``: the maximum over the state's own
  choices.
* Grounding (App. G):             ``Q_gr(x) = sum_z nu(z|x) Qbar(z)``  (``ground(nu, Qbar)``).
* Abstract update (App. G):       ``(Fbar Qbar)(z) = (F Q_gr)(g(z))``  -- F evaluated at the
  representatives only (identical numbers to computing F on all n choices and reading out).
* Lifting by decoder read-out:    ``(L Q)(z) = Q(g(z))`` (docs/method.md#operators; the deterministic-decoder lift).
* Value-level lifting / grounding (eq. (7)): ``(L V)(sbar) = sum_s eta_S(s|sbar) V(s)``,
  ``(Gamma Vbar)(s) = sum_sbar nu_S(sbar|s) Vbar(sbar)``.
* Deformed Bellman operator (Def. 3): ``Tdag = L T Gamma``.

Greedy policies take, in every state, its lowest choice (in label order) among those within
``tie_rtol * max(1, ||Q||_inf)`` of the state's maximum (:func:`greedy_policy`,
docs/method.md#greedy-ties); a policy is the ``(S,)`` array of the chosen choice indices.

The products with ``P`` of the value iteration are dense (``P``'s dense ``(n, S)`` block, whose BLAS
products define the optimal references of the published numbers) up to
:data:`DENSE_VALUE_ITERATION_MAX_ENTRIES` entries of that block (every default domain), and sparse
(CSR) above, so that a model of 10^5 states holds no ``(n, S)`` array; the other operators here use
the sparse matrix.
"""

from __future__ import annotations

import time
import warnings

import numpy as np

from rdabs import checks
from rdabs import conventions as cv
from rdabs.sizing import PLAN_DENSE_BLOCK_ENTRIES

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


def check_mdp_arrays(P, R, gamma, row_groups, *, where: str = "MDP"):
    """Return ``(P, R, gamma, row_groups)`` (canonical CSR, float64 ``(n,)``, a float, int64
    ``(S+1,)``) after the MDP check of :func:`rdabs.conventions.validate_mdp` (layout, finite entries,
    ``P >= 0``, rows of ``P`` summing to 1, ``gamma`` in [0, 1)); the ``ValueError`` names ``where``,
    the array, the index and the value. Planning does not read action labels."""
    try:
        P = cv.canonical_transitions(P, where=where)
        R = np.ascontiguousarray(R, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{where}: P and R must be numeric arrays: {e}") from None
    rg = np.asarray(row_groups)
    if rg.ndim != 1 or rg.size < 2 or not np.issubdtype(rg.dtype, np.integer):
        raise ValueError(f"{where}: row_groups must be a 1-D integer array of length S + 1 >= 2, got shape {rg.shape}")
    rg = rg.astype(np.int64)
    k = np.diff(rg)
    if rg[0] != 0 or (k < 1).any():
        s = int(np.flatnonzero(k < 1)[0]) if (k < 1).any() else 0
        raise ValueError(f"{where}: row_groups must start at 0 and give every state a choice (state {s} owns none)")
    position = np.arange(int(rg[-1]), dtype=np.int64) - np.repeat(rg[:-1], k)  # any valid labels
    cv.validate_mdp(P, R, gamma, rg, position, n_actions=int(k.max()), where=where)
    return P, R, float(gamma), rg


def _values(name, x, shapes):
    """A finite float64 array of one of ``shapes`` (``ValueError`` naming ``name`` otherwise)."""
    a = checks.array(name, x)
    if a.shape not in shapes:
        raise ValueError(f"{name} must have shape {' or '.join(map(str, shapes))}, got {a.shape}")
    return a


def backup(P, R, gamma, V, *, row_groups):
    """One-step backup ``(B V)(x) = r(x) + gamma E_{s'~P(.|x)} V(s')`` (paper eq. (1)).

    ``V`` ``(S,)`` -> ``(n,)``.
    """
    P, R, gamma, rg = check_mdp_arrays(P, R, gamma, row_groups, where="backup")
    V = _values("V", V, [(rg.size - 1,)])
    return R + gamma * (P @ V)


def bellman_optimality(P, R, gamma, V, *, row_groups):
    """Bellman optimality operator ``(T V)(s) = max_{x in s} (B V)(x)`` (paper Sec. 3). ``(S,) -> (S,)``."""
    return cv.state_max(backup(P, R, gamma, V, row_groups=row_groups), row_groups)


def concrete_update(P, R, gamma, Q, *, row_groups):
    """Concrete optimality update on Q (App. G): ``(F Q)(x) = r(x) + gamma sum_s' P(s'|x) max_{x' in s'} Q(x')``.

    ``Q`` ``(n,)`` -> ``(n,)``.
    """
    P, R, gamma, rg = check_mdp_arrays(P, R, gamma, row_groups, where="concrete_update")
    Q = _values("Q", Q, [(R.size,)])
    return R + gamma * (P @ cv.state_max(Q, rg))


DENSE_VALUE_ITERATION_MAX_ENTRIES = PLAN_DENSE_BLOCK_ENTRIES
"""Largest ``n * S`` for which value iteration multiplies by the dense ``(n, S)`` block of ``P``
(2^24 entries, 128 MiB; the published numbers' products); above, by the CSR matrix (the same sums up
to rounding). :data:`rdabs.sizing.PLAN_DENSE_BLOCK_ENTRIES`, which sizes the job."""


def value_iteration(P, R, gamma, tol=1e-12, max_iter=20000, *, row_groups, log=None):
    """Optimal references by value iteration from ``V_0 = 0`` (docs/method.md#operators).

    ``V_{k+1} = T V_k``; stops at the first ``k`` with ``||V_{k+1} - V_k||_inf < tol`` (strict) and
    returns that last iterate ``V* = V_{k+1}`` and ``Q* = r + gamma P V*`` (``(n,)``, one value per
    choice). The products use the dense ``(n, S)`` block of ``P`` up to
    :data:`DENSE_VALUE_ITERATION_MAX_ENTRIES` entries, the sparse matrix above (module docstring). Warns if
    ``max_iter`` sweeps do not reach the tolerance (the last iterate is returned).

    Returns ``(V_star (S,), Q_star (n,))``.
    """
    P, R, gamma, rg = check_mdp_arrays(P, R, gamma, row_groups, where="value_iteration")
    tol = checks.real("tol", tol, minimum=0.0, exclusive_minimum=True)
    max_iter = checks.count("max_iter", max_iter)
    S = rg.size - 1
    P2 = cv.dense_transitions(P) if P.shape[0] * S <= DENSE_VALUE_ITERATION_MAX_ENTRIES else P
    V = np.zeros(S)
    t0 = time.perf_counter()
    converged = False
    change = np.inf
    for it in range(int(max_iter)):
        V_new = cv.state_max(R + gamma * (P2 @ V), rg)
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
    Q = R + gamma * (P2 @ V)
    return V, Q


GREEDY_TIE_RTOL = 1e-9
"""Default relative tie tolerance of the greedy policy (docs/method.md#greedy-ties)."""


def greedy_policy(Q, row_groups, tie_rtol=GREEDY_TIE_RTOL):
    """Deterministic greedy policy ``pi(s) = min { x in s : Q(x) >= max_{y in s} Q(y) - tau }`` (docs/method.md#greedy-ties).

    The tie rule: every choice of ``s`` within ``tau = tie_rtol * max(1, max_x |Q(x)|)`` of the state's
    maximum counts as tied, and the **lowest** tied choice (lowest action label, choices being in label
    order) is taken. The scale is the sup norm of the whole Q (not of the state's choices) because a Q
    computed by another summation order (another grounding ``nu @ Qbar``, another BLAS) differs from
    this one by a few ulps of that scale in every entry; with ``tie_rtol = 1e-9`` (the default,
    :data:`GREEDY_TIE_RTOL`) such a Q gives the same policy unless an action gap lies within ~1e-14
    relative of ``tau`` itself. ``tie_rtol = 0`` is the plain argmax (only bit-identical values tie, so
    actions that tie in exact arithmetic are decided by rounding).

    ``Q`` is ``(n,)``, one value per choice of the layout ``row_groups``. Returns int64 ``(S,)``: the
    chosen choice index of every state (``choice_action`` of it gives the action label).
    """
    Q = checks.array("greedy_policy: Q", Q, ndim=1)
    rg = np.asarray(row_groups)
    if rg.ndim != 1 or rg.size < 2 or not np.issubdtype(rg.dtype, np.integer) or int(rg[-1]) != Q.size:
        raise ValueError(f"greedy_policy: row_groups must be (S+1,) integers ending at n = {Q.size}, got {rg!r}")
    if (np.diff(rg) < 1).any() or rg[0] != 0:
        raise ValueError(
            "greedy_policy: every state must own at least one choice (row_groups strictly increasing from 0)"
        )
    tie_rtol = check_tie_rtol(tie_rtol)
    return greedy_actions(Q, rg.astype(np.int64), tie_rtol)


def check_tie_rtol(tie_rtol) -> float:
    """``tie_rtol`` as a float after checking it is a finite number >= 0 (ValueError naming it)."""
    return checks.real("tie_rtol", tie_rtol, minimum=0.0)


def greedy_actions(Q, row_groups, tie_rtol=GREEDY_TIE_RTOL):
    """Unchecked core of :func:`greedy_policy` for a finite ``(n,)`` array (lowest tied choice)."""
    return cv.greedy_choices(Q, row_groups, tie_rtol)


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


def abstract_update(P, R, gamma, nu, g, Qbar, *, row_groups):
    """Abstract update by decoder read-out: ``(Fbar Qbar)(z) = (F Gamma Qbar)(g(z))`` (App. G).

    Only the grounded *greedy values* ``max_{x in s} (nu Qbar)(x)`` and the backup at the ``K``
    representative choices are needed; F is never computed on all ``n`` choices.
    ``nu`` ``(n, K)``, ``g`` ``(K,)`` int, ``Qbar`` ``(K,)`` -> ``(K,)``.
    """
    P, R, gamma, rg = check_mdp_arrays(P, R, gamma, row_groups, where="abstract_update")
    n = R.size
    nu = _check_encoder(nu)
    if nu.shape[0] != n:
        raise ValueError(f"encoder must have n = {n} rows (one per choice), got {nu.shape}")
    g = checks.index_array("decoder", g, n, shape=(nu.shape[1],), kind="choice index")
    V = cv.state_max(nu @ _values("Qbar", Qbar, [(nu.shape[1],)]), rg)
    return R[g] + gamma * (P[g] @ V)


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


def deformed_operator(P, R, gamma, nu_S, eta_S, Vbar, *, row_groups):
    """Deformed Bellman operator (paper Def. 3): ``Tdag Vbar = L T Gamma Vbar``.

    ``(Tdag Vbar)(sbar) = sum_s eta_S(s|sbar) (T Gamma Vbar)(s)``. ``nu_S`` ``(S, Sbar)``,
    ``eta_S`` ``(Sbar, S)``, ``Vbar`` ``(Sbar,)`` -> ``(Sbar,)``. A gamma-contraction in sup norm
    (Lemma 1) for any stochastic ``nu_S`` and ``eta_S``.
    """
    P, R, gamma, rg = check_mdp_arrays(P, R, gamma, row_groups, where="deformed_operator")
    S = rg.size - 1
    nu_S = checks.stochastic_rows("nu_S", nu_S, shape=(S, None))
    eta_S = checks.stochastic_rows("eta_S", eta_S, shape=(nu_S.shape[1], S))
    W = nu_S @ _values("Vbar", Vbar, [(nu_S.shape[1],)])
    TW = cv.state_max(R + gamma * (P @ W), rg)
    return eta_S @ TW
