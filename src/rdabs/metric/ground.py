"""State-level ground costs: from a pair metric ``d`` to a state metric ``rho`` (docs/method.md#ground-costs).

Notation (paper Sec. 4.1 / App. C; docs/method.md#ground-costs). Pairs are the enabled choices
(:mod:`rdabs.conventions`): state ``s`` owns choices ``row_groups[s]:row_groups[s+1]``, in label
order. For states ``s, u`` write the ``k_s x k_u`` block ``B[a, b] = d(x_a, y_b)`` over the choices
``x_a`` of ``s`` and ``y_b`` of ``u``. The three state updates are

* ``same_action`` (Ferns, App. C eq. (35)): ``rho(s,u) = max_a B[a, a]`` over the common labels when
  ``s`` and ``u`` enable the same label set, else ``M``;
* ``matching`` (bottleneck bijective action matching):
  ``rho(s,u) = min_{phi} max_a B[a, phi(a)]`` over the bijections between the two choice sets when
  ``k_s = k_u``, else ``M`` (no bijection exists);
* ``hausdorff`` (the paper's ``D_H``, Definition 4 and App. C eq. (36)):
  ``rho(s,u) = max{ max_a min_b B[a,b], max_b min_a B[a,b] }`` (any two choice sets).

``M`` is the metric's upper bound ``span(R) / (1 - gamma)`` (``1 / (1 - gamma)`` for constant
rewards; :func:`mismatch_distance`), the value a pair of states that cannot be compared takes
(docs/method.md#ground-costs proves that each update stays monotone and a ``gamma``-contraction).
In the full layout (every action enabled) no pair is mismatched and the updates are the paper's.

For a fixed ``d`` (and pairs that are not mismatched): hausdorff <= matching <= same_action
pointwise. All are computed on the upper triangle ``s < u`` and mirrored; the diagonal is 0.

The bottleneck assignment is exact without enumerating permutations: its value is one of the
``k^2`` block entries, it is at least the Hausdorff value (every row and every column must be
matched), and a threshold ``t`` is feasible iff the bipartite graph ``{B <= t}`` has a perfect
matching (checked by augmenting paths). We binary-search the sorted entries.

Two entry points share the block kernels:

* :func:`state_update` / :func:`hausdorff_state_distance` take a dense ``(n, n)`` pair metric;
* :func:`state_update_table` takes ``d`` implicitly as
  ``d(x, y) = |r[x] - r[y]| + gamma * T[ix[x], ix[y]]`` (a table ``T`` over distinct next-state
  distributions or, for deterministic MDPs, over successor states), which is how the fixed-point
  iteration avoids forming the ``(n, n)`` matrix at every step.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from rdabs import checks

GROUND_COSTS = ("same_action", "matching", "hausdorff")
_CODES = {"same_action": 0, "matching": 1, "hausdorff": 2}


def row_major_pair(i, j, D):
    """The position ``i D - i (i + 1) / 2 + j - i - 1`` of the pair ``i < j`` of ``D`` items in
    row-major order (the order of ``numpy.triu_indices(D, 1)``), for integers or integer arrays;
    :func:`row_major_pair_jit` is the same function for numba kernels. With ``j = 0`` it is the
    offset ``p`` such that pair ``(i, j)`` is at ``p + j``."""
    return i * D - (i * (i + 1)) // 2 + j - i - 1


row_major_pair_jit = njit(cache=True, nogil=True, inline="always")(row_major_pair)


@njit(cache=True, nogil=True, inline="always")
def row_major_rows(q, D):
    """The pair ``(i, j)``, ``i < j``, at row-major position ``q`` of the pairs of ``D`` items (the
    inverse of :func:`row_major_pair`): the root of ``i D - i (i + 1) / 2 <= q``, corrected to exact
    integers."""
    c = 2 * D - 1
    i = int((c - math.sqrt(max(0.0, float(c) * c - 8.0 * q))) / 2.0)
    i = min(max(i, 0), D - 2)
    while i > 0 and row_major_pair_jit(i, i + 1, D) > q:
        i -= 1
    while i < D - 2 and row_major_pair_jit(i + 1, i + 2, D) <= q:
        i += 1
    return i, q - row_major_pair_jit(i, i + 1, D) + i + 1


@njit(cache=True, nogil=True)
def row_major_rows_array(q, D):
    """:func:`row_major_rows` of each entry of the int64 array ``q`` ``(k,)``: ``(i, j)``, two int64
    arrays ``(k,)``."""
    i = np.empty(q.shape[0], np.int64)
    j = np.empty(q.shape[0], np.int64)
    for t in range(q.shape[0]):
        i[t], j[t] = row_major_rows(q[t], D)
    return i, j


def ground_cost_code(ground_cost: str) -> int:
    """Integer code of a ground-cost name; ``ValueError`` naming the value otherwise."""
    try:
        return _CODES[ground_cost]
    except (KeyError, TypeError):
        raise ValueError(f"ground_cost must be one of {list(GROUND_COSTS)}, got {ground_cost!r}") from None


# ----------------------------------------------------------------------------------------------
# block kernels (B is a (K, K) work array; a block uses its top-left m x k corner)
# ----------------------------------------------------------------------------------------------


@njit(cache=True, inline="always")
def _block_same(B, A):
    v = 0.0
    for a in range(A):
        if B[a, a] > v:
            v = B[a, a]
    return v


@njit(cache=True, inline="always")
def _block_hausdorff(B, m, k):
    v = 0.0
    for a in range(m):  # max_a min_b
        mn = B[a, 0]
        for b in range(1, k):
            if B[a, b] < mn:
                mn = B[a, b]
        if mn > v:
            v = mn
    for b in range(k):  # max_b min_a
        mn = B[0, b]
        for a in range(1, m):
            if B[a, b] < mn:
                mn = B[a, b]
        if mn > v:
            v = mn
    return v


@njit(cache=True)
def _perfect_matching(B, A, t, matchL, matchR, prevR, queue):
    """True iff the bipartite graph {(a, b): B[a, b] <= t} has a perfect matching."""
    for i in range(A):
        matchL[i] = -1
        matchR[i] = -1
    for u in range(A):
        for i in range(A):
            prevR[i] = -2
        head = 0
        tail = 1
        queue[0] = u
        found = -1
        while head < tail and found < 0:
            v = queue[head]
            head += 1
            for r in range(A):
                if B[v, r] <= t and prevR[r] == -2:
                    prevR[r] = v
                    if matchR[r] == -1:
                        found = r
                        break
                    queue[tail] = matchR[r]
                    tail += 1
        if found < 0:
            return False
        r = found
        while r != -1:
            v = prevR[r]
            nxt = matchL[v]
            matchL[v] = r
            matchR[r] = v
            r = nxt
    return True


@njit(cache=True)
def _block_matching(B, A, vals, matchL, matchR, prevR, queue):
    """Exact bottleneck assignment value min_phi max_a B[a, phi(a)] of the A x A corner."""
    lo = _block_hausdorff(B, A, A)  # lower bound, and an entry of B
    if _perfect_matching(B, A, lo, matchL, matchR, prevR, queue):
        return lo
    hi = _block_same(B, A)  # the identity bijection: feasible upper bound
    m = 0
    for a in range(A):
        for b in range(A):
            if B[a, b] > lo and B[a, b] <= hi:
                vals[m] = B[a, b]
                m += 1
    c = np.sort(vals[:m])
    # smallest c[k] that is feasible; c[m-1] == hi is feasible
    i, j = 0, m - 1
    while i < j:
        k = (i + j) // 2
        if _perfect_matching(B, A, c[k], matchL, matchR, prevR, queue):
            j = k
        else:
            i = k + 1
    return c[i]


@njit(cache=True)
def _reduce_block(B, m, k, code, vals, matchL, matchR, prevR, queue):
    """Ground cost ``code`` (1 matching, 2 hausdorff) of the ``m x k`` block (matching: ``m == k``)."""
    if code == 2:
        return _block_hausdorff(B, m, k)
    return _block_matching(B, m, vals, matchL, matchR, prevR, queue)


@njit(cache=True)
def _update_from_d(d, rg, lab, code, mismatch):
    S = rg.size - 1
    K = 1
    for s in range(S):
        K = max(K, rg[s + 1] - rg[s])
    out = np.zeros((S, S))
    B = np.empty((K, K))
    vals = np.empty(K * K)
    matchL = np.empty(K, np.int64)
    matchR = np.empty(K, np.int64)
    prevR = np.empty(K, np.int64)
    queue = np.empty(K + 1, np.int64)
    for s in range(S):
        a0 = rg[s]
        ks = rg[s + 1] - a0
        for u in range(s + 1, S):
            b0 = rg[u]
            ku = rg[u + 1] - b0
            if code == 0:
                if lab[s] != lab[u]:
                    v = mismatch
                else:
                    v = 0.0
                    for t in range(ks):
                        x = d[a0 + t, b0 + t]
                        if x > v:
                            v = x
            elif code == 1 and ks != ku:
                v = mismatch
            else:
                for a in range(ks):
                    for b in range(ku):
                        B[a, b] = d[a0 + a, b0 + b]
                v = _reduce_block(B, ks, ku, code, vals, matchL, matchR, prevR, queue)
            out[s, u] = v
            out[u, s] = v
    return out


@njit(cache=True, nogil=True)
def update_from_table_rows(T, ix, r, rg, lab, gamma, code, mismatch, s_lo, s_hi, out):
    """Rows ``s_lo <= s < s_hi`` of :func:`update_from_table` into ``out`` (both triangles): each
    state pair (s, u), s < u, is computed by the chunk that owns s, so chunks never write the same
    entry and the result does not depend on how the rows are split."""
    S = rg.size - 1
    K = 1
    for s in range(S):
        K = max(K, rg[s + 1] - rg[s])
    B = np.empty((K, K))
    vals = np.empty(K * K)
    matchL = np.empty(K, np.int64)
    matchR = np.empty(K, np.int64)
    prevR = np.empty(K, np.int64)
    queue = np.empty(K + 1, np.int64)
    for s in range(s_lo, s_hi):
        out[s, s] = 0.0
        a0 = rg[s]
        ks = rg[s + 1] - a0
        for u in range(s + 1, S):
            b0 = rg[u]
            ku = rg[u + 1] - b0
            if code == 0:
                if lab[s] != lab[u]:
                    v = mismatch
                else:
                    v = 0.0
                    for t in range(ks):
                        x = abs(r[a0 + t] - r[b0 + t]) + gamma * T[ix[a0 + t], ix[b0 + t]]
                        if x > v:
                            v = x
            elif code == 1 and ks != ku:
                v = mismatch
            else:
                for a in range(ks):
                    ia = ix[a0 + a]
                    ra = r[a0 + a]
                    for b in range(ku):
                        B[a, b] = abs(ra - r[b0 + b]) + gamma * T[ia, ix[b0 + b]]
                v = _reduce_block(B, ks, ku, code, vals, matchL, matchR, prevR, queue)
            out[s, u] = v
            out[u, s] = v


@njit(cache=True, nogil=True)
def update_from_table(T, ix, r, rg, lab, gamma, code, mismatch):
    S = rg.size - 1
    out = np.zeros((S, S))
    update_from_table_rows(T, ix, r, rg, lab, gamma, code, mismatch, 0, S, out)
    return out


@njit(cache=True, nogil=True)
def update_hausdorff_compact_rows(T, cnt, oidx, orew, gamma, s_lo, s_hi, out):
    """Rows ``s_lo <= s < s_hi`` of :func:`update_hausdorff_compact` into ``out`` (both triangles)."""
    S = len(cnt)
    K = oidx.shape[1]
    B = np.empty((K, K))
    for s in range(s_lo, s_hi):
        out[s, s] = 0.0
        ns = cnt[s]
        for u in range(s + 1, S):
            nu = cnt[u]
            for a in range(ns):
                ia = oidx[s, a]
                ra = orew[s, a]
                for b in range(nu):
                    B[a, b] = abs(ra - orew[u, b]) + gamma * T[ia, oidx[u, b]]
            v = 0.0
            for a in range(ns):
                m = B[a, 0]
                for b in range(1, nu):
                    if B[a, b] < m:
                        m = B[a, b]
                if m > v:
                    v = m
            for b in range(nu):
                m = B[0, b]
                for a in range(1, ns):
                    if B[a, b] < m:
                        m = B[a, b]
                if m > v:
                    v = m
            out[s, u] = v
            out[u, s] = v


@njit(cache=True, nogil=True)
def update_hausdorff_compact(T, cnt, oidx, orew, gamma):
    """Hausdorff update on per-state *distinct* options ``(r(x), ix[x])``.

    ``D_H`` only depends on the set ``{d(x, .)}`` over the choices ``x`` of a state, so choices of a
    state with the same reward and the same next-state law (e.g. blocked moves, illegal pickups)
    are merged beforehand.
    """
    S = len(cnt)
    out = np.zeros((S, S))
    update_hausdorff_compact_rows(T, cnt, oidx, orew, gamma, 0, S, out)
    return out


@njit(cache=True, nogil=True, inline="always")
def hausdorff_select(B, ns, nu, v):
    """``(value, a, b)``: the Hausdorff value ``max{max_a min_b B[a, b], max_b min_a B[a, b]}`` of the
    ``ns x nu`` block ``B`` and an entry ``B[a, b]`` that attains it (docs/method.md#frozen-selections).

    Tie rule (exact comparisons, first wins): the rows ``a`` in order, each with its first smallest
    entry, then the columns ``b`` in order, each with its first smallest entry; a candidate replaces
    the selection only if it is strictly larger than the current value, which starts at ``v`` (below
    every entry). A tie changes which entry is selected, never the value."""
    ba = 0
    bb = 0
    for a in range(ns):
        m, mb = B[a, 0], 0
        for b in range(1, nu):
            if B[a, b] < m:
                m, mb = B[a, b], b
        if m > v:
            v, ba, bb = m, a, mb
    for b in range(nu):
        m, ma = B[0, b], 0
        for a in range(1, ns):
            if B[a, b] < m:
                m, ma = B[a, b], a
        if m > v:
            v, ba, bb = m, ma, b
    return v, ba, bb


@njit(cache=True, nogil=True)
def hausdorff_selection_rows(T, cnt, oidx, orew, gamma, s_lo, s_hi, sel_i, sel_j, sel_c):
    """For the state pairs ``s < u`` with ``s_lo <= s < s_hi``: the option pair that attains the value of
    :func:`update_hausdorff_compact` at ``T`` (docs/method.md#frozen-selections), by the tie rule of
    :func:`hausdorff_select`. At the flat position ``p = s S - s (s + 1) / 2 + u - s - 1`` it writes the
    two options' laws ``sel_i[p] = oidx[s, a]``, ``sel_j[p] = oidx[u, b]`` and ``sel_c[p] = |orew[s, a] -
    orew[u, b]|``, so that ``sel_c[p] + gamma * T[sel_i[p], sel_j[p]]`` is the update's entry, bit for bit."""
    S = len(cnt)
    K = oidx.shape[1]
    B = np.empty((K, K))
    for s in range(s_lo, s_hi):
        ns = cnt[s]
        p = row_major_pair_jit(s, 0, S)
        for u in range(s + 1, S):
            nu = cnt[u]
            for a in range(ns):
                for b in range(nu):
                    B[a, b] = abs(orew[s, a] - orew[u, b]) + gamma * T[oidx[s, a], oidx[u, b]]
            _, ba, bb = hausdorff_select(B, ns, nu, -np.inf)
            sel_i[p + u] = oidx[s, ba]
            sel_j[p + u] = oidx[u, bb]
            sel_c[p + u] = abs(orew[s, ba] - orew[u, bb])


@njit(cache=True, nogil=True)
def update_selected_rows(rho, sel_c, ptr, col, val, gamma, s_lo, s_hi, out, change):
    """Rows ``s_lo <= s < s_hi`` of the update with every selection and plan fixed, upper triangle and
    diagonal only: ``out[s, u] = sel_c[p] + gamma * sum_e val[e] rho.ravel()[col[e]]`` over row ``p``
    of the CSR arrays ``(ptr, col, val)`` (``p`` the flat position of ``s < u`` as in
    :func:`hausdorff_selection_rows`; ``col`` indexes the upper triangle or the diagonal, so the
    lower triangle of ``rho`` is never read and that of ``out`` never written), ``out[s, s] = 0``, and
    ``change[s] = max_u |out[s, u] - rho[s, u]|``. A linear, monotone ``gamma``-contraction in ``rho``."""
    S = rho.shape[0]
    rf = rho.ravel()
    for s in range(s_lo, s_hi):
        out[s, s] = 0.0
        p = row_major_pair_jit(s, 0, S)
        ch = 0.0
        for u in range(s + 1, S):
            acc = 0.0
            for e in range(ptr[p + u], ptr[p + u + 1]):
                acc += val[e] * rf[col[e]]
            v = sel_c[p + u] + gamma * acc
            out[s, u] = v
            ch = max(ch, abs(v - rho[s, u]))
        change[s] = ch


@njit(cache=True, nogil=True, inline="always")
def _pair_value(vals, i, j, D):
    """``T[i, j]`` of the ``(D, D)`` table whose pairs ``i < j`` hold ``vals`` in row-major order
    (zero diagonal), read from ``vals`` (no table)."""
    if i == j:
        return 0.0
    if i > j:
        i, j = j, i
    return vals[row_major_pair_jit(i, j, D)]


@njit(cache=True, nogil=True)
def hausdorff_values_rows(vals, D, cnt, oidx, orew, gamma, s_lo, s_hi, out):
    """Rows ``s_lo <= s < s_hi`` of :func:`update_hausdorff_compact` at the table of the pair values
    ``vals`` (every pair ``i < j`` of ``D`` laws, row-major) without the ``(D, D)`` table: the same
    bits (docs/performance.md#metric-memory)."""
    S = len(cnt)
    K = oidx.shape[1]
    B = np.empty((K, K))
    for s in range(s_lo, s_hi):
        out[s, s] = 0.0
        ns = cnt[s]
        for u in range(s + 1, S):
            nu = cnt[u]
            for a in range(ns):
                for b in range(nu):
                    w = _pair_value(vals, oidx[s, a], oidx[u, b], D)
                    B[a, b] = abs(orew[s, a] - orew[u, b]) + gamma * w
            v, _, _ = hausdorff_select(B, ns, nu, -np.inf)
            out[s, u] = v
            out[u, s] = v


@njit(cache=True)
def _pair_metric_from_values(vals, D, ix, r, gamma):
    n = r.size
    d = np.zeros((n, n))
    for x in range(n):
        for y in range(x + 1, n):
            v = abs(r[x] - r[y]) + gamma * _pair_value(vals, ix[x], ix[y], D)
            d[x, y] = v
            d[y, x] = v
    return d


def pair_metric_from_values(vals, D, idx, R, gamma: float) -> np.ndarray:
    """:func:`pair_metric_from_table` at the table of the pair values ``vals`` (``D (D - 1) / 2``,
    every pair ``i < j`` of ``D`` laws in row-major order) without forming the table: the same bits."""
    vals = checks.array("vals", vals, ndim=1)
    D = int(D)
    if len(vals) != D * (D - 1) // 2:
        raise ValueError(
            f"vals must hold the D (D - 1) / 2 = {D * (D - 1) // 2} pair values of D = {D} laws, got {len(vals)}"
        )
    R = checks.array("R", R, ndim=1, allow_empty=False)
    idx = checks.index_array("idx", idx, D, shape=R.shape, kind="law")
    return _pair_metric_from_values(vals, D, idx, R, checks.real("gamma", gamma, minimum=0.0))


@njit(cache=True, nogil=True)
def mirror_upper(a):
    """``a[u, s] = a[s, u]`` for ``s < u``: the symmetric matrix of an upper triangle, in place."""
    S = a.shape[0]
    for s in range(S):
        for u in range(s + 1, S):
            a[u, s] = a[s, u]


def compact_actions(ix, r, row_groups):
    """Per-state distinct options ``(ix[x], r[x])`` over the choices of each state: ``cnt`` (S,),
    ``oidx`` (S, K), ``orew`` (S, K) with ``K`` the largest number of choices of a state."""
    ix = np.asarray(ix, dtype=np.int64)
    r = np.asarray(r, dtype=np.float64)
    rg = np.asarray(row_groups, dtype=np.int64)
    S = rg.size - 1
    K = int(np.diff(rg).max(initial=1))
    cnt = np.zeros(S, np.int64)
    oidx = np.zeros((S, K), np.int64)
    orew = np.zeros((S, K))
    for s in range(S):
        seen = {}
        for x in range(rg[s], rg[s + 1]):
            key = (int(ix[x]), float(r[x]))
            if key not in seen:
                seen[key] = len(seen)
                oidx[s, len(seen) - 1] = key[0]
                orew[s, len(seen) - 1] = key[1]
        cnt[s] = len(seen)
    return cnt, oidx, orew


@njit(cache=True)
def _pair_metric_from_table(T, ix, r, gamma):
    n = r.size
    d = np.zeros((n, n))
    for x in range(n):
        for y in range(x + 1, n):
            v = abs(r[x] - r[y]) + gamma * T[ix[x], ix[y]]
            d[x, y] = v
            d[y, x] = v
    return d


# ----------------------------------------------------------------------------------------------
# layout helpers
# ----------------------------------------------------------------------------------------------


def label_set_ids(row_groups, choice_action) -> np.ndarray:
    """An id per state, equal for two states iff they enable the same set of action labels
    (int64 ``(S,)``, ids in order of first occurrence)."""
    rg = np.asarray(row_groups, dtype=np.int64)
    ca = np.asarray(choice_action, dtype=np.int64)
    ids: dict[bytes, int] = {}
    out = np.empty(rg.size - 1, dtype=np.int64)
    for s in range(rg.size - 1):
        out[s] = ids.setdefault(ca[rg[s] : rg[s + 1]].tobytes(), len(ids))
    return out


def mismatch_distance(R, gamma: float) -> float:
    """``M``, the distance of two states that the ground cost cannot compare (``same_action``:
    different label sets; ``matching``: different numbers of choices): the metric's upper bound
    ``span(R) / (1 - gamma)``, ``span = max R - min R``, or ``1 / (1 - gamma)`` when the rewards are
    constant (so that such states are never at distance 0; docs/method.md#ground-costs)."""
    R = checks.array("R", R, allow_empty=False)
    g = checks.real("gamma", gamma, minimum=0.0, maximum=1.0, exclusive_maximum=True)
    span = float(R.max() - R.min())
    return (span if span > 0.0 else 1.0) / (1.0 - g)


def has_mismatch(row_groups, choice_action, ground_cost: str) -> bool:
    """Whether some pair of states is mismatched under ``ground_cost`` (never for ``hausdorff``, nor
    in the full layout)."""
    code = ground_cost_code(ground_cost)
    if code == 2:
        return False
    if code == 1:
        return bool(np.unique(np.diff(np.asarray(row_groups))).size > 1)
    return bool(np.unique(label_set_ids(row_groups, choice_action)).size > 1)


# ----------------------------------------------------------------------------------------------
# public functions
# ----------------------------------------------------------------------------------------------


def _check_layout(row_groups, choice_action, n):
    from rdabs.conventions import MDPValidationError, validate_layout

    if choice_action is None:  # labels not needed (hausdorff): the position of a choice in its state
        rg = np.asarray(row_groups)
        if rg.ndim != 1 or rg.size < 2 or not np.issubdtype(rg.dtype, np.integer) or int(rg[-1]) != n:
            raise ValueError(f"row_groups must be (S+1,) integers from 0 to n = {n}, got shape {rg.shape}")
        if int(rg[0]) != 0 or (np.diff(rg) < 1).any():
            raise ValueError("row_groups must start at 0 and give every state at least one choice")
        rg = rg.astype(np.int64)
        ca = np.arange(n, dtype=np.int64) - np.repeat(rg[:-1], np.diff(rg))
    else:
        ca = np.asarray(choice_action)
    A = int(ca.max()) + 1 if ca.size and np.issubdtype(ca.dtype, np.integer) else 1
    try:
        return validate_layout(row_groups, ca, A, n_choices=n, where="layout")
    except MDPValidationError as e:
        raise ValueError(str(e)) from None


def _check_pair_metric(d, row_groups, choice_action=None):
    d = checks.array("d", d, ndim=2)
    if d.shape[0] != d.shape[1]:
        raise ValueError(f"d must be a square (n, n) pair metric, got shape {d.shape}")
    rg, ca = _check_layout(row_groups, choice_action, d.shape[0])
    return d, rg, ca


def _check_table(T, idx, R, gamma):
    """``T`` (D, D) finite, ``idx`` (n,) indices into T, ``R`` (n,) finite, ``gamma`` finite >= 0."""
    T = checks.array("T", T, ndim=2)
    if T.shape[0] != T.shape[1]:
        raise ValueError(f"T must be a square (D, D) table, got shape {T.shape}")
    R = checks.array("R", R, ndim=1, allow_empty=False)
    idx = checks.index_array("idx", idx, T.shape[0], shape=R.shape, kind="row of T")
    gamma = checks.real("gamma", gamma, minimum=0.0)
    return T, idx, R, gamma


def _mismatch_value(mismatch, rg, ca, ground_cost, where):
    if mismatch is None:
        if has_mismatch(rg, ca, ground_cost):
            raise ValueError(
                f"{where}: some states cannot be compared under {ground_cost!r} (different label sets or numbers of "
                "choices); give mismatch, the metric's upper bound (rdabs.metric.mismatch_distance(R, gamma))"
            )
        return 0.0
    return checks.real("mismatch", mismatch, minimum=0.0)


def hausdorff_state_distance(d, row_groups) -> np.ndarray:
    """Hausdorff / lax-matching state distance ``D_H`` (paper Definition 4).

    ``D_H(s,u) = max{ max_a min_b d(x_a, y_b), max_b min_a d(x_a, y_b) }`` over the choices ``x_a``
    of ``s`` and ``y_b`` of ``u``, for any pair metric ``d`` of shape ``(n, n)`` on the choices of
    the layout ``row_groups``. Returns ``(S, S)`` with zero diagonal (computed on ``s < u`` and
    mirrored, so ``d`` is assumed symmetric).
    """
    d, rg, _ = _check_pair_metric(d, row_groups)
    return _update_from_d(d, rg, np.zeros(rg.size - 1, np.int64), 2, 0.0)


def state_update(d, row_groups, choice_action, ground_cost: str, *, mismatch=None) -> np.ndarray:
    """State metric from a pair metric ``d`` (docs/method.md#ground-costs, variants (a)-(c)).

    ``ground_cost``: ``"same_action"`` (``max_a d(x_a, y_a)`` over the common labels), ``"matching"``
    (bottleneck bijection ``min_phi max_a d(x_a, y_phi(a))``, exact) or ``"hausdorff"`` (``D_H``).
    ``d`` is ``(n, n)`` on the choices of the layout ``(row_groups, choice_action)``; ``mismatch``
    is the value of pairs of states the ground cost cannot compare (needed only if there are any;
    :func:`mismatch_distance`). Returns ``(S, S)`` with zero diagonal.
    """
    code = ground_cost_code(ground_cost)
    d, rg, ca = _check_pair_metric(d, row_groups, choice_action)
    m = _mismatch_value(mismatch, rg, ca, ground_cost, "state_update")
    return _update_from_d(d, rg, label_set_ids(rg, ca), code, m)


def state_update_table(T, idx, R, row_groups, choice_action, gamma: float, ground_cost: str, *, mismatch=None):
    """:func:`state_update` for ``d(x, y) = |R[x] - R[y]| + gamma * T[idx[x], idx[y]]``.

    ``T`` is a ``(D, D)`` table (Wasserstein distances between the ``D`` distinct next-state
    distributions, or the state metric itself for deterministic MDPs with ``idx`` = successor),
    ``idx`` is ``(n,)`` int64, ``R`` is ``(n,)``; ``T`` and ``R`` finite (``T`` is used as given: a
    Wasserstein table is non-negative up to rounding), ``gamma`` finite and >= 0 (a scale factor
    here, e.g. ``gamma * C``). Returns ``(S, S)``.
    """
    code = ground_cost_code(ground_cost)
    T, idx, R, gamma = _check_table(T, idx, R, gamma)
    rg, ca = _check_layout(row_groups, choice_action, R.size)
    m = _mismatch_value(mismatch, rg, ca, ground_cost, "state_update_table")
    return update_from_table(T, idx, R, rg, label_set_ids(rg, ca), gamma, code, m)


def pair_metric_from_table(T, idx, R, gamma: float) -> np.ndarray:
    """``d[x, y] = |R[x] - R[y]| + gamma * T[idx[x], idx[y]]`` for all choices, zero diagonal; ``(n, n)``.

    Arguments as in :func:`state_update_table` (checked the same way)."""
    return _pair_metric_from_table(*_check_table(T, idx, R, gamma))


def bottleneck_assignment(B) -> float:
    """Exact ``min_phi max_a B[a, phi(a)]`` over permutations for a square block ``B`` of finite
    numbers (``ValueError`` naming ``B`` for a NaN or infinite entry or another shape)."""
    B = checks.array("bottleneck_assignment: B", B, ndim=2)
    if B.ndim != 2 or B.shape[0] != B.shape[1] or B.shape[0] < 1:
        raise ValueError(f"B must be a non-empty square matrix, got shape {B.shape}")
    A = B.shape[0]
    return float(
        _block_matching(
            B,
            A,
            np.empty(A * A),
            np.empty(A, np.int64),
            np.empty(A, np.int64),
            np.empty(A, np.int64),
            np.empty(A + 1, np.int64),
        )
    )
