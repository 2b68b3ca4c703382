"""Theorem 1 certificate (paper Sec. 4.2, Def. 4, Theorem 1 and its proof in App. A) and a second,
pair-level certificate of the same proof (docs/method.md#certificate, docs/method.md#pair-certificate).

Theorem 1: if ``Gamma Vbar`` lies in the value class ``V`` of the distortion ``d``, then

    ||Gamma Vbar - V*||_inf <= ( ||Tdag Vbar - Vbar||_inf + Delta_H(kappa_S; d) ) / (1 - gamma),

with ``Tdag = L T Gamma`` (Def. 3), ``Delta_H(kappa_S; d) = sup_s E_{U ~ kappa_S(.|s)} D_H(s, U)``
(Def. 4) and the Hausdorff state distance
``D_H(s,u) = max{ max_a min_b d((s,a),(u,b)), max_b min_a d((s,a),(u,b)) }`` over the choices of
``s`` and ``u``.

Instance used here (flat joint code, docs/method.md#choice-switching-error [reconstruction], see
:func:`rdabs.plan.soft_mdp.flat_state_projection`): abstract states are the distinct
representative states ``U = {state of g(z)}``; ``nu_S(u|s) = (1/k_s) sum_{x in s} sum_{z: u(z)=u} nu(z|x)``
(``mu(x|s) = 1/k_s`` over the ``k_s`` choices of ``s``);
``eta_S(s|u) = 1{s=u}``; hence ``(L V)(u) = V(u)``, ``(Gamma Vbar)(s) = sum_u nu_S(u|s) Vbar(u)``,
``kappa_S = nu_S`` and ``(Tdag Vbar)(u) = (T Gamma Vbar)(u)``.

**Choice of Vbar** (the bound holds for any Vbar; this is the one certified): for a grounded
pair function ``Q_gr = nu Qbar``, ``Vbar(u) = max_a Q_gr(u, a)``, the grounded greedy value at
the representative state ``u``. For the base trace (identity abstraction) ``Vbar = max_a Q_k``,
``Gamma`` is the identity and the abstraction term is 0 (there the bound is Lemma 4 and needs no
hypothesis; ``hypothesis_holds`` is still reported).

**The hypothesis, tested directly.** "``Gamma Vbar`` in ``V``" means that ``d`` is Bellman-compatible
for ``W = Gamma Vbar`` (paper eq. (10)): ``|(B W)(x) - (B W)(y)| <= d(x, y)`` for all pairs ``x, y``,
with ``(B W)(x) = r(x) + gamma sum_s' P(s'|x) W(s')`` an ``(n,)`` vector. This is what the proof of
Prop. 1 (App. A) uses. ``bellman_excess = max_{x,y} |B W(x) - B W(y)| - d(x, y)`` is the exact
maximum over all ``n^2`` pairs at every checkpoint: the number of one pass over the stored ``d``,
found from the rows that can still reach it (:class:`BellmanExcessTracker`,
docs/method.md#certificate-pruning), and
``hypothesis_holds`` iff ``bellman_excess <= tol * max(1, ||B W||_inf)``. The Lipschitz test of the
earlier implementation (``|W(s) - W(s')| <= rho(s, s')``, ``lipschitz_excess``, ``lipschitz_holds``)
is kept as a second column: it implies the hypothesis only when ``d = |dr| + gamma W_{1,rho}``
holds exactly (App. C, eq. (33)), which a truncated or approximate metric (and the published Four
Rooms W formula) does not satisfy.

**Informativeness.** ``||Gamma Vbar - V*|| <= ||Gamma Vbar|| + ||V*||`` holds for any ``Vbar``, so the
bound says something only where it is below that trivial cap: ``trivial_cap`` and
``bound_informative = bound < trivial_cap``.

**Pair-level certificate** (docs/method.md#pair-certificate). The planner's own iterate is a pair
function ``Q_gr = nu_U qc`` with the update ``Q_next = nu_U (F Q_gr)[reps]`` (``reps`` the distinct
representatives, ``nu_U`` the merged encoder). The proof of Theorem 1 run on pairs with the pair
round-trip kernel ``kappa(y|x) = sum_{u: reps[u] = y} nu_U(u|x)`` (paper eq. (8)) instead of its
state projection gives, with ``V_gr = max_a Q_gr`` and if ``|B V_gr(x) - B V_gr(y)| <= d(x, y)`` on
the support of ``kappa``,

    ||Q_gr - Q*||_inf <= ( ||Q_next - Q_gr||_inf + Delta_pair ) / (1 - gamma),
    Delta_pair = max_x sum_u nu_U(u|x) d(x, reps[u]),

a bound on ``q_error`` (and so on ``value_error``). Columns ``pair_learning_term``,
``pair_abstraction_term``, ``pair_bound``, ``pair_bellman_excess``, ``pair_hypothesis_holds``,
``pair_bound_holds``, ``pair_trivial_cap = ||Q_gr|| + ||Q*||`` and ``pair_bound_informative``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from rdabs import checks
from rdabs import conventions as cv
from rdabs.lifted import LiftedMatrix
from rdabs.plan.operators import check_mdp_arrays
from rdabs.plan.soft_mdp import flat_state_projection

__all__ = [
    "CertificateInputs",
    "as_certificate_inputs",
    "hausdorff_abstraction_error",
    "pair_abstraction_error",
    "lipschitz_excess",
    "bellman_excess",
    "BellmanExcessTracker",
    "same_law_groups",
    "class_excess",
    "certificate",
    "CERTIFICATE_COLUMNS",
    "FLAG_COLUMNS",
]

CERTIFICATE_COLUMNS = (
    "learning_term",
    "abstraction_term",
    "bound",
    "true_error",
    "hypothesis_holds",
    "bellman_excess",
    "lipschitz_excess",
    "lipschitz_holds",
    "bound_holds",
    "trivial_cap",
    "bound_informative",
    "pair_learning_term",
    "pair_abstraction_term",
    "pair_bound",
    "pair_bellman_excess",
    "pair_hypothesis_holds",
    "pair_bound_holds",
    "pair_trivial_cap",
    "pair_bound_informative",
)
"""Columns of one checkpoint's certificate (module docstring); flags are 1.0 / 0.0."""

