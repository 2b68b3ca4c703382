"""Exact optimal transport for small dense problems: a compiled primal network simplex (paper App. C).

The problem is the transportation LP

    W = min_{x >= 0} sum_{i,j} C[i, j] x[i, j]   s.t.   sum_j x[i, j] = a[i],   sum_i x[i, j] = b[j]

for ``m`` sources with masses ``a`` (m,), ``k`` sinks with masses ``b`` (k,) (equal totals) and a cost
``C`` (m, k). It is solved exactly (never entropically) by the primal network simplex on the
bipartite graph sources -> sinks. A basis is a spanning tree of the ``N = m + k`` nodes (sources
``0..m-1``, sinks ``m..N-1``) with ``N - 1`` arcs and their flows; it is stored as a parent array
(every node but the root ``N - 1``, the last sink, records its parent and the flow on the arc to it).
The dual potentials ``u`` (sources) and ``v`` (sinks) satisfy ``u[i] + v[j] = C[i, j]`` on tree
arcs with ``v[k-1] = 0``; an arc enters when its reduced cost ``C[i, j] - u[i] - v[j]`` is negative,
and the arc leaving is found by the ratio test on the cycle it closes.

Anti-cycling: strongly feasible trees (Cunningham 1976; Ahuja, Magnanti and Orlin, *Network Flows*,
sec. 11.5). The first tree comes from a least-cost crash (the cheapest arc between an open source
and an open sink carries as much as it can, repeatedly) run on the perturbed problem in which every
non-root node carries an extra supply ``eps`` that the root absorbs: remaining amounts are compared
lexicographically as ``x + c eps`` with an integer ``c``. In the perturbed problem every crash step
closes exactly one node, so the crash returns a spanning tree whose zero-flow arcs all point
towards the root: a strongly feasible tree. The leaving arc is the *last* blocking arc met when the
pivot cycle is traversed from its apex in the direction of the entering arc, which keeps the tree
strongly feasible. Then every degenerate pivot moves the potential sum ``sum(u) - sum(v)`` strictly
in one direction, so no basis repeats and the method terminates whatever the entering rule.
Entering rule: block search (the most negative reduced cost within blocks of about ``sqrt(m k)``
arcs, scanned cyclically by rows, lowest index among equals), as in LEMON and POT.

Optimality tolerance. An arc enters only if its reduced cost is below ``-RC_RTOL * max|C|``, with
``RC_RTOL = 1e-13`` and ``max|C|`` over the problem's cost matrix. The potentials are sums along tree
paths, so their rounding error is a small multiple of ``1e-16 * max|C|`` per tree level; the
tolerance keeps that noise (reduced costs that are exactly zero in exact arithmetic, which symmetric
problems have in large numbers) from triggering pivots. The value does not depend on the tolerance
beyond rounding: the optimal value is unique even when the optimal plan is not, and a feasible tree
whose reduced costs are all ``>= -tau`` is within ``tau * sum(a)`` of the optimum (for any feasible
``x*``: ``<C, x*> = sum_ij (rc_ij + u_i + v_j) x*_ij >= -tau sum(a) + <C, x_tree>``), so the value
returned differs from the exact optimum by at most ``RC_RTOL * max|C| * sum(a)`` plus rounding.
Before optimality is declared after a pivot, the potentials are recomputed from the tree (no drift
from incremental updates) and every arc is priced again.

Warm re-solve. For a new cost matrix on the same marginals a stored tree stays primal feasible and
strongly feasible (both are properties of the flows alone). Its potentials under the new costs are
computed, every arc is priced, and if no reduced cost is below the tolerance the tree is optimal and
the value is ``sum(flow * C_new)`` with no pivot; otherwise the simplex continues from it.

Closed forms: a problem with one source (or one sink) has a single feasible plan (the star), so its
value is ``sum_j b[j] C[0, j]`` (or ``sum_i a[i] C[i, 0]``); an empty side means zero mass, value 0.

Public: :func:`solve_dense` (one problem, cold or warm), :class:`TransportSolution`,
:class:`TransportError`, :data:`RC_RTOL`; the batch kernels behind
:class:`rdabs.metric.wasserstein.PairSolver`: :func:`pair_supports`, :func:`solve_pairs`,
:func:`plan_values_pairs`, :func:`hausdorff_plans_rows`, :func:`plan_rows_fill`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from rdabs.metric.ground import hausdorff_select, row_major_pair_jit, row_major_rows

RC_RTOL = 1e-13  # entering threshold on reduced costs, relative to max|C| (module docstring)
PIVOT_CAP = 50  # at most PIVOT_CAP * (m + k)**2 pivots per solve (a safeguard; never reached in practice)
SKIP_MAX_ARCS = 64  # pairs with at most this many arcs m k keep a pricing-skip key (docs/method.md#pricing-skip)

OK = 0
ERR_PIVOTS = 1  # pivot cap reached
ERR_TREE = 2  # the stored basis is not a spanning tree
ERR_TOL = 3  # a basic arc priced below the tolerance with fresh potentials
_STATUS_TEXT = {
    ERR_PIVOTS: "the pivot cap was reached",
    ERR_TREE: "the basis is not a spanning tree",
    ERR_TOL: "a basic arc has a reduced cost below the tolerance (rounding exceeds RC_RTOL)",
}


class TransportError(RuntimeError):
    """The network simplex could not certify an optimal solution."""


def status_text(code: int) -> str:
    return _STATUS_TEXT.get(int(code), f"status {int(code)}")


# ----------------------------------------------------------------------------------------------
# Spanning tree (N = m + k nodes, root N-1): parent[v], flow[v] on the arc between v and parent[v]
# (for v < m the arc is v -> parent[v] - m, else parent[v] -> v - m). For pivots the tree is linked:
# child lists fchild/nsib/psib and depth.
# ----------------------------------------------------------------------------------------------


@njit(cache=True, nogil=True, inline="always")
def _arc_index(v, p, m, k):
    """Flat index ``i * k + j`` of the arc between node ``v`` and its parent ``p``."""
    if v < m:
        return v * k + (p - m)
    return p * k + (v - m)


@njit(cache=True, nogil=True, inline="always")
def _add_child(p, c, fchild, nsib, psib):
    h = fchild[p]
    nsib[c] = h
    psib[c] = -1
    if h != -1:
        psib[h] = c
    fchild[p] = c


@njit(cache=True, nogil=True, inline="always")
def _remove_child(p, c, fchild, nsib, psib):
    a = psib[c]
    b = nsib[c]
    if a != -1:
        nsib[a] = b
    else:
        fchild[p] = b
    if b != -1:
        psib[b] = a


@njit(cache=True, nogil=True)
def _potentials(C, m, k, parent, pot, mark, stack):
    """``pot`` from the parent array (root 0): each node after its parent. False if not a tree."""
    N = m + k
    root = N - 1
    for v in range(N):
        mark[v] = 0
    mark[root] = 1
    pot[root] = 0.0
    for v in range(N):
        if mark[v]:
            continue
        sp = 0
        w = v
        while mark[w] == 0:
            if sp == N or w < 0 or w >= N:
                return False
            mark[w] = 2  # on the current path: meeting it again means a cycle
            stack[sp] = w
            sp += 1
            w = parent[w]
            if w < 0 or w >= N or mark[w] == 2:
                return False
        while sp > 0:
            sp -= 1
            w = stack[sp]
            p = parent[w]
            pot[w] = C[_arc_index(w, p, m, k)] - pot[p]
            mark[w] = 1
    return True


@njit(cache=True, nogil=True)
def _link(m, k, parent, depth, fchild, nsib, psib, stack):
    """Child lists and depths of the tree given by ``parent``."""
    N = m + k
    for v in range(N):
        fchild[v] = -1
    for v in range(N - 2, -1, -1):
        _add_child(parent[v], v, fchild, nsib, psib)
    root = N - 1
    nsib[root] = -1
    psib[root] = -1
    depth[root] = 0
    stack[0] = root
    sp = 1
    while sp > 0:
        sp -= 1
        v = stack[sp]
        c = fchild[v]
        while c != -1:
            depth[c] = depth[v] + 1
            stack[sp] = c
            sp += 1
            c = nsib[c]


@njit(cache=True, nogil=True)
def _fresh_potentials(C, m, k, parent, fchild, nsib, pot, stack):
    """Recompute the potentials from the linked tree (root 0), discarding incremental drift."""
    root = m + k - 1
    pot[root] = 0.0
    stack[0] = root
    sp = 1
    while sp > 0:
        sp -= 1
        v = stack[sp]
        c = fchild[v]
        while c != -1:
            pot[c] = C[_arc_index(c, v, m, k)] - pot[v]
            stack[sp] = c
            sp += 1
            c = nsib[c]


@njit(cache=True, nogil=True)
def _tree_value(C, m, k, parent, flow):
    """``sum_v flow[v] C[arc(v)]`` over the tree arcs, in node order."""
    val = 0.0
    for v in range(m + k - 1):
        val += flow[v] * C[_arc_index(v, parent[v], m, k)]
    return val


@njit(cache=True, nogil=True)
def _quantize(a, b, m, k):
    """Round the masses to the grid ``g = 2**(E - 52)`` with ``2**E >= sum(a)`` and balance them
    exactly (the largest sink mass absorbs the difference). Every sum and difference of grid values
    of magnitude <= 2 * 2**E is then exact in float64, so the simplex handles flows without rounding:
    ties and zero flows are exact, and so are the strongly-feasible-tree decisions. Each mass moves by
    at most g / 2 (about 1.1e-16 of the total), which changes the value by at most
    ``(m + k) * 1.1e-16 * sum(a) * max|C|``. Returns the grid step (0 if the total is 0)."""
    sa = 0.0
    for i in range(m):
        sa += a[i]
    if not sa > 0.0:
        for i in range(m):
            a[i] = 0.0
        for j in range(k):
            b[j] = 0.0
        return 0.0
    g = math.ldexp(1.0, math.frexp(sa)[1] - 52)
    ta = 0.0
    for i in range(m):
        a[i] = math.floor(a[i] / g + 0.5) * g
        ta += a[i]
    tb = 0.0
    jb = 0
    for j in range(k):
        b[j] = math.floor(b[j] / g + 0.5) * g
        tb += b[j]
        if b[j] > b[jb]:
            jb = j
    b[jb] += ta - tb
    if b[jb] < 0.0:  # only for grossly unbalanced input (callers check the totals)
        b[jb] = 0.0
    return g


@njit(cache=True, nogil=True)
def _heap_push(hc, hi, n, c, i):
    """Push (c, i) on the binary min-heap ``hc``/``hi`` of size n (keys compared as (c, i))."""
    p = n
    while p > 0:
        par = (p - 1) // 2
        if hc[par] < c or (hc[par] == c and hi[par] < i):
            break
        hc[p] = hc[par]
        hi[p] = hi[par]
        p = par
    hc[p] = c
    hi[p] = i
    return n + 1


@njit(cache=True, nogil=True)
def _heap_pop(hc, hi, n):
    """Remove the minimum of the heap of size n (read it at index 0 first); returns the new size."""
    n -= 1
    lc = hc[n]
    li = hi[n]
    p = 0
    while True:
        c1 = 2 * p + 1
        if c1 >= n:
            break
        c2 = c1 + 1
        if c2 < n and (hc[c2] < hc[c1] or (hc[c2] == hc[c1] and hi[c2] < hi[c1])):
            c1 = c2
        if lc < hc[c1] or (lc == hc[c1] and li < hi[c1]):
            break
        hc[p] = hc[c1]
        hi[p] = hi[c1]
        p = c1
    if n > 0:
        hc[p] = lc
        hi[p] = li
    return n


@njit(cache=True, nogil=True)
def _cheapest_open(C, i, k, ca, j0, c0):
    """(cost, column) of a cheapest open column of row i, scanning cyclically from column ``j0 + 1``.

    ``c0`` is a lower bound on the answer (the row's previous minimum over a superset of open
    columns, or ``-inf``): the scan stops at the first open column that attains it. So ties are
    taken in cyclic order after the last choice, and rows with many equal costs stay cheap."""
    jb = -1
    cb = 0.0
    j = j0
    for _ in range(k):
        j += 1
        if j == k:
            j = 0
        if ca[j] == 1:
            c = C[i * k + j]
            if jb < 0 or c < cb:
                cb = c
                jb = j
                if c <= c0:
                    break
    return cb, jb


@njit(cache=True, nogil=True)
def _crash(C, m, k, a, b, arc_s, arc_t, arc_f, hc, rs, rd, hi, bj, rsc, ra, rdc, ca):
    """Least-cost crash on the eps-perturbed problem: m+k-1 arcs (arc_s -> arc_t, flow arc_f).

    Repeatedly the cheapest arc between an open source and an open sink carries the lexicographic
    minimum of their remaining amounts ``x + c eps``, which closes exactly one of them (module
    docstring). Rows are kept in a heap keyed by (cheapest open cost, row), each with its cheapest
    open column (:func:`_cheapest_open`), refreshed lazily when that column has closed."""
    for i in range(m):
        rs[i] = a[i]
        rsc[i] = 1  # supply a_i + eps
        ra[i] = 1
    for j in range(k):
        rd[j] = b[j]
        rdc[j] = -1  # demand b_j - eps (a non-root node supplies eps)
        ca[j] = 1
    rdc[k - 1] = m + k - 1  # the root absorbs every eps
    nra = m
    nca = k
    n = 0
    for i in range(m):
        c, j = _cheapest_open(C, i, k, ca, k - 1, -np.inf)
        bj[i] = j
        n = _heap_push(hc, hi, n, c, i)
    ne = 0
    while n > 0:
        i = hi[0]
        c0 = hc[0]
        n = _heap_pop(hc, hi, n)
        j = bj[i]
        if ca[j] == 0:  # stale: the row's cheapest column has closed
            c, j = _cheapest_open(C, i, k, ca, j, c0)
            bj[i] = j
            n = _heap_push(hc, hi, n, c, i)
            continue
        arc_s[ne] = i
        arc_t[ne] = j
        if nra == 1 and nca == 1:  # the last arc closes both
            arc_f[ne] = rs[i] if rs[i] > 0.0 else 0.0
            return ne + 1
        sink_first = rd[j] < rs[i] or (rd[j] == rs[i] and rdc[j] < rsc[i])
        if nca == 1:
            sink_first = False  # rounding guards: the last open node of a side closes last
        if nra == 1:
            sink_first = True
        if sink_first:
            f = rd[j]
            arc_f[ne] = f
            rs[i] -= f
            if rs[i] < 0.0:
                rs[i] = 0.0
            rsc[i] -= rdc[j]
            ca[j] = 0
            nca -= 1
            c, jn = _cheapest_open(C, i, k, ca, j, c0)
            bj[i] = jn
            n = _heap_push(hc, hi, n, c, i)
        else:
            f = rs[i]
            arc_f[ne] = f
            rd[j] -= f
            if rd[j] < 0.0:
                rd[j] = 0.0
            rdc[j] -= rsc[i]
            ra[i] = 0
            nra -= 1
        ne += 1
    return ne


@njit(cache=True, nogil=True)
def _staircase_tree(m, k, a, b, parent, flow):
    """The tree of :func:`_crash_tree` when every cost is the same number, bit for bit, written
    straight into ``parent`` and ``flow`` (N,) (docs/method.md#constant-cost-crash).

    With equal costs the least-cost crash always takes the lowest open row and, in it, the lowest
    open column: it walks the north-west corner staircase, closing at each step the row or the
    column that the lexicographic comparison of ``x + c eps`` closes first (the same comparisons,
    guards and flow updates as :func:`_crash`). Rooted at the last sink, each arc's child is the node
    that the arc closed (it meets no later arc), so no arc list or search is needed, and only the
    current row's and column's remaining amounts."""
    N = m + k
    i = 0
    j = 0
    rs, rsc = a[0], 1  # remaining supply of row i: rs + rsc eps
    rd, rdc = b[0], (N - 1 if k == 1 else -1)  # remaining demand of column j (the root absorbs every eps)
    nra = m
    nca = k
    while not (nra == 1 and nca == 1):  # the last arc closes both
        sink_first = rd < rs or (rd == rs and rdc < rsc)
        if nca == 1:
            sink_first = False  # rounding guards: the last open node of a side closes last
        if nra == 1:
            sink_first = True
        if sink_first:  # column j closes: its parent is row i
            parent[m + j] = i
            flow[m + j] = rd
            rs -= rd
            if rs < 0.0:
                rs = 0.0
            rsc -= rdc
            nca -= 1
            j += 1
            rd, rdc = b[j], (N - 1 if j == k - 1 else -1)
        else:  # row i closes: its parent is column j
            parent[i] = m + j
            flow[i] = rs
            rd -= rs
            if rd < 0.0:
                rd = 0.0
            rdc -= rsc
            nra -= 1
            i += 1
            rs, rsc = a[i], 1
    parent[i] = m + j  # row m - 1 below the root, column k - 1
    flow[i] = rs if rs > 0.0 else 0.0
    parent[N - 1] = -1
    flow[N - 1] = 0.0


@njit(cache=True, nogil=True)
def _tree_from_arcs(m, k, arc_s, arc_t, arc_f, parent, flow, deg, adj_off, adj, queue):
    """Parent array (root N-1) of the spanning tree given as an arc list; False if not spanning."""
    N = m + k
    for v in range(N):
        deg[v] = 0
    for e in range(N - 1):
        deg[arc_s[e]] += 1
        deg[m + arc_t[e]] += 1
    adj_off[0] = 0
    for v in range(N):
        adj_off[v + 1] = adj_off[v] + deg[v]
        deg[v] = adj_off[v]
    for e in range(N - 1):
        u = arc_s[e]
        w = m + arc_t[e]
        adj[deg[u]] = e
        deg[u] += 1
        adj[deg[w]] = e
        deg[w] += 1
    for v in range(N):
        parent[v] = -2
    root = N - 1
    parent[root] = -1
    flow[root] = 0.0
    queue[0] = root
    head = 0
    tail = 1
    while head < tail:
        v = queue[head]
        head += 1
        for t in range(adj_off[v], adj_off[v + 1]):
            e = adj[t]
            w = arc_s[e] if v >= m else m + arc_t[e]
            if parent[w] != -2:
                continue
            parent[w] = v
            flow[w] = arc_f[e]
            queue[tail] = w
            tail += 1
    return tail == N


@njit(cache=True, nogil=True, inline="always")
def _apex(s, t, parent, depth):
    """The apex (nearest common ancestor) of nodes ``s`` and ``t`` in the tree ``parent`` (docs/method.md#exact-ot)."""
    u = s
    w = t
    while depth[u] > depth[w]:
        u = parent[u]
    while depth[w] > depth[u]:
        w = parent[w]
    while u != w:
        u = parent[u]
        w = parent[w]
    return u


@njit(cache=True, nogil=True, inline="always")
def _leaving_arc(s, t, apex, m, parent, flow):
    """Ratio test with the strongly feasible leaving rule (docs/method.md#exact-ot): ``(theta, q, x, y)``.

    ``q`` is the node above the leaving arc, ``x`` the end of the entering arc on its side, ``y`` the other."""
    # The cycle, oriented along the entering arc: apex -> ... -> s -> t -> ... -> apex. Flow decreases
    # on arcs traversed against their direction: the arc above a sink on t's side (traversed
    # upwards) and the arc above a source on s's side (traversed downwards). One pass per side:
    # t's side keeps the highest arc of least flow (<=), s's side the lowest (<).
    tmin = np.inf
    tq = -1
    w = t
    while w != apex:
        if w >= m and flow[w] <= tmin:
            tmin = flow[w]
            tq = w
        w = parent[w]
    smin = np.inf
    sq = -1
    w = s
    while w != apex:
        if w < m and flow[w] < smin:
            smin = flow[w]
            sq = w
        w = parent[w]
    # leaving arc: the last blocking arc of the oriented cycle - on t's side if one blocks there
    # (every t-side arc follows every s-side arc), else the lowest blocking arc on s's side
    if tmin <= smin:
        return tmin, tq, t, s
    return smin, sq, s, t


@njit(cache=True, nogil=True, inline="always")
def _augment(s, t, apex, m, theta, parent, flow):
    """Push ``theta > 0`` around the cycle closed by the entering arc ``(s, t)`` (docs/method.md#exact-ot)."""
    w = t
    while w != apex:
        if w >= m:
            flow[w] -= theta
        else:
            flow[w] += theta
        w = parent[w]
    w = s
    while w != apex:
        if w < m:
            flow[w] -= theta
        else:
            flow[w] += theta
        w = parent[w]


@njit(cache=True, nogil=True, inline="always")
def _rehang(q, x, y, theta, parent, flow, fchild, nsib, psib, path):
    """Drop the arc ``(q, parent[q])``; re-hang the subtree of ``q`` below ``y`` through ``x``, reversing ``x -> q`` (docs/method.md#exact-ot)."""
    _remove_child(parent[q], q, fchild, nsib, psib)
    L = 0
    w = x
    while w != q:
        path[L] = w
        L += 1
        w = parent[w]
    path[L] = q
    for tt in range(L - 1, -1, -1):
        lo = path[tt]
        hi = path[tt + 1]
        _remove_child(hi, lo, fchild, nsib, psib)
        parent[hi] = lo
        flow[hi] = flow[lo]
        _add_child(lo, hi, fchild, nsib, psib)
    parent[x] = y
    flow[x] = theta
    _add_child(y, x, fchild, nsib, psib)


@njit(cache=True, nogil=True, inline="always")
def _shift_subtree(x, y, m, rc, depth, fchild, nsib, pot, stack):
    """Potentials and depths of the moved subtree of ``x``: nodes on ``x``'s side shift by ``rc``, the others by ``-rc`` (docs/method.md#exact-ot)."""
    x_src = x < m
    depth[x] = depth[y] + 1
    stack[0] = x
    sp = 1
    while sp > 0:
        sp -= 1
        v = stack[sp]
        if (v < m) == x_src:
            pot[v] += rc
        else:
            pot[v] -= rc
        c = fchild[v]
        while c != -1:
            depth[c] = depth[v] + 1
            stack[sp] = c
            sp += 1
            c = nsib[c]


@njit(cache=True, nogil=True)
def _pivot(ei, ej, rc, m, k, parent, flow, depth, fchild, nsib, psib, pot, path, stack):
    """Enter arc (ei -> ej) with reduced cost rc < 0; strongly feasible leaving rule. Returns theta.

    The steps of one primal network simplex pivot (docs/method.md#exact-ot): apex of the cycle,
    ratio test, augmentation, re-hanging of the subtree, its potentials and depths."""
    s = ei
    t = m + ej
    apex = _apex(s, t, parent, depth)
    theta, q, x, y = _leaving_arc(s, t, apex, m, parent, flow)
    if theta > 0.0:
        _augment(s, t, apex, m, theta, parent, flow)
    _rehang(q, x, y, theta, parent, flow, fchild, nsib, psib, path)
    _shift_subtree(x, y, m, rc, depth, fchild, nsib, pot, stack)
    return theta


@njit(cache=True, nogil=True)
def _row_min(C, base, pot, m, k):
    """``min_j (C[base + j] - pot[m + j])`` (exact whatever the order of comparisons; four
    accumulators and unsigned index arithmetic for speed)."""
    ub = np.uint64(base)
    um = np.uint64(m)
    uk = np.uint64(k)
    m0 = np.inf
    m1 = np.inf
    m2 = np.inf
    m3 = np.inf
    j = np.uint64(0)
    while j + np.uint64(4) <= uk:
        r0 = C[ub + j] - pot[um + j]
        r1 = C[ub + j + np.uint64(1)] - pot[um + j + np.uint64(1)]
        r2 = C[ub + j + np.uint64(2)] - pot[um + j + np.uint64(2)]
        r3 = C[ub + j + np.uint64(3)] - pot[um + j + np.uint64(3)]
        m0 = r0 if r0 < m0 else m0
        m1 = r1 if r1 < m1 else m1
        m2 = r2 if r2 < m2 else m2
        m3 = r3 if r3 < m3 else m3
        j += np.uint64(4)
    while j < uk:
        r0 = C[ub + j] - pot[um + j]
        m0 = r0 if r0 < m0 else m0
        j += np.uint64(1)
    m0 = m1 if m1 < m0 else m0
    m2 = m3 if m3 < m2 else m2
    return m2 if m2 < m0 else m0


@njit(cache=True, nogil=True)
def _row_argmin(C, base, pot, m, k, x):
    """The first ``j`` with ``C[base + j] - pot[m + j] == x``."""
    for j in range(k):
        if C[base + j] - pot[m + j] == x:
            return j
    return -1


@njit(cache=True, nogil=True)
def _simplex(C, m, k, parent, flow, depth, fchild, nsib, psib, pot, path, stack, eps, max_piv):
    """Pivot until no arc prices below ``-eps`` with fresh potentials. Returns (pivots, status).

    Needs the linked tree and its potentials. Reduced costs are evaluated as ``(C[i, j] - v[j]) -
    u[i]``. Block search over rows: blocks of ``ceil(sqrt(m k) / k)`` rows (at least 10 arcs),
    resumed where the last search stopped; the entering arc is the most negative of the first block
    that has one (the lowest index among equals)."""
    nA = m * k
    B = int(np.sqrt(nA))
    if B * B < nA:
        B += 1
    rows_per_block = max(1, (max(B, 10) + k - 1) // k)
    row = 0
    pivots = 0
    fresh = True
    while True:
        best = -eps
        braw = 0.0
        brow = -1
        done = 0
        while done < m:
            for _ in range(rows_per_block):
                xr = _row_min(C, row * k, pot, m, k)
                x = xr - pot[row]
                if x < best:
                    best = x
                    braw = xr
                    brow = row
                row += 1
                if row == m:
                    row = 0
                done += 1
                if done == m:
                    break
            if brow >= 0:
                break
        if brow < 0:
            if fresh:
                return pivots, OK
            _fresh_potentials(C, m, k, parent, fchild, nsib, pot, stack)
            fresh = True
            continue
        ej = _row_argmin(C, brow * k, pot, m, k, braw)
        ei = brow
        if parent[ei] == m + ej or parent[m + ej] == ei:  # a basic arc: only rounding can price it
            if fresh:
                return pivots, ERR_TOL
            _fresh_potentials(C, m, k, parent, fchild, nsib, pot, stack)
            fresh = True
            continue
        _pivot(ei, ej, best, m, k, parent, flow, depth, fchild, nsib, psib, pot, path, stack)
        pivots += 1
        fresh = False
        if pivots >= max_piv:
            return pivots, ERR_PIVOTS


WS_INTS = 16  # int64 workspace per node, see _views
WS_FLOATS = 5  # float64 workspace per node: pot, flow, arc flows, crash amounts (2 per node)


@njit(cache=True, nogil=True)
def _views(ws_i, m, k):
    N = m + k
    o = 11 * N + 1
    return (
        ws_i[0:N],  # parent
        ws_i[N : 2 * N],  # depth
        ws_i[2 * N : 3 * N],  # fchild
        ws_i[3 * N : 4 * N],  # nsib
        ws_i[4 * N : 5 * N],  # psib
        ws_i[5 * N : 6 * N],  # path / mark
        ws_i[6 * N : 7 * N],  # stack / deg
        ws_i[7 * N : 8 * N + 1],  # adj_off
        ws_i[8 * N + 1 : 10 * N + 1],  # adj
        ws_i[10 * N + 1 : 11 * N + 1],  # queue
        ws_i[o : o + N],  # arc sources (crash)
        ws_i[o + N : o + N + 4 * m + 2 * k],  # crash: hi, bj, rsc, ra (m each), rdc, ca (k each)
    )


@njit(cache=True, nogil=True)
def _crash_tree(C, m, k, a, b, ws_i, ws_f):
    """Crash basis as a parent array (``_views(ws_i)[0]``) with flows in ``ws_f[N:2N]``."""
    N = m + k
    parent, depth, _, _, _, _, stack, adj_off, adj, queue, arcs, ci = _views(ws_i, m, k)
    wflow = ws_f[N : 2 * N]
    arc_f = ws_f[2 * N : 3 * N]
    cf = ws_f[3 * N : 5 * N]
    # scratch while the tree is built: arc sinks in `depth`, degrees in `stack`
    ne = _crash(
        C,
        m,
        k,
        a,
        b,
        arcs,
        depth,
        arc_f,
        cf[0:m],
        cf[m : 2 * m],
        cf[2 * m : 2 * m + k],
        ci[0:m],
        ci[m : 2 * m],
        ci[2 * m : 3 * m],
        ci[3 * m : 4 * m],
        ci[4 * m : 4 * m + k],
        ci[4 * m + k : 4 * m + 2 * k],
    )
    if ne != N - 1:
        return False
    return _tree_from_arcs(m, k, arcs, depth, arc_f, parent, wflow, stack, adj_off, adj, queue)


@njit(cache=True, nogil=True)
def _solve_tree(C, m, k, parent, flow, warm, eps, ws_i, pot, potentials_done, max_piv):
    """Simplex from the tree in ``parent``/``flow`` (work arrays of length N, root N-1), at most
    ``max_piv`` pivots (status ``ERR_PIVOTS`` after that, the tree left consistent).

    ``potentials_done``: ``pot`` already holds the tree's potentials under ``C``. Returns
    ``(value, value_before, pivots, status)``; ``value_before`` is the starting tree's value under
    ``C`` if ``warm`` (NaN otherwise)."""
    _, depth, fchild, nsib, psib, path, stack, _, _, _, _, _ = _views(ws_i, m, k)
    if not potentials_done:
        if not _potentials(C, m, k, parent, pot, path, stack):
            return np.nan, np.nan, 0, ERR_TREE
    before = _tree_value(C, m, k, parent, flow) if warm else np.nan
    _link(m, k, parent, depth, fchild, nsib, psib, stack)
    pivots, status = _simplex(C, m, k, parent, flow, depth, fchild, nsib, psib, pot, path, stack, eps, max_piv)
    if status != OK:
        return np.nan, before, pivots, status
    if pivots == 0 and warm:
        return before, before, 0, OK
    return _tree_value(C, m, k, parent, flow), before, pivots, OK


@njit(cache=True, nogil=True)
def _tree_flows(m, k, parent, a, b, flow):
    """The flows of the tree ``parent`` for the marginals ``a``, ``b`` (leaves first); False if one is
    negative (the tree is not feasible for these marginals)."""
    N = m + k
    fchild = np.empty(N, np.int64)
    nsib = np.empty(N, np.int64)
    psib = np.empty(N, np.int64)
    depth = np.empty(N, np.int64)
    stack = np.empty(N, np.int64)
    _link(m, k, parent, depth, fchild, nsib, psib, stack)
    order = np.empty(N, np.int64)
    net = np.empty(N)
    for v in range(N):
        net[v] = a[v] if v < m else -b[v - m]
    n = 0
    stack[0] = N - 1
    sp = 1
    while sp > 0:
        sp -= 1
        v = stack[sp]
        order[n] = v
        n += 1
        c = fchild[v]
        while c != -1:
            stack[sp] = c
            sp += 1
            c = nsib[c]
    if n != N:
        return False
    for t in range(N - 1, 0, -1):
        v = order[t]
        f = net[v] if v < m else -net[v]
        if f < 0.0:
            return False
        flow[v] = f
        net[parent[v]] += net[v]
    return True


@njit(cache=True, nogil=True)
def _solve_dense_kernel(C, m, k, a, b, parent, flow, warm, rc_rtol):
    N = m + k
    ws_i = np.empty(WS_INTS * N + 1, dtype=np.int64)
    ws_f = np.empty(WS_FLOATS * N)
    pot = ws_f[0:N]
    wflow = ws_f[N : 2 * N]
    scale = 0.0
    for e in range(m * k):
        c = abs(C[e])
        if c > scale:
            scale = c
    wpar = ws_i[0:N]
    if warm:
        for v in range(N):
            wpar[v] = parent[v]
            wflow[v] = flow[v]
    elif not _crash_tree(C, m, k, a, b, ws_i, ws_f):
        return np.nan, np.nan, 0, ERR_TREE, pot.copy()
    val, before, pivots, status = _solve_tree(
        C, m, k, wpar, wflow, warm, rc_rtol * scale, ws_i, pot, False, PIVOT_CAP * N * N
    )
    for v in range(N):
        parent[v] = wpar[v]
        flow[v] = wflow[v]
    return val, before, pivots, status, pot.copy()


# ----------------------------------------------------------------------------------------------
# one dense problem (public)
# ----------------------------------------------------------------------------------------------


@dataclass
class TransportSolution:
    """Result of :func:`solve_dense`.

    ``value`` the optimal ``<C, x>``; the basis: ``src`` (m+k-1,) source indices, ``snk`` (m+k-1,)
    sink indices and ``flow`` (m+k-1,) the optimal plan on the tree arcs (``x[i, j] = 0`` off the
    tree); ``u`` (m,), ``v`` (k,) dual potentials (``u[i] + v[j] = C[i, j]`` on tree arcs,
    ``C - u - v >= -RC_RTOL * max|C|`` everywhere, ``v[k-1] = 0``); ``pivots`` the simplex pivots
    taken; ``value_before`` the value of the warm-start basis under ``C`` (NaN for a cold solve).
    """

    value: float
    src: np.ndarray
    snk: np.ndarray
    flow: np.ndarray
    u: np.ndarray
    v: np.ndarray
    pivots: int
    value_before: float

    def plan(self) -> np.ndarray:
        """The dense optimal plan ``x`` (m, k)."""
        x = np.zeros((len(self.u), len(self.v)))
        np.add.at(x, (self.src, self.snk), self.flow)
        return x

    @property
    def basis(self):
        """``(src, snk, flow)``: pass as ``basis=`` to warm-start a solve with new costs."""
        return self.src, self.snk, self.flow


def _check_vector(x, name):
    x = np.ascontiguousarray(x, dtype=np.float64)
    if x.ndim != 1 or len(x) == 0:
        raise ValueError(f"{name} must be a non-empty 1-d array of masses, got shape {x.shape}")
    if not np.all(np.isfinite(x)) or np.any(x < 0):
        raise ValueError(f"{name} must hold finite non-negative masses")
    return x


def _arcs_to_parent(m, k, src, snk, flow):
    """Parent array (root m+k-1) and per-node flows of a spanning tree given by its arcs."""
    N = m + k
    parent = np.empty(N, np.int64)
    pflow = np.zeros(N)
    ws = np.empty(4 * N + 1, np.int64)
    ok = _tree_from_arcs(
        m, k, src, snk, flow, parent, pflow, ws[:N], ws[N : 2 * N + 1], ws[2 * N + 1 : 4 * N + 1], np.empty(N, np.int64)
    )
    if not ok:
        raise ValueError("basis arcs do not form a spanning tree of the m + k nodes")
    return parent, pflow


def solve_dense(a, b, C, *, basis=None, rc_rtol: float = RC_RTOL) -> TransportSolution:
    """Exact ``min <C, x>`` over couplings of ``a`` (m,) and ``b`` (k,) for a cost ``C`` (m, k).

    ``a`` and ``b`` must have equal totals (to 1e-12 relative); ``b`` is rescaled to ``a``'s total
    exactly before solving. ``basis=(src, snk, flow)`` (e.g. ``TransportSolution.basis`` of an
    earlier solve of the same marginals) warm-starts the simplex from that tree. Raises
    :class:`TransportError` if the simplex fails to certify optimality.
    """
    a = _check_vector(a, "a")
    b = _check_vector(b, "b")
    C = np.asarray(C, dtype=np.float64)
    m, k = len(a), len(b)
    if C.shape != (m, k):
        raise ValueError(f"C must have shape (len(a), len(b)) = {(m, k)}, got {C.shape}")
    if not np.all(np.isfinite(C)):
        raise ValueError("C must be finite")
    sa, sb = float(a.sum()), float(b.sum())
    if abs(sa - sb) > 1e-12 * max(sa, sb):
        raise ValueError(f"a and b must have equal totals, got sum(a) = {sa!r} and sum(b) = {sb!r}")
    if sb > 0:
        b = b * (sa / sb)
    a, b = a.copy(), b.copy()
    _quantize(a, b, m, k)  # exact flow arithmetic (see _quantize)
    N = m + k
    if basis is None:
        parent = np.zeros(N, np.int64)
        flow = np.zeros(N)
        warm = False
    else:
        src, snk, bflow = (np.asarray(x) for x in basis)
        if not (src.shape == snk.shape == bflow.shape == (N - 1,)):
            raise ValueError(
                f"basis must hold m + k - 1 = {N - 1} arcs, got shapes {src.shape}, {snk.shape}, {bflow.shape}"
            )
        src = src.astype(np.int64)
        snk = snk.astype(np.int64)
        bflow = bflow.astype(np.float64)
        if N > 1 and (src.min() < 0 or src.max() >= m or snk.min() < 0 or snk.max() >= k or np.any(bflow < 0)):
            raise ValueError("basis arcs must index sources 0..m-1 and sinks 0..k-1 with flows >= 0")
        x = np.zeros((m, k))
        np.add.at(x, (src, snk), bflow)
        tol = 1e-9 * max(sa, 1e-300)
        if np.max(np.abs(x.sum(1) - a)) > tol or np.max(np.abs(x.sum(0) - b)) > tol:
            raise ValueError("basis flows do not have the marginals a and b (a warm start keeps the marginals)")
        parent, _ = _arcs_to_parent(m, k, src, snk, bflow)
        flow = np.zeros(N)
        if not _tree_flows(m, k, parent, a, b, flow):
            raise ValueError("basis tree is not feasible for the marginals a and b")
        warm = True
    Cf = np.ascontiguousarray(C).ravel()
    val, before, pivots, status, pot = _solve_dense_kernel(Cf, m, k, a, b, parent, flow, warm, float(rc_rtol))
    if status != OK:
        raise TransportError(f"network simplex on a {m}x{k} problem: {status_text(status)}")
    v_nodes = np.arange(N - 1)
    p = parent[: N - 1]
    is_src = v_nodes < m
    src = np.where(is_src, v_nodes, p)
    snk = np.where(is_src, p - m, v_nodes - m)
    return TransportSolution(
        float(val), src, snk, flow[: N - 1].copy(), pot[:m].copy(), pot[m:].copy(), int(pivots), float(before)
    )


# ----------------------------------------------------------------------------------------------
# batches of distribution pairs (used by rdabs.metric.wasserstein.PairSolver)
# ----------------------------------------------------------------------------------------------


@njit(cache=True, nogil=True, inline="always")
def _support_entry(rows, p, r, s, reduce, mass_eps):
    """Where state ``s`` goes in the pair problem of rows ``p, r``: 1 a source, 2 a sink, 3 both
    (unreduced only), 0 neither (thresholds of :func:`pair_supports`)."""
    if reduce:
        d = rows[p, s] - rows[r, s]
        if d > mass_eps:
            return 1
        if d < -mass_eps:
            return 2
        return 0
    return (1 if rows[p, s] > mass_eps else 0) + (2 if rows[r, s] > mass_eps else 0)


@njit(cache=True, nogil=True, inline="always")
def pair_rows(q, pi, pj, D):
    """The two laws ``(pi[q], pj[q])`` of pair ``q``; empty ``pi``, ``pj``: pair ``q`` of all the pairs
    ``i < j`` of the ``D`` laws in row-major order (:func:`rdabs.metric.ground.row_major_rows`)."""
    if len(pi) == 0:
        return row_major_rows(q, D)
    return np.int64(pi[q]), np.int64(pj[q])


@njit(cache=True, nogil=True)
def _supports_pass(rows, nz_off, nz_idx, pi, pj, M, reduce, mass_eps, nsrc, sup_off, sup_idx, fill):
    """One pass over the ``M`` pairs (:func:`pair_rows`): count (``fill`` False: ``nsrc`` and the
    offsets ``sup_off``) or write (``fill`` True: ``sup_idx``) their supports.

    The states of a pair are those of the union of the two laws' nonzero entries (``nz_idx`` at
    ``nz_off[i]:nz_off[i+1]``, increasing), merged in increasing order: ``O(|supp p| + |supp r|)``
    per pair instead of ``O(S)``, the same states in the same order as a scan of all states
    (a state outside both supports has ``p_s = r_s = 0`` and is in neither side)."""
    D = rows.shape[0]
    p, r = 0, 0  # the row-major walk over the pairs (empty pi, pj)
    for q in range(M):
        if len(pi):
            p, r = pi[q], pj[q]
        else:
            r += 1
            if q == 0 or r == D:
                p, r = (0, 1) if q == 0 else (p + 1, p + 2)
        a = nz_off[p]
        a_end = nz_off[p + 1]
        b = nz_off[r]
        b_end = nz_off[r + 1]
        ns = 0
        nt = 0
        o = sup_off[q] if fill else 0
        t = o + nsrc[q] if fill else 0
        while a < a_end or b < b_end:
            if b >= b_end or (a < a_end and nz_idx[a] < nz_idx[b]):
                s = nz_idx[a]
                a += 1
            elif a >= a_end or nz_idx[b] < nz_idx[a]:
                s = nz_idx[b]
                b += 1
            else:
                s = nz_idx[a]
                a += 1
                b += 1
            w = _support_entry(rows, p, r, s, reduce, mass_eps)
            if w & 1:
                if fill:
                    sup_idx[o] = s
                    o += 1
                ns += 1
            if w & 2:
                if fill:
                    sup_idx[t] = s
                    t += 1
                nt += 1
        if not fill:
            nsrc[q] = ns
            sup_off[q + 1] = sup_off[q] + ns + nt


def law_nonzeros(rows):
    """The nonzero entries of each law, CSR: ``(nz_off (D+1,), nz_idx)`` with increasing states."""
    rows = np.ascontiguousarray(rows, dtype=np.float64)
    r, c = np.nonzero(rows)
    nz_off = np.zeros(rows.shape[0] + 1, np.int64)
    np.cumsum(np.bincount(r, minlength=rows.shape[0]), out=nz_off[1:])
    return nz_off, np.ascontiguousarray(c, dtype=np.int64)


def pair_supports(rows, pi, pj, *, reduce: bool, mass_eps: float):
    """Supports of the pair problems ``(rows[pi[q]], rows[pj[q]])``, as CSR over pairs; ``pi = pj =
    None``: every pair ``i < j`` of the rows in row-major order, with no index arrays.

    ``reduce``: sources ``{s: p_s - r_s > mass_eps}`` and sinks ``{s: r_s - p_s > mass_eps}`` (the
    Kantorovich-Rubinstein reduction); otherwise ``supp(p)`` and ``supp(r)``. Returns ``nsrc`` (M,)
    int32, ``sup_off`` (M+1,) and ``sup_idx`` (sources then sinks of pair q at
    ``sup_off[q]:sup_off[q+1]``, increasing; int16 state indices when the states fit, else int32).
    The work per pair is the size of the two laws' supports (merged), not ``S``; no array of the
    pairs' length is made besides these three.
    """
    rows = np.ascontiguousarray(rows, dtype=np.float64)
    if pi is None:
        D = rows.shape[0]
        M = D * (D - 1) // 2
        pi = pj = np.empty(0, np.int64)
    else:
        pi, pj = np.ascontiguousarray(pi), np.ascontiguousarray(pj)
        if pi.dtype not in (np.int32, np.int64) or pj.dtype != pi.dtype:
            pi, pj = pi.astype(np.int64), pj.astype(np.int64)
        M = len(pi)
    nz_off, nz_idx = law_nonzeros(rows)
    nsrc = np.zeros(M, np.int32)  # at most S sources
    sup_off = np.zeros(M + 1, np.int64)
    dt = np.int16 if rows.shape[1] <= np.iinfo(np.int16).max else np.int32
    args = (rows, nz_off, nz_idx, pi, pj, M, bool(reduce), float(mass_eps), nsrc, sup_off)
    _supports_pass(*args, np.empty(0, dt), False)
    sup_idx = np.empty(int(sup_off[-1]), dtype=dt)
    _supports_pass(*args, sup_idx, True)
    return nsrc, sup_off, sup_idx


@njit(cache=True)
def tree_layout(sup_off, nsrc, arc_off, lp):
    """The stored trees' offsets of the pairs with supports ``sup_off``, ``nsrc``: ``arc_off`` (M+1,)
    (``m + k - 1`` arcs when both sides are non-empty, else none) and ``lp`` (M,) whether the pair
    needs the simplex (``m, k >= 2``); returns the largest ``m`` and ``k``."""
    mmax = kmax = 0
    arc_off[0] = 0
    for q in range(len(nsrc)):
        m = nsrc[q]
        k = sup_off[q + 1] - sup_off[q] - m
        arc_off[q + 1] = arc_off[q] + (m + k - 1 if m > 0 and k > 0 else 0)
        lp[q] = m >= 2 and k >= 2
        mmax = max(mmax, m)
        kmax = max(kmax, k)
    return mmax, kmax


@njit(cache=True, nogil=True)
def _masses(rows, p, r, src, snk, m, k, reduce, a, b):
    sa = 0.0
    for i in range(m):
        s = src[i]
        a[i] = rows[p, s] - rows[r, s] if reduce else rows[p, s]
        sa += a[i]
    sb = 0.0
    for j in range(k):
        s = snk[j]
        b[j] = rows[r, s] - rows[p, s] if reduce else rows[r, s]
        sb += b[j]
    f = sa / sb  # balance, then the exact grid of _quantize
    for j in range(k):
        b[j] *= f
    _quantize(a, b, m, k)


@njit(cache=True, nogil=True)
def _gather(rho, src, snk, C, m, k):
    """``C[i, j] = rho[src[i], snk[j]]``; returns ``max|C|`` (unsigned index arithmetic)."""
    S = np.uint64(rho.shape[1])
    rf = rho.ravel()
    uk = np.uint64(k)
    scale = 0.0
    for i in range(m):
        ui = np.uint64(i)
        rb = np.uint64(src[ui]) * S
        cb = ui * uk
        for j in range(k):
            uj = np.uint64(j)
            c = rf[rb + np.uint64(snk[uj])]
            C[cb + uj] = c
            ac = abs(c)
            scale = ac if ac > scale else scale
    return scale


@njit(cache=True, nogil=True)
def _gather_price(rho, src, snk, C, pot, m, k):
    """:func:`_gather` fused with pricing every arc at ``pot``: ``(max|C|, min reduced cost)``.

    Two accumulators per quantity and unsigned index arithmetic: this pass is the whole cost of a
    warm solve whose basis is still optimal."""
    S = np.uint64(rho.shape[1])
    rf = rho.ravel()
    uk = np.uint64(k)
    um = np.uint64(m)
    one = np.uint64(1)
    scale = 0.0
    mn = np.inf
    for i in range(m):
        ui = np.uint64(i)
        rb = np.uint64(src[ui]) * S
        cb = ui * uk
        a0 = np.inf
        a1 = np.inf
        s0 = 0.0
        s1 = 0.0
        j = np.uint64(0)
        while j + one < uk:
            c0 = rf[rb + np.uint64(snk[j])]
            c1 = rf[rb + np.uint64(snk[j + one])]
            C[cb + j] = c0
            C[cb + j + one] = c1
            b0 = abs(c0)
            b1 = abs(c1)
            s0 = b0 if b0 > s0 else s0
            s1 = b1 if b1 > s1 else s1
            x0 = c0 - pot[um + j]
            x1 = c1 - pot[um + j + one]
            a0 = x0 if x0 < a0 else a0
            a1 = x1 if x1 < a1 else a1
            j += np.uint64(2)
        if j < uk:
            c0 = rf[rb + np.uint64(snk[j])]
            C[cb + j] = c0
            b0 = abs(c0)
            s0 = b0 if b0 > s0 else s0
            x0 = c0 - pot[um + j]
            a0 = x0 if x0 < a0 else a0
        s0 = s1 if s1 > s0 else s0
        a0 = a1 if a1 < a0 else a0
        scale = s0 if s0 > scale else scale
        x = a0 - pot[ui]
        mn = x if x < mn else mn
    return scale, mn


#: Outcomes of one pair's simplex solve in :func:`solve_pairs` (besides the status).
_SOLVED = 0  # the simplex ran: its value, pivots and status are reported, the tree stored if OK
_STILL_OPTIMAL = 1  # warm: the stored tree is still optimal under the new costs (no pivot)
_TREE_FAILED = 2  # the stored or crash basis is not a spanning tree (status ERR_TREE, nothing else set)


@njit(cache=True, nogil=True, inline="always")
def _star_value(rows, row_p, row_r, reduce, src, snk, m, k, qpar, qflow, warm, rho, a, b):
    """``W`` of a pair with one source or one sink: the single feasible plan (the star, stored as the
    crash makes it when ``warm`` is False), ``sum_v flow[v] rho[arc(v)]`` (docs/method.md#exact-ot)."""
    N = m + k
    if not warm:
        _masses(rows, row_p, row_r, src, snk, m, k, reduce, a, b)
        if m == 1:  # sinks 1..N-2 hang below the source, the source below the root
            qpar[0] = N - 1
            qflow[0] = b[k - 1]
            for v in range(1, N - 1):
                qpar[v] = 0
                qflow[v] = b[v - 1]
        else:  # every source below the root sink
            for v in range(N - 1):
                qpar[v] = N - 1
                qflow[v] = a[v]
    val = 0.0
    for v in range(N - 1):
        p = qpar[v]
        if v < m:
            val += qflow[v] * rho[src[v], snk[p - m]]
        else:
            val += qflow[v] * rho[src[p], snk[v - m]]
    return val


@njit(cache=True, nogil=True, inline="always")
def _warm_solve(Cq, m, k, qpar, qflow, src, snk, rho, rc_rtol, tpar, tflow, ws_i, ws_f):
    """Warm re-solve from the stored tree (docs/method.md#exact-ot): its potentials under ``rho``, one
    fused gather + pricing pass, and the simplex only if an arc prices below the tolerance.

    Returns ``(outcome, value, value_before, pivots, status)``; the optimal tree is in ``ws_i[0:N]``,
    ``ws_f[N:2N]`` when the outcome is ``_SOLVED``."""
    N = m + k
    wpar = ws_i[0:N]
    pot = ws_f[0:N]
    wflow = ws_f[N : 2 * N]
    # potentials of the stored tree under rho, then one fused gather + pricing pass
    for v in range(N - 1):
        p = qpar[v]
        tpar[v] = p
        tflow[v] = qflow[v]
        if v < m:
            Cq[v * k + p - m] = rho[src[v], snk[p - m]]
        else:
            Cq[p * k + v - m] = rho[src[p], snk[v - m]]
    tpar[N - 1] = -1
    mark = ws_i[5 * N : 6 * N]
    stack = ws_i[6 * N : 7 * N]
    if not _potentials(Cq, m, k, tpar, pot, mark, stack):
        return _TREE_FAILED, np.nan, np.nan, 0, ERR_TREE
    scale, mn = _gather_price(rho, src, snk, Cq, pot, m, k)
    before = _tree_value(Cq, m, k, tpar, tflow)
    if mn >= -rc_rtol * scale:  # still optimal: no pivot
        return _STILL_OPTIMAL, before, before, 0, OK
    for v in range(N):
        wpar[v] = tpar[v]
        wflow[v] = tflow[v]
    eps = rc_rtol * scale
    val, _, piv, status = _solve_tree(Cq, m, k, wpar, wflow, False, eps, ws_i, pot, True, PIVOT_CAP * N * N)
    return _SOLVED, val, before, piv, status


@njit(cache=True, nogil=True, inline="always")
def _all_equal(C, n):
    """Whether ``C[0:n]`` are all the same number (exact comparison)."""
    c0 = C[0]
    for e in range(1, n):
        if C[e] != c0:
            return False
    return True


@njit(cache=True, nogil=True, inline="always")
def _cold_solve(Cq, m, k, rows, row_p, row_r, reduce, src, snk, rho, rc_rtol, a, b, ws_i, ws_f):
    """Cold solve (docs/method.md#exact-ot): costs gathered from ``rho``, masses, crash basis, simplex;
    when every cost is the same, the staircase crash's tree without the simplex (it could not pivot:
    every reduced cost is exactly zero).

    Returns ``(outcome, value, value_before, pivots, status)`` as :func:`_warm_solve`."""
    N = m + k
    wpar = ws_i[0:N]
    pot = ws_f[0:N]
    wflow = ws_f[N : 2 * N]
    scale = _gather(rho, src, snk, Cq, m, k)
    _masses(rows, row_p, row_r, src, snk, m, k, reduce, a, b)
    if _all_equal(Cq, m * k):  # every feasible plan is optimal (docs/method.md#constant-cost-crash)
        _staircase_tree(m, k, a, b, wpar, wflow)
        return _SOLVED, _tree_value(Cq, m, k, wpar, wflow), np.nan, 0, OK
    if not _crash_tree(Cq, m, k, a, b, ws_i, ws_f):
        return _TREE_FAILED, np.nan, np.nan, 0, ERR_TREE
    val, before, piv, status = _solve_tree(
        Cq, m, k, wpar, wflow, False, rc_rtol * scale, ws_i, pot, False, PIVOT_CAP * N * N
    )
    return _SOLVED, val, before, piv, status


@njit(cache=True, nogil=True, inline="always")
def _nonbasic_slack(Cq, m, k, tpar, pot, mark):
    """The smallest reduced cost ``C[i, j] - u[i] - v[j]`` over the arcs not in the tree ``tpar``
    (``pot``: ``u`` then ``v``), ``inf`` if every arc is in the tree; ``mark`` (>= m k,) is scratch."""
    for e in range(m * k):
        mark[e] = False
    for v in range(m + k - 1):
        p = tpar[v]
        if v < m:
            mark[v * k + p - m] = True
        else:
            mark[p * k + v - m] = True
    mn = np.inf
    for i in range(m):
        for j in range(k):
            if not mark[i * k + j]:
                x = Cq[i * k + j] - pot[i] - pot[m + j]
                mn = x if x < mn else mn
    return mn


@njit(cache=True, nogil=True, inline="always")
def _skip_key(slack, N, drift):
    """The pricing-skip key of a tree whose smallest non-tree reduced cost is ``slack`` at the
    cumulative drift ``drift``: ``drift + slack / (2 N)``, stored as float32 rounded below it, or
    ``-inf`` (never skip) unless ``slack > 0`` (docs/method.md#pricing-skip)."""
    if not slack > 0.0:
        return np.float32(-np.inf)
    kv = drift + slack / (2.0 * N)
    return np.float32(kv - abs(kv) * 1e-6)


@njit(cache=True, nogil=True, inline="always")
def _store_tree(qpar, qflow, ws_i, ws_f, N):
    """Store the optimal tree of the work arrays (parent ``ws_i[0:N]``, flows ``ws_f[N:2N]``) as the pair's basis (docs/method.md#exact-ot)."""
    wpar = ws_i[0:N]
    wflow = ws_f[N : 2 * N]
    for v in range(N - 1):
        qpar[v] = wpar[v]
        qflow[v] = wflow[v]


@njit(cache=True, nogil=True, inline="always")
def _workspace(mmax, kmax):
    """Scratch arrays of :func:`solve_pairs` for problems of up to ``mmax x kmax``: costs, masses,
    simplex work arrays, a tree copy and the arc marks of :func:`_nonbasic_slack`."""
    nmax = mmax + kmax
    C = np.empty(max(mmax * kmax, 1))
    a = np.empty(max(mmax, 1))
    b = np.empty(max(kmax, 1))
    ws_i = np.empty(WS_INTS * nmax + 1, dtype=np.int64)
    ws_f = np.empty(WS_FLOATS * max(nmax, 1))
    tpar = np.empty(max(nmax, 1), dtype=np.int64)
    tflow = np.empty(max(nmax, 1))
    mark = np.empty(max(mmax * kmax, 1), dtype=np.bool_)
    return C, a, b, ws_i, ws_f, tpar, tflow, mark


@njit(cache=True, nogil=True)
def solve_pairs(
    ks,
    rows,
    pi,
    pj,
    reduce,
    sup_off,
    sup_idx,
    nsrc,
    arc_off,
    par,
    flow,
    has_basis,
    rho,
    rc_rtol,
    mmax,
    kmax,
    key,
    drift,
    out_val,
    out_before,
    out_piv,
    out_status,
):
    """Exact ``W_rho`` of the pairs ``ks`` (:func:`pair_rows`), cold where ``has_basis`` is False, else
    warm from the stored tree (``par``, ``flow`` at ``arc_off[q]:arc_off[q+1]``, one entry per non-root
    node), then replaced by the optimal one. Per position t: value, the stored basis' value before
    (NaN if cold), pivots (-1: the pricing was skipped), status. ``key`` (M,) float32, ``drift``: a
    warm pair with ``key[q] > drift`` gets its plan's value, the bits pricing would give
    (docs/method.md#pricing-skip); an empty ``key``: no skip."""
    use_key = len(key) > 0
    rf = rho.ravel()
    Su = np.uint64(rho.shape[1])
    C, a, b, ws_i, ws_f, tpar, tflow, mark = _workspace(mmax, kmax)
    for t in range(len(ks)):
        q = ks[t]
        o = sup_off[q]
        m = nsrc[q]
        k = sup_off[q + 1] - o - m
        out_piv[t], out_status[t] = 0, OK
        if m == 0 or k == 0:
            out_val[t], out_before[t] = 0.0, (0.0 if has_basis[q] else np.nan)
            has_basis[q] = True
            continue
        warm = has_basis[q]
        if warm and use_key and m > 1 and k > 1 and key[q] > drift:  # provably still optimal: no pricing
            out_val[t] = out_before[t] = _plan_value(np.uint64(q), sup_off, sup_idx, nsrc, arc_off, par, flow, rf, Su)
            out_piv[t] = -1
            continue  # before any array view of the pair is made: they cost more than the skip
        p, r = pair_rows(q, pi, pj, rows.shape[0]) if not warm else (0, 0)  # the laws: read when cold only
        src = sup_idx[o : o + m]
        snk = sup_idx[o + m : o + m + k]
        ao = arc_off[q]
        N = m + k
        qpar = par[ao : ao + N - 1]
        qflow = flow[ao : ao + N - 1]
        if m == 1 or k == 1:  # a single feasible plan: the star (parent array as the crash makes it)
            val = _star_value(rows, p, r, reduce, src, snk, m, k, qpar, qflow, warm, rho, a, b)
            has_basis[q] = True
            out_val[t], out_before[t] = val, (val if warm else np.nan)
            continue
        Cq = C[: m * k]
        if warm:
            sol = _warm_solve(Cq, m, k, qpar, qflow, src, snk, rho, rc_rtol, tpar, tflow, ws_i, ws_f)
        else:
            sol = _cold_solve(Cq, m, k, rows, p, r, reduce, src, snk, rho, rc_rtol, a, b, ws_i, ws_f)
        outcome, val, before, piv, status = sol
        if outcome == _TREE_FAILED:
            out_status[t] = ERR_TREE
            continue
        out_val[t], out_before[t] = val, before
        if use_key:  # a still-optimal tree gets a key from its slack; a new tree is priced next time
            slack = _nonbasic_slack(Cq, m, k, tpar, ws_f[0:N], mark) if outcome == _STILL_OPTIMAL else -np.inf
            key[q] = _skip_key(slack if m * k <= SKIP_MAX_ARCS else -np.inf, N, drift)
        if outcome == _STILL_OPTIMAL:
            continue
        out_piv[t], out_status[t] = piv, status
        if status == OK:
            _store_tree(qpar, qflow, ws_i, ws_f, N)
            has_basis[q] = True


@njit(cache=True, nogil=True, inline="always")
def _plan_value(q, sup_off, sup_idx, nsrc, arc_off, par, flow, rf, S):
    """``<zeta_q, rho>`` of pair ``q``'s stored plan (``rf`` the raveled ``rho``, ``S`` its side as uint64)."""
    o = np.uint64(sup_off[q])
    m = np.uint64(nsrc[q])
    ao = np.uint64(arc_off[q])
    na = np.uint64(arc_off[q + np.uint64(1)]) - ao
    val = 0.0
    for v in range(min(m, na)):  # arcs above sources: source v -> sink parent
        e = ao + np.uint64(v)
        val += flow[e] * rf[np.uint64(sup_idx[o + np.uint64(v)]) * S + np.uint64(sup_idx[o + np.uint64(par[e])])]
    for v in range(m, na):  # arcs above sinks: source parent -> sink v
        e = ao + np.uint64(v)
        val += flow[e] * rf[np.uint64(sup_idx[o + np.uint64(par[e])]) * S + np.uint64(sup_idx[o + np.uint64(v)])]
    return val


@njit(cache=True, nogil=True)
def plan_values_pairs(ks, sup_off, sup_idx, nsrc, arc_off, par, flow, rho, out):
    """``<zeta_q, rho> = sum_v flow[v] rho[arc(v)]`` of the stored plan of each pair in ``ks`` (summed
    in the same order as :func:`solve_pairs`, so an unchanged optimal plan gives the same bits).

    Node ``v`` of pair q is the state ``sup_idx[sup_off[q] + v]`` (sources, then sinks). Unsigned
    index arithmetic (no negative-index wraparound) makes this evaluation loop about twice faster."""
    S = np.uint64(rho.shape[1])
    rf = rho.ravel()
    for t in range(len(ks)):
        out[t] = _plan_value(np.uint64(ks[t]), sup_off, sup_idx, nsrc, arc_off, par, flow, rf, S)


@njit(cache=True, nogil=True)
def plan_table_rows(D, i_lo, i_hi, sup_off, sup_idx, nsrc, arc_off, par, flow, rho, T):
    """Rows ``i_lo <= i < i_hi`` of the ``(D, D)`` symmetric table of the stored plans' values when
    the pairs are all ``i < j`` in row-major order (pair ``i D - i (i + 1) / 2 + j - i - 1``), zero
    diagonal: :func:`plan_values_pairs` written straight into the table (the same bits). Entry
    ``(i, j)`` and ``(j, i)`` are written by the chunk owning row ``i`` only."""
    S = np.uint64(rho.shape[1])
    rf = rho.ravel()
    for i in range(i_lo, i_hi):
        T[i, i] = 0.0
        k = np.uint64(row_major_pair_jit(i, i + 1, D))
        for j in range(i + 1, D):
            v = _plan_value(k, sup_off, sup_idx, nsrc, arc_off, par, flow, rf, S)
            T[i, j] = v
            T[j, i] = v
            k += np.uint64(1)


@njit(cache=True, nogil=True)
def hausdorff_plans_rows(rho, cnt, oidx, orew, gamma, D, store, s_lo, s_hi, out, sel_k, sel_c):
    """Rows ``s_lo <= s < s_hi`` of the Hausdorff update at the stored plans, ``T_zeta(rho)``, without
    the ``(D, D)`` table of plan values (docs/method.md#frozen-selections): each option pair's plan
    value ``<zeta_{ij}, rho>`` is evaluated where the update needs it (``store`` the plan store of
    :class:`rdabs.metric.wasserstein.PairSolver`, pairs ``i < j`` of ``D`` laws in row-major order).
    Writes ``out[s, u] = out[u, s]`` (the bits of :func:`rdabs.metric.ground.update_hausdorff_compact`
    on the table) and, at the flat position ``p`` of :func:`rdabs.metric.ground.hausdorff_selection_rows`, the selected option pair's law pair
    ``sel_k[p]`` (row-major index, -1 for equal laws) and reward term ``sel_c[p]``.

    Evaluates each law pair once per option pair that uses it: as many evaluations as the table when
    every law belongs to the options of one state only (the case it is used for)."""
    S = len(cnt)
    K = oidx.shape[1]
    B = np.empty((K, K))
    W = np.empty((K, S * K))  # row s's plan values: W[a, u K + b] for option a of s and b of u
    sup_off, sup_idx, nsrc, arc_off, par, flow = store
    rf = rho.ravel()
    Su = np.uint64(rho.shape[1])
    for s in range(s_lo, s_hi):
        out[s, s] = 0.0
        ns = cnt[s]
        p = row_major_pair_jit(s, 0, S)
        for a in range(ns):  # one law's plans at a time: the store read in order of its pairs
            ia = oidx[s, a]
            for u in range(s + 1, S):
                for b in range(cnt[u]):
                    ib = oidx[u, b]
                    w = 0.0
                    if ia != ib:
                        i, j = min(ia, ib), max(ia, ib)
                        q = np.uint64(row_major_pair_jit(i, j, D))
                        w = _plan_value(q, sup_off, sup_idx, nsrc, arc_off, par, flow, rf, Su)
                    W[a, u * K + b] = w
        for u in range(s + 1, S):
            nu = cnt[u]
            for a in range(ns):
                for b in range(nu):
                    B[a, b] = abs(orew[s, a] - orew[u, b]) + gamma * W[a, u * K + b]
            v, ba, bb = hausdorff_select(B, ns, nu, -np.inf)
            out[s, u] = v
            out[u, s] = v
            i, j = min(oidx[s, ba], oidx[u, bb]), max(oidx[s, ba], oidx[u, bb])
            sel_k[p + u] = -1 if i == j else row_major_pair_jit(i, j, D)
            sel_c[p + u] = abs(orew[s, ba] - orew[u, bb])


@njit(cache=True, nogil=True)
def plan_rows_fill(ks, sup_off, sup_idx, nsrc, arc_off, par, flow, S, upper, ptr, col, val, prev):
    """The stored plans of the pairs ``ks`` as the rows of a sparse matrix over the raveled ``rho``:
    row ``t`` holds, at ``ptr[t]:ptr[t+1]``, the flat index ``i S + j`` (``col``) and the flow
    (``val``) of every arc ``(i, j)`` of pair ``ks[t]``'s tree, in the order of :func:`_plan_value`
    (so ``sum(val * rho.ravel()[col])`` over a row has the bits of ``<zeta_q, rho>`` for a symmetric
    ``rho``). ``upper``: the index of ``(min(i, j), max(i, j))`` instead, so that only the upper
    triangle and the diagonal of ``rho`` are read. ``ks[t] < 0`` is an empty row (a pair of identical
    laws, value 0). ``ptr`` (len(ks) + 1,) holds the row offsets.

    ``prev = (ks0, ptr0, col0, val0)``, the rows of an earlier call with the same plans and ``upper``
    (``ks0`` empty: none): a row whose pair is that row's pair is copied from it (the same numbers,
    read in order instead of from the store)."""
    ks0, ptr0, col0, val0 = prev
    reuse = len(ks0) == len(ks)
    for t in range(len(ks)):
        q = ks[t]
        if q < 0:
            continue
        if reuse and ks0[t] == q:
            e0, f0 = ptr[t], ptr0[t]
            for v in range(ptr[t + 1] - e0):
                col[e0 + v] = col0[f0 + v]
                val[e0 + v] = val0[f0 + v]
            continue
        o = sup_off[q]
        m = nsrc[q]
        ao = arc_off[q]
        e0 = ptr[t]
        for v in range(arc_off[q + 1] - ao):
            e = ao + v
            if v < m:  # arc above a source: source v -> sink parent
                i, j = sup_idx[o + v], sup_idx[o + par[e]]
            else:  # arc above a sink: source parent -> sink v
                i, j = sup_idx[o + par[e]], sup_idx[o + v]
            if upper and i > j:
                i, j = j, i
            col[e0 + v] = i * S + j
            val[e0 + v] = flow[e]
