"""Deterministic MDPs (Taxi, DoorKey; docs/method.md#deterministic-w): ``W_rho(delta_i, delta_j) = rho(i, j)``.

If every row of ``P`` is a point mass, ``P(. | x) = delta_{succ(x)}``, the pair metric is
``d(x, y) = |r(x) - r(y)| + gamma * rho(succ(x), succ(y))`` (choices ``x``, ``y``) and the state
update reads the current ``rho`` directly through the successor table; each iteration is one
compiled ``O(|S|^2 k^2)`` pass (``O(|S|^2 k)`` for ``same_action``, ``k`` choices per state), and the
``(n, n)`` pair matrix is formed only once at the end
(:func:`rdabs.metric.ground.pair_metric_from_table` with ``T = rho``).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from rdabs.metric.ground import hausdorff_select

DET_ATOL = 1e-12


def deterministic_successors(P, atol: float = DET_ATOL):
    """``succ`` (n,) int64 if every row of ``P`` (the ``(n, S)`` choice-by-state matrix, dense or
    sparse) is a point mass (largest entry ``>= 1 - atol``), else ``None``."""
    import scipy.sparse as sp

    if sp.issparse(P):
        M = sp.csr_array(P)
        M.sort_indices()
        if M.shape[0] and np.any(np.diff(M.indptr) == 0):
            return None
        mx = np.maximum.reduceat(M.data, M.indptr[:-1]) if M.shape[0] else np.zeros(0)
        if np.any(mx < 1.0 - atol):
            return None
        rows = np.repeat(np.arange(M.shape[0]), np.diff(M.indptr))
        first = np.full(M.shape[0], M.nnz, dtype=np.int64)
        hit = M.data == mx[rows]
        np.minimum.at(first, rows[hit], np.flatnonzero(hit))
        return np.ascontiguousarray(M.indices[first].astype(np.int64))
    P = np.asarray(P)
    mx = P.max(axis=1)
    if np.any(mx < 1.0 - atol):
        return None
    return np.ascontiguousarray(P.argmax(axis=1).astype(np.int64))


# ----------------------------------------------------------------------------------------------
# exactness certificate (deterministic MDPs)
# ----------------------------------------------------------------------------------------------
#
# At any rho the state update picks, for every state pair (s, u), one block entry
# B[a*, b*] = |r(s,a*) - r(u,b*)| + gamma rho(succ(s,a*), succ(u,b*)) as its value (same_action: a* = b*;
# matching: the bottleneck entry; hausdorff: the entry realising max-min). With the selections fixed,
# rho = c + gamma rho o next is a linear system on a functional graph over state pairs; it is solved
# exactly by following each path to a known value or to a cycle (cycle value sum gamma^t c / (1 - gamma^L)).
# If one more exact update leaves that solution unchanged (to floating point), it is the fixed point.


@njit(cache=True)
def _selections(rho, succ, r, rg, lab, gamma, code, mismatch):
    """Selected entry per state pair for ``same_action`` (code 0) and ``hausdorff`` (code 2); a
    mismatched pair (``same_action``, different label sets) is the constant ``mismatch``."""
    S = rg.size - 1
    K = 1
    for s in range(S):
        K = max(K, rg[s + 1] - rg[s])
    nxt = np.full(S * S, -1, np.int64)
    cost = np.zeros(S * S)
    B = np.empty((K, K))
    for s in range(S):
        a0 = rg[s]
        ks = rg[s + 1] - a0
        for u in range(s + 1, S):
            b0 = rg[u]
            ku = rg[u + 1] - b0
            if code == 0 and lab[s] != lab[u]:
                cost[s * S + u] = mismatch
                continue
            for a in range(ks):
                for b in range(ku):
                    B[a, b] = abs(r[a0 + a] - r[b0 + b]) + gamma * rho[succ[a0 + a], succ[b0 + b]]
            best_a, best_b = 0, 0
            v = -1.0
            if code == 0:
                for a in range(ks):
                    if B[a, a] > v:
                        v = B[a, a]
                        best_a, best_b = a, a
            else:  # the Hausdorff selection (entries >= 0 > v: the start is below every one)
                v, best_a, best_b = hausdorff_select(B, ks, ku, v)
            i = succ[a0 + best_a]
            j = succ[b0 + best_b]
            cost[s * S + u] = abs(r[a0 + best_a] - r[b0 + best_b])
            if i != j:
                nxt[s * S + u] = min(i, j) * S + max(i, j)
    return nxt, cost


@njit(cache=True)
def _selections_matching(rho, succ, r, rg, gamma, target, mismatch):
    """Selections for the bottleneck matching: an entry equal to the bottleneck value ``target``
    (a pair of states with different numbers of choices is the constant ``mismatch``)."""
    S = rg.size - 1
    nxt = np.full(S * S, -1, np.int64)
    cost = np.zeros(S * S)
    for s in range(S):
        a0 = rg[s]
        ks = rg[s + 1] - a0
        for u in range(s + 1, S):
            b0 = rg[u]
            ku = rg[u + 1] - b0
            if ks != ku:
                cost[s * S + u] = mismatch
                continue
            t = target[s, u]
            best_a, best_b, best_gap = 0, 0, np.inf
            for a in range(ks):
                for b in range(ku):
                    x = abs(r[a0 + a] - r[b0 + b]) + gamma * rho[succ[a0 + a], succ[b0 + b]]
                    g = abs(x - t)
                    if g < best_gap:
                        best_gap, best_a, best_b = g, a, b
            i = succ[a0 + best_a]
            j = succ[b0 + best_b]
            cost[s * S + u] = abs(r[a0 + best_a] - r[b0 + best_b])
            if i != j:
                nxt[s * S + u] = min(i, j) * S + max(i, j)
    return nxt, cost


@njit(cache=True)
def _evaluate_functional_graph(nxt, cost, gamma, S):
    """Exact solution of v = cost + gamma v[nxt] (v = 0 where nxt = -1 is reached) on upper-pair nodes."""
    N = S * S
    val = np.zeros(N)
    state = np.zeros(N, np.int8)  # 0 new, 1 on the current path, 2 done
    pos = np.full(N, -1, np.int64)
    path = np.empty(N, np.int64)
    for s in range(S):
        for u in range(s + 1, S):
            v0 = s * S + u
            if state[v0] == 2:
                continue
            L = 0
            v = v0
            while v != -1 and state[v] == 0:
                state[v] = 1
                pos[v] = L
                path[L] = v
                L += 1
                v = nxt[v]
            if v != -1 and state[v] == 1:  # a cycle path[j:L]
                j = pos[v]
                acc = 0.0
                g = 1.0
                for t in range(j, L):
                    acc += g * cost[path[t]]
                    g *= gamma
                val[path[j]] = acc / (1.0 - g)
                state[path[j]] = 2
                for t in range(L - 1, j, -1):
                    w = path[t]
                    nx = nxt[w]
                    val[w] = cost[w] + gamma * val[nx]
                    state[w] = 2
                L = j
            for t in range(L - 1, -1, -1):
                w = path[t]
                nx = nxt[w]
                val[w] = cost[w] + (gamma * val[nx] if nx != -1 else 0.0)
                state[w] = 2
    out = np.zeros((S, S))
    for s in range(S):
        for u in range(s + 1, S):
            out[s, u] = val[s * S + u]
            out[u, s] = out[s, u]
    return out


def certify_deterministic(rho, succ, r, row_groups, lab, gamma, code, mismatch, update, attempts: int = 4):
    """Exact fixed point from the selections at ``rho`` (see above), verified by one more update.

    ``succ`` (n,) successors, ``r`` (n,) rewards, ``row_groups`` and ``lab`` (label-set id per state,
    :func:`rdabs.metric.ground.label_set_ids`) the layout, ``mismatch`` the value of mismatched
    state pairs; ``update(T)`` is the state update in the table convention (``T = rho``). Returns
    ``(rho_exact, residual, certified)``; ``certified`` iff ``||update(rho_exact) - rho_exact||`` is at
    floating-point level (``1e-12 * max(1, max rho)``); otherwise the input ``rho`` is returned.
    """
    rg = np.asarray(row_groups, dtype=np.int64)
    cur = rho
    for _ in range(attempts):
        if code == 1:
            nxt, cost = _selections_matching(cur, succ, r, rg, gamma, update(cur), mismatch)
        else:
            nxt, cost = _selections(cur, succ, r, rg, lab, gamma, code, mismatch)
        ex = _evaluate_functional_graph(nxt, cost, gamma, rg.size - 1)
        res = float(np.max(np.abs(update(ex) - ex), initial=0.0))
        if res <= 1e-12 * max(1.0, float(ex.max(initial=0.0))):
            return ex, res, True
        cur = ex
    return rho, None, False