FLAG_COLUMNS = tuple(c for c in CERTIFICATE_COLUMNS if c.endswith(("_holds", "_informative")))

SPARSE_DENSITY = 0.2  # matrices with a smaller fraction of non-zeros are multiplied in CSR form


def as_operator(M):
    """``M`` (dense, or a scipy sparse matrix) as a dense C-contiguous array, or CSR if its density
    is below :data:`SPARSE_DENSITY`.

    Returns ``(op, nnz)``; ``op @ v`` is the product. The same rule is used everywhere so that two
    computations of the same product round identically (a sparse input gives the CSR matrix of its
    nonzeros in column order, exactly the one a dense input with the same entries gives).
    """
    if sp.issparse(M):
        C = sp.csr_matrix(M, dtype=np.float64)
        C.eliminate_zeros()
        C.sort_indices()
        nnz = int(C.nnz)
        size = C.shape[0] * C.shape[1]
        if size and nnz < SPARSE_DENSITY * size:
            return C, nnz
        return np.ascontiguousarray(C.toarray()), nnz
    M = np.ascontiguousarray(M, dtype=np.float64)
    nnz = int(np.count_nonzero(M))
    if M.size and nnz < SPARSE_DENSITY * M.size:
        return sp.csr_matrix(M), nnz
    return M, nnz


@dataclass(frozen=True)
class CertificateInputs:
    """Inputs of the Theorem 1 certificate built by the caller.

    * ``D_H`` ``(S, S)``: Hausdorff state distance of the pair metric ``d`` (Def. 4), e.g. from
      ``rdabs.metric.hausdorff_state_distance``.
    * ``rho`` ``(S, S)``: the ground metric inside ``d``'s Wasserstein term (for the Lipschitz proxy
      ``lipschitz_holds``).
    * ``d`` ``(n, n)``: the pair distortion itself; the hypothesis (Bellman compatibility,
      eq. (10)) and the pair-level abstraction term are evaluated on it.
    * ``tol``: relative tolerance of the hypothesis tests and of ``bound_holds`` (module docstring).

    Each matrix is an array or a :class:`rdabs.lifted.LiftedMatrix` (a metric stored on a
    bisimulation quotient, never formed at ``(n, n)``); every number of the certificate is then the
    one the formed lift gives, bit for bit (docs/method.md#class-level-readers).
    """

    D_H: np.ndarray
    rho: np.ndarray
    d: np.ndarray
    tol: float = 1e-9

    @property
    def d_symmetric(self) -> bool:
        """Whether ``d`` is exactly symmetric (checked once, by blocks of rows; then one triangle of it is read)."""
        cached = self.__dict__.get("_d_symmetric")
        if cached is None:
            cached = self.d.is_symmetric() if isinstance(self.d, LiftedMatrix) else is_symmetric(self.d)
            object.__setattr__(self, "_d_symmetric", cached)
        return cached


def is_symmetric(d) -> bool:
    """``d == d.T`` entry by entry for a square ``d`` ``(n, n)``, compared by blocks of
    :data:`_BLOCK_ROWS` rows against the same columns (no ``n x n`` temporary)."""
    n = d.shape[0]
    for i0 in range(0, n, _BLOCK_ROWS):
        if not np.array_equal(d[i0 : i0 + _BLOCK_ROWS], d[:, i0 : i0 + _BLOCK_ROWS].T):
            return False
    return True


def as_certificate_inputs(obj, n_states: int, n_pairs: int | None = None) -> CertificateInputs | None:
    """Validate ``obj`` (a :class:`CertificateInputs`, a mapping with ``D_H``, ``rho`` and ``d``, or
    None); ``n_pairs`` (the number of choices; default: any ``n >= n_states``) is the expected side
    of ``d``."""
    if obj is None:
        return None
    if isinstance(obj, CertificateInputs):
        D_H, rho, d, tol = obj.D_H, obj.rho, obj.d, obj.tol
    else:
        try:
            D_H, rho, d = obj["D_H"], obj["rho"], obj["d"]
        except (KeyError, TypeError):
            raise ValueError(
                "certificate_inputs must be a CertificateInputs or a mapping with keys 'D_H', 'rho' and "
                f"'d', got {type(obj).__name__}"
            ) from None
        tol = obj.get("tol", 1e-9) if hasattr(obj, "get") else 1e-9
    S = int(n_states)
    d_arr = d if isinstance(d, LiftedMatrix) else np.asarray(d, dtype=np.float64)
    n = int(n_pairs) if n_pairs is not None else (d_arr.shape[0] if d_arr.ndim == 2 else -1)
    if n_pairs is None and n < S:
        raise ValueError(f"certificate_inputs.d must have shape (n, n) with n >= S = {S} choices, got {d_arr.shape}")
    out = [
        _checked_matrix(f"certificate_inputs.{name}", M, shape)
        for name, M, shape in (("D_H", D_H, (S, S)), ("rho", rho, (S, S)), ("d", d_arr, (n, n)))
    ]
    tol = checks.real("certificate_inputs.tol", tol, minimum=0.0)
    return CertificateInputs(D_H=out[0], rho=out[1], d=out[2], tol=tol)


