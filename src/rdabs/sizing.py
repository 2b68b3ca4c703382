"""The size guard: how much memory a job of each stage needs, and refusing domains that exceed a limit.

A job's peak memory is estimated from the domain's size: ``S`` states, ``n`` choices (the enabled
state-action pairs, docs/method.md#conventions) and ``m`` transitions (the stored entries of the
sparse ``(n, S)`` matrix ``P``), by a model of the arrays it holds at once. The coefficients were
measured on this package (peak RSS of each stage runner in a fresh process on random MDPs with
n = 2000, 2400 and 4000; the growth with n gives the coefficients) and rounded up: on those MDPs the
estimate is 1.2 to 1.6 times the measured peak (``tests/test_sizing.py`` checks that it stays within
1 to 2.5 times):

* every job: the interpreter with numpy, numba (and the memory of its compilation), h5py and the
  package, :data:`BASE_MB`;
* ``n x n`` float64 arrays (8 n^2 bytes each): the metric ``d`` and its working copies (metric
  stage 4, the homomorphism components 3), the Blahut-Arimoto kernel ``exp(-beta d)`` with the
  distortion matrix, the posterior and their temporaries (rd stage 8), ``d`` with the certificate's
  distances and the abstract operators (plan stage 3), and for the adaptive trace one ``(n, K)``
  encoder per rung with ``K <= n`` (measured on SysAdmin N = 7 with 101 rungs: 788 MB, about 0.6 of
  an ``n x n`` array per rung; counted as a whole one);
* dense ``(n, S)`` float64 blocks of ``P`` (8 n S bytes), for the stages that ask for one: the metric
  (its distinct next-state laws and their transport supports are dense rows) and the plan stage
  (value iteration, the policy evaluator and the certificate use the dense products that define the
  published numbers); :data:`DENSE_BLOCKS`;
* the sparse model, :data:`TRANSITION_BYTES` per stored entry of ``P`` (its CSR parts and working
  copies), :data:`CHOICE_BYTES` per choice (row pointers, rewards, the layout) and
  :data:`STATE_BYTES` per state (labels, and for a PRISM model stormpy's exact build with its state
  valuations): the whole ``mdp`` stage (the builders and sources never form a dense ``(S, A, S)``
  array), and the sparse refinement of the bisimulation baseline. Measured on the ``mdp`` stage up
  to 1.25 x 10^5 states and 3.2 x 10^6 transitions (``bench/bench_mdp_memory.py``,
  ``bench/results/mdp_memory.json``);
* for a metric on the exact optimal-transport path (paper App. C; docs/method.md#exact-ot), every
  pair of distinct next-state laws is a transport problem whose plan and bookkeeping cost up to
  :data:`OT_BYTES_PER_PAIR` (measured: 1.4 kB per pair on random laws with 3 successors, n = 1200;
  1.8 kB on SysAdmin N = 8, 1792 laws with supports of about 126 states, peak 3.3 GB). With ``L``
  distinct laws there are ``L (L - 1) / 2`` pairs; before the MDP is built ``L`` is bounded by
  ``n``, from the MDP it is counted exactly (:func:`ot_laws`).

* counts that make a job hold more (:data:`COUNT_BYTES`): a planning trace keeps one row of its
  columns per checkpoint (:data:`TRACE_ROW_BYTES`; measured 620 to 700 bytes per row of 32 columns,
  the rows as Python lists and then as arrays), and a trace has at most ``B n + 2`` rows for the budget
  ``B`` (a fixed trace of one code runs ``B n`` sweeps; :func:`trace_rows_bound`); the metric records
  one change per iteration and a fit one objective per outer iteration (:data:`HISTORY_BYTES`);
* reading a source file: :data:`PROGRAM_READ_BYTES` per byte of a model program (stormpy's PRISM
  parser: measured 108 bytes per byte of text), :data:`ARRAY_READ_BYTES` per byte of an array file
  (its arrays and their float64 copies),
  checked before the file is read (:func:`file_problem`); and stormpy's exploration of a PRISM model,
  :data:`PRISM_STATE_BYTES` per state (measured 550 to 730 bytes per state in exact arithmetic with
  state valuations). The program's bound on its states (the product of its variables' ranges) is
  often far above the states it reaches (csma2-2: 1.3e8 against about 1,000), so it does not refuse
  a model; where it does not rule out an exploration above the limit, the exploration runs under
  :class:`MemoryWatchdog`, which stops the job with a named error when its memory reaches the limit.

The largest limit the config accepts is :data:`MAX_LIMIT_MB`; the config schema's maximum of every
count that sizes a job (:func:`count_maxima`) is the largest count for which the smallest domain (one
pair) fits that limit, and the sweep sizes are bounded the same way, so no count can ask for a job that
no limit allows.

A size whose transition count is not known before building (``n_transitions=None``) is bounded
by ``n S``. The estimate guards against the quadratic growth (SysAdmin N = 12: ``d`` alone needs
22.7 GB); it is not an exact prediction. :func:`check_domain` refuses a domain whose largest stage
estimate exceeds the configured limit (``limits.max_job_memory_mb``), naming the domain, ``n``, the
stage and the estimate; it runs at config validation (from the registry's cheap :class:`Size`), in
the ``mdp`` job of a PRISM model before the model is converted (from stormpy's state, choice and
transition counts) and in every job (from the ``mdp`` artifact). :func:`job_mem_mb` is the
``mem_mb`` resource of a rule.
"""

