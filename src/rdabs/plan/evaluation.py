"""Exact policy evaluation (paper App. G "Evaluation"; docs/method.md#evaluation).

For a deterministic policy ``pi`` ``(S,)`` (the chosen choice of every state, one of its own
choices): solve ``(I - gamma P^pi) v = r^pi`` by a direct linear solve, with ``r^pi(s) = r(pi(s))``
and ``P^pi(s, s') = P(s'|pi(s))`` (the ``(S, S)`` block of the chosen rows): dense LU (LAPACK) up to
:data:`DENSE_SOLVE_MAX_STATES` states, sparse LU (SuperLU, COLAMD ordering) of the stored entries
above, so that memory follows the transitions, not ``S^2`` (both exact up to rounding; tested to agree
to 1e-12 relative). The reported return is
the uniform state average ``(1/|S|) sum_s v(s)`` over **all** states (absorbing, terminal and
unreachable states included). Results are cached per policy, so one evaluator never solves the
same policy twice.
"""

from __future__ import annotations

import numpy as np

from rdabs.plan.operators import check_mdp_arrays
from rdabs.sizing import PLAN_DENSE_SOLVE_STATES

__all__ = ["PolicyEvaluator", "DENSE_SOLVE_MAX_STATES", "solve_policy"]

DENSE_SOLVE_MAX_STATES = PLAN_DENSE_SOLVE_STATES
"""Up to this many states a policy's system is solved dense (every default domain: the published
numbers); above, by sparse LU (:data:`rdabs.sizing.PLAN_DENSE_SOLVE_STATES`, which sizes the job)."""


def solve_policy(P_pi, r_pi, gamma: float) -> np.ndarray:
    """``v = (I - gamma P_pi)^{-1} r_pi`` ``(S,)`` for the chosen rows ``P_pi`` ``(S, S)`` (sparse) and
    rewards ``r_pi`` ``(S,)``: dense up to :data:`DENSE_SOLVE_MAX_STATES` states, sparse LU above."""
    S = P_pi.shape[0]
    if S <= DENSE_SOLVE_MAX_STATES:
        return np.linalg.solve(np.eye(S) - gamma * P_pi.toarray(), r_pi)
    import scipy.sparse as sp
    from scipy.sparse.linalg import splu

    A = (sp.identity(S, format="csc") - gamma * sp.csc_matrix(P_pi)).tocsc()
    A.sort_indices()
    return splu(A, permc_spec="COLAMD").solve(np.ascontiguousarray(r_pi, dtype=np.float64))


class PolicyEvaluator:
    """Cached exact evaluator of deterministic policies of one concrete MDP.

    ``P`` the ``(n, S)`` choice-by-state matrix, ``R`` ``(n,)``, ``gamma``, ``row_groups`` the
    layout. ``evaluator.value(pi)`` -> ``v^pi`` ``(S,)`` (read-only array),
    ``evaluator.mean_return(pi)`` -> ``mean_s v^pi(s)``, for ``pi`` ``(S,)`` choice indices with
    ``pi[s]`` a choice of ``s``. ``n_solves`` counts the linear solves actually performed (one per
    distinct policy); ``n_calls`` counts requests.
    """

    def __init__(self, P, R, gamma, *, row_groups):
        P, R, gamma, rg = check_mdp_arrays(P, R, gamma, row_groups, where="PolicyEvaluator")
        self.P, self.R, self.gamma, self.row_groups = P, R, gamma, rg
        self.S = rg.size - 1
        self._cache: dict[bytes, tuple[np.ndarray, float]] = {}
        self.n_solves = 0
        self.n_calls = 0

    def _check(self, pi):
        a = np.asarray(pi)
        if a.shape != (self.S,) or not np.issubdtype(a.dtype, np.integer):
            raise ValueError(f"policy pi must be an integer array of shape (S,) = ({self.S},), got {a.dtype} {a.shape}")
        a = np.ascontiguousarray(a, dtype=np.int64)
        bad = (a < self.row_groups[:-1]) | (a >= self.row_groups[1:])
        if bad.any():
            s = int(np.flatnonzero(bad)[0])
            raise ValueError(
                f"policy pi[{s}] = {int(a[s])} is not a choice of state {s} (its choices are "
                f"{int(self.row_groups[s])}..{int(self.row_groups[s + 1]) - 1})"
            )
        return a

    def _solve(self, pi):
        key = pi.tobytes()
        hit = self._cache.get(key)
        self.n_calls += 1
        if hit is None:
            v = solve_policy(self.P[pi], self.R[pi], self.gamma)
            v.setflags(write=False)
            hit = (v, float(np.mean(v)))
            self._cache[key] = hit
            self.n_solves += 1
        return hit

    def value(self, pi) -> np.ndarray:
        """Exact ``v^pi`` ``(S,)`` of the deterministic policy ``pi``."""
        return self._solve(self._check(pi))[0]

    def mean_return(self, pi) -> float:
        """``(1/|S|) sum_s v^pi(s)`` over all states."""
        return self._solve(self._check(pi))[1]

    @property
    def n_policies(self) -> int:
        return len(self._cache)