def _checked_matrix(name, M, shape):
    """``M`` as a C-contiguous float64 array (or a :class:`LiftedMatrix` as it is) of ``shape``,
    finite and non-negative (a lifted matrix: its quotient matrix is)."""
    lifted = isinstance(M, LiftedMatrix)
    if not lifted:
        M = np.ascontiguousarray(M, dtype=np.float64)
    if M.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {M.shape}")
    A = M.quotient if lifted else M
    where = " (on the quotient)" if lifted else ""
    if not np.isfinite(A).all():
        raise ValueError(f"{name} contains non-finite entries{where}")
    if (A < 0).any():
        idx = tuple(int(i) for i in np.argwhere(A < 0)[0])
        raise ValueError(f"{name}{list(idx)}{where} is negative: {A[idx]!r}")
    return M


def _columns(M, cols):
    """``M[:, cols]`` of an array or a :class:`LiftedMatrix`."""
    return M.columns(cols) if isinstance(M, LiftedMatrix) else M[:, cols]


def _row_block(M, i0, i1, cols):
    """``M[i0:i1][:, cols]`` of an array or a :class:`LiftedMatrix`."""
    return M.rows(i0, i1, cols) if isinstance(M, LiftedMatrix) else M[i0:i1][:, cols]


def _entries(M, rows, cols):
    """``M[rows, cols]`` (elementwise) of an array or a :class:`LiftedMatrix`."""
    return M.pairs(rows, cols) if isinstance(M, LiftedMatrix) else M[rows, cols]


def hausdorff_abstraction_error(kappa_S, rep_states, D_H) -> float:
    """Abstraction error bound (Def. 4): ``Delta_H = max_s sum_j kappa_S(rep_states[j]|s) D_H(s, rep_states[j])``.

    ``kappa_S`` ``(S, m)`` (rows sum to 1 within :data:`rdabs.checks.ROW_SUM_ATOL`), ``rep_states``
    ``(m,)`` state indices, ``D_H`` ``(S, S)`` finite and non-negative (an array or a
    :class:`rdabs.lifted.LiftedMatrix`).
    """
    if isinstance(D_H, LiftedMatrix):
        D_H = _checked_matrix("D_H", D_H, D_H.shape)
    else:
        D_H = checks.array("D_H", D_H, ndim=2, nonnegative=True, allow_empty=False)
    S = D_H.shape[0]
    if D_H.shape != (S, S) or S == 0:
        raise ValueError(f"D_H must be square (S, S) with S >= 1, got {D_H.shape}")
    rep_states = checks.index_array("rep_states", rep_states, S, shape=(None,), kind="state index")
    kappa_S = checks.stochastic_rows("kappa_S", kappa_S, shape=(S, rep_states.size))
    return _hausdorff_abstraction_error(kappa_S, rep_states, D_H)


def _hausdorff_abstraction_error(kappa_S, rep_states, D_H) -> float:
    if sp.issparse(kappa_S):  # the identity of the base trace: the same sum over its stored entries
        return _pair_abstraction_error(kappa_S, rep_states, D_H)
    return float(np.max(np.sum(kappa_S * _columns(D_H, rep_states), axis=1)))


def pair_abstraction_error(nu_U, reps, d) -> float:
    """Pair-level abstraction term ``Delta_pair = max_x sum_u nu_U(u|x) d(x, reps[u])``
    (docs/method.md#pair-certificate): the worst-case expected round-trip distortion of the pair
    kernel (paper eq. (8), (9)). ``nu_U`` ``(n, U)`` dense or CSR (rows sum to 1), ``reps`` ``(U,)``
    choice indices, ``d`` ``(n, n)`` finite and non-negative (an array or a
    :class:`rdabs.lifted.LiftedMatrix`)."""
    if isinstance(d, LiftedMatrix):
        d = _checked_matrix("d", d, d.shape)
    else:
        d = checks.array("d", d, ndim=2, nonnegative=True, allow_empty=False)
    if d.shape[0] != d.shape[1]:
        raise ValueError(f"d must be square (n, n), got {d.shape}")
    reps = checks.index_array("reps", reps, d.shape[0], shape=(None,), kind="choice index")
    if sp.issparse(nu_U):
        M = sp.csr_matrix(nu_U)
        if M.shape != (d.shape[0], reps.size):
            raise ValueError(f"nu_U must have shape (n, U) = {(d.shape[0], reps.size)}, got {M.shape}")
        if not np.isfinite(M.data).all() or (M.data < 0).any():
            raise ValueError("nu_U must have finite, non-negative entries")
        dev = np.abs(np.asarray(M.sum(axis=1)).ravel() - 1.0)
        if dev.size and float(dev.max()) > checks.ROW_SUM_ATOL:
            raise ValueError(f"nu_U row {int(np.argmax(dev))} does not sum to 1 (tolerance {checks.ROW_SUM_ATOL:g})")
    else:
        M = checks.stochastic_rows("nu_U", nu_U, shape=(d.shape[0], reps.size))
    return _pair_abstraction_error(M, reps, d)