from __future__ import annotations

import math
import os
from typing import NamedTuple

MB = 10**6
"""Bytes in a megabyte (Snakemake's ``mem_mb`` and ``limits.max_job_memory_mb`` count 10^6 bytes)."""

BASE_MB = 300
"""Memory of a job before it allocates anything domain-sized (interpreter and imports), in MB."""

N2_ARRAYS = {"mdp": 0, "quotient": 0, "metric": 4, "rd": 8, "plan": 3, "baselines": 3, "ladder": 2, "report": 2}
"""Stage -> number of (n, n) float64 arrays held at the peak (measured, rounded up)."""

DENSE_BLOCKS = {"mdp": 0, "quotient": 0, "metric": 1, "rd": 0, "plan": 1, "baselines": 0, "ladder": 0, "report": 0}
"""Stage -> number of dense (n, S) float64 blocks of ``P`` held at the peak."""

SPARSE_COPIES = {"mdp": 1, "quotient": 1, "metric": 1, "rd": 0, "plan": 1, "baselines": 1, "ladder": 0, "report": 0}
"""Stage -> whether it holds the sparse model (:data:`TRANSITION_BYTES` per transition, ...)."""

TRANSITION_BYTES = 200
"""Memory per stored transition of a job that holds the sparse model: the CSR parts (16 bytes),
their working copies and, for a PRISM model, stormpy's exact (rational) entries and their
conversion (least-squares fits of the peaks of the ``mdp`` stage: 58 bytes per transition from a
file, 155 from a PRISM model; bench/results/mdp_memory.json)."""

CHOICE_BYTES = 64
"""Memory per choice of a job that holds the sparse model (row pointers, rewards, layout arrays;
in the fits it is not separable from the states' share, which it is counted with)."""

STATE_BYTES = 2048
"""Memory per state of a job that holds the sparse model: state labels and, for a PRISM model,
stormpy's state valuations and the conversion's per-state bookkeeping (fits: 1.3 to 1.4 kB per
state with its choices for a PRISM model, 0.6 kB for a file's state with four choices)."""

OT_BYTES_PER_PAIR = 2048
"""Memory of one transport problem of the exact-OT metric path (plan and bookkeeping), in bytes."""

STAGES = tuple(N2_ARRAYS)

TRACE_ROW_BYTES = 1024
"""Memory of one row (checkpoint) of a planning trace while it is recorded and stored, in bytes."""
HISTORY_BYTES = 64
"""Memory of one recorded iteration (the metric's change, a fit's objective), in bytes."""
COUNT_BYTES = {
    # count: (the stage whose job it sizes, bytes per unit)
    "trace_rows": ("plan", TRACE_ROW_BYTES),
    "metric_iterations": ("metric", HISTORY_BYTES),
    "fit_iterations": ("rd", HISTORY_BYTES),
}
"""Counts that make a job hold more, beyond the domain's size (``counts`` of :func:`estimate_bytes`)."""
PROGRAM_READ_BYTES = 128
"""Memory of parsing a model program (stormpy's PRISM parser, measured at 108), per byte of its text."""
ARRAY_READ_BYTES = 2
"""Memory of reading an array file (its arrays and their float64 copies), per byte of the file."""
MODEL_FILE_READ_BYTES = 4
"""Memory of reading a PRISM explicit or DRN model file (:mod:`rdabs.formats`), per byte of the file
(bench/results/formats.json: peak 1.2 to 1.4 bytes per byte for explicit files, 2.9 to 3.1 for DRN)."""
PRISM_STATE_BYTES = 1024
"""Memory of stormpy's exact exploration of a PRISM model, per state (measured 550 to 730)."""
MAX_LIMIT_MB = 10**7
"""The largest ``limits.max_job_memory_mb`` the config accepts (10 TB)."""

