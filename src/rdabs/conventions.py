"""The one array convention of the package (docs/method.md#conventions).

* ``P``: float64 array of shape ``(S, A, S)``, ``P[s, a, s2] = P(s2 | s, a)``.
* ``R``: float64 array of shape ``(S, A)``, the *expected* immediate reward ``r(s, a)``.
* ``gamma``: discount in ``[0, 1)``.
* Pairs ``x = (s, a)`` are flattened state-major: ``x = s * A + a``, ``n = S * A``.
  The inverse is ``s = x // A``, ``a = x % A``.
* A pair metric ``d`` is an ``(n, n)`` array; a state metric ``rho`` is ``(S, S)``.
* An encoder ``nu`` is ``(n, K)`` (rows sum to 1); a decoder ``g`` is ``(K,)`` of pair indices.
* ``mu`` is uniform on pairs, ``mu(x) = 1 / n``.
* Every reported information quantity is in bits.

:func:`validate_mdp` is called whenever an MDP is built or loaded.
"""

from __future__ import annotations

import numpy as np

STOCHASTIC_ATOL = 1e-12


class MDPValidationError(ValueError):
    """An MDP array violates the package convention."""


def validate_mdp(P, R, gamma, *, where: str = "MDP") -> None:
    """Check shapes, finiteness, non-negativity and row-stochasticity of ``(P, R, gamma)``.

    Raises :class:`MDPValidationError` naming the array, the first bad index and the value.
    """
    P = np.asarray(P)
    R = np.asarray(R)
    if P.ndim != 3:
        raise MDPValidationError(f"{where}: P must have shape (S, A, S), got ndim={P.ndim} shape={P.shape}")
    S, A, S2 = P.shape
    if S2 != S:
        raise MDPValidationError(f"{where}: P must have shape (S, A, S), got {P.shape} (last axis {S2} != {S})")
    if S < 1 or A < 1:
        raise MDPValidationError(f"{where}: P has an empty axis: shape {P.shape}")
    if R.shape != (S, A):
        raise MDPValidationError(f"{where}: R must have shape (S, A) = {(S, A)} to match P, got {R.shape}")
    if not np.issubdtype(P.dtype, np.floating) or not np.issubdtype(R.dtype, np.floating):
        raise MDPValidationError(f"{where}: P and R must be floating point, got {P.dtype} and {R.dtype}")
    bad = ~np.isfinite(P)
    if bad.any():
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        raise MDPValidationError(f"{where}: P{list(idx)} is not finite: {float(P[idx])!r}")
    bad = ~np.isfinite(R)
    if bad.any():
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        raise MDPValidationError(f"{where}: R{list(idx)} is not finite: {float(R[idx])!r}")
    bad = P < 0
    if bad.any():
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        raise MDPValidationError(f"{where}: P{list(idx)} is negative: {float(P[idx])!r}")
    sums = P.sum(axis=2)
    bad = np.abs(sums - 1.0) > STOCHASTIC_ATOL
    if bad.any():
        s, a = (int(i) for i in np.argwhere(bad)[0])
        raise MDPValidationError(
            f"{where}: P is not row-stochastic: sum_s2 P[{s}, {a}, s2] = {float(sums[s, a])!r} "
            f"(|sum - 1| > {STOCHASTIC_ATOL:g})"
        )
    try:
        g = float(gamma)
    except (TypeError, ValueError):
        raise MDPValidationError(f"{where}: gamma must be a number, got {gamma!r}") from None
    if not (0.0 <= g < 1.0) or not np.isfinite(g):
        raise MDPValidationError(f"{where}: gamma must be in [0, 1), got {gamma!r}")


#: The columns every planning trace has, one value per checkpoint (group ``trace`` of a plan
#: artifact; docs/method.md#planning). Traces may carry more (``rdabs.plan.EXTRA_COLUMNS``).
TRACE_COLUMNS = (
    "sweep",
    "beta",
    "rung",
    "active_codes",
    "cost",
    "residual",
    "abstraction_error",
    "policy_return",
    "q_error",
    "value_error",
    "switch",
    "learning_term",
    "abstraction_term",
    "bound",
    "true_error",
    "hypothesis_holds",
)