def _pair_abstraction_error(nu_U, reps, d) -> float:
    if sp.issparse(nu_U):
        M = sp.csr_matrix(nu_U)
        rows = np.repeat(np.arange(M.shape[0]), np.diff(M.indptr))
        per_row = np.bincount(rows, weights=M.data * _entries(d, rows, reps[M.indices]), minlength=M.shape[0])
    else:  # by blocks of rows: each row's sum is the same sum of the same products
        nu_U = np.asarray(nu_U, dtype=np.float64)
        per_row = np.empty(nu_U.shape[0])
        for i0 in range(0, nu_U.shape[0], _BLOCK_ROWS):
            i1 = i0 + _BLOCK_ROWS
            per_row[i0:i1] = np.sum(nu_U[i0:i1] * _row_block(d, i0, i1, reps), axis=1)
    return float(np.max(per_row)) if per_row.size else 0.0


def lipschitz_excess(W, rho) -> float:
    """``max_{s,s'} ( |W(s) - W(s')| - rho(s, s') )``; ``W`` is 1-Lipschitz w.r.t. ``rho`` iff this is <= 0.

    ``W`` ``(S,)`` finite (S >= 1), ``rho`` ``(S, S)`` finite and non-negative (an array or a
    :class:`rdabs.lifted.LiftedMatrix`: then by class pairs, the same number)."""
    W = checks.array("W", W, ndim=1, allow_empty=False)
    if isinstance(rho, LiftedMatrix):
        rho = _checked_matrix("rho", rho, (W.size, W.size))
    else:
        rho = checks.array("rho", rho, shape=(W.size, W.size), nonnegative=True)
    return _lipschitz_excess(W, rho)


def _lipschitz_excess(W, rho) -> float:
    if isinstance(rho, LiftedMatrix):
        return class_excess(W, rho, rho.is_symmetric())
    return float(np.max(np.abs(W[:, None] - W[None, :]) - rho))


#: Up to this many pairs the all-pairs test runs as blocked numpy (no compiled code to load in a job
#: that certifies small MDPs); above it, one compiled pass (numba, loaded on first use).
NUMPY_MAX_PAIRS = 1024
_BLOCK_ROWS = 256
SUPPORT_COPY_MAX_BYTES = 2**27
"""A compiled rung keeps the distortions of its dense pair support, ``d[:, reps]`` ``(n, U)``, when they
take at most this many bytes (128 MiB: every default domain), so each checkpoint's test reads them
once; above, the test gathers them from ``d`` by blocks of rows at every checkpoint (the same values,
so the same numbers, without an ``(n, U)`` copy per rung)."""


def _all_pairs_excess_loop(b, d, symmetric):  # pragma: no cover - compiled by _compiled_all_pairs
    n = b.shape[0]
    best = -d[0, 0]
    for i in range(n):
        bi = b[i]
        row = d[i]
        for j in range(i if symmetric else 0, n):
            best = max(best, abs(bi - b[j]) - row[j])
    return best


_COMPILED = {}


def _compiled_all_pairs():
    """:func:`_all_pairs_excess_loop` compiled with numba (cached on disk), on first use."""
    if "all_pairs" not in _COMPILED:
        from numba import njit

        _COMPILED["all_pairs"] = njit(cache=True)(_all_pairs_excess_loop)
    return _COMPILED["all_pairs"]


def _blocked_excess(b, d):
    """The same maximum by blocks of rows in numpy (the same float operations entry by entry)."""
    best = -np.inf
    for i0 in range(0, b.size, _BLOCK_ROWS):
        blk = np.abs(b[i0 : i0 + _BLOCK_ROWS, None] - b[None, :])
        blk -= d[i0 : i0 + _BLOCK_ROWS]
        best = max(best, float(blk.max()))
    return best


def _class_excess_loop(bmax, bmin, M, symmetric):  # pragma: no cover - compiled by _compiled_class_pairs
    m = bmax.shape[0]
    best = -M[0, 0]
    for i in range(m):
        row = M[i]
        for j in range(i if symmetric else 0, m):
            best = max(best, max(bmax[i] - bmin[j], bmax[j] - bmin[i]) - row[j])
    return best


def _compiled_class_pairs():
    """:func:`_class_excess_loop` compiled with numba (cached on disk), on first use."""
    if "class_pairs" not in _COMPILED:
        from numba import njit

        _COMPILED["class_pairs"] = njit(cache=True)(_class_excess_loop)
    return _COMPILED["class_pairs"]


def class_excess(b, M: LiftedMatrix, symmetric=None) -> float:
    """``max_{x,y} ( |b(x) - b(y)| - M(x, y) )`` over all ``n^2`` pairs of a lifted matrix
    ``M[x, y] = M_q[c(x), c(y)]``, by the ``m^2`` class pairs (docs/method.md#class-level-readers):

        max_{I,J} ( max(bmax_I - bmin_J, bmax_J - bmin_I) - M_q(I, J) ),

    with ``bmax_I``, ``bmin_I`` the largest and smallest ``b`` on class ``I``. Floating-point
    subtraction is monotone in each argument, so this is the all-pairs maximum bit for bit. Blocks of
    rows in numpy up to :data:`NUMPY_MAX_PAIRS` classes, one compiled pass above (the upper triangle
    when ``M_q`` is symmetric; ``symmetric=None`` checks it)."""
    bmax, bmin = M.class_extrema(b)
    Mq = M.quotient
    m = Mq.shape[0]
    if m <= NUMPY_MAX_PAIRS:
        best = -np.inf
        for i0 in range(0, m, _BLOCK_ROWS):
            i1 = min(m, i0 + _BLOCK_ROWS)
            blk = np.maximum(bmax[i0:i1, None] - bmin[None, :], bmax[None, :] - bmin[i0:i1, None])
            blk -= Mq[i0:i1]
            best = max(best, float(blk.max()))
        return best
    if symmetric is None:
        symmetric = M.is_symmetric()
    return float(_compiled_class_pairs()(bmax, bmin, Mq, bool(symmetric)))


