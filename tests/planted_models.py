"""Random MDPs with planted bisimilar copies of their states, for the quotient tests of the fits."""

from __future__ import annotations

import numpy as np


def planted_dense(seed, S0=4, A=2, max_copies=3):
    """``(P (S, A, S), R (S, A))``: copies (1..``max_copies`` each, shuffled) of ``S0`` random base states
    with every action enabled; Dirichlet base laws whose class mass is split at random among a class's
    copies, rewards uniform on [0, 1], so copies of one base state are bisimilar."""
    rng = np.random.default_rng(seed)
    P0 = rng.dirichlet(np.full(S0, 0.7), size=(S0, A))
    R0 = rng.random((S0, A))
    base = np.repeat(np.arange(S0), rng.integers(1, max_copies + 1, size=S0))
    base = base[rng.permutation(base.size)]
    S = base.size
    P = np.zeros((S, A, S))
    for j in range(S0):
        members = np.flatnonzero(base == j)
        split = rng.dirichlet(np.ones(members.size), size=(S, A))  # class mass split among the copies
        P[:, :, members] = P0[base][:, :, j][:, :, None] * split
    return P, R0[base]