DEFAULT_LIMIT_MB = 16000
"""The default of ``limits.max_job_memory_mb``."""

LIMIT_ENV = "RDABS_MAX_JOB_MEMORY_MB"
"""Environment variable through which the workflow hands the configured limit to its jobs (so
that changing the limit reruns nothing)."""

MEM_MB_FACTOR = 1.5
"""``mem_mb`` of a rule = this factor times the estimate, rounded up to 100 MB (headroom for the
error of the model, so a cluster does not kill a job at the estimate)."""


class Size(NamedTuple):
    """The size of a domain: ``n_states`` ``S``, ``n_choices`` ``n`` and ``n_transitions`` ``m`` (the
    stored entries of ``P``; ``None`` when not known before building, then bounded by ``n S``)."""

    n_states: int
    n_choices: int
    n_transitions: int | None = None

    @property
    def transitions_bound(self) -> int:
        return int(self.n_transitions) if self.n_transitions is not None else self.n_states * self.n_choices


class SizeError(ValueError):
    """A domain is too large for the configured memory limit; the message names it."""


def _pos(v, what) -> int:
    if isinstance(v, bool) or int(v) != v or v < 1:
        raise ValueError(f"{what} must be a positive integer, got {v!r}")
    return int(v)


def _counts(counts) -> dict[str, int]:
    out = {}
    for k, v in (counts or {}).items():
        if k not in COUNT_BYTES:
            raise ValueError(f"unknown count {k!r}; known counts: {list(COUNT_BYTES)}")
        if isinstance(v, bool) or int(v) != v or v < 0:
            raise ValueError(f"count {k} must be a non-negative integer, got {v!r}")
        out[k] = int(v)
    return out


def _size(n_states, n_choices, n_transitions) -> tuple[int, int, int]:
    S = _pos(n_states, "n_states")
    n = _pos(n_choices, "n_choices")
    if n < S:
        raise ValueError(f"n_choices = {n} is below n_states = {S}: every state has at least one choice")
    m = S * n if n_transitions is None else _pos(n_transitions, "n_transitions")
    return S, n, m


def estimate_bytes(
    stage: str,
    n_states: int,
    n_choices: int,
    n_transitions: int | None = None,
    *,
    ot_laws: int = 0,
    rungs: int = 0,
    counts=None,
) -> int:
    """Estimated peak memory of a job of ``stage`` on a domain of ``n_states`` states,
    ``n_choices`` choices and ``n_transitions`` transitions (``None``: bounded by ``n S``; model:
    module docstring). ``ot_laws``: number of distinct next-state laws on the exact-OT path of the
    metric (0 when the metric does not solve transport problems); it enters the metric stage only.
    ``rungs``: the adaptive ladder's length; it enters the plan stage only (0 for the base and fixed
    traces). ``counts``: the counts of :data:`COUNT_BYTES` that size the job (trace rows, recorded
    iterations); each enters the stage it sizes."""
    if stage not in N2_ARRAYS:
        raise ValueError(f"unknown stage {stage!r}; known stages: {list(STAGES)}")
    S, n, m = _size(n_states, n_choices, n_transitions)
    total = BASE_MB * MB + 8 * (N2_ARRAYS[stage] * n * n + DENSE_BLOCKS[stage] * n * S)
    if SPARSE_COPIES[stage]:
        total += TRANSITION_BYTES * m + CHOICE_BYTES * n + STATE_BYTES * S
    if stage == "metric" and ot_laws:
        L = int(ot_laws)
        total += OT_BYTES_PER_PAIR * L * (L - 1) // 2
    if stage == "plan" and rungs:
        total += 8 * int(rungs) * n * n
    for k, v in _counts(counts).items():
        if COUNT_BYTES[k][0] == stage:
            total += COUNT_BYTES[k][1] * v
    return int(total)


