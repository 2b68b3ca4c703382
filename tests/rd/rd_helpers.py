"""Test/benchmark helpers for the rd stage: cheap stand-in metrics (NOT the project's metric module).

* :func:`ferns_deterministic` - same-action Ferns iteration on a deterministic successor (docs/method.md#deterministic-w),
  used for Taxi and DoorKey before/independently of ``rdabs.metric``.
* :func:`random_metric` - a random finite metric (Euclidean distances of random points).
"""

from __future__ import annotations

import numpy as np


def successor_table(P):
    """(S, A) int successor of a deterministic P (S, A, S); raises if P is not deterministic."""
    P = np.asarray(P)
    succ = P.argmax(axis=2)
    if not np.allclose(np.take_along_axis(P, succ[..., None], axis=2)[..., 0], 1.0):
        raise ValueError("P is not deterministic")
    return succ


def ferns_deterministic(P, R, gamma, tol, cap):
    """Same-action Ferns metric on a deterministic MDP (docs/method.md#deterministic-w).

    rho_{k+1}(s,u) = max_a |r(s,a) - r(u,a)| + gamma rho_k(succ_a(s), succ_a(u)), diag 0, from 0,
    stop at the first sup-change < tol (return that iterate) or at ``cap``. Then
    d(x,y) = |r(x) - r(y)| + gamma rho(succ(x), succ(y)), d(x,x) = 0. Returns (d (n,n), rho, iters).
    """
    succ = successor_table(P)
    R = np.asarray(R, dtype=np.float64)
    S, A = R.shape
    rho = np.zeros((S, S))
    it = 0
    for it in range(1, cap + 1):
        new = np.zeros((S, S))
        for a in range(A):
            sa = succ[:, a]
            np.maximum(new, np.abs(R[:, a][:, None] - R[:, a][None, :]) + gamma * rho[np.ix_(sa, sa)], out=new)
        np.fill_diagonal(new, 0.0)
        change = np.abs(new - rho).max()
        rho = new
        if change < tol:
            break
    r = R.reshape(-1)
    sx = succ.reshape(-1)
    d = np.abs(r[:, None] - r[None, :]) + gamma * rho[np.ix_(sx, sx)]
    np.fill_diagonal(d, 0.0)
    return d, rho, it


def random_metric(n, dim=3, seed=0, scale=1.0):
    """Euclidean distance matrix of n random points in [0, scale]^dim (a genuine metric)."""
    rng = np.random.default_rng(seed)
    X = rng.random((n, dim)) * scale
    d = np.sqrt(((X[:, None, :] - X[None, :, :]) ** 2).sum(-1))
    np.fill_diagonal(d, 0.0)
    return d