def bellman_excess(b, d, *, symmetric=None) -> float:
    """``max_{x,y} ( |b(x) - b(y)| - d(x, y) )`` over **all** ``n^2`` pairs, for ``b = B W`` ``(n,)`` and
    ``d`` ``(n, n)``: ``d`` is Bellman-compatible for ``W`` (paper eq. (10)) iff this is <= 0.

    No ``n x n`` temporary: blocks of rows in numpy up to :data:`NUMPY_MAX_PAIRS` pairs, one compiled
    pass above; for an exactly symmetric ``d`` (``symmetric=None`` checks it) the compiled pass reads
    only the upper triangle with the diagonal, which gives the same maximum because ``|b(x) - b(y)|``
    is symmetric. Every entry is the same IEEE expression on either path, so the result does not
    depend on the path. ``b`` finite (n >= 1), ``d`` finite and non-negative; a
    :class:`rdabs.lifted.LiftedMatrix` ``d`` is read by class pairs (:func:`class_excess`,
    the same number)."""
    b = checks.array("bellman_excess: b", b, ndim=1, allow_empty=False)
    if isinstance(d, LiftedMatrix):
        return _bellman_excess(
            np.ascontiguousarray(b), _checked_matrix("bellman_excess: d", d, (b.size, b.size)), symmetric
        )
    d = checks.array("bellman_excess: d", d, shape=(b.size, b.size), nonnegative=True)
    return _bellman_excess(np.ascontiguousarray(b), np.ascontiguousarray(d), symmetric)


def _bellman_excess(b, d, symmetric=None) -> float:
    if isinstance(d, LiftedMatrix):
        return class_excess(b, d, symmetric)
    if b.size <= NUMPY_MAX_PAIRS:
        return _blocked_excess(b, d)
    if symmetric is None:
        symmetric = is_symmetric(d)
    return float(_compiled_all_pairs()(b, d, bool(symmetric)))


#: Relative margin of the pruned all-pairs test (:class:`BellmanExcessTracker`): a row is skipped only
#: if its bound is below the current lower bound by more than this times the scale of ``b`` and ``d``
#: (ten million times the rounding error it covers; docs/method.md#certificate-pruning).
PRUNE_RTOL = 1e-9

#: At most this many same-law pairs per choice are kept for evaluation at every call
#: (:class:`BellmanExcessTracker`); above it the groups are dropped, which only makes fewer rows skippable.
SAME_LAW_PAIRS_PER_ROW = 64


def same_law_groups(P) -> np.ndarray:
    """``(n,)`` int64 labels of the rows of ``P`` ``(n, S)`` (dense or CSR, as :func:`as_operator` gives
    it): two choices share a label iff their next-state laws are identical, entry for entry."""
    if sp.issparse(P):
        C = sp.csr_matrix(P)
        keys: dict = {}
        lab = np.empty(C.shape[0], dtype=np.int64)
        ind, val, ptr = C.indices, C.data, C.indptr
        for x in range(C.shape[0]):
            lo, hi = ptr[x], ptr[x + 1]
            lab[x] = keys.setdefault((ind[lo:hi].tobytes(), val[lo:hi].tobytes()), len(keys))
        return lab
    A = np.ascontiguousarray(P, dtype=np.float64)
    return np.unique(A, axis=0, return_inverse=True)[1].reshape(-1).astype(np.int64)


def _excess_rows_loop(b, d, symmetric, groups, rows, out):  # pragma: no cover - compiled by _compiled_rows
    n = b.shape[0]
    for k in range(rows.shape[0]):
        i = rows[k]
        bi = b[i]
        gi = groups[i]
        row = d[i]
        best = -np.inf
        for j in range(i + 1 if symmetric else 0, n):
            if groups[j] != gi:
                best = max(best, abs(bi - b[j]) - row[j])
        out[k] = best


def _compiled_rows():
    """:func:`_excess_rows_loop` compiled with numba (cached on disk), on first use."""
    if "rows" not in _COMPILED:
        from numba import njit

        _COMPILED["rows"] = njit(cache=True)(_excess_rows_loop)
    return _COMPILED["rows"]