def estimate_mb(
    stage: str,
    n_states: int,
    n_choices: int,
    n_transitions: int | None = None,
    *,
    ot_laws: int = 0,
    rungs: int = 0,
    counts=None,
) -> float:
    """:func:`estimate_bytes` in MB (10^6 bytes, Snakemake's unit of ``mem_mb``)."""
    return estimate_bytes(stage, n_states, n_choices, n_transitions, ot_laws=ot_laws, rungs=rungs, counts=counts) / MB


def largest(
    n_states: int,
    n_choices: int,
    n_transitions: int | None = None,
    *,
    ot_laws: int = 0,
    rungs: int = 0,
    stages=STAGES,
    counts=None,
) -> tuple[str, float]:
    """``(stage, MB)`` of the stage with the largest estimate."""
    est = {
        s: estimate_mb(s, n_states, n_choices, n_transitions, ot_laws=ot_laws, rungs=rungs, counts=counts)
        for s in stages
    }
    stage = max(est, key=lambda s: (est[s], -list(stages).index(s)))
    return stage, est[stage]


def trace_rows_bound(budget, n_pairs: int) -> int:
    """Most rows a planning trace of budget ``B`` full sweeps can have on ``n`` pairs: ``ceil(B n) + 2``
    (a fixed trace of one code runs ``B n`` sweeps, one row each, after its row 0; the adaptive trace
    has one more initial row)."""
    return int(math.ceil(float(budget) * _pos(n_pairs, "n_pairs"))) + 2


def count_maxima() -> dict[str, int]:
    """The largest value of each count of :data:`COUNT_BYTES` for which a domain of one pair fits
    :data:`MAX_LIMIT_MB`: the config schema's maxima (``budget`` is the trace rows' maximum in full
    sweeps of one pair)."""
    room = MAX_LIMIT_MB * MB - max(estimate_bytes(s, 1, 1, 1) for s in STAGES)
    out = {k: room // per for k, (_, per) in COUNT_BYTES.items()}
    out["budget"] = out["trace_rows"] - 2
    return out


def file_problem(path, bytes_per_byte: int, limit_mb: float, *, where: str = "") -> str | None:
    """The message refusing to read the source file ``path`` whose reading holds ``bytes_per_byte`` per
    byte of the file (:data:`PROGRAM_READ_BYTES`, :data:`ARRAY_READ_BYTES`; the source kind's
    ``read_bytes``) because it would need more than ``limit_mb``, or None. Only the file's size is
    looked at (``os.stat``); nothing is read."""
    size = os.stat(path).st_size
    mb = int(bytes_per_byte) * size / MB
    if mb <= limit_mb:
        return None
    return (
        f"source file {str(path)!r}{where} is {_fmt(size / MB)}; reading it needs an estimated {_fmt(mb)} "
        f"({int(bytes_per_byte)} bytes per byte of the file), above limits.max_job_memory_mb = {limit_mb:g} MB"
    )


def exploration_estimate_mb(state_bound: int) -> float:
    """Memory that exploring a model of up to ``state_bound`` states could need
    (:data:`PRISM_STATE_BYTES` per state), in MB."""
    return (BASE_MB * MB + PRISM_STATE_BYTES * int(state_bound)) / MB


def exploration_problem(domain: str, limit_mb: float, rss_mb: float, state_bound: int | None) -> str:
    """The message of an exploration stopped by :class:`MemoryWatchdog`: it held ``rss_mb`` against the
    limit ``limit_mb``; ``state_bound``, the program's bound on its states, if known."""
    bound = "" if state_bound is None else f" (its variables' ranges allow up to {int(state_bound):,} states)"
    return (
        f"domain {domain!r} is too large to explore{bound}: stormpy's exploration held {_fmt(rss_mb)} and was "
        f"stopped at limits.max_job_memory_mb = {limit_mb:g} MB (narrow the variables' ranges or the constants "
        "that bound the states, or raise the limit)"
    )


def resident_mb() -> float | None:
    """The resident set size of this process in MB (``/proc/self/statm``), or None where it is not known."""
    try:
        with open("/proc/self/statm") as fh:
            pages = int(fh.read().split()[1])
    except (OSError, ValueError, IndexError):
        return None
    return pages * os.sysconf("SC_PAGE_SIZE") / MB


class MemoryWatchdog:
    """Stop this process when the memory the ``with`` block adds exceeds its share of ``limit_mb``.

    For a computation inside compiled code that Python cannot interrupt (stormpy's exploration of a
    PRISM model, whose number of states is known only once it is done): a daemon thread reads the
    resident set every ``interval`` seconds and, once it has grown by more than
    :meth:`allowance_mb` since the block was entered (the estimates' share above the base a process
    holds, so a process that already holds more than the base, a test run, is not stopped for it), writes
    ``message(rss_mb)`` to standard error and ends the process with exit status
    :data:`EXIT_TOO_LARGE` (``os._exit``: no exception can reach a thread that is inside C++).
    Nothing is written by the stopped computation, so nothing already computed is touched
    (docs/usage.md#size-guard). Where the resident set is not known (no ``/proc``) it does nothing."""

    def __init__(self, limit_mb: float, message, *, interval: float = 0.05):
        import threading

        self.limit_mb, self.message, self.interval = float(limit_mb), message, float(interval)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._watch, name="rdabs-memory-watchdog", daemon=True)
        self._ceiling = math.inf

    def _watch(self):
        import sys

        while not self._stop.wait(self.interval):
            rss = resident_mb()
            if rss is not None and rss > self._ceiling:
                sys.stderr.write(f"SizeError: {self.message(rss)}\n")
                sys.stderr.flush()
                os._exit(EXIT_TOO_LARGE)

    @staticmethod
    def allowance_mb(limit_mb: float) -> float:
        """What the block may add: ``limit_mb -`` :data:`BASE_MB`, and at least
        :data:`WATCHDOG_MIN_MB` (a limit at or below the base leaves the exploration no share; the
        counts checked after it refuse the model instead, and an allowance of zero would stop the
        process at its first allocation)."""
        return max(float(limit_mb) - BASE_MB, WATCHDOG_MIN_MB)

    def __enter__(self):
        base = resident_mb()
        if base is not None:
            self._ceiling = base + self.allowance_mb(self.limit_mb)
            self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join()
        return False


