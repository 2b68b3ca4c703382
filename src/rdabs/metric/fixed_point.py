"""Fixed-point state-action bisimulation metrics (paper App. C / App. G "Distortion"; docs/method.md#metric).

The pair metric is ``d_rho(x, y) = |r(x) - r(y)| + gamma * W_rho(P_x, P_y)`` (``x = (s, a)``,
``y = (u, b)`` the enabled choices, all pairs, across actions) for a state metric ``rho`` that is itself the fixed point
of ``rho = G(d_rho)`` with ``G`` one of the ground costs of :mod:`rdabs.metric.ground`
(``same_action``, ``matching``, ``hausdorff``). ``rho -> G(d_rho)`` is monotone and a
``gamma``-contraction in the sup norm, so the fixed point is unique.

Two iteration schemes (docs/method.md#metric-choices):

* ``iteration="rho"`` (Taxi, DoorKey, SysAdmin): ``rho_{k+1} = G(d_{rho_k})`` from ``rho_0 = 0``;
  stop at the first ``||rho_{k+1} - rho_k||_inf < tol`` (strict) or after ``max_iter`` updates;
  return the last iterate and form ``d = d_rho`` once, for all pairs, with zero diagonal.
* ``iteration="joint"`` (Four Rooms): Gauss-Seidel ``d_new = d_{rho_old}``, ``rho_new = G(d_new)``
  from ``d = 0, rho = 0``; change ``max(||d_new - d_old||, ||rho_new - rho_old||)``; the last ``d``
  and ``rho`` are returned.

Solvers for ``iteration="rho"``:

* ``"picard"``: the plain iteration above (the paper's SysAdmin 40-iterate metric needs it).
* ``"policy_iteration"`` (stochastic exact-OT path only): policy iteration over couplings. With
  one optimal transport plan ``zeta_xy`` fixed per distribution pair, ``T_zeta(rho) =
  G(|r(x)-r(y)| + gamma <zeta_xy, rho>)`` is a monotone ``gamma``-contraction and
  ``T = min_zeta T_zeta``. The plans are the optimal transport bases the pair solver keeps.
  Evaluate the plans (compiled sweeps of ``T_zeta``, no LP; to a hundredth of the round's residual
  while plans still change, to ``eval_tol`` once none did: modified policy iteration), re-solve all
  transports at the new ``rho`` warm from their plans (a plan still optimal costs one pricing pass),
  count the plans that strictly improve, repeat; when none improves after a tight evaluation,
  ``rho = T_zeta(rho) = T(rho)`` is the fixed point of ``T`` (an exactness certificate up to
  floating point). ``final_change`` is then the
  measured residual ``||T(rho) - rho||_inf``, evaluated with the freshly solved exact transports.
* ``"auto"``: policy iteration when the exact-OT path is used and the cap cannot bind (``max_iter``
  is at least the number of Picard updates the contraction bound needs to reach ``tol``); otherwise
  Picard (truncation semantics, e.g. SysAdmin's 40 iterates).

Wasserstein evaluation (``wasserstein=``): ``"deterministic"`` (successor lookup), ``"four_rooms_exact"``
(exact uniform-reset + sparse structure), ``"four_rooms_published"`` (the published defect, docs/method.md#four-rooms-w-published),
``"exact_ot"`` (the compiled network simplex of :mod:`rdabs.metric.transport` on every distinct
distribution pair, one per symmetry orbit, each pair's basis kept from one iteration to the next) and
``"auto"`` (deterministic rows -> successor lookup; every row uniform + <= 2 atoms -> exact structured
formula; otherwise exact OT).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from rdabs import conventions as cv
from rdabs.metric.deterministic import certify_deterministic, deterministic_successors
from rdabs.metric.four_rooms import StructuredW, uniform_sparse_structure
from rdabs.metric.ground import (
    compact_actions,
    ground_cost_code,
    has_mismatch,
    hausdorff_selection_rows,
    hausdorff_values_rows,
    label_set_ids,
    mirror_upper,
    mismatch_distance,
    pair_metric_from_table,
    pair_metric_from_values,
    row_major_pair,
    row_major_pair_jit,
    update_from_table,
    update_from_table_rows,
    update_hausdorff_compact,
    update_hausdorff_compact_rows,
    update_selected_rows,
)
from rdabs.metric.symmetry import distribution_maps, find_symmetries, orbit_codes
from rdabs.metric.transport import hausdorff_plans_rows
from rdabs.metric.wasserstein import PairSolver, check_threads, dedupe_distributions, max_plan_value
from rdabs.provenance import keyed_by

ITERATIONS = ("rho", "joint")
SOLVERS = ("auto", "picard", "policy_iteration")
# a round whose plans changed evaluates them to EVAL_RELATIVE * its residual (docs/method.md#policy-iteration)
EVAL_RELATIVE = 1e-2
# frozen-selection sweeps after each full evaluation sweep, at most (docs/method.md#frozen-selections)
FROZEN_SWEEPS = 50


@dataclass
class MetricResult:
    """Result of :func:`compute_metric`.

    ``d`` (n, n) pair metric on the choices (choice index ``x``; ``s*A + a`` in the full layout);
    ``rho`` (S, S) state metric; ``iterations``
    (updates, or policy-iteration rounds); ``final_change`` (last sup-norm change, or for policy
    iteration the residual ``||T(rho) - rho||``); ``converged`` (``final_change < tol``);
    ``max_d``; ``changes`` (per-iteration changes); ``info`` (solver details); ``rho_ground`` the
    state metric inside ``d``'s Wasserstein term, ``d = |dr| + gamma W_{rho_ground}`` (equal to ``rho``
    except for the joint iteration, whose ``d`` is built from the iterate before the last update). It
    defines the value class (1-Lipschitz w.r.t. ``rho_ground``) for which ``d`` is Bellman-compatible.
    """

    d: np.ndarray
    rho: np.ndarray
    iterations: int
    final_change: float
    converged: bool
    max_d: float
    changes: np.ndarray
    info: dict = field(default_factory=dict)
    rho_ground: np.ndarray | None = None

    def __post_init__(self):
        if self.rho_ground is None:
            self.rho_ground = self.rho


@njit(cache=True)
def _max_abs_diff_sub(T1, T2, used):
    m = 0.0
    for a in range(len(used)):
        i = used[a]
        for b in range(a + 1, len(used)):
            j = used[b]
            v = abs(T1[i, j] - T2[i, j])
            if v > m:
                m = v
    return m


@njit(cache=True, nogil=True)
def _fill_table_rows(vals, inv, D, i_lo, i_hi, T):
    """Rows ``i_lo <= i < i_hi`` of :func:`_fill_table` (each pair i < j written by the chunk owning i)."""
    ident = 1 if len(inv) == 0 else 0
    for i in range(i_lo, i_hi):
        T[i, i] = 0.0
        k = row_major_pair_jit(i, i + 1, D)  # pairs (i', j) with i' < i come first
        for j in range(i + 1, D):
            v = vals[inv[k]] if ident == 0 else vals[k]
            T[i, j] = v
            T[j, i] = v
            k += 1


@njit(cache=True, nogil=True)
def _fill_table(vals, inv, D):
    """(D, D) symmetric table from orbit values; ``inv`` enumerates the pairs i < j row by row (its
    orbit), an empty ``inv`` the identity (every pair its own orbit)."""
    T = np.empty((D, D))
    _fill_table_rows(vals, inv, D, 0, D, T)
    return T


def _orbit_pairs(D, maps):
    """The orbit representatives of the law pairs ``i < j`` of ``D`` laws under the symmetry maps
    ``maps``: ``(pi, pj, inv)``, with ``inv`` (D (D-1)/2,) the orbit of each pair in row-major order
    (docs/method.md#symmetry). Without maps every pair is its own orbit and the solver holds no pair
    list (:meth:`rdabs.metric.wasserstein.PairSolver.all_pairs`)."""
    I, J = np.triu_indices(D, 1)
    codes = orbit_codes(I, J, maps, D)
    del I, J
    reps, inv = np.unique(codes, return_inverse=True)
    return reps // D, reps % D, inv.ravel()


def _same_action_codes(idx, rg, choice_action, maps, D):
    """The orbit codes (sorted, unique) of the law pairs ``same_action`` compares: the laws of
    same-label choices of two states with equal label sets (``idx`` the law of each choice)."""
    lab = label_set_ids(rg, choice_action)
    k = np.diff(rg)
    ia_parts, ib_parts = [], []
    for g in np.unique(lab):
        members = np.flatnonzero(lab == g)
        if members.size < 2:
            continue
        s, u = members[np.triu_indices(members.size, 1)[0]], members[np.triu_indices(members.size, 1)[1]]
        off = np.arange(int(k[members[0]]))
        ia_parts.append((rg[s][:, None] + off[None, :]).ravel())
        ib_parts.append((rg[u][:, None] + off[None, :]).ravel())
    ia = idx[np.concatenate(ia_parts)] if ia_parts else np.zeros(0, np.int64)
    ib = idx[np.concatenate(ib_parts)] if ib_parts else np.zeros(0, np.int64)
    keep = ia != ib
    return np.unique(orbit_codes(ia[keep], ib[keep], maps, D))


def _pair_positions(codes, D, maps, solver):
    """Positions in the solver's pair list of the orbit codes ``codes`` (sorted, unique)."""
    if maps is None:  # every pair its own orbit, in row-major order
        return row_major_pair(codes // D, codes % D, D)
    reps = solver.pi.astype(np.int64) * D + solver.pj
    return np.searchsorted(reps, codes)


# ----------------------------------------------------------------------------------------------
# Wasserstein back ends: each provides idx (n,) into a (D, D) table T with
# d(x, y) = |r[x] - r[y]| + gamma * T[idx[x], idx[y]] over the choices x, y
# ----------------------------------------------------------------------------------------------


class _DeterministicBackend:
    kind = "deterministic"

    def __init__(self, succ):
        self.idx = succ
        self.used = np.unique(succ)
        self.info = {"w_path": "deterministic"}

    def table(self, rho, which="all"):
        return rho


class _StructuredBackend:
    def __init__(self, rows, idx, structure, S, defect):
        self.kind = "four_rooms_published" if defect else "four_rooms_exact"
        self.sw = StructuredW(structure, S, defect=defect)
        self.idx = np.ascontiguousarray(self.sw.remap[idx])
        self.used = np.arange(len(rows))
        self.info = {
            "w_path": self.kind,
            "distinct_distributions": int(len(rows)),
            "reset_weights": sorted({round(float(x), 12) for x in structure[0]}),
        }

    def table(self, rho, which="all"):
        return self.sw.table(rho)


def laws_in_choice_order(rows, idx):
    """``(rows', idx')``: the same laws renumbered in the order of the first choice that uses each
    (``rows'[idx'[x]] = rows[idx[x]]``), so that a state's options, and neighbouring states' ones,
    have neighbouring law ids and the sweeps read the law table and the plan store in order."""
    D = len(rows)
    first = np.full(D, len(idx), np.int64)
    np.minimum.at(first, idx, np.arange(len(idx), dtype=np.int64))
    order = np.argsort(first, kind="stable")
    new_id = np.empty(D, np.int64)
    new_id[order] = np.arange(D, dtype=np.int64)
    return np.ascontiguousarray(rows[order]), new_id[idx]


class OTBackend:
    kind = "exact_ot"

    def __init__(
        self,
        P,
        R,
        rows,
        idx,
        ground_cost,
        symmetry,
        row_groups,
        choice_action,
        log=None,
        reduce=True,
        state_metric=None,
        threads=1,
    ):
        rg = np.asarray(row_groups, dtype=np.int64)
        self.lg = _Logger(log) if log is not None else None  # progress lines of long solves (~10 s apart)
        D = len(rows)
        self.D = D
        self.idx = idx
        self.used = np.arange(D)
        group = find_symmetries(P, R, rg, choice_action, symmetry)
        if state_metric is not None:  # a fixed ground metric must itself be invariant (one-step use)
            group = [
                g
                for g in group
                if np.max(np.abs(state_metric[np.ix_(g[0], g[0])] - state_metric), initial=0.0) <= 1e-12
            ]
        maps = distribution_maps(group, idx, D, rg, choice_action) if len(group) > 1 else None
        if maps is None and len(group) > 1:
            group = group[:1]  # distribution ids not consistent under the group: do not reduce
        self.group_size = len(group)
        if maps is None:  # no symmetry reduction: the laws numbered by their first choice (locality)
            rows, idx = laws_in_choice_order(rows, idx)
            self.idx = idx
        if maps is None:  # every law pair its own orbit: no pair list, no orbit map
            self.inv = None
            self.solver = PairSolver.all_pairs(rows, reduce=reduce, threads=threads)
        else:
            pi, pj, self.inv = _orbit_pairs(D, maps)
            self.solver = PairSolver(rows, pi, pj, reduce=reduce, threads=threads)
            del pi, pj
        self.n_reps = self.solver.m
        self.history = []  # per solve call: phase and the solver's deterministic counts
        # the orbit pairs of the iteration (None: every one); same_action compares only some laws
        self.iter_subset = None
        if ground_cost == "same_action":
            sub = _pair_positions(_same_action_codes(idx, rg, choice_action, maps, D), D, maps, self.solver)
            self.iter_subset = None if len(sub) == self.n_reps else sub
        self.n_iter = self.n_reps if self.iter_subset is None else len(self.iter_subset)
        self.vals = None  # (n_reps,) the last values of table(), allocated at its first call
        self.vals_rho = None  # the rho at which self.vals were solved (identity check)
        self.info = {
            "w_path": "exact_ot",
            "distinct_distributions": int(D),
            "symmetry_group_size": self.group_size,
            "distribution_pairs": int(D * (D - 1) // 2),
            "orbit_pairs": int(self.n_reps),
            "orbit_pairs_iteration": int(self.n_iter),
        }
        if log is not None:
            log(
                f"metric: exact OT, {D} distinct distributions, symmetry group of order {self.group_size}, "
                f"{self.n_reps} orbit pairs ({self.n_iter} per iteration), mean reduced support "
                f"{[round(x, 1) for x in self.solver.mean_sizes()]}, basis store "
                f"{self.solver.nbytes / 2**20:.1f} MiB, {self.solver.threads} thread(s)"
            )

    def fill(self, vals_all):
        """The (D, D) table of the orbit values ``vals_all`` (n_reps,)."""
        pool = self.solver.pool
        inv = self.inv if self.inv is not None else np.zeros(0, np.int64)  # empty: pair k is orbit k
        if pool.threads == 1:
            return _fill_table(vals_all, inv, self.D)
        D = self.D
        T = np.empty((D, D))
        bounds = pool.bounds(D, weights=np.arange(D - 1, -1, -1))
        pool.run(_fill_table_rows, bounds, lambda lo, hi: (vals_all, inv, D, lo, hi, T))
        return T

    def solve(self, rho, sub, phase, out=None, improved_thr=None):
        """Exact W at ``rho`` for the orbit pairs ``sub`` (None: every one), warm from their stored
        bases, into ``out`` if given; the call's counts (pairs, simplex solves, cold solves, pairs
        that pivoted, pivots, pricing skipped) go to ``history``. ``self.improved`` is then the number
        of pairs whose value is below the stored plan's by more than ``improved_thr``
        (:meth:`rdabs.metric.wasserstein.PairSolver.solve`; 0 when ``improved_thr`` is None)."""
        n = self.n_reps if sub is None else len(sub)
        vals = np.empty(n) if out is None else out
        if not np.any(rho):  # W_0 = 0 for every pair: nothing to solve, no basis worth keeping
            vals[:] = 0.0
            stats = {"pairs": int(n), "simplex": 0, "cold": 0, "pivoted": 0, "pivots": 0, "skipped": 0}
        else:
            self.solver.solve(rho, subset=sub, progress=self._progress(phase), out=vals, improved_thr=improved_thr)
            stats = dict(self.solver.last)
        self.improved = int(stats.pop("improved", 0))
        self.history.append({"phase": phase, **stats})
        return vals

    def improvement_threshold(self, rho):
        """``1e-12 * max(1, max value)`` over the stored plans of the iteration's pairs at ``rho``,
        the value the plans had before the round's solve (docs/method.md#policy-iteration)."""
        return 1e-12 * max(1.0, max_plan_value(self.solver, rho, self.iter_subset) if np.any(rho) else 0.0)

    def release(self):
        """The solves are over: drop the solver's supports and plans before ``d`` is formed."""
        self.solver.release()

    def _progress(self, phase):
        """``progress(done, total)`` for :meth:`PairSolver.solve`: a log line at most every ~10 s."""
        lg = self.lg
        if lg is None:
            return None
        t0 = lg.elapsed()
        return lambda done, total: lg(f"metric: {phase}: transports solved {done}/{total} ({lg.elapsed() - t0:.1f}s)")

    def table(self, rho, which="iter", phase=""):
        full = which == "all" or self.iter_subset is None
        if self.vals is None:
            self.vals = np.full(self.n_reps, np.nan)
        if full and self.vals_rho is rho:
            return self.fill(self.vals)  # already solved at this very rho
        if full:
            self.solve(rho, None, phase, out=self.vals)
        else:
            self.vals[self.iter_subset] = self.solve(rho, self.iter_subset, phase)
        self.vals_rho = rho if full else None
        return self.fill(self.vals)

    def progress(self):
        """``re-solved x/y pairs, z pivots`` for the last solve call (log lines)."""
        h = self.history[-1]
        return f"pairs re-solved {h['pivoted']}/{h['pairs']} pivots {h['pivots']} pricing skipped {h['skipped']}"

    def hausdorff_sweep(self, rho, cnt, oidx, orew, gamma, bounds):
        """``T_zeta(rho)`` for ``hausdorff`` read straight from the plan store, with its selections
        ``(ks, sel_c)`` (:func:`rdabs.metric.transport.hausdorff_plans_rows` over the state rows
        ``bounds``; every law pair its own orbit, row-major)."""
        S, sv = rho.shape[0], self.solver
        out, ks, sel_c = np.empty((S, S)), np.empty(S * (S - 1) // 2, np.int64), np.empty(S * (S - 1) // 2)
        args = (rho, cnt, oidx, orew, gamma, self.D, sv.store)
        sv.pool.run(hausdorff_plans_rows, bounds, lambda lo, hi: (*args, lo, hi, out, ks, sel_c))
        return out, (ks, sel_c)


# ----------------------------------------------------------------------------------------------


def _deterministic_path(P, R, row_groups, choice_action, wasserstein, ground_cost, symmetry, log, threads):
    """``wasserstein="deterministic"``: successor lookup; every row of ``P`` must be a point mass."""
    succ = deterministic_successors(P)
    if succ is None:
        raise ValueError(
            "wasserstein='deterministic' needs point-mass transitions, but some row of P is not a point mass"
        )
    return _DeterministicBackend(succ)


def _structured_path(P, R, row_groups, choice_action, wasserstein, ground_cost, symmetry, log, threads):
    """``wasserstein="four_rooms_exact"`` / ``"four_rooms_published"``: the structured closed form
    (docs/method.md#four-rooms-w); every next-state law must be a uniform reset plus <= 2 atoms."""
    rows, idx = dedupe_distributions(P)
    st = uniform_sparse_structure(rows)
    if st is None:
        raise ValueError(
            f"wasserstein={wasserstein!r} needs every next-state law to be a uniform reset "
            "plus at most two atoms, which P does not have"
        )
    return _StructuredBackend(rows, idx, st, P.shape[1], defect=(wasserstein == "four_rooms_published"))


def _exact_ot_path(P, R, row_groups, choice_action, wasserstein, ground_cost, symmetry, log, threads):
    """``wasserstein="exact_ot"``: exact transport per distinct distribution pair."""
    rows, idx = dedupe_distributions(P)
    return OTBackend(P, R, rows, idx, ground_cost, symmetry, row_groups, choice_action, log=log, threads=threads)


def _auto_path(P, R, row_groups, choice_action, wasserstein, ground_cost, symmetry, log, threads):
    """``wasserstein="auto"``: the deterministic path where ``P`` allows it, else the exact structured
    closed form where the laws allow it, else exact transport."""
    succ = deterministic_successors(P)
    if succ is not None:
        return _DeterministicBackend(succ)
    rows, idx = dedupe_distributions(P)
    st = uniform_sparse_structure(rows)
    if st is not None:
        return _StructuredBackend(rows, idx, st, P.shape[1], defect=False)
    return OTBackend(P, R, rows, idx, ground_cost, symmetry, row_groups, choice_action, log=log, threads=threads)


WASSERSTEIN_PATHS = keyed_by(
    "wasserstein",
    {
        "auto": _auto_path,
        "deterministic": _deterministic_path,
        "four_rooms_exact": _structured_path,
        "four_rooms_published": _structured_path,
        "exact_ot": _exact_ot_path,
    },
)
"""``wasserstein`` mode -> the function that builds its backend. A dispatch table: a metric job's
code hash counts the path of its own mode (docs/pipeline.md#code-hashes)."""
WASSERSTEIN_MODES = tuple(WASSERSTEIN_PATHS)


def _select_backend(P, R, row_groups, choice_action, wasserstein, ground_cost, symmetry, log, threads=1):
    """The Wasserstein back end for the dense ``(n, S)`` block ``P`` and rewards ``R`` ``(n,)``."""
    if wasserstein not in WASSERSTEIN_PATHS:
        raise ValueError(f"wasserstein must be one of {list(WASSERSTEIN_PATHS)}, got {wasserstein!r}")
    return WASSERSTEIN_PATHS[wasserstein](
        P, R, row_groups, choice_action, wasserstein, ground_cost, symmetry, log, threads
    )


def _picard_bound_iterations(R, gamma, tol, mismatch=None):
    """Updates after which the contraction bound guarantees ``||rho_{k+1} - rho_k|| < tol``
    (``mismatch``: the value of mismatched state pairs, if there are any; it bounds the first change)."""
    span = float(np.max(R) - np.min(R))
    if mismatch is not None:
        span = max(span, float(mismatch))
    if span <= 0.0 or gamma <= 0.0:
        return 2
    return int(math.ceil(math.log(tol / span) / math.log(gamma))) + 2


def _make_update(idx, R, rg, lab, gamma, code, mismatch, pool=None):
    """``T -> G(d_T)`` for the table convention (hausdorff merges duplicate per-state options);
    ``idx`` (n,), ``R`` (n,), ``rg`` the row groups, ``lab`` the label-set id of each state,
    ``mismatch`` the value of state pairs the ground cost cannot compare.

    ``pool`` (a :class:`rdabs.metric.wasserstein.ThreadChunks`) spreads the state rows over its
    threads; every entry is computed as in the serial update, so the result is the same."""
    S = rg.size - 1
    threaded = pool is not None and pool.threads > 1
    bounds = pool.bounds(S, weights=np.arange(S - 1, -1, -1)) if threaded else None
    if code == 2:
        cnt, oidx, orew = compact_actions(idx, R, rg)
        if int(cnt.max(initial=0)) < oidx.shape[1]:
            if not threaded:
                return lambda T: update_hausdorff_compact(T, cnt, oidx, orew, gamma)

            def update_compact(T):
                out = np.empty((S, S))
                pool.run(update_hausdorff_compact_rows, bounds, lambda lo, hi: (T, cnt, oidx, orew, gamma, lo, hi, out))
                return out

            return update_compact
    if not threaded:
        return lambda T: update_from_table(T, idx, R, rg, lab, gamma, code, mismatch)

    def update(T):
        out = np.empty((S, S))
        pool.run(
            update_from_table_rows, bounds, lambda lo, hi: (T, idx, R, rg, lab, gamma, code, mismatch, lo, hi, out)
        )
        return out

    return update


def _pool(backend):
    """The exact-OT back end's thread pool (None for the other back ends, which need none)."""
    return backend.solver.pool if backend.kind == "exact_ot" else None


class _Logger:
    def __init__(self, log, every_s=10.0):
        self.log = log
        self.t0 = time.perf_counter()
        self.last = -1e9
        self.every_s = every_s

    def elapsed(self):
        return time.perf_counter() - self.t0

    def __call__(self, msg, force=False):
        if self.log is None:
            return
        now = self.elapsed()
        if force or now - self.last >= self.every_s:
            self.last = now
            self.log(f"{msg} elapsed {now:.1f}s")


def compute_metric(
    P,
    R,
    gamma,
    *,
    row_groups,
    choice_action,
    ground_cost: str = "hausdorff",
    tol: float = 1e-9,
    max_iter: int = 100_000,
    iteration: str = "rho",
    wasserstein: str = "auto",
    symmetry="auto",
    solver: str = "auto",
    certify: bool = False,
    threads: int = 1,
    log=None,
) -> MetricResult:
    """Fixed-point state-action bisimulation metric ``d`` and its ground state metric ``rho``.

    Parameters follow docs/method.md#metric-choices: ``P`` the ``(n, S)`` choice-by-state matrix (canonical
    CSR, :mod:`rdabs.conventions`; the metric asks for its dense block), ``R`` (n,), ``gamma``,
    ``row_groups`` (S+1,) and ``choice_action`` (n,) the layout of the choices; ``ground_cost`` in
    {``same_action``, ``matching``, ``hausdorff``} (on the choices of each state; a pair of states the
    ground cost cannot compare is at the metric's upper bound, :func:`rdabs.metric.ground.mismatch_distance`); stop at a sup-norm change ``< tol`` or after
    ``max_iter`` updates; ``iteration`` in {``rho``, ``joint``}; ``wasserstein`` in
    {``auto``, ``deterministic``, ``four_rooms_exact``, ``four_rooms_published``, ``exact_ot``};
    ``symmetry`` ``auto`` / ``none`` / list of ``(sigma, tau)`` (exact-OT path only, verified);
    ``solver`` in {``auto``, ``picard``, ``policy_iteration``}; ``certify`` (deterministic path,
    ``iteration="rho"``): after Picard has converged, replace the last iterate by the exact fixed point
    of the selections and verify it with one more update (``info["certified"]``; ``final_change`` is
    then that verification residual) - off by default because the paper profile returns the last
    iterate; ``threads`` (exact-OT path) the number of threads the independent per-pair transport
    solves of each round run on (the result is byte-identical for any value); ``log`` an optional
    callable for progress lines. Returns a :class:`MetricResult` (``d`` is (n, n) over the choices).

    On the exact-OT path every pair keeps its optimal transport basis between iterations, and each
    iteration re-prices it under the new ``rho`` and pivots only where it stopped being optimal
    (:class:`rdabs.metric.wasserstein.PairSolver`). ``info["transport"]`` lists, per solve call,
    its phase, the pairs solved, the simplex solves among them, the cold (first) solves, the pairs
    that needed at least one pivot and the pivots in all.
    """
    P, R, gamma, rg, ca, code, tol, max_iter, threads = _check_metric_args(
        P, R, gamma, row_groups, choice_action, ground_cost, tol, max_iter, iteration, solver, symmetry, threads
    )
    lg = _Logger(log)
    t0 = time.perf_counter()
    lab = label_set_ids(rg, ca)
    mismatch = mismatch_distance(R, gamma)
    lay = (rg, lab, mismatch)
    Pd = cv.dense_transitions(P)  # the distinct laws and their transport supports are dense rows
    backend = _select_backend(Pd, R, rg, ca, wasserstein, ground_cost, symmetry, log, threads=threads)
    del Pd
    use_pi = _use_policy_iteration(solver, backend, iteration, max_iter, R, gamma, tol, mismatch, rg, ca, ground_cost)
    info = dict(backend.info)
    if has_mismatch(rg, ca, ground_cost):
        info["mismatch_distance"] = mismatch
    info.update(
        {
            "ground_cost": ground_cost,
            "iteration": iteration,
            "tol": tol,
            "max_iter": max_iter,
            "solver": "policy_iteration" if use_pi else "picard",
        }
    )
    if use_pi:
        rho, d, its, final, changes, extra = _policy_iteration(backend, R, lay, gamma, code, tol, max_iter, lg)
    elif iteration == "rho":
        rho, d, its, final, changes, extra = _picard_rho(
            backend, R, lay, gamma, code, tol, max_iter, lg, certify=bool(certify)
        )
    else:
        rho, d, its, final, changes, extra = _picard_joint(backend, R, lay, gamma, code, tol, max_iter, lg)
    rho_ground = extra.pop("rho_ground", None)
    info.update(extra)
    if backend.kind == "exact_ot":
        _add_transport_info(info, backend)
    info["seconds"] = time.perf_counter() - t0
    return _metric_result(d, rho, its, final, changes, info, rho_ground, tol, use_pi, gamma, ground_cost, backend, lg)


def _check_metric_args(
    P, R, gamma, row_groups, choice_action, ground_cost, tol, max_iter, iteration, solver, symmetry, threads
):
    """Validated arguments of :func:`compute_metric` (docs/method.md#metric-choices), checked in order.

    Returns ``(P canonical (n, S), R (n,), gamma, row_groups (S+1,), choice_action (n,), ground-cost code, tol, max_iter, threads)``."""
    ca = np.asarray(choice_action)
    A = int(ca.max()) + 1 if ca.size and np.issubdtype(ca.dtype, np.integer) else 1
    P = cv.canonical_transitions(P, where="compute_metric")
    cv.validate_mdp(P, R, gamma, row_groups, choice_action, n_actions=A, where="compute_metric")
    rg, ca = cv.validate_layout(row_groups, choice_action, A)
    R = np.ascontiguousarray(R, dtype=np.float64)
    gamma = float(gamma)
    code = ground_cost_code(ground_cost)
    if iteration not in ITERATIONS:
        raise ValueError(f"iteration must be one of {list(ITERATIONS)}, got {iteration!r}")
    if solver not in SOLVERS:
        raise ValueError(f"solver must be one of {list(SOLVERS)}, got {solver!r}")
    try:
        tol = float(tol)
    except (TypeError, ValueError):
        raise ValueError(f"tol must be a positive number, got {tol!r}") from None
    if not (tol > 0.0) or not np.isfinite(tol):
        raise ValueError(f"tol must be a positive number, got {tol!r}")
    try:  # int(nan) and int("x") raise a ValueError that would not name the argument
        ok = not isinstance(max_iter, bool) and int(max_iter) == max_iter and max_iter >= 1
    except (TypeError, ValueError, OverflowError):
        ok = False
    if not ok:
        raise ValueError(f"max_iter must be an integer >= 1, got {max_iter!r}")
    max_iter = int(max_iter)
    if not (isinstance(symmetry, str) and symmetry in ("auto", "none")) and isinstance(symmetry, str):
        raise ValueError(f"symmetry must be 'auto', 'none' or a list of (sigma, tau), got {symmetry!r}")
    threads = check_threads(threads)
    return P, R, gamma, rg, ca, code, tol, max_iter, threads


def _use_policy_iteration(solver, backend, iteration, max_iter, R, gamma, tol, mismatch, rg, ca, ground_cost):
    """Whether the fixed point is found by policy iteration (docs/method.md#policy-iteration) rather than Picard."""
    use_pi = False
    if solver == "policy_iteration":
        if backend.kind != "exact_ot" or iteration != "rho":
            raise ValueError(
                "solver='policy_iteration' needs iteration='rho' and the exact-OT Wasserstein path "
                f"(got iteration={iteration!r}, Wasserstein path {backend.kind!r})"
            )
        use_pi = True
    elif solver == "auto":
        use_pi = (
            backend.kind == "exact_ot"
            and iteration == "rho"
            and max_iter
            >= _picard_bound_iterations(R, gamma, tol, mismatch if has_mismatch(rg, ca, ground_cost) else None)
        )
    return use_pi


def _add_transport_info(info, backend):
    """The exact-OT back end's solve counts into ``info`` (docs/method.md#exact-ot); closes its thread pool."""
    info["lp_solves"] = int(backend.solver.n_lp)
    info["transport_cold_solves"] = int(sum(h["cold"] for h in backend.history))
    info["transport_pivots"] = int(sum(h["pivots"] for h in backend.history))
    info["transport"] = backend.history
    backend.solver.close()


def _metric_result(d, rho, its, final, changes, info, rho_ground, tol, use_pi, gamma, ground_cost, backend, lg):
    """The :class:`MetricResult`, with the distance bound to the fixed point (docs/method.md#fixed-point-error)."""
    converged = bool(final < tol)
    # distance to the true fixed point (contraction): a Picard change c = ||rho_k - rho_{k-1}|| gives
    # ||rho_k - rho*|| <= gamma c / (1 - gamma); a residual r = ||T(rho) - rho|| gives <= r / (1 - gamma)
    residual_based = use_pi or bool(info.get("certified"))
    info["fixed_point_error_bound"] = float((1.0 if residual_based else gamma) * final / (1.0 - gamma))
    max_d = float(d.max()) if d.size else 0.0
    lg(
        f"metric: done ({info['solver']}, {ground_cost}, W={backend.kind}) iterations {its} final change "
        f"{final:.3e} converged {converged} max_d {max_d:.6g}",
        force=True,
    )
    return MetricResult(
        d=d,
        rho=rho,
        iterations=int(its),
        final_change=float(final),
        converged=converged,
        max_d=max_d,
        changes=np.asarray(changes, dtype=np.float64),
        info=info,
        rho_ground=rho_ground,
    )


def _picard_rho(backend, R, lay, gamma, code, tol, max_iter, lg, certify=False):
    rg, lab, mismatch = lay
    S = rg.size - 1
    rho = np.zeros((S, S))
    changes = []
    update = _make_update(backend.idx, R, rg, lab, gamma, code, mismatch, pool=_pool(backend))
    ot = backend.kind == "exact_ot"
    for k in range(max_iter):
        T = backend.table(rho, "iter", phase=f"iteration {k}") if ot else backend.table(rho, "iter")
        rho_new = update(T)
        ch = float(np.max(np.abs(rho_new - rho))) if S > 1 else 0.0
        rho = rho_new
        changes.append(ch)
        lg(f"metric: iteration {k} change {ch:.3e}" + (f" {backend.progress()}" if ot else ""), force=(k == 0))
        if ch < tol:
            break
    final = changes[-1]
    extra = {"stop_iteration": len(changes) - 1}
    if certify:
        extra["certified"] = False
        if backend.kind == "deterministic" and final < tol:
            ex, res, ok = certify_deterministic(rho, backend.idx, R, rg, lab, gamma, code, mismatch, update)
            if ok:
                extra.update(
                    {
                        "certified": True,
                        "picard_final_change": final,
                        "certificate_shift": float(np.max(np.abs(ex - rho), initial=0.0)),
                    }
                )
                rho, final = ex, res
            lg(f"metric: exactness certificate {'verified' if ok else 'not obtained'}", force=True)
    T = backend.table(rho, "all", phase="final") if ot else backend.table(rho, "all")
    if ot:
        lg(f"metric: final transports at the last iterate, {backend.progress()}", force=True)
    d = pair_metric_from_table(T, backend.idx, R, gamma)
    return rho, d, len(changes), final, changes, extra


def _picard_joint(backend, R, lay, gamma, code, tol, max_iter, lg):
    rg, lab, mismatch = lay
    S = rg.size - 1
    rho = np.zeros((S, S))
    T_old = None
    changes = []
    r = R.ravel()
    dr = float(r.max() - r.min()) if r.size else 0.0
    T = None
    update = _make_update(backend.idx, R, rg, lab, gamma, code, mismatch, pool=_pool(backend))
    ot = backend.kind == "exact_ot"
    for k in range(max_iter):
        rho_ground = rho
        T = backend.table(rho, "all", phase=f"iteration {k}") if ot else backend.table(rho, "all")
        if T_old is None:
            # d_old = 0: ||d_new|| = max_{x<y} |r(x)-r(y)| + gamma T  (T = W_0 = 0 at rho = 0)
            dch = dr + gamma * float(np.max(T)) if T.size else dr
        else:
            dch = gamma * float(_max_abs_diff_sub(T, T_old, backend.used))
        rho_new = update(T)
        ch = max(dch, float(np.max(np.abs(rho_new - rho))) if S > 1 else 0.0)
        rho = rho_new
        T_old = T  # never mutated in place
        changes.append(ch)
        lg(f"metric: iteration {k} change {ch:.3e}" + (f" {backend.progress()}" if ot else ""), force=(k == 0))
        if ch < tol:
            break
    d = pair_metric_from_table(T, backend.idx, R, gamma)
    return rho, d, len(changes), changes[-1], changes, {"stop_iteration": len(changes) - 1, "rho_ground": rho_ground}


class FrozenSweeps:
    """Sweeps ``rho <- T_{zeta,sigma}(rho)`` with the stored plans ``zeta`` and the Hausdorff
    selections ``sigma`` of a full sweep both fixed (docs/method.md#frozen-selections): each state
    pair reads the one stored plan its selected option pair uses, a CSR row of about ``m + k - 1``
    arcs, instead of every law pair's plan. Applies to the exact-OT back end when every law pair is
    its own orbit and in the iteration, with the ``hausdorff`` ground cost.

    When no law belongs to the options of two states (:attr:`fused`), the full sweeps are made here
    too, without the ``(D, D)`` table of plan values (:meth:`full_sweep`)."""

    def __init__(self, backend, R, rg, gamma):
        self.cnt, self.oidx, self.orew = compact_actions(backend.idx, R, rg)
        self.backend, self.solver, self.D, self.gamma = backend, backend.solver, backend.D, float(gamma)
        self.S = rg.size - 1
        self.bounds = self.solver.pool.bounds(self.S, weights=np.arange(self.S - 1, -1, -1))
        opts = np.arange(self.oidx.shape[1])[None, :] < self.cnt[:, None]
        laws, owners = self.oidx[opts], np.repeat(np.arange(self.S), self.cnt)
        self.fused = len(np.unique(laws)) == len(np.unique(owners * self.D + laws))
        self._rows = None  # the last batch's plan rows, while the plans are those it read

    def new_plans(self):
        """The stored plans have changed (a new round): forget the last batch's plan rows."""
        self._rows = None

    @staticmethod
    def applies(backend, code):
        """Whether the frozen sweeps apply: exact OT, ``hausdorff`` (code 2), no orbit reduction."""
        return backend.kind == "exact_ot" and code == 2 and backend.inv is None and backend.iter_subset is None

    def full_sweep(self, rho):
        """``(T_zeta(rho), (ks, sel_c))``: the update at the stored plans, the bits of the table
        path, and its selections as :meth:`selection` gives them, from the plan store directly."""
        return self.backend.hausdorff_sweep(rho, self.cnt, self.oidx, self.orew, self.gamma, self.bounds)

    def selection(self, T):
        """``(ks, sel_c)``: per state pair ``s < u`` (flat, row-major) the pair index of the law pair
        its selected options use at ``T`` (-1 for equal laws) and the reward term ``|r(x) - r(y)|``."""
        S, D = self.S, self.D
        npairs = S * (S - 1) // 2
        sel_i, sel_j, sel_c = np.empty(npairs, np.int64), np.empty(npairs, np.int64), np.empty(npairs)
        args = (T, self.cnt, self.oidx, self.orew, self.gamma)
        self.solver.pool.run(hausdorff_selection_rows, self.bounds, lambda lo, hi: (*args, lo, hi, sel_i, sel_j, sel_c))
        i, j = np.minimum(sel_i, sel_j), np.maximum(sel_i, sel_j)
        return np.where(i == j, -1, row_major_pair(i, j, D)), sel_c

    def values_update(self, vals):
        """The update at the table of the law-pair values ``vals`` (n_reps,), the bits of the table
        path, without the ``(D, D)`` table (:func:`rdabs.metric.ground.hausdorff_values_rows`)."""
        out = np.empty((self.S, self.S))
        args = (vals, self.D, self.cnt, self.oidx, self.orew, self.gamma)
        self.solver.pool.run(hausdorff_values_rows, self.bounds, lambda lo, hi: (*args, lo, hi, out))
        return out

    def __call__(self, sel, rho, stop, max_sweeps):
        """``max_sweeps`` sweeps (fewer if a change is at most ``stop``) from ``rho`` with the
        selections ``sel = (ks, sel_c)``, on the upper triangle (mirrored at the end); returns
        ``(rho', sweeps)``."""
        g, pool = self.gamma, self.solver.pool
        ks, sel_c = sel
        ptr, col, val = self.solver.plan_rows(ks, upper=True, previous=self._rows)
        self._rows = (ks, ptr, col, val)  # the next batch with these plans copies its unchanged rows
        a, b = rho, np.empty_like(rho)
        change = np.zeros(self.S)
        for sweep in range(max_sweeps):
            pool.run(
                update_selected_rows,
                self.bounds,
                lambda lo, hi, a=a, b=b: (a, sel_c, ptr, col, val, g, lo, hi, b, change),
            )
            a, b = b, (np.empty_like(rho) if a is rho else a)  # never overwrite the caller's rho
            if float(change.max(initial=0.0)) <= stop:
                break
        mirror_upper(a)
        return a, sweep + 1


def _evaluate_plans(backend, update, rho, vals_all, round_tol, phase, lg, max_sweeps, frozen=None):
    """Sweeps ``rho <- T_zeta(rho)`` with the stored plans until the change is at most
    ``max(round_tol, 1e-14 * max(1, max rho))`` (the floating-point floor of the current scale) or
    ``max_sweeps`` were made; ``vals_all`` (n_reps,) is the orbit-value buffer it may overwrite.

    With ``frozen`` (a :class:`FrozenSweeps`), a batch of frozen-selection sweeps follows each sweep
    (``FROZEN_SWEEPS`` at first; halved, to at least 1, after a restart, doubled after a kept batch),
    and the sweep after them, ``T_zeta(y)``, is kept only if it raised no entry of ``y`` by more than
    the floor; otherwise ``rho`` restarts from ``min(z, T_zeta(y) + gamma up / (1 - gamma))`` (``z`` the
    sweep before the batch, ``up`` the largest rise), which again satisfies ``T_zeta(rho) <= rho``
    (docs/method.md#frozen-selections). Returns ``(rho, sweeps, last change, frozen sweeps, restarts)``."""
    solver, sub = backend.solver, backend.iter_subset
    S = rho.shape[0]
    direct = backend.inv is None and sub is None
    n_frozen = restarts = 0
    depth = (
        FROZEN_SWEEPS if frozen is not None else 0
    )  # frozen sweeps per batch: halved on a restart (at least 1), doubled when kept
    top = None  # the sweep before the last frozen sweeps (T_zeta(top) <= top), or None
    for sw in range(max_sweeps):
        T = sel = None
        if frozen is not None and frozen.fused:  # the update and its selections with no (D, D) table
            rho_new, sel = frozen.full_sweep(rho)
        else:
            if direct:  # every pair its own orbit and in the iteration: the plan values straight into the table
                T = solver.plan_table(rho, backend.D)
            else:
                vals_all[slice(None) if sub is None else sub] = solver.plan_values(rho, sub)
                T = backend.fill(vals_all)
            rho_new = update(T)
        ch = float(np.max(np.abs(rho_new - rho))) if S > 1 else 0.0
        if top is not None:
            up = float(np.max(rho_new - rho))
            if up > 1e-14 * max(1.0, float(rho.max(initial=0.0))):  # the frozen sweeps went below T_zeta's fixed point
                rho = np.minimum(top, rho_new + frozen.gamma * up / (1.0 - frozen.gamma))
                np.fill_diagonal(rho, 0.0)
                top, restarts, depth = None, restarts + 1, max(1, depth // 2)
                lg(f"metric: {phase} evaluation sweep {sw + 1} rise {up:.3e}: restart")
                continue
        if top is not None:
            depth = min(FROZEN_SWEEPS, 2 * depth)
        rho = rho_new
        lg(f"metric: {phase} evaluation sweep {sw + 1} change {ch:.3e}")
        stop = max(round_tol, 1e-14 * max(1.0, float(rho.max(initial=0.0))))
        if ch <= stop:
            break
        top = None
        if depth > 0:
            top = rho
            rho, k = frozen(sel if sel is not None else frozen.selection(T), rho, 0.5 * stop, depth)
            n_frozen += k
        del T, sel
    if frozen is not None:
        frozen.new_plans()  # not held through the next round's solves (nor read by the next evaluation)
    return rho, sw + 1, ch, n_frozen, restarts


def _policy_iteration(backend, R, lay, gamma, code, tol, max_rounds, lg, max_sweeps=100_000):
    """Policy iteration over couplings; the plans are the transport bases the solver keeps per pair.

    Each round re-solves every pair warm from its plan at the current ``rho`` (a plan that is still
    optimal costs one pricing pass and no pivot), counts the plans that strictly improve (value
    below the old plan's value at ``rho`` by more than ``1e-12 * max(1, max value)``) and evaluates
    the plans by sweeps ``rho <- T_zeta(rho)``: to ``eval_tol`` (tight) when none improved, else to
    ``max(eval_tol, EVAL_RELATIVE * residual)``. It stops when no plan improves after a tight
    evaluation (docs/method.md#policy-iteration).
    """
    rg, lab, mismatch = lay
    S = rg.size - 1
    sub = backend.iter_subset  # None: every orbit pair
    update = _make_update(backend.idx, R, rg, lab, gamma, code, mismatch, pool=_pool(backend))
    frozen = FrozenSweeps(backend, R, rg, gamma) if FROZEN_SWEEPS > 0 and FrozenSweeps.applies(backend, code) else None
    # rho_0 = M off the diagonal, the metric's upper bound: T(rho_0) <= rho_0, kept by every round
    rho = np.full((S, S), mismatch)
    np.fill_diagonal(rho, 0.0)
    changes, sweeps_per_round, improved_per_round, tol_per_round, frozen_per_round = [], [], [], [], []
    eval_tol = max(1e-15, min(tol, 1e-6) * (1.0 - gamma) * 1e-3)
    vals_all = np.full(backend.n_reps, np.nan)
    residual = float("inf")
    rounds = 0
    tight = certified = False  # tight: the last evaluation went to eval_tol
    for rnd in range(max_rounds):
        rounds = rnd + 1
        # a plan improves if its new value is below its value before by more than thr (round 0: all new)
        thr = backend.improvement_threshold(rho) if rnd > 0 else None
        vals_opt = backend.solve(rho, sub, f"round {rnd}", out=vals_all if sub is None else None, improved_thr=thr)
        if sub is not None:
            vals_all[sub] = vals_opt
        del vals_opt
        n_imp = backend.n_iter if rnd == 0 else backend.improved
        rho_T = frozen.values_update(vals_all) if frozen is not None else update(backend.fill(vals_all))
        residual = float(np.max(np.abs(rho_T - rho))) if S > 1 else 0.0
        del rho_T
        changes.append(residual)
        improved_per_round.append(n_imp)
        lg(
            f"metric: policy-iteration round {rnd} residual {residual:.3e} improved plans {n_imp} {backend.progress()}",
            force=True,
        )
        if (rnd > 0 and n_imp == 0 and tight) or residual == 0.0:
            certified = True
            break
        # evaluate the fixed plans: rho <- fixed point of T_zeta (monotone gamma-contraction), to
        # eval_tol when no plan improved (the certifying evaluation), else to EVAL_RELATIVE * residual
        round_tol = eval_tol if rnd > 0 and n_imp == 0 else max(eval_tol, EVAL_RELATIVE * residual)
        tight = round_tol == eval_tol
        rho, sweeps, ch, n_frz, n_rst = _evaluate_plans(
            backend, update, rho, vals_all, round_tol, f"round {rnd}", lg, max_sweeps, frozen
        )
        sweeps_per_round.append(sweeps)
        tol_per_round.append(round_tol)
        frozen_per_round.append([n_frz, n_rst])
        lg(
            f"metric: evaluation {sweeps} sweeps ({n_frz} frozen, {n_rst} restarts) to {round_tol:.1e}, last change {ch:.3e}"
        )
    # pair metric at the final rho (exact transports at rho: vals_all[sub] hold them)
    if sub is not None:
        vals_all[:] = backend.solve(rho, None, "final")
        lg(f"metric: final transports at the fixed point, {backend.progress()}", force=True)
    backend.release()
    if backend.inv is None:  # every law pair its own orbit: d read from the pair values, no (D, D) table
        d = pair_metric_from_values(vals_all, backend.D, backend.idx, R, gamma)
    else:
        d = pair_metric_from_table(backend.fill(vals_all), backend.idx, R, gamma)
    extra = {
        "rounds": rounds,
        "evaluation_sweeps": sweeps_per_round,
        "evaluation_tols": tol_per_round,
        "frozen_sweeps": [f for f, _ in frozen_per_round],
        "frozen_restarts": [r for _, r in frozen_per_round],
        "improved_plans": improved_per_round,
        "certified": certified,
        "evaluation_tol": eval_tol,
    }
    return rho, d, rounds, residual, changes, extra