class BellmanExcessTracker:
    """:func:`bellman_excess` of a sequence of vectors ``b_1, b_2, ...`` ``(n,)`` against one ``d``
    ``(n, n)``: each call returns the all-pairs maximum ``max_{x,y} |b(x) - b(y)| - d(x, y)`` bit for
    bit, from the pairs that can still reach it (docs/method.md#certificate-pruning).

    The pairs of choices with the same next-state law (``groups``, :func:`same_law_groups`) and the
    diagonal are evaluated at every call: ``b(x) - b(y)`` is then a reward difference, so these
    pairs sit at their own constant excess (often 0, tight) and no bound prunes them. For every other
    pair the row ``x`` keeps ``e_x``, its largest excess at the call where it was last evaluated, with
    that call's ``b(x)`` and the cumulative drift ``D = sum_t ||b_t - b_{t-1}||_inf`` then; at a later
    call every such pair of row ``x`` has excess at most

        e_x + |b(x) - b_ref(x)| + (D - D_ref(x)) + margin,

    so a row whose bound is below the maximum already found (diagonal and same-law pairs) is skipped,
    and every other row is evaluated again. ``margin = PRUNE_RTOL (4 max ||b||_inf + 2 max d + D) +
    D calls 2^-52`` covers the rounding of both evaluations, of the drifts and of the bound itself.
    ``rows_evaluated`` counts the rows read, ``calls`` the calls.
    """

    def __init__(self, d, symmetric: bool, groups):
        self.d = d
        n = d.shape[0]
        self.n = n
        self.compiled = n > NUMPY_MAX_PAIRS  # else blocks of whole rows in numpy (no compiled code to load)
        self.symmetric = bool(symmetric) and self.compiled  # the upper triangle only on the compiled path
        self.groups = np.ascontiguousarray(groups, dtype=np.int64)
        if self.groups.shape != (n,):
            raise ValueError(f"groups must have shape (n,) = ({n},), got {self.groups.shape}")
        self.pi, self.pj = self._same_law_pairs()
        self.d_pairs = np.ascontiguousarray(d[self.pi, self.pj])
        self.diagonal = float(np.max(-np.diagonal(d))) if n else -np.inf
        self.d_max = max([0.0] + [float(d[i0 : i0 + _BLOCK_ROWS].max()) for i0 in range(0, n, _BLOCK_ROWS)])
        self.row_max = np.full(n, np.inf)  # e_x; +inf: never evaluated
        self.b_ref = np.zeros(n)
        self.drift_ref = np.zeros(n)
        self.drift = 0.0
        self.b_norm = 0.0
        self.previous = None
        self.calls = self.rows_evaluated = 0

    def _same_law_pairs(self):
        """The ordered pairs ``(x, y)``, ``x != y``, of one group (``x < y`` on the symmetric path); none
        (every choice its own group) if they would be more than :data:`SAME_LAW_PAIRS_PER_ROW` per row."""
        sizes = np.bincount(self.groups)
        if float(np.sum(sizes * (sizes - 1.0))) > SAME_LAW_PAIRS_PER_ROW * self.n:
            self.groups = np.arange(self.n, dtype=np.int64)
        order = np.argsort(self.groups, kind="stable")
        g = self.groups[order]
        cut = np.flatnonzero(np.diff(g)) + 1
        pi, pj = [], []
        for members in np.split(order, cut):
            if members.size < 2:
                continue
            a, c = np.meshgrid(members, members, indexing="ij")
            keep = a < c if self.symmetric else a != c
            pi.append(a[keep])
            pj.append(c[keep])
        if not pi:
            return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
        return np.concatenate(pi).astype(np.int64), np.concatenate(pj).astype(np.int64)

    def _rows(self, b, rows):
        """The largest excess of each row of ``rows`` over its pairs with other laws (``-inf``: none)."""
        out = np.empty(rows.size)
        if rows.size == 0:
            return out
        if self.compiled:
            _compiled_rows()(b, self.d, self.symmetric, self.groups, rows, out)
            return out
        for k0 in range(0, rows.size, _BLOCK_ROWS):
            r = rows[k0 : k0 + _BLOCK_ROWS]
            blk = np.abs(b[r, None] - b[None, :])
            blk -= self.d[r]
            blk[self.groups[r, None] == self.groups[None, :]] = -np.inf
            out[k0 : k0 + r.size] = blk.max(axis=1)
        return out

    def __call__(self, b) -> float:
        b = np.ascontiguousarray(b, dtype=np.float64)
        if self.previous is not None:
            self.drift += float(np.max(np.abs(b - self.previous)))
        self.previous = b.copy()
        self.calls += 1
        self.b_norm = max(self.b_norm, float(np.max(np.abs(b))))
        lower = self.diagonal
        if self.pi.size:
            lower = max(lower, float(np.max(np.abs(b[self.pi] - b[self.pj]) - self.d_pairs)))
        margin = PRUNE_RTOL * (4.0 * self.b_norm + 2.0 * self.d_max + self.drift) + self.drift * self.calls * 2.0**-52
        bound = self.row_max + np.abs(b - self.b_ref) + (self.drift - self.drift_ref) + margin
        rows = np.flatnonzero(bound >= lower)
        vals = self._rows(b, rows)
        self.row_max[rows] = vals
        self.b_ref[rows] = b[rows]
        self.drift_ref[rows] = self.drift
        self.rows_evaluated += int(rows.size)
        return max(lower, float(vals.max(initial=-np.inf)))


def _dense_support(reps, d):
    """``("dense", reps, d[:, reps] (n, U) or None)``: the copy only up to :data:`SUPPORT_COPY_MAX_BYTES`."""
    if d.shape[0] * reps.size * 8 <= SUPPORT_COPY_MAX_BYTES:
        return ("dense", reps, np.ascontiguousarray(_columns(d, reps)))
    return ("dense", reps, None)