EXIT_TOO_LARGE = 3
"""Exit status of a process stopped by :class:`MemoryWatchdog`."""
WATCHDOG_MIN_MB = 100.0
"""The least a :class:`MemoryWatchdog` block may add (:meth:`MemoryWatchdog.allowance_mb`)."""


def job_mem_mb(
    stage: str, n_states: int, n_choices: int, n_transitions: int | None = None, *, ot_laws: int = 0, rungs: int = 0
) -> int:
    """The ``mem_mb`` resource of a ``stage`` job: :data:`MEM_MB_FACTOR` times the estimate,
    rounded up to a multiple of 100 MB."""
    mb = MEM_MB_FACTOR * estimate_mb(stage, n_states, n_choices, n_transitions, ot_laws=ot_laws, rungs=rungs)
    return int(100 * math.ceil(mb / 100))


def _fmt(mb: float) -> str:
    if mb >= 10**6:
        return f"{mb / 10**6:.1f} TB"
    return f"{mb / 1000:.1f} GB" if mb >= 1000 else f"{mb:.0f} MB"


def problem(
    domain: str,
    n_states: int,
    n_choices: int,
    n_transitions: int | None,
    limit_mb: float,
    *,
    ot_laws: int = 0,
    rungs: int = 0,
    stages=STAGES,
    where: str = "",
    counts=None,
) -> str | None:
    """The message refusing ``domain`` if some stage's estimate exceeds ``limit_mb``, else None."""
    stage, mb = largest(n_states, n_choices, n_transitions, ot_laws=ot_laws, rungs=rungs, stages=stages, counts=counts)
    if mb <= limit_mb:
        return None
    S, n, m = _size(n_states, n_choices, n_transitions)
    d_mb = 8 * n * n / MB
    ot = f", counting {ot_laws} next-state laws for exact transport" if ot_laws and stage == "metric" else ""
    ot += f", {rungs} adaptive rungs" if rungs and stage == "plan" else ""
    trans = f"{m} transitions" if n_transitions is not None else f"at most {m} transitions"
    names = {"trace_rows": "trace rows", "metric_iterations": "metric iterations", "fit_iterations": "fit iterations"}
    for k, v in _counts(counts).items():
        if COUNT_BYTES[k][0] == stage and COUNT_BYTES[k][1] * v >= MB:  # the counts that matter
            ot += f", {v:,} {names[k]} ({_fmt(COUNT_BYTES[k][1] * v / MB)})"
    return (
        f"domain {domain!r} is too large{where}: |S| = {S}, n = {n} choices (state-action pairs), {trans}{ot}; "
        f"its {stage} stage needs an estimated {_fmt(mb)} (the n x n pair metric d alone is {_fmt(d_mb)}), "
        f"above limits.max_job_memory_mb = {limit_mb:g} MB (raise the limit or choose a smaller domain)"
    )


