"""One-step Bellman-compatible distortions (paper App. C; docs/method.md#one-step-metrics).

* ``kind="tv"``: ``d(x, y) = |r(x) - r(y)| + gamma * C * d_TV(P_x, P_y)`` with the paper's
  ``d_TV(p, q) = sum_s |p(s) - q(s)|`` (App. C, bounded ``L^inf`` class of radius ``C``);
  ``half=True`` uses ``(1/2) sum |p - q|`` (docs/method.md#one-step-metrics, docs/method.md#choice-tv-convention, the convention that accompanied the
  published configuration).
* ``kind="lipschitz"``: ``d(x, y) = |r(x) - r(y)| + gamma * C * W_{1,rho}(P_x, P_y)`` for a given
  base state metric ``rho`` (S, S) (App. C, bounded Lipschitz class). ``W`` is exact: successor
  lookup for deterministic ``P``, the exact structured formula for uniform + sparse laws, otherwise
  the network simplex (one solve per distinct distribution pair, Kantorovich-Rubinstein reduced
  when ``rho`` is a pseudometric, the plain transport problem otherwise).

Both return the ``(n, n)`` pair matrix over the choices (:mod:`rdabs.conventions`) with zero
diagonal; neither compares action sets, so they are defined for any layout.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from rdabs import conventions as cv
from rdabs.metric.deterministic import deterministic_successors
from rdabs.metric.four_rooms import StructuredW, uniform_sparse_structure
from rdabs.metric.ground import pair_metric_from_table
from rdabs.metric.wasserstein import dedupe_distributions, is_pseudometric


@njit(cache=True)
def _l1_table(rows):
    D, S = rows.shape
    T = np.zeros((D, D))
    for i in range(D):
        for j in range(i + 1, D):
            v = 0.0
            for k in range(S):
                v += abs(rows[i, k] - rows[j, k])
            T[i, j] = v
            T[j, i] = v
    return T


def one_step_metric(
    P,
    R,
    gamma,
    *,
    row_groups,
    choice_action,
    kind: str = "tv",
    C: float = 1.0,
    half: bool = False,
    rho=None,
    symmetry="auto",
) -> np.ndarray:
    """One-step distortion of App. C (see module docstring); returns ``(n, n)``.

    ``P`` is the ``(n, S)`` choice-by-state matrix (canonical CSR), ``R`` ``(n,)``, ``row_groups`` and
    ``choice_action`` the layout. ``symmetry`` (``kind='lipschitz'``, exact-OT path): verified MDP
    automorphisms that also leave ``rho`` invariant are used to share transport solves, as in
    :func:`compute_metric`.
    """
    ca = np.asarray(choice_action)
    A = int(ca.max()) + 1 if ca.size and np.issubdtype(ca.dtype, np.integer) else 1
    P = cv.canonical_transitions(P, where="one_step_metric")
    cv.validate_mdp(P, R, gamma, row_groups, choice_action, n_actions=A, where="one_step_metric")
    R = np.ascontiguousarray(R, dtype=np.float64)
    S = P.shape[1]
    P = cv.dense_transitions(P)
    try:
        C = float(C)
    except (TypeError, ValueError):
        raise ValueError(f"C must be a non-negative number, got {C!r}") from None
    if not (C >= 0.0) or not np.isfinite(C):
        raise ValueError(f"C must be a non-negative number, got {C!r}")
    rows, idx = dedupe_distributions(P)
    if kind == "tv":
        if rho is not None:
            raise ValueError("rho is only used with kind='lipschitz'")
        T = _l1_table(rows) * (0.5 if half else 1.0)
    elif kind == "lipschitz":
        if half:
            raise ValueError("half applies to kind='tv' only")
        if rho is None:
            raise ValueError("kind='lipschitz' needs a base state metric rho of shape (S, S)")
        rho = np.ascontiguousarray(rho, dtype=np.float64)
        if rho.shape != (S, S):
            raise ValueError(f"rho must have shape (S, S) = {(S, S)}, got {rho.shape}")
        if not np.isfinite(rho).all() or np.any(rho < 0):
            raise ValueError("rho must be finite and non-negative")
        metric = is_pseudometric(rho)
        succ = deterministic_successors(P)
        if succ is not None:
            T, idx = rho, succ
        else:
            st = uniform_sparse_structure(rows) if metric else None
            if st is not None:
                sw = StructuredW(st, S)
                T, idx = sw.table(rho), sw.remap[idx]
            else:
                from rdabs.metric.fixed_point import OTBackend

                be = OTBackend(
                    P, R, rows, idx, "hausdorff", symmetry, row_groups, choice_action, reduce=metric, state_metric=rho
                )
                T, idx = be.table(rho, "all"), be.idx  # the back end's law numbering
    else:
        raise ValueError(f"kind must be 'tv' or 'lipschitz', got {kind!r}")
    return pair_metric_from_table(T, idx, R, float(gamma) * C)
