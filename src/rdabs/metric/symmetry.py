"""MDP automorphisms and orbit reduction of the Wasserstein solves.

An automorphism ``g = (sigma, tau)`` permutes states and actions with
``P[sigma(s), tau(a), sigma(s')] = P[s, a, s']`` and ``R[sigma(s), tau(a)] = R[s, a]``. The metric
operators commute with ``g``, so every iterate (from ``rho = 0``) and the fixed point are
``g``-invariant: ``rho(sigma s, sigma u) = rho(s, u)``, and then
``W_rho(P_{g x}, P_{g y}) = W_rho(P_x, P_y)``. Hence one Wasserstein solve per orbit of
distribution pairs suffices.

Candidates are never assumed from a domain name: ``"auto"`` proposes the dihedral group of a
machine ring when ``S = 2**N`` and ``A = N + 1`` (SysAdmin's layout: bit ``i`` = machine ``i``,
action ``0`` fixed, action ``1 + i`` -> ``1 + pi(i)``), and each candidate is **verified** on the
given ``P, R``; only verified elements are used (they form a subgroup).
"""

from __future__ import annotations

import numpy as np

SYMMETRY_ATOL = 1e-13  # entrywise; orbit sharing then changes W by <= 2 S * atol * max(rho)


def ring_dihedral_candidates(n_states: int, n_actions: int):
    """The ``2N`` ring symmetries (rotations, reflections) as ``(sigma, tau)`` permutation arrays.

    Empty list unless ``n_states == 2**N`` and ``n_actions == N + 1`` for some ``N >= 2``.
    """
    N = n_actions - 1
    if N < 2 or n_states != 2**N:
        return []
    states = np.arange(n_states)
    bits = (states[:, None] >> np.arange(N)[None, :]) & 1  # (S, N)
    out = []
    for refl in (False, True):
        for k in range(N):
            perm = np.array([((k - i) if refl else (i + k)) % N for i in range(N)])  # machine i -> perm[i]
            sigma = (bits << perm[None, :]).sum(axis=1)  # state s -> sum_i x_i 2^{perm(i)}
            tau = np.concatenate([[0], 1 + perm])
            out.append((sigma.astype(np.int64), tau.astype(np.int64)))
    # drop duplicates (N = 2: reflections coincide with rotations)
    uniq, seen = [], set()
    for s, t in out:
        key = (s.tobytes(), t.tobytes())
        if key not in seen:
            seen.add(key)
            uniq.append((s, t))
    return uniq


def is_automorphism(P, R, sigma, tau, atol: float = SYMMETRY_ATOL) -> bool:
    """True iff ``(sigma, tau)`` maps ``(P, R)`` to itself up to ``atol`` (max abs difference)."""
    sigma = np.asarray(sigma, dtype=np.int64)
    tau = np.asarray(tau, dtype=np.int64)
    S, A, _ = P.shape
    if sigma.shape != (S,) or tau.shape != (A,):
        return False
    if not (np.array_equal(np.sort(sigma), np.arange(S)) and np.array_equal(np.sort(tau), np.arange(A))):
        return False
    Pg = P[np.ix_(sigma, tau, sigma)]
    Rg = R[np.ix_(sigma, tau)]
    return bool(np.max(np.abs(Pg - P)) <= atol and np.max(np.abs(Rg - R)) <= atol)


def find_symmetries(P, R, symmetry="auto"):
    """Verified automorphism group elements (identity included) as a list of ``(sigma, tau)``.

    ``symmetry``: ``"none"`` (identity only), ``"auto"`` (ring-dihedral candidates, verified) or an
    explicit iterable of ``(sigma, tau)`` candidates (each verified; a candidate that is not an
    automorphism raises ``ValueError``).
    """
    S, A, _ = P.shape
    ident = (np.arange(S, dtype=np.int64), np.arange(A, dtype=np.int64))
    if isinstance(symmetry, str):
        if symmetry == "none":
            return [ident]
        if symmetry != "auto":
            raise ValueError(f"symmetry must be 'auto', 'none' or a list of (sigma, tau), got {symmetry!r}")
        cands = ring_dihedral_candidates(S, A)
        group = [g for g in cands if is_automorphism(P, R, *g)]
    else:
        group = []
        for k, g in enumerate(symmetry):
            sigma, tau = g
            if not is_automorphism(P, R, sigma, tau):
                raise ValueError(f"symmetry[{k}] is not an automorphism of the given (P, R)")
            group.append((np.asarray(sigma, np.int64), np.asarray(tau, np.int64)))
    if not any(np.array_equal(s, ident[0]) and np.array_equal(t, ident[1]) for s, t in group):
        group.insert(0, ident)
    return group


def distribution_maps(group, idx, n_dist: int):
    """Action of each group element on distribution ids: ``maps[g, i]`` = id of ``P_{g x}`` for
    any pair ``x`` with id ``i``. Returns ``(G, D)`` int64, or ``None`` if some map is not a
    well-defined permutation (then the caller must not use the reduction)."""
    S, A = idx.shape
    flat = idx.ravel()
    first = np.full(n_dist, -1, np.int64)
    order = np.arange(S * A)[::-1]
    first[flat[order]] = order  # first pair with each id
    maps = np.empty((len(group), n_dist), np.int64)
    for k, (sigma, tau) in enumerate(group):
        img = idx[np.ix_(sigma, tau)].ravel()  # id of P_{g x} for every pair x
        m = img[first]
        # well defined: pairs sharing an id map to pairs sharing an id
        if not np.array_equal(m[flat], img):
            return None
        if not np.array_equal(np.sort(m), np.arange(n_dist)):
            return None
        maps[k] = m
    return maps


def orbit_codes(pi, pj, maps, n_dist: int):
    """Canonical code ``min_g (min(g i, g j) * D + max(g i, g j))`` of each unordered pair ``{i, j}``."""
    pi = np.asarray(pi, np.int64)
    pj = np.asarray(pj, np.int64)
    best = np.minimum(pi, pj) * n_dist + np.maximum(pi, pj)
    if maps is None:
        return best
    for m in maps:
        a, b = m[pi], m[pj]
        best = np.minimum(best, np.minimum(a, b) * n_dist + np.maximum(a, b))
    return best