def check_domain(
    domain,
    n_states,
    n_choices,
    n_transitions,
    limit_mb,
    *,
    ot_laws: int = 0,
    rungs: int = 0,
    stages=STAGES,
    where: str = "",
    counts=None,
):
    """Raise :class:`SizeError` with :func:`problem`'s message when ``domain`` is too large."""
    msg = problem(
        domain,
        n_states,
        n_choices,
        n_transitions,
        limit_mb,
        ot_laws=ot_laws,
        rungs=rungs,
        stages=stages,
        where=where,
        counts=counts,
    )
    if msg:
        raise SizeError(msg)


def ot_laws(P, wasserstein: str) -> int:
    """Distinct next-state laws the metric solves transport problems between (0 if none).

    ``P`` is the ``(n, S)`` choice-by-state matrix (sparse or dense). ``wasserstein`` is the
    metric's mode: ``deterministic`` and the structured Four Rooms formulas solve none; ``exact_ot``
    and ``auto`` solve them unless every row of ``P`` is a point mass (then ``auto`` takes the
    successor lookup). Rows are grouped after rounding to 12 decimals (as the metric's
    de-duplication does)."""
    import numpy as np
    import scipy.sparse as sp

    if wasserstein in ("deterministic", "four_rooms_exact", "four_rooms_published"):
        return 0
    M = sp.csr_array(P)
    M.sort_indices()
    n = M.shape[0]
    data = np.round(M.data, 12) + 0.0  # grouped as the metric groups them (12 decimals)
    if wasserstein == "auto" and n and bool(np.all(np.maximum.reduceat(data, M.indptr[:-1]) == 1.0)):
        return 0
    keys = {
        (M.indices[a:b][data[a:b] != 0].tobytes(), data[a:b][data[a:b] != 0].tobytes())
        for a, b in zip(M.indptr[:-1], M.indptr[1:])
    }
    return len(keys)


def ot_laws_bound(n_choices: int, wasserstein: str) -> int:
    """Before the MDP exists: ``n`` laws on a path that may solve transport problems, else 0."""
    return 0 if wasserstein in ("deterministic", "four_rooms_exact", "four_rooms_published") else int(n_choices)


def limit_mb() -> float:
    """The memory limit handed to a job (:data:`LIMIT_ENV`), or :data:`DEFAULT_LIMIT_MB`."""
    raw = os.environ.get(LIMIT_ENV)
    if raw is None or raw == "":
        return float(DEFAULT_LIMIT_MB)
    try:
        v = float(raw)
    except ValueError:
        raise SizeError(f"environment variable {LIMIT_ENV}={raw!r} is not a number of MB") from None
    if not v > 0:
        raise SizeError(f"environment variable {LIMIT_ENV}={raw!r} must be positive")
    return v


__all__ = [
    "BASE_MB",
    "WATCHDOG_MIN_MB",
    "COUNT_BYTES",
    "DEFAULT_LIMIT_MB",
    "HISTORY_BYTES",
    "MAX_LIMIT_MB",
    "PRISM_STATE_BYTES",
    "ARRAY_READ_BYTES",
    "PROGRAM_READ_BYTES",
    "TRACE_ROW_BYTES",
    "LIMIT_ENV",
    "MEM_MB_FACTOR",
    "N2_ARRAYS",
    "CHOICE_BYTES",
    "DENSE_BLOCKS",
    "OT_BYTES_PER_PAIR",
    "SPARSE_COPIES",
    "STATE_BYTES",
    "Size",
    "TRANSITION_BYTES",
    "STAGES",
    "SizeError",
    "check_domain",
    "count_maxima",
    "estimate_bytes",
    "exploration_problem",
    "file_problem",
    "estimate_mb",
    "job_mem_mb",
    "largest",
    "limit_mb",
    "ot_laws",
    "ot_laws_bound",
    "problem",
    "trace_rows_bound",
]
