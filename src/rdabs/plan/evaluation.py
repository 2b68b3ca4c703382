"""Exact policy evaluation (paper App. G "Evaluation"; docs/method.md#evaluation).

For a deterministic policy ``pi`` ``(S,)``: solve ``(I - gamma P^pi) v = r^pi`` by a dense linear
solve, with ``r^pi(s) = r(s, pi(s))`` and ``P^pi(s, s') = P(s'|s, pi(s))``. The reported return is
the uniform state average ``(1/|S|) sum_s v(s)`` over **all** states (absorbing, terminal and
unreachable states included). Results are cached per policy, so one evaluator never solves the
same policy twice.
"""

from __future__ import annotations

import numpy as np

from rdabs import checks
from rdabs.plan.operators import check_mdp_arrays

__all__ = ["PolicyEvaluator"]


class PolicyEvaluator:
    """Cached exact evaluator of deterministic policies of one concrete MDP.

    ``evaluator.value(pi)`` -> ``v^pi`` ``(S,)`` (read-only array), ``evaluator.mean_return(pi)`` ->
    ``mean_s v^pi(s)``. ``n_solves`` counts the linear solves actually performed (one per distinct
    policy); ``n_calls`` counts requests.
    """

    def __init__(self, P, R, gamma):
        P, R, gamma = check_mdp_arrays(P, R, gamma, where="PolicyEvaluator")
        self.P, self.R, self.gamma = P, R, gamma
        self.S, self.A = R.shape
        self._cache: dict[bytes, tuple[np.ndarray, float]] = {}
        self.n_solves = 0
        self.n_calls = 0

    def _check(self, pi):
        return checks.index_array("policy pi", pi, self.A, shape=(self.S,), kind="action")

    def _solve(self, pi):
        key = pi.tobytes()
        hit = self._cache.get(key)
        self.n_calls += 1
        if hit is None:
            idx = np.arange(self.S)
            P_pi = self.P[idx, pi, :]
            r_pi = self.R[idx, pi]
            v = np.linalg.solve(np.eye(self.S) - self.gamma * P_pi, r_pi)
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