def _support_of(nu_U, reps, d):
    """The support of the pair round-trip kernel ``kappa(.|x)`` of ``nu_U`` ``(n, U)`` (dense or CSR):
    the pairs ``(x, reps[u])`` with ``nu_U(u|x) > 0`` and their distortions. Returns ``("dense", reps,
    d_rep)`` when every entry of ``nu_U`` is positive (soft Blahut-Arimoto encoders: the support is every
    ``(x, reps[u])``; ``d_rep`` is ``d[:, reps]`` or, above :data:`SUPPORT_COPY_MAX_BYTES`, None and the
    distortions are read from ``d`` by blocks of rows at each test), else
    ``("sparse", rows (nnz,), targets (nnz,), d_support (nnz,))``."""
    reps = np.asarray(reps, dtype=np.int64)
    if not sp.issparse(nu_U) and np.all(np.asarray(nu_U) > 0):
        return _dense_support(reps, d)
    M = sp.csr_matrix(nu_U if sp.issparse(nu_U) else np.asarray(nu_U, dtype=np.float64))
    M.eliminate_zeros()
    if M.nnz == M.shape[0] * M.shape[1]:
        return _dense_support(reps, d)
    rows = np.repeat(np.arange(M.shape[0]), np.diff(M.indptr))
    targets = reps[M.indices]
    return ("sparse", rows, targets, np.ascontiguousarray(_entries(d, rows, targets)))


class RungCertifier:
    """Per-rung precomputation of both certificates for the flat-code instance (module docstring).

    ``rep_states`` ``(m,)`` and ``nu_S`` ``(S, m)`` describe the state abstraction; ``pair`` is
    ``(nu_U (n, U) dense or CSR, reps (U,))``, the merged pair encoder and its distinct representatives
    (``None``: the identity abstraction of the base trace). ``evaluate(V_gr, Q_gr, Q_next)`` takes the
    grounded greedy values ``V_gr(s) = max_a Q_gr(s, a)`` ``(S,)``, the grounded ``Q_gr`` ``(n,)`` and
    its update ``Q_next`` ``(n,)``, and returns the numbers of :data:`CERTIFICATE_COLUMNS`.
    """

    def __init__(
        self, P, R, gamma, row_groups, rep_states, nu_S, inputs: CertificateInputs, V_star, Q_star, *, pair=None
    ):
        rg = np.asarray(row_groups, dtype=np.int64)
        S, n = rg.size - 1, int(rg[-1])
        self.gamma = gamma
        self.S, self.n = S, n
        self.rep_states = np.asarray(rep_states, dtype=np.int64)
        m = self.rep_states.size
        self.m = m
        self.nu_S, _ = as_operator(nu_S)
        self.abstraction_term = _hausdorff_abstraction_error(
            nu_S if sp.issparse(nu_S) else np.asarray(nu_S), self.rep_states, inputs.D_H
        )
        self.P_all, _ = as_operator(P)
        self.r = np.ascontiguousarray(R, dtype=np.float64)
        # the choices of the representative states, and their row groups
        k = np.diff(rg)[self.rep_states]
        self.rep_groups = np.zeros(m + 1, dtype=np.int64)
        np.cumsum(k, out=self.rep_groups[1:])
        self.rep_rows = (
            np.repeat(rg[self.rep_states], k) + np.arange(int(self.rep_groups[-1])) - np.repeat(self.rep_groups[:-1], k)
        ).astype(np.int64)
        self.rho = inputs.rho
        self.d = inputs.d
        self.d_symmetric = inputs.d_symmetric
        self._excess = None  # the all-pairs test over this rung's checkpoints, made at the first one
        self.tol = inputs.tol
        self.V_star = np.asarray(V_star, dtype=np.float64)
        self.Q_star = np.asarray(Q_star, dtype=np.float64).reshape(-1)
        self.V_star_norm = float(np.max(np.abs(self.V_star)))
        self.Q_star_norm = float(np.max(np.abs(self.Q_star)))
        self.bound_tol = inputs.tol * max(1.0, self.V_star_norm)
        self.pair_bound_tol = inputs.tol * max(1.0, self.Q_star_norm)
        if pair is None:  # identity: kappa(y|x) = 1{y = x}
            self.pair_abstraction_term = 0.0
            self.support = None
        else:
            nu_U, reps = pair
            self.reps = np.ascontiguousarray(reps, dtype=np.int64)
            self.pair_abstraction_term = _pair_abstraction_error(nu_U, self.reps, self.d)
            self.support = _support_of(nu_U, self.reps, self.d)

    def support_excess(self, b) -> float:
        """``max |b(x) - b(y)| - d(x, y)`` over the support of the pair kernel (``y = reps[u]``,
        ``nu_U(u|x) > 0``); 0 for the identity abstraction (``kappa(.|x) = delta_x``)."""
        if self.support is None:
            return 0.0
        if self.support[0] == "dense":
            _, reps, d_rep = self.support
            b_rep = b[reps]
            best = -np.inf
            for i0 in range(0, b.size, _BLOCK_ROWS):
                blk = np.abs(b[i0 : i0 + _BLOCK_ROWS, None] - b_rep[None, :])
                blk -= _row_block(self.d, i0, i0 + _BLOCK_ROWS, reps) if d_rep is None else d_rep[i0 : i0 + _BLOCK_ROWS]
                best = max(best, float(blk.max()))
            return best
        _, rows, targets, d_support = self.support
        if rows.size == 0:
            return 0.0
        return float(np.max(np.abs(b[rows] - b[targets]) - d_support))

    def bellman_excess(self, b) -> float:
        """:func:`bellman_excess` of ``b`` ``(n,)`` against ``d``: by class pairs for a lifted ``d``, else by
        this rung's :class:`BellmanExcessTracker` (made at its first checkpoint), the same number."""
        if isinstance(self.d, LiftedMatrix):
            return _bellman_excess(b, self.d, self.d_symmetric)
        if self._excess is None:
            self._excess = BellmanExcessTracker(self.d, self.d_symmetric, same_law_groups(self.P_all))
        return self._excess(b)

    def backup(self, W):
        """``(B W)(x) = r(x) + gamma sum_s' P(s'|x) W(s')`` ``(n,)`` (paper eq. (1))."""
        return self.r + self.gamma * (self.P_all @ W)

    def evaluate(self, V_gr, Q_gr, Q_next):
        Vbar = V_gr[self.rep_states]
        W = self.nu_S @ Vbar  # Gamma Vbar, (S,)
        BW = self.backup(W)  # (n,)
        TW = cv.state_max(BW[self.rep_rows], self.rep_groups)  # (T Gamma Vbar)(u) on U
        learning = float(np.max(np.abs(TW - Vbar)))
        bound = (learning + self.abstraction_term) / (1.0 - self.gamma)
        true_error = float(np.max(np.abs(W - self.V_star)))
        W_norm = float(np.max(np.abs(W)))
        b_excess = self.bellman_excess(BW)
        hyp = b_excess <= self.tol * max(1.0, float(np.max(np.abs(BW))))
        l_excess = _lipschitz_excess(W, self.rho)
        lip = l_excess <= self.tol * max(1.0, W_norm)
        cap = W_norm + self.V_star_norm
        # pair-level certificate of Q_gr (docs/method.md#pair-certificate)
        FQ = self.backup(V_gr)  # (F Q_gr)(x) = (B V_gr)(x)
        pair_learning = float(np.max(np.abs(Q_next - Q_gr)))
        pair_bound = (pair_learning + self.pair_abstraction_term) / (1.0 - self.gamma)
        pair_true = float(np.max(np.abs(Q_gr - self.Q_star)))
        p_excess = self.support_excess(FQ)
        p_hyp = p_excess <= self.tol * max(1.0, float(np.max(np.abs(FQ))))
        pair_cap = float(np.max(np.abs(Q_gr))) + self.Q_star_norm
        return {
            "learning_term": learning,
            "abstraction_term": self.abstraction_term,
            "bound": bound,
            "true_error": true_error,
            "hypothesis_holds": 1.0 if hyp else 0.0,
            "bellman_excess": b_excess,
            "lipschitz_excess": l_excess,
            "lipschitz_holds": 1.0 if lip else 0.0,
            "bound_holds": 1.0 if true_error <= bound + self.bound_tol else 0.0,
            "trivial_cap": cap,
            "bound_informative": 1.0 if bound < cap else 0.0,
            "pair_learning_term": pair_learning,
            "pair_abstraction_term": self.pair_abstraction_term,
            "pair_bound": pair_bound,
            "pair_bellman_excess": p_excess,
            "pair_hypothesis_holds": 1.0 if p_hyp else 0.0,
            "pair_bound_holds": 1.0 if pair_true <= pair_bound + self.pair_bound_tol else 0.0,
            "pair_trivial_cap": pair_cap,
            "pair_bound_informative": 1.0 if pair_bound < pair_cap else 0.0,
        }


