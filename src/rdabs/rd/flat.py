"""Flat pairwise Blahut-Arimoto solver (paper App. F, Algorithm 2; docs/method.md#flat-ba).

For one temperature ``beta`` the solver minimises

    I_mu(X; Z) + beta * sum_x mu(x) sum_z nu(z|x) D[x, g(z)],        X = (S, A) (pair index x),

over a joint soft encoder ``nu`` (n, K) and a deterministic decoder ``g`` (K,) of concrete pair
indices, with ``mu`` uniform (1/n) and ``K = n`` codes (docs/method.md#ba-objective). The information is in nats
inside the algorithm (the BA update uses the natural exp(-beta d)); diagnostics in bits are in
:mod:`rdabs.rd.info`.

The loop is the one the published runs used (docs/method.md#ba-loop):

* outer iteration: freeze the decoder, ``C[x, z] = D[x, g(z)]``, ``q = mu nu`` floored at 1e-15;
* inner BA loop: ``nu(z|x) ∝ q(z) exp(-beta C[x, z])``, ``q = mu nu`` floored, adopted, stopping
  when both ``max|Δnu| < tol`` and ``max|Δq| < tol``;
* medoid step: ``g(z) <- argmin_y sum_x w_z(x) D[x, y]`` over all n pairs with
  ``w_z(x) = mu(x) nu(z|x) / q(z)``, for every code with ``sum_x w_z(x) > 1e-14``; ties go to the
  lowest index among the candidates within a relative ``tie_rtol`` of the minimum (docs/method.md#medoid-ties;
  ``tie_break`` selects another rule, for sensitivity studies);
* outer stop: the decoder is unchanged (``outer_stop="decoder"``, published) or the objective
  changed by at most ``objective_eps`` (``outer_stop="objective"``, the paper's Algorithm 2);
* pruning: keep codes with ``q(z) > prune_threshold``, renormalise the rows (docs/method.md#pruning).

Implementation (none of it changes the trajectory beyond floating-point rounding):

* The kernel ``exp(-beta C)`` is formed once per decoder. If ``beta * max D <= 600`` it is a column
  gather of ``E = exp(-beta D)`` (computed once per fit; every entry is a normal double >= e^-600,
  and the per-row log-sum-exp shift cancels in the normalisation). Otherwise the kernel is formed
  per decoder with the per-row shift ``min_z C[x, z]`` (the log-sum-exp stabilisation), so any
  ``beta`` is safe from overflow and NaN.
* The encoder is never formed inside the inner loop: it is ``q(z) Kmat[x, z] b(x)``, and one step is
  two matrix-vector products on the kernel (:mod:`rdabs.rd.kernels`).
* ``max|Δnu|`` is decided exactly: it is only needed when ``max|Δq| < tol``; then a cheap upper
  bound (``|Δnu| = nu_old |ratio - 1| <= |ratio - 1|``) or a cheap lower bound (entries at the
  representatives' rows) usually decides it, and otherwise an exact pass over the kernel is made
  (stopping at the first row that reaches ``tol``).
* The medoid step is one matrix product for all codes: codes that share a representative share a
  kernel column, so their posteriors ``w_z`` are proportional and only one cost row per distinct
  representative is computed (``cost = W^T D``, then a column-wise tolerant argmin).
* The objective is recorded after every outer iteration from quantities already computed (O(n)
  per iteration): it is a diagnostic and never used unless ``outer_stop="objective"``.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from rdabs import checks
from rdabs.rd import kernels
from rdabs.rd.validation import check_beta, check_distortion, check_positive_int

#: ``beta * max D`` up to which the kernel is gathered from one exp(-beta D) per fit.
GATHER_EXPONENT_LIMIT = 600.0
#: Kernels of at least this many bytes lend their buffer to the medoid cost matrix (and are formed
#: again after the medoid step, the same numbers): one ``n x K`` array less at the peak, one more
#: kernel formation per outer iteration. Below it (every paper domain) nothing changes.
KERNEL_LEND_BYTES = 1 << 27
#: Codes whose posterior mass ``sum_x w_z(x)`` is at most this are not re-decoded (docs/method.md#ba-loop step 3).
POSTERIOR_MASS_MIN = 1e-14


@dataclass(frozen=True)
class FlatFit:
    """Result of :func:`fit_flat` for one ``beta``.

    Attributes
    ----------
    encoder : (n, K_active) float64
        Pruned encoder nu(z|x), rows sum to 1 (docs/method.md#pruning).
    decoder : (K_active,) int64
        Pruned decoder g(z), concrete pair indices x = s * |A| + a.
    marginal : (K_active,) float64
        Code marginal q(z) = sum_x mu(x) nu(z|x) of the pruned encoder (sums to 1).
    encoder_full, decoder_full : (n, K), (K,)
        The unpruned solution (the warm start of the next beta, docs/method.md#warm-vs-cold).
    outer_iterations, inner_iterations : int
        Outer iterations run; inner BA steps in total.
    converged : bool
        The outer stop rule fired before ``max_outer`` was exhausted (or at the last iteration).
    objective : (outer_iterations,) float64
        I(X;Z) [nats] + beta * Delta of the unpruned (nu, g) after each outer iteration (after its
        medoid step). Diagnostic only.
    beta : float
    objective_initial : float
        The objective of the initial (nu, g).
    inner_per_outer : (outer_iterations,) int64
        Inner BA steps in each outer iteration.
    kept : (K_active,) int64
        Indices of the kept codes in the unpruned alphabet.
    """

    encoder: np.ndarray
    decoder: np.ndarray
    marginal: np.ndarray
    encoder_full: np.ndarray
    decoder_full: np.ndarray
    outer_iterations: int
    inner_iterations: int
    converged: bool
    objective: np.ndarray
    beta: float
    objective_initial: float = float("nan")
    inner_per_outer: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    kept: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))

    @property
    def n_active(self) -> int:
        return int(self.decoder.shape[0])


def cold_start_decoder(n: int, K: int) -> np.ndarray:
    """Cold decoder (docs/method.md#ba-initialisation): ``g(z) = floor(z (n-1)/(K-1))`` (the identity for ``K = n``)."""
    if K == 1:
        return np.zeros(1, dtype=np.int64)
    return (np.arange(K, dtype=np.int64) * (n - 1)) // (K - 1)


def cold_start(n: int, n_codes: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Cold initialisation (docs/method.md#ba-initialisation): ``g(z) = floor(z (n-1)/(K-1))`` and ``nu(z|x) = 1/K``.

    For ``K = n`` the decoder is the identity. Returns ``(nu (n, K), g (K,))``.
    """
    n = check_positive_int("n", n)
    K = n if n_codes is None else check_positive_int("n_codes", n_codes)
    return np.full((n, K), 1.0 / K), cold_start_decoder(n, K)


def warm_start_init(nu_full, g_full, D, eps: float = 1e-3) -> tuple[np.ndarray, np.ndarray]:
    """Warm start from the previous beta's *unpruned* fit, diversified (docs/method.md#ba-initialisation).

    1. Decoder: scan codes z = 0..K-1; a code whose representative already appeared at an earlier
       code is a duplicate. ``cover(x) = min_r D[x, r]`` over the distinct representatives r. Each
       duplicate in code order gets ``argmax_x cover(x)`` (ties to the lowest index), then
       ``cover <- min(cover, D[:, new])`` (greedy farthest-point placement; once cover is 0
       everywhere every remaining duplicate becomes pair 0).
    2. Encoder: ``nu <- (1 - eps) nu + eps / K``, rows renormalised.

    Parameters: ``nu_full`` (n, K) conditional laws (rows sum to 1 within
    :data:`rdabs.checks.ROW_SUM_ATOL`), ``g_full`` (K,) int pair indices, ``D`` (n, n), ``eps`` in
    [0, 1]. Returns new ``(nu, g)``.
    """
    D = check_distortion(D)
    n = D.shape[0]
    nu = checks.stochastic_rows("nu_full", nu_full, shape=(n, None)).copy()
    K = nu.shape[1]
    g = checks.index_array("g_full", g_full, n, shape=(K,), kind="pair index").copy()
    eps = checks.real("eps", eps, minimum=0.0, maximum=1.0)
    _, first = np.unique(g, return_index=True)
    is_first = np.zeros(K, dtype=bool)
    is_first[first] = True
    cover = D[:, np.unique(g)].min(axis=1)
    dups = np.flatnonzero(~is_first)
    for i, z in enumerate(dups):
        if cover.max() <= 0.0:
            g[dups[i:]] = 0
            break
        r = int(np.argmax(cover))
        g[z] = r
        np.minimum(cover, D[:, r], out=cover)
    nu = (1.0 - eps) * nu + eps / K
    nu /= nu.sum(axis=1, keepdims=True)
    return nu, g


# --------------------------------------------------------------------------------------------
# the solver


def _medoid_costs(Kmat, b, mu, D, g, update, scratch=None, cost_buffer=None):
    """Cost rows ``cost[r, y] = sum_x w(x) D[x, y]`` per distinct representative of the updated codes.

    Returns ``(classes, inverse, cost_normalised)`` where ``classes`` are the distinct
    representatives, ``inverse[i]`` the class of the i-th updated code, and the rows of the cost
    are normalised so that the posterior weights sum to one. The posteriors ``W`` (n, m) are formed
    in ``scratch`` (a free buffer of at least ``n * m`` float64 entries) when it is given, and the
    cost in ``cost_buffer`` (another one, e.g. ``Kmat`` itself once ``W`` is formed) when given.
    """
    codes = np.flatnonzero(update)
    reps = g[codes]
    classes, first, inverse = np.unique(reps, return_index=True, return_inverse=True)
    cols = codes[first]
    n, m = Kmat.shape[0], cols.size
    # W (n, m) in Fortran order (the layout of the column gather Kmat[:, cols], which fixes the
    # summation order of its column sums and the BLAS call below), as the transpose of a C-ordered
    # (m, n) view at the start of the free buffer, filled in blocks of columns
    WT = np.empty((m, n)) if scratch is None else scratch.reshape(-1)[: n * m].reshape(m, n)
    step = max(1, min(64, kernels.BLOCK_ELEMENTS // max(n, 1)))  # temporaries of at most n x 64
    for i in range(0, m, step):
        WT[i : i + step] = Kmat[:, cols[i : i + step]].T
    W = WT.T
    W *= (mu * b)[:, None]  # (n, m): w_z(x) up to a positive factor per column
    W /= W.sum(axis=0, keepdims=True)
    if cost_buffer is None:
        cost = W.T @ D  # (m, n)
    else:  # the same product, written into a C-ordered (m, n) view of the lent buffer
        cost = np.matmul(W.T, D, out=cost_buffer.reshape(-1)[: m * n].reshape(m, n))
    return classes, inverse, cost


#: Medoid tie-break rules of :func:`fit_flat` (``tie_break``); ``"lowest"`` is the published one.
TIE_BREAKS = ("lowest", "highest", "sticky")


def medoid_tie_break(cost, rtol: float, rule: str = "lowest", current=None) -> np.ndarray:
    """Row-wise choice among the tied minimisers of a medoid cost ``(m, n)``.

    The candidates of row r are the columns y with ``cost[r, y] <= min_y cost[r, y] + rtol *
    |min|`` (relative tolerance ``rtol``, docs/method.md#medoid-ties). ``rule``:

    * ``"lowest"`` - the lowest candidate index (the published rule);
    * ``"highest"`` - the highest candidate index;
    * ``"sticky"`` - ``current[r]`` (the row's present representative) if it is a candidate,
      otherwise the lowest candidate; needs ``current`` of shape ``(m,)``.

    ``cost`` must be finite, ``rtol`` finite and >= 0. Returns ``(m,)`` int64 column indices.
    """
    cost = checks.array("cost", cost, ndim=2)
    if cost.shape[1] < 1:
        raise ValueError(f"cost must have at least one column (candidate), got shape {cost.shape}")
    rtol = checks.real("rtol", rtol, minimum=0.0)
    return _medoid_tie_break(cost, rtol, rule, current)


def _medoid_tie_break(cost, rtol, rule, current):
    mn = cost.min(axis=1)
    if rule == "lowest":  # row blocks: the candidate mask is never (m, n) at once
        out = np.empty(cost.shape[0], dtype=np.int64)
        rows = max(1, kernels.BLOCK_ELEMENTS // max(cost.shape[1], 1))
        for i in range(0, cost.shape[0], rows):
            j = min(cost.shape[0], i + rows)
            out[i:j] = np.argmax(cost[i:j] <= (mn[i:j] + rtol * np.abs(mn[i:j]))[:, None], axis=1)
        return out
    cand = cost <= (mn + rtol * np.abs(mn))[:, None]
    if rule == "highest":
        return (cost.shape[1] - 1 - np.argmax(cand[:, ::-1], axis=1)).astype(np.int64)
    if rule == "sticky":
        current = np.asarray(current if current is not None else [], dtype=np.int64)
        if current.shape != (cost.shape[0],):
            raise ValueError(f"tie_break='sticky' needs current of shape ({cost.shape[0]},), got {current.shape}")
        keep = cand[np.arange(cost.shape[0]), current]
        return np.where(keep, current, np.argmax(cand, axis=1)).astype(np.int64)
    raise ValueError(f"tie_break must be one of {list(TIE_BREAKS)}, got {rule!r}")


def _explicit_objective(nu, g, D, mu, beta):
    """I(X;Z) [nats] + beta * Delta for an explicit encoder (used once, for the initial point)."""
    q = mu @ nu
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(nu > 0, nu / q[None, :], 1.0)
        info = float(np.sum(mu[:, None] * nu * np.log(ratio)))
    dist = float(np.sum(mu[:, None] * nu * D[:, g]))
    return info + beta * dist


def fit_flat(
    D,
    beta,
    *,
    max_outer: int,
    max_inner: int,
    tol: float = 1e-6,
    init=None,
    outer_stop: str = "decoder",
    objective_eps: float = 1e-6,
    prune_threshold: float = 1e-4,
    q_floor: float = 1e-15,
    tie_rtol: float = 1e-9,
    tie_break: str = "lowest",
    n_codes: int | None = None,
    log: Callable[[str], None] | None = None,
) -> FlatFit:
    """Fit the flat pairwise rate-distortion abstraction at one ``beta`` (Algorithm 2, docs/method.md#ba-loop).

    Parameters
    ----------
    D : (n, n) array
        Pair distortion d(x, y), finite and non-negative, x = s * |A| + a.
    beta : float >= 0
        Inverse temperature, in raw distortion units (no normalisation of D).
    max_outer, max_inner : int
        Limits on outer (medoid) and inner (BA) iterations (e.g. 10/100 Taxi, 500/50 Four Rooms).
    tol : float
        Inner stop: both max|Δnu| < tol and max|Δq| < tol.
    init : None or (nu (n, K), g (K,))
        None is the cold start (identity decoder, uniform encoder); otherwise e.g. the output of
        :func:`warm_start_init`.
    outer_stop : "decoder" | "objective"
        Stop when the decoder is unchanged (published runs), or when the objective changes by at
        most ``objective_eps`` (the paper's Algorithm 2).
    prune_threshold : float
        Keep codes with q(z) > prune_threshold (strict; if none, the argmax code).
    q_floor : float
        Entrywise floor of the code marginal inside the loop.
    tie_rtol : float
        Medoid ties: the candidates are the pairs within relative ``tie_rtol`` of the minimum.
    tie_break : "lowest" | "highest" | "sticky"
        Which candidate becomes the representative (:func:`medoid_tie_break`): the lowest index
        (the published rule and the pipeline's), the highest index, or the code's present
        representative when it is a candidate. Exactly tied candidates have identical columns of
        ``D``, so the rule changes the labels (and the projected state/action split) but not the
        encoder, the distortion or the total rate; the alternatives exist to measure that
        sensitivity (paper App. G, Table 1 split).
    n_codes : int, optional
        Alphabet size K for the cold start (default n). Ignored when ``init`` is given.
    log : callable, optional
        Receives one progress line per outer iteration.

    Returns
    -------
    FlatFit
    """
    t0 = time.perf_counter()
    D, beta, opts = _check_flat_options(
        D, beta, max_outer, max_inner, tol, outer_stop, objective_eps, q_floor, prune_threshold, tie_rtol, tie_break
    )
    n = D.shape[0]
    mu = np.full(n, 1.0 / n)
    nu0, g = _initial_point(n, init, n_codes)
    if init is None:  # uniform encoder: I = 0, Delta = mean_x mean_z D[x, g(z)]
        K = g.shape[0]
        col_means = D.mean(axis=0)
        objective_initial = beta * float(np.mean(col_means[g]))
        q0 = np.full(K, 1.0 / K)
    else:
        objective_initial = _explicit_objective(nu0, g, D, mu, beta)
        q0 = mu @ nu0
    state = _outer_loop(D, beta, mu, nu0, g, q0, objective_initial, opts, log, t0)
    return _flat_result(state, D, beta, objective_initial, opts.prune_threshold, log, t0)


@dataclass(frozen=True)
class _FlatOptions:
    """The validated loop parameters of :func:`fit_flat` (docs/method.md#ba-loop)."""

    max_outer: int
    max_inner: int
    tol: float
    outer_stop: str
    objective_eps: float
    q_floor: float
    prune_threshold: float
    tie_rtol: float
    tie_break: str


def _check_flat_options(
    D,
    beta,
    max_outer,
    max_inner,
    tol,
    outer_stop,
    objective_eps,
    q_floor,
    prune_threshold,
    tie_rtol,
    tie_break,
    name="D",
):
    """Validated ``(D (n, n), beta, options)`` of :func:`fit_flat` (docs/method.md#ba-objective), checked in order."""
    D = check_distortion(D, name)
    beta = check_beta(beta)
    max_outer = check_positive_int("max_outer", max_outer)
    max_inner = check_positive_int("max_inner", max_inner)
    tol = checks.real("tol", tol, minimum=0.0, exclusive_minimum=True)
    if outer_stop not in ("decoder", "objective"):
        raise ValueError(f"outer_stop must be 'decoder' or 'objective', got {outer_stop!r}")
    objective_eps = checks.real("objective_eps", objective_eps, minimum=0.0)
    q_floor = checks.real("q_floor", q_floor, minimum=0.0, exclusive_minimum=True, maximum=1.0, exclusive_maximum=True)
    prune_threshold = checks.real("prune_threshold", prune_threshold, minimum=0.0)
    tie_rtol = checks.real("tie_rtol", tie_rtol, minimum=0.0)
    if tie_break not in TIE_BREAKS:
        raise ValueError(f"tie_break must be one of {list(TIE_BREAKS)}, got {tie_break!r}")
    opts = _FlatOptions(
        max_outer, max_inner, tol, outer_stop, objective_eps, q_floor, prune_threshold, tie_rtol, tie_break
    )
    return D, beta, opts


def _initial_point(n, init, n_codes):
    """The initial ``(nu (n, K), g (K,))``: cold or the given warm start (docs/method.md#ba-initialisation)."""
    if init is None:
        K0 = n if n_codes is None else check_positive_int("n_codes", n_codes)
        g = cold_start_decoder(n, K0)
        # the uniform encoder as a zero-copy view (only read, never written)
        nu0 = np.broadcast_to(np.float64(1.0 / K0), (n, K0))
    else:
        try:
            nu0, g = init
        except (TypeError, ValueError):
            raise ValueError("init must be None or a pair (nu (n, K), g (K,))") from None
        nu0 = checks.stochastic_rows("init encoder", nu0, shape=(n, None))
        g = checks.index_array("init decoder", g, n, shape=(nu0.shape[1],), kind="pair index").copy()
    return nu0, g


def _make_kernel(use_gather, E, D, beta, gg, out, sh):
    """Step 1 of docs/method.md#ba-loop: the kernel ``exp(-beta C)``, ``C[x, z] = D[x, g(z)]``, into ``out`` (n, K)."""
    if use_gather:
        kernels.gather_columns(E, gg, out)
        sh[:] = 0.0
    else:
        kernels.shifted_kernel(D, gg, beta, out, sh)


@dataclass
class _FlatState:
    """The end of the outer loop: the last encoder ``nu = a_prev[z] Kprev[x, z] b_prev[x]``, the decoder ``g``."""

    Kprev: np.ndarray
    a_prev: np.ndarray
    b_prev: np.ndarray
    g: np.ndarray
    objective: list
    inner_counts: list
    total_inner: int
    converged: bool


def _outer_loop(D, beta, mu, nu0, g, q0, objective_initial, opts, log, t0, groups=None):
    """The outer iterations of docs/method.md#ba-loop (steps 1-4) from ``(nu0 (n, K), g (K,))``.

    ``groups`` None: one code per column. Otherwise a :class:`CodeGroupState`: column C stands for
    ``groups.w[C]`` identical original codes, ``q`` is their summed marginal and ``a_prev`` the
    marginal of one of them (docs/method.md#flat-ba-quotient)."""
    n = D.shape[0]
    K = g.shape[0]
    ar = np.arange(K)
    # kernel source
    use_gather = beta * float(D.max()) <= GATHER_EXPONENT_LIMIT
    E = None
    if use_gather:  # exp(-beta D) formed in its own buffer (no second n x n temporary)
        E = np.multiply(D, -beta)
        np.exp(E, out=E)
    Kmat = np.empty((n, K))
    Kold = np.empty((n, K))
    shift = np.zeros(n)
    shift_old = np.zeros(n)
    # previous encoder, as (Kprev, a_prev, b_prev): nu_prev = a_prev[z] Kprev[x, z] b_prev[x]
    Kprev = nu0
    a_prev = np.ones(K)
    b_prev = np.ones(n)
    g_prev_rows = g.copy()  # rows at which the previous encoder is cheaply bounded from below
    q = np.maximum(q0, opts.q_floor if groups is None else groups.floor)
    objective = []
    inner_counts = []
    total_inner = 0
    converged = False
    obj_last = objective_initial
    for outer in range(1, opts.max_outer + 1):
        _make_kernel(use_gather, E, D, beta, g, Kmat, shift)
        n_inner, dq, qraw, q, a_prev, b_prev, Kprev, g_prev_rows = _inner_loop(
            Kmat, q, mu, Kprev, a_prev, b_prev, g, g_prev_rows, ar, opts, groups
        )
        total_inner += n_inner
        inner_counts.append(n_inner)
        qraw_c, q_c = (qraw, q) if groups is None else (qraw / groups.w, q / groups.w)
        obj_pre = _objective_before_medoid(mu, b_prev, beta, shift, qraw, a_prev, qraw_c)
        update = qraw_c > POSTERIOR_MASS_MIN * q_c
        lend = Kmat.nbytes >= KERNEL_LEND_BYTES
        g_new, delta_change = _medoid_step(
            Kmat, b_prev, mu, D, g, qraw, update, opts, scratch=Kold, cost_buffer=Kmat if lend else None
        )
        if lend:  # the kernel lent its buffer to the cost: form it again, the same numbers
            _make_kernel(use_gather, E, D, beta, g, Kmat, shift)
        obj = obj_pre + beta * delta_change
        objective.append(obj)
        n_changed = int(np.count_nonzero(g_new != g)) if groups is None else groups.record(g, g_new, update)
        if log is not None:
            log(
                f"rd.flat beta={beta:g} outer={outer} inner={n_inner} dq={dq:.3g} "
                f"changed={n_changed} distinct={np.unique(g_new).size} objective={obj:.6f} "
                f"elapsed={time.perf_counter() - t0:.2f}s"
            )
        # keep the kernel of the decoder the current encoder was computed with
        Kmat, Kold = Kold, Kmat
        Kprev = Kold
        shift, shift_old = shift_old, shift
        g_old = g
        g = g_new
        if opts.outer_stop == "decoder":
            if n_changed == 0:
                converged = True
                break
        else:
            if abs(obj - obj_last) <= opts.objective_eps:
                converged = True
                break
        obj_last = obj
        g_prev_rows = g_old
    return _FlatState(Kprev, a_prev, b_prev, g, objective, inner_counts, total_inner, converged)


def _inner_loop(Kmat, q, mu, Kprev, a_prev, b_prev, g, g_prev_rows, ar, opts, groups=None):
    """Step 2 of docs/method.md#ba-loop: BA updates ``nu ∝ q(z) Kmat[x, z]``, ``q = max(mu nu, q_floor)`` until both changes < tol.

    With ``groups`` the floor, ``max|Δq|`` and ``max|Δnu|`` are those of one original code
    (docs/method.md#flat-ba-quotient). Returns ``(n_inner, dq, qraw, q, a_prev, b_prev, Kprev,
    g_prev_rows)`` after the last adoption."""
    same_kernel = False  # first step compares with the previous decoder's (or init) encoder
    n_inner = 0
    for inner in range(1, opts.max_inner + 1):
        b, acc = kernels.ba_matvec(Kmat, q, mu)
        qraw = q * acc
        if groups is None:
            q_new = np.maximum(qraw, opts.q_floor)
            dq = float(np.abs(q_new - q).max())
            q_c = q
        else:
            q_new = np.maximum(qraw, groups.floor)
            dq = float((np.abs(q_new - q) / groups.w).max())
            q_c = q / groups.w
        stop = False
        if dq < opts.tol:
            stop = _nu_change_below(opts.tol, Kmat, q_c, b, Kprev, a_prev, b_prev, same_kernel, g, g_prev_rows, ar)
        n_inner = inner
        # adopt: nu = q_c * Kmat * b, q = q_new
        a_prev = q_c
        b_prev = b
        Kprev = Kmat
        g_prev_rows = g
        q = q_new
        same_kernel = True
        if stop:
            break
    return n_inner, dq, qraw, q, a_prev, b_prev, Kprev, g_prev_rows


def _objective_before_medoid(mu, b_prev, beta, shift, qraw, a_prev, qraw_c):
    """``I(X;Z) + beta Delta`` [nats] of ``(nu, g)`` before the medoid step, O(n) (docs/method.md#ba-loop).

    ``qraw`` is the (summed) marginal of each column, ``a_prev`` and ``qraw_c`` those of one original code."""
    pos = qraw > 0
    return float(np.sum(mu * (np.log(b_prev) + beta * shift))) + float(
        np.sum(qraw[pos] * (np.log(a_prev[pos]) - np.log(qraw_c[pos])))
    )


def _medoid_step(Kmat, b_prev, mu, D, g, qraw, update, opts, scratch=None, cost_buffer=None):
    """Step 3 of docs/method.md#ba-loop: ``g(z) <- argmin_y sum_x w_z(x) D[x, y]`` (docs/method.md#medoid-ties).

    ``update`` (K,) bool: the codes whose posterior mass exceeds :data:`POSTERIOR_MASS_MIN`;
    ``scratch`` an unused float64 buffer of at least ``Kmat.size`` entries for the posteriors;
    ``cost_buffer`` one for the cost matrix (``Kmat`` may be lent: it is only read before the cost).
    Returns ``(g_new (K,), delta_change)``, the change of ``sum_z q(z) cost`` the new decoder makes."""
    g_new = g.copy()
    delta_change = 0.0
    if update.any():
        classes, inverse, cost = _medoid_costs(Kmat, b_prev, mu, D, g, update, scratch, cost_buffer)
        best = _medoid_tie_break(cost, opts.tie_rtol, opts.tie_break, classes)
        codes = np.flatnonzero(update)
        g_new[codes] = best[inverse]
        changed_codes = codes[g_new[codes] != g[codes]]
        if changed_codes.size:
            cls = inverse[np.searchsorted(codes, changed_codes)]
            delta_change = float(
                np.sum(qraw[changed_codes] * (cost[cls, g_new[changed_codes]] - cost[cls, g[changed_codes]]))
            )
    return g_new, delta_change


def _flat_result(state, D, beta, objective_initial, prune_threshold, log, t0):
    """The explicit unpruned encoder, pruned (docs/method.md#pruning), as a :class:`FlatFit`."""
    # explicit unpruned encoder nu = a_prev * Kprev * b_prev, formed in place in the buffer of the
    # last inner loop's kernel (no longer needed)
    nu_full = kernels.form_encoder(state.Kprev, state.a_prev, state.b_prev, state.Kprev)
    if not np.isfinite(nu_full).all():  # cannot happen for validated input; guard anyway
        raise FloatingPointError("fit_flat produced a non-finite encoder")
    g = state.g
    encoder, decoder, marginal, kept = _prune(nu_full, g, prune_threshold, D)
    if log is not None:
        log(
            f"rd.flat beta={beta:g} done: outer={len(state.objective)} inner={state.total_inner} "
            f"converged={state.converged} active={kept.size} elapsed={time.perf_counter() - t0:.2f}s"
        )
    return FlatFit(
        encoder=encoder,
        decoder=decoder,
        marginal=marginal,
        encoder_full=nu_full,
        decoder_full=g.copy(),
        outer_iterations=len(state.objective),
        inner_iterations=state.total_inner,
        converged=state.converged,
        objective=np.asarray(state.objective, dtype=np.float64),
        beta=beta,
        objective_initial=objective_initial,
        inner_per_outer=np.asarray(state.inner_counts, dtype=np.int64),
        kept=kept,
    )


def _nu_change_below(tol, Kmat, q, b, Kprev, a_prev, b_prev, same_kernel, g, g_prev_rows, ar):
    """Exact decision of ``max_{x,z} |nu_new - nu_old| < tol``.

    nu_new = q[z] Kmat[x,z] b[x]; nu_old = a_prev[z] Kprev[x,z] b_prev[x].
    """
    if same_kernel:
        # nu_new = nu_old * rho_z * tau_x with nu_old <= 1: |Δ| <= max |rho tau - 1|.
        rho = q / a_prev
        tau = b / b_prev
        ub = max(rho.max() * tau.max() - 1.0, 1.0 - rho.min() * tau.min(), 0.0)
        if ub < tol:
            return True
    # lower bound from the entries at the representatives' rows
    for rows in (g, g_prev_rows):
        lb = np.abs(Kmat[rows, ar] * q * b[rows] - Kprev[rows, ar] * a_prev * b_prev[rows]).max()
        if lb >= tol:
            return False
    return kernels.max_abs_change(Kmat, q, b, Kprev, a_prev, b_prev, tol) < tol


# --------------------------------------------------------------------------------------------
# the fit on a quotient: weighted pairs, codes with multiplicities (docs/method.md#flat-ba-quotient)


class CodeGroupState:
    """Bookkeeping of grouped codes inside :func:`fit_flat_weighted` (docs/method.md#flat-ba-quotient).

    Column C of the quotient problem stands for ``w[C]`` original codes with identical columns.
    ``floor`` (K_q,) is ``q_floor * w`` (the floor of one original code, summed); ``at_rep[C]`` counts
    the original codes of C whose pair is the representative of C's class; ``redecoded[C]`` is
    whether C's codes have had a medoid step (otherwise each keeps its initial pair).
    """

    def __init__(self, w, q_floor, at_rep):
        self.w = np.asarray(w, dtype=np.float64)
        self.floor = q_floor * self.w
        self.at_rep = np.asarray(at_rep, dtype=np.float64).copy()
        self.redecoded = np.zeros(self.w.shape[0], dtype=bool)

    def record(self, g, g_new, update) -> int:
        """The number of original codes whose pair the medoid step changes; updates the bookkeeping.

        An updated code moves to the representative of its new class: every original code of a
        group whose class changes moves, and of a group whose class stays, those not yet at the
        representative."""
        moved = update & (g_new != g)
        stayed = update & (g_new == g)
        n_changed = int(round(float(self.w[moved].sum() + (self.w[stayed] - self.at_rep[stayed]).sum())))
        self.at_rep[update] = self.w[update]
        self.redecoded |= update
        return n_changed


@dataclass(frozen=True)
class WeightedFit:
    """Result of :func:`fit_flat_weighted`: the unpruned fit on the quotient (docs/method.md#flat-ba-quotient).

    Attributes
    ----------
    encoder_q : (n_q, K_q) float64
        ``nu(z | x)`` of ONE original code z of quotient code C at a pair x of quotient pair j
        (rows satisfy ``sum_C w[C] encoder_q[j, C] = 1``).
    decoder_q : (K_q,) int64
        Quotient pair of each quotient code.
    code_weights : (K_q,) int64
        ``w[C]``, the number of original codes behind quotient code C.
    redecoded : (K_q,) bool
        The code has had a medoid step (its original codes sit at the representative pair).
    code_class, code_pairs : (K,) int64
        Quotient code and initial pair of every original code.
    choice_class : (n,) int64
        Quotient pair of every original pair.
    outer_iterations, inner_iterations, converged, objective, beta, objective_initial, inner_per_outer
        As in :class:`FlatFit` (the objective is that of the full problem).
    prune_threshold : float
        Applied by :func:`rdabs.rd.lift_weighted_fit` to the marginal of one original code.
    """

    encoder_q: np.ndarray
    decoder_q: np.ndarray
    code_weights: np.ndarray
    redecoded: np.ndarray
    code_class: np.ndarray
    code_pairs: np.ndarray
    choice_class: np.ndarray
    outer_iterations: int
    inner_iterations: int
    converged: bool
    objective: np.ndarray
    beta: float
    objective_initial: float
    inner_per_outer: np.ndarray
    prune_threshold: float

    @property
    def representatives(self) -> np.ndarray:
        """(n_q,) the lowest original pair of every quotient pair."""
        return representative_pairs(self.choice_class)

    @property
    def decoder_full(self) -> np.ndarray:
        """(K,) the decoder of the full problem: the representative of the code's quotient pair, or
        the code's initial pair if it was never re-decoded."""
        rep = self.representatives[self.decoder_q[self.code_class]]
        return np.where(self.redecoded[self.code_class], rep, self.code_pairs).astype(np.int64)


def representative_pairs(choice_class) -> np.ndarray:
    """(n_q,) the lowest original pair index of every quotient pair of ``choice_class`` (n,)."""
    cc = np.asarray(choice_class, dtype=np.int64)
    _, first = np.unique(cc, return_index=True)
    return first.astype(np.int64)


def check_choice_class(choice_class, n_q: int) -> np.ndarray:
    """``choice_class`` (n,) as int64: every quotient pair of ``0..n_q-1`` has a member, and the
    representatives (lowest members) increase with the quotient index (docs/method.md#flat-ba-quotient)."""
    cc = checks.index_array("choice_class", choice_class, n_q, kind="quotient pair index")
    cc = np.asarray(cc, dtype=np.int64)
    if cc.ndim != 1:
        raise ValueError(f"choice_class must be 1-D, got shape {cc.shape}")
    counts = np.bincount(cc, minlength=n_q)
    if (counts == 0).any():
        raise ValueError(f"choice_class: quotient pair {int(np.flatnonzero(counts == 0)[0])} has no member")
    if (np.diff(representative_pairs(cc)) <= 0).any():
        raise ValueError("choice_class: the representatives (lowest members) must increase with the quotient index")
    return cc


def _code_groups(choice_class, code_class, code_pairs, n_q):
    """Validated ``(code_class (K,), code_pairs (K,), w (K_q,), g_q (K_q,), at_rep (K_q,))``."""
    n = choice_class.shape[0]
    if code_class is None:
        code_class, code_pairs = choice_class.copy(), np.arange(n, dtype=np.int64)
    code_pairs = np.asarray(checks.index_array("code_pairs", code_pairs, n, kind="pair index"), dtype=np.int64)
    K = code_pairs.shape[0]
    code_class = checks.index_array("code_class", code_class, max(K, 1), shape=(K,), kind="quotient code index")
    code_class = np.asarray(code_class, dtype=np.int64)
    K_q = int(code_class.max()) + 1
    w = np.bincount(code_class, minlength=K_q)
    if (w == 0).any():
        raise ValueError(f"code_class: quotient code {int(np.flatnonzero(w == 0)[0])} has no original code")
    _, first = np.unique(code_class, return_index=True)
    g_q = choice_class[code_pairs[first]]
    if (choice_class[code_pairs] != g_q[code_class]).any():
        raise ValueError("the original codes of one quotient code must decode to pairs of one quotient pair")
    rep = representative_pairs(choice_class)
    at_rep = np.bincount(code_class, weights=(code_pairs == rep[g_q[code_class]]), minlength=K_q)
    return code_class, code_pairs, w, g_q.astype(np.int64), at_rep


def fit_flat_weighted(
    D_q,
    beta,
    *,
    choice_class,
    max_outer: int,
    max_inner: int,
    tol: float = 1e-6,
    code_class=None,
    code_pairs=None,
    init_encoder=None,
    outer_stop: str = "decoder",
    objective_eps: float = 1e-6,
    prune_threshold: float = 1e-4,
    q_floor: float = 1e-15,
    tie_rtol: float = 1e-9,
    log: Callable[[str], None] | None = None,
) -> WeightedFit:
    """:func:`fit_flat` of the full problem ``D = D_q[choice_class][:, choice_class]``, run on the quotient
    (docs/method.md#flat-ba-quotient).

    ``D_q`` (n_q, n_q) the quotient distortion; ``choice_class`` (n,) the quotient pair of every
    pair (:func:`check_choice_class`); the pair weights are ``mu_q = bincount(choice_class) / n``.
    Codes: cold start (``code_class`` None: one code per pair, ``K = n``, grouped by the class of its
    pair), or ``code_class`` (K,) and ``code_pairs`` (K,) (the quotient code and the initial pair of
    every original code) with ``init_encoder`` (n_q, K_q), the encoder of one original code of each
    quotient code (e.g. :func:`rdabs.rd.quotient_warm_start`). The tie rule is the lowest index
    (the only one that maps to the quotient). The other options are those of :func:`fit_flat`;
    lift the result with :func:`rdabs.rd.lift_weighted_fit`.
    """
    t0 = time.perf_counter()
    D_q, beta, opts = _check_flat_options(
        D_q,
        beta,
        max_outer,
        max_inner,
        tol,
        outer_stop,
        objective_eps,
        q_floor,
        prune_threshold,
        tie_rtol,
        "lowest",
        "D_q",
    )
    n_q = D_q.shape[0]
    cc = check_choice_class(choice_class, n_q)
    n = cc.shape[0]
    mu = np.bincount(cc, minlength=n_q) / n
    if (code_class is None) != (init_encoder is None) or (code_class is None) != (code_pairs is None):
        raise ValueError("code_class, code_pairs and init_encoder are given together (warm start) or not at all")
    code_class, code_pairs, w, g, at_rep = _code_groups(cc, code_class, code_pairs, n_q)
    K = code_pairs.shape[0]
    groups = CodeGroupState(w, opts.q_floor, at_rep)
    if init_encoder is None:
        nu0 = np.broadcast_to(np.float64(1.0 / K), (n_q, w.shape[0]))
        objective_initial = beta * float(np.sum(w * (mu @ D_q)[g]) / K)
        q0 = w / K
    else:
        nu0 = _weighted_encoder(init_encoder, mu, w)
        objective_initial = _weighted_objective(nu0, g, D_q, mu, w, beta)
        q0 = (mu @ nu0) * w
    state = _outer_loop(D_q, beta, mu, nu0, g, q0, objective_initial, opts, log, t0, groups)
    nu_q = np.empty((n_q, w.shape[0]))
    kernels.form_encoder(state.Kprev, state.a_prev, state.b_prev, nu_q)
    if not np.isfinite(nu_q).all():  # cannot happen for validated input; guard anyway
        raise FloatingPointError("fit_flat_weighted produced a non-finite encoder")
    return WeightedFit(
        nu_q, state.g.copy(), w.astype(np.int64), groups.redecoded.copy(), code_class, code_pairs, cc,
        len(state.objective), state.total_inner, state.converged, np.asarray(state.objective, dtype=np.float64),
        beta, objective_initial, np.asarray(state.inner_counts, dtype=np.int64), opts.prune_threshold,
    )  # fmt: skip


def _weighted_encoder(init_encoder, mu, w):
    """The warm encoder of one original code per quotient code, validated: ``sum_C w[C] nu[j, C] = 1``."""
    nu = checks.array("init_encoder", init_encoder, shape=(mu.shape[0], w.shape[0]), nonnegative=True)
    rs = nu @ w
    bad = np.abs(rs - 1.0) > checks.ROW_SUM_ATOL
    if bad.any():
        j = int(np.flatnonzero(bad)[0])
        raise ValueError(f"init_encoder row {j}: the weighted row sum is {rs[j]!r}, not 1")
    return np.ascontiguousarray(nu, dtype=np.float64)


def _weighted_objective(nu, g, D_q, mu, w, beta):
    """:func:`_explicit_objective` of the full problem from one original code per quotient code."""
    q = mu @ nu
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(nu > 0, nu / q[None, :], 1.0)
        info = float(np.sum((mu[:, None] * nu * np.log(ratio)) * w[None, :]))
    dist = float(np.sum((mu[:, None] * nu * D_q[:, g]) * w[None, :]))
    return info + beta * dist


def prune(nu_full, g_full, threshold: float = 1e-4, D=None):
    """Prune codes with marginal ``q(z) <= threshold`` and renormalise the rows (docs/method.md#pruning).

    Keeps codes with ``q(z) > threshold`` (strict); if none survives, keeps ``argmax q``. Rows whose
    kept mass is zero (only possible for extreme beta) are sent to their nearest kept
    representative under ``D`` (or the first kept code if ``D`` is None).

    ``nu_full`` (n, K) conditional laws (rows sum to 1 within :data:`rdabs.checks.ROW_SUM_ATOL`),
    ``g_full`` (K,) pair indices, ``threshold`` >= 0 (>= 1 keeps only ``argmax q``), ``D`` None or finite non-negative (n, n).
    Returns ``(encoder (n, K_active), decoder (K_active,), marginal (K_active,), kept (K_active,))``.
    """
    nu_full = checks.stochastic_rows("nu_full", nu_full)
    n, K = nu_full.shape
    g_full = checks.index_array("g_full", g_full, n, shape=(K,), kind="pair index")
    threshold = checks.real("threshold", threshold, minimum=0.0)
    if D is not None:
        D = checks.array("D", D, shape=(n, n), nonnegative=True)
    return _prune(nu_full, g_full, threshold, D)


def _prune(nu_full, g_full, threshold, D):
    n = nu_full.shape[0]
    q = nu_full.sum(axis=0) / n
    kept = np.flatnonzero(q > threshold)
    if kept.size == 0:
        kept = np.array([int(np.argmax(q))], dtype=np.int64)
    enc = nu_full[:, kept]
    rs = enc.sum(axis=1)
    bad = ~(rs > 0)
    if bad.any():
        dec = g_full[kept]
        rows = np.flatnonzero(bad)
        if D is not None:
            j = np.argmin(D[np.ix_(rows, dec)], axis=1)
        else:
            j = np.zeros(rows.size, dtype=np.int64)
        enc[rows] = 0.0
        enc[rows, j] = 1.0
        rs = enc.sum(axis=1)
    enc /= rs[:, None]  # enc is a copy (fancy indexing)
    decoder = g_full[kept].copy()
    marginal = enc.sum(axis=0) / n
    return enc, decoder, marginal, kept.astype(np.int64)