def certificate(P, R, gamma, encoder, decoder, Qbar, *, row_groups, V_star, certificate_inputs, Q_star=None):
    """Both certificates of one abstract Q function of a flat joint code (module docstring).

    ``P`` the ``(n, S)`` choice-by-state matrix, ``R`` ``(n,)``, ``row_groups`` the layout;
    ``encoder`` ``(n, K)``, ``decoder`` ``(K,)`` choice indices, ``Qbar`` ``(K,)``, ``V_star`` ``(S,)``;
    ``Q_star`` ``(n,)`` defaults to ``r + gamma P V_star``. ``Vbar(u) = max_{x in u} (nu Qbar)(x)`` on the
    representative states; the pair certificate is that of ``Q_gr = nu Qbar`` with the update
    ``Q_next = nu (F Q_gr)[decoder]``. Returns a dict of :data:`CERTIFICATE_COLUMNS`: ``learning_term``
    ``||Tdag Vbar - Vbar||``, ``abstraction_term`` ``Delta_H(kappa_S; d)``, ``bound``
    ``(learning + abstraction)/(1-gamma)``, ``true_error`` ``||Gamma Vbar - V*||``,
    ``hypothesis_holds`` (Bellman compatibility for ``Gamma Vbar`` on all pairs), ``bound_holds``,
    ``bound_informative`` (bound below ``||Gamma Vbar|| + ||V*||``), the pair-level numbers, ...
    """
    P, R, gamma, rg = check_mdp_arrays(P, R, gamma, row_groups, where="certificate")
    S, n = rg.size - 1, int(rg[-1])
    inputs = as_certificate_inputs(certificate_inputs, S, n)
    if inputs is None:
        raise ValueError("certificate: certificate_inputs is required")
    enc = checks.stochastic_rows("encoder", encoder, shape=(n, None))
    Qbar = checks.array("Qbar", Qbar, shape=(enc.shape[1],))
    V_star = checks.array("V_star", V_star, shape=(S,))
    if Q_star is None:
        Q_star = R + gamma * (P @ V_star)
    rep_states, nu_S = flat_state_projection(enc, decoder, rg)
    dec = np.asarray(decoder, dtype=np.int64)
    cert = RungCertifier(P, R, gamma, rg, rep_states, nu_S, inputs, V_star, Q_star, pair=(enc, dec))
    Q_gr = enc @ Qbar
    V_gr = cv.state_max(Q_gr, rg)
    Q_next = enc @ cert.backup(V_gr)[dec]
    return cert.evaluate(V_gr, Q_gr, Q_next)
