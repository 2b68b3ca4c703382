"""The size guard: how much memory a job of each stage needs, and refusing domains that exceed a limit.

A job's peak memory is estimated from the domain's size: ``S`` states, ``n`` choices (the enabled
state-action pairs, docs/method.md#conventions) and ``m`` transitions (the stored entries of the
sparse ``(n, S)`` matrix ``P``), by a model of the arrays its code allocates at once, rounded up.
``bench/bench_guard.py`` (``bench/results/guard.json``) sets each stage's estimate beside its peak
(``VmHWM`` of the stage runner in a fresh process) on the jobs of the default domains, on random
sparse MDPs and on SysAdmin N = 8: every estimate of the metric, rd, plan and baselines stages there
is at least the peak and at most twice it (``tests/test_sizing.py`` checks the committed table, and
the peaks of small models measured afresh):

* every job: the interpreter with numpy, scipy, h5py and the package, :data:`BASE_MB`, and in a job
  that loads numba, numba with its compiled kernels (:data:`COMPILE_MB`);
* ``n x n`` float64 arrays (8 n^2 bytes each): the metric ``d`` and its working copies (metric
  stage 3; measured 1 to 2.6 beyond the transport's bookkeeping), ``d`` with the homomorphism's
  edge mask and components (baselines 2; measured 1.1 to 1.7), the Blahut-Arimoto kernel ``exp(-beta d)`` with the
  distortion matrix, the posterior and their temporaries (rd stage 8), ``d`` in the plan stage (1),
  and there each ``(n, K)`` encoder twice (:data:`ENCODER_COPIES`: as read from its fit, and merged
  once the trace compiles it; docs/pipeline.md#plan-memory) for each encoder the job holds at once:
  the one of a fixed-beta trace, two of an adaptive ladder (the compiled rung and the one it
  probes; the others stay in their files); ``K = n`` before the fits exist, in the job their own
  ``K`` (``codes``; none for the base trace);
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
* for a metric on the exact optimal-transport path (paper App. C; docs/method.md#exact-ot), the
  transport's bookkeeping (:func:`transport_bytes`, from :class:`Transport`): with ``L`` distinct
  next-state laws there are ``P = L (L - 1) / 2`` law pairs, of which the symmetry reduction keeps
  ``M`` orbit pairs (``M = P`` without symmetry). Per law pair the metric holds the ``(L, L)`` table
  of the values (:data:`OT_LAW_PAIR_BYTES`) and its orbit (:data:`OT_ORBIT_MAP_BYTES`) and, while the
  orbits are formed, their codes and sort (:data:`OT_BUILD_BYTES`); per orbit pair its counts,
  offsets, value and flags (:data:`OT_ORBIT_PAIR_BYTES`), its two law indices
  (:data:`OT_PAIR_INDEX_BYTES`) and, per state of its reduced support
  (at most ``min(S, |supp a| + |supp b|)``, so on average at most ``min(S, 2 s)`` for the laws'
  mean support ``s``), the support index and one tree arc (:data:`OT_SUPPORT_BYTES`). Before the MDP
  is built ``L`` is bounded by ``n``, the supports' sum by ``m`` and there is no symmetry: an upper
  bound. In the metric job the laws, their supports and the orbit pairs of the verified symmetry
  group are counted exactly (:func:`transport_counts`; Burnside's lemma on the group's action on the
  laws). The metric job also holds numba's compiled kernels (:data:`COMPILE_MB`).

* counts that make a job hold more (:data:`COUNT_BYTES`): a planning trace keeps one row of its
  columns per checkpoint (:data:`TRACE_ROW_BYTES`; measured 620 to 700 bytes per row of 32 columns,
  the rows as Python lists and then as arrays), and a trace has at most ``ceil(B n / K) + 2`` rows for
  the budget ``B`` and the fewest codes ``K`` of its fits (a fixed trace of ``K`` codes runs
  ``ceil(B n / K)`` sweeps; :func:`trace_rows_bound`: ``K = 1`` before the fits exist, ``K = n`` for
  the base trace); the metric records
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
22.7 GB); it is not an exact prediction. Before any job runs it is an upper bound from the sizes
alone (``L <= n`` laws, supports summing to at most ``m``, no symmetry, ``K <= n`` codes per rung);
a job counts what it will hold (the metric its transport problems, :func:`transport_counts`; a plan
its fits' codes), and a job on a bisimulation quotient checks the quotient's sizes
(:func:`quotient_problem`). :func:`check_domain` refuses a domain whose largest stage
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

BASE_MB = 150
"""Memory of a job before it allocates anything domain-sized (the interpreter with numpy, scipy, h5py
and the package, and Snakemake's script machinery), in MB (measured: 77 to 90 MB for a stage runner
alone on the smallest domains, up to 126 MB in Snakemake's benchmark files of their jobs)."""

N2_ARRAYS = {"mdp": 0, "quotient": 0, "metric": 3, "rd": 8, "plan": 1, "baselines": 2, "ladder": 2, "report": 2}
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

BUILD_STATE_BYTES = 1024
"""Memory per state of the ``mdp`` job beyond :data:`STATE_BYTES`: what building the model from its
source holds per state while the artifact is written (a PRISM model's valuations and labels as
Python strings next to stormpy's; the mdp jobs of the 111,294-state Crowds chain of
``bench/results/large_model.json`` peak at up to 2.4 kB per state beyond the transitions and the
base, sampled peaks that vary by 1.5x between runs)."""

OT_LAW_PAIR_BYTES = 16
"""Bytes held per pair of distinct laws on the exact-OT path: its two entries of the ``(L, L)`` table
of the values (float64). Every path but one forms the table; the Hausdorff ground cost without a
symmetry reduction reads the values without it (docs/performance.md#metric-memory), and is counted
with it all the same (an upper bound)."""
OT_ORBIT_MAP_BYTES = 8
"""Bytes per pair of distinct laws for its orbit (int64), held with a symmetry reduction; counted
whether or not one is found, so that the estimate before the symmetry is known bounds both."""
OT_BUILD_BYTES = 64
"""Bytes per pair of distinct laws while the orbits are formed: the pair indices, the orbit codes
and their sort (the sorted copy, the permutation, the inverse; 57 bytes, rounded up)."""
OT_ORBIT_PAIR_BYTES = 40
"""Bytes per orbit pair (one transport problem): support and arc offsets (int64), the source count
(int32), its value (float64), the float32 pricing-skip key and the basis and simplex flags (34
bytes, rounded up)."""
OT_PAIR_INDEX_BYTES = 8
"""Bytes per orbit pair for its two law indices (int32), held with a symmetry reduction (without
one the pairs are all ``i < j`` in row-major order and no list is held); counted always, as
:data:`OT_ORBIT_MAP_BYTES`."""
OT_SUPPORT_BYTES = 12
"""Bytes per state of an orbit pair's reduced support: its index (int16) and one tree arc (an int16
parent and a float64 flow); :data:`OT_SUPPORT_BYTES_WIDE` when the indices need int32."""
OT_SUPPORT_BYTES_WIDE = 16
""":data:`OT_SUPPORT_BYTES` for more than 16383 states (int32 indices)."""
COMPILE_MB = {"metric": 150, "plan": 150}
"""Stage -> memory of numba and its compiled kernels (LLVM) in a job that loads them, in MB, beyond
:data:`BASE_MB` (measured: a metric job of SysAdmin N = 2 peaks at 203 MB, a plan job of 1165
pairs at 216 MB). The metric always loads them; a plan job only above :data:`PLAN_COMPILED_PAIRS`."""
PLAN_DENSE_BLOCK_ENTRIES = 2**24
"""Up to this many entries ``n S`` the plan's value iteration multiplies by the dense ``(n, S)`` block
of ``P`` (``rdabs.plan.operators.DENSE_VALUE_ITERATION_MAX_ENTRIES`` is this number), above by CSR."""
PLAN_DENSE_SOLVE_STATES = 2048
"""Up to this many states the plan's policy evaluator solves a policy's system dense
(``rdabs.plan.evaluation.DENSE_SOLVE_MAX_STATES`` is this number), above by sparse LU."""
PLAN_COMPILED_PAIRS = 1024
"""Above this many pairs the plan's all-pairs hypothesis test is compiled
(``rdabs.plan.certificate.NUMPY_MAX_PAIRS``); at or below it the plan job does not load numba."""


class Transport(NamedTuple):
    """The transport problems of an exact-OT metric: ``laws`` ``L`` distinct next-state laws whose
    supports sum to ``support_sum``; ``orbit_pairs`` ``M``, the pairs the symmetry reduction keeps
    (``None``: every one of the ``L (L - 1) / 2`` law pairs)."""

    laws: int
    support_sum: int
    orbit_pairs: int | None = None

    @property
    def law_pairs(self) -> int:
        return self.laws * (self.laws - 1) // 2


def transport_bytes(t: Transport, n_states: int) -> int:
    """Bytes of the exact-OT path's bookkeeping for the transport problems ``t`` on ``n_states``
    states (module docstring): the larger of the orbit construction, ``OT_BUILD_BYTES P``, and what
    the solves hold, ``(OT_LAW_PAIR_BYTES + OT_ORBIT_MAP_BYTES) P + M (OT_ORBIT_PAIR_BYTES +
    OT_PAIR_INDEX_BYTES + w OT_SUPPORT_BYTES)`` with ``w = min(S, 2 support_sum / L)`` the mean bound
    of a pair's reduced support."""
    L = int(t.laws)
    if L < 2:
        return 0
    P = t.law_pairs
    M = P if t.orbit_pairs is None else min(int(t.orbit_pairs), P)
    S = _pos(n_states, "n_states")
    w = min(float(S), 2.0 * int(t.support_sum) / L)
    per_state = OT_SUPPORT_BYTES if S <= 16383 else OT_SUPPORT_BYTES_WIDE
    per_orbit = OT_ORBIT_PAIR_BYTES + OT_PAIR_INDEX_BYTES + math.ceil(w * per_state)
    solves = (OT_LAW_PAIR_BYTES + OT_ORBIT_MAP_BYTES) * P + M * per_orbit
    return int(max(OT_BUILD_BYTES * P, solves))


STAGES = tuple(N2_ARRAYS)

MODEL_STAGES = ("mdp", "quotient")
"""The stages that hold the model itself, whatever its bisimulation quotient. Before the quotient job
has run only these can be sized exactly; the later stages compute on (or read at) the quotient's
sizes and are checked by their own jobs (docs/pipeline.md#size-guard-quotient). The ``mdp`` job
checks these; the check before any job adds the least the later stages can take
(:func:`quotient_first_problem`) when the variant's quotient is enabled, every stage on the model
when it is disabled."""

ENCODER_COPIES = 2
"""Copies of each ``(n, K)`` encoder a plan job holds at once: the encoder as read from its fit and,
once the trace has compiled the rung, its merged pair encoder ``nu_U``."""

ADAPTIVE_RUNGS_HELD = 2
"""Rungs of an adaptive ladder whose encoders a plan job holds at once: the compiled rung and the
finer one it probes (the controller drops a probe it skips, and a rung it has left; the other rungs'
encoders stay in their files, :class:`rdabs.stages.plan.StoredEncoder`)."""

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


def as_transport(ot_laws, n_states: int, n_transitions: int) -> Transport:
    """``ot_laws`` as a :class:`Transport`: a :class:`Transport` as it is, a number ``L`` of laws with
    their supports bounded by the transitions (``min(m, L S)``) and no symmetry."""
    if isinstance(ot_laws, Transport):
        return ot_laws
    L = int(ot_laws)
    return Transport(L, min(int(n_transitions), L * int(n_states)))


def _dense_side(stage: str, S: int, n: int, m: int) -> int:
    """The second side of a stage's dense ``(n, .)`` block (:data:`DENSE_BLOCKS`): ``S`` (a dense
    ``(n, S)`` block of ``P``, or the policy evaluator's ``(S, S)`` system), except for a plan job
    that forms neither: more than :data:`PLAN_DENSE_SOLVE_STATES` states (the evaluator factors the
    sparse system), more than :data:`PLAN_DENSE_BLOCK_ENTRIES` entries ``n S`` (value iteration
    multiplies by the CSR matrix) and ``P`` stored sparse (``m < 0.2 n S``,
    :data:`rdabs.plan.certificate.SPARSE_DENSITY`: the certificate's products are sparse). The sparse
    LU's factors are then counted in the job's :data:`TRANSITION_BYTES` per transition (measured in
    bench/results/large_model.json)."""
    if stage == "plan" and S > PLAN_DENSE_SOLVE_STATES and n * S > PLAN_DENSE_BLOCK_ENTRIES and m < 0.2 * n * S:
        return 0
    return S


def estimate_bytes(
    stage: str,
    n_states: int,
    n_choices: int,
    n_transitions: int | None = None,
    *,
    ot_laws: int | Transport = 0,
    rungs: int = 0,
    codes: int | None = None,
    counts=None,
    metric_size: tuple[int, int] | None = None,
) -> int:
    """Estimated peak memory of a job of ``stage`` on a domain of ``n_states`` states,
    ``n_choices`` choices and ``n_transitions`` transitions (``None``: bounded by ``n S``; model:
    module docstring). ``ot_laws``: the exact-OT path's transport problems, a :class:`Transport`
    (:func:`transport_counts`) or a number of distinct next-state laws (:func:`as_transport`; 0 when
    the metric does not solve transport problems); it enters the metric stage only.
    ``rungs``: the adaptive ladder's length (0 for the base and fixed traces) and ``codes``: the codes of
    the encoders the plan holds at once (their ``K``, known once the fits exist, the two largest of an
    adaptive ladder, :func:`rdabs.stages.plan.job_counts`; 0 for the base trace); they enter the plan
    stage only, as ``ENCODER_COPIES 8 n codes`` bytes (:data:`ENCODER_COPIES`), with
    ``codes = min(max(rungs, 1), ADAPTIVE_RUNGS_HELD) n`` when ``codes`` is None (before the fits exist). ``counts``: the counts of :data:`COUNT_BYTES` that size the job (trace rows, recorded
    iterations); each enters the stage it sizes. ``metric_size``: ``(S_q, n_q)`` of a metric stored on a
    bisimulation quotient that the job reads as :class:`rdabs.lifted.LiftedMatrix` (plan,
    baselines; docs/method.md#class-level-readers): its ``n x n`` arrays are then ``n_q x n_q`` and its
    two state matrices ``S_q x S_q``, with the class maps; the rest is sized on the model."""
    if stage not in N2_ARRAYS:
        raise ValueError(f"unknown stage {stage!r}; known stages: {list(STAGES)}")
    S, n, m = _size(n_states, n_choices, n_transitions)
    compiled = stage != "plan" or n > PLAN_COMPILED_PAIRS
    total = (BASE_MB + (COMPILE_MB.get(stage, 0) if compiled else 0)) * MB
    if metric_size is None:
        total += 8 * N2_ARRAYS[stage] * n * n
    else:
        S_q, n_q = (_pos(v, f) for v, f in zip(metric_size, ("S_q", "n_q")))
        total += 8 * (N2_ARRAYS[stage] * n_q * n_q + 2 * S_q * S_q + n + S)
    total += 8 * DENSE_BLOCKS[stage] * n * _dense_side(stage, S, n, m)
    if SPARSE_COPIES[stage]:
        total += TRANSITION_BYTES * m + CHOICE_BYTES * n + STATE_BYTES * S
    if stage == "mdp":
        total += BUILD_STATE_BYTES * S
    if stage == "metric" and ot_laws:
        total += transport_bytes(as_transport(ot_laws, S, m), S)
    if stage == "plan":  # the encoders (n, K) with K <= n, each as read and merged (docs/pipeline.md#plan-memory)
        if codes is None:  # before the fits exist: K = n for each encoder held at once
            codes = min(max(int(rungs), 1), ADAPTIVE_RUNGS_HELD) * n
        total += ENCODER_COPIES * 8 * n * int(codes)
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
    ot_laws: int | Transport = 0,
    rungs: int = 0,
    codes: int | None = None,
    counts=None,
    metric_size: tuple[int, int] | None = None,
) -> float:
    """:func:`estimate_bytes` in MB (10^6 bytes, Snakemake's unit of ``mem_mb``)."""
    kw = dict(ot_laws=ot_laws, rungs=rungs, codes=codes, counts=counts, metric_size=metric_size)
    return estimate_bytes(stage, n_states, n_choices, n_transitions, **kw) / MB


def largest(
    n_states: int,
    n_choices: int,
    n_transitions: int | None = None,
    *,
    ot_laws: int | Transport = 0,
    rungs: int = 0,
    codes: int | None = None,
    stages=STAGES,
    counts=None,
    metric_size: tuple[int, int] | None = None,
) -> tuple[str, float]:
    """``(stage, MB)`` of the stage with the largest estimate."""
    kw = dict(ot_laws=ot_laws, rungs=rungs, codes=codes, counts=counts, metric_size=metric_size)
    est = {s: estimate_mb(s, n_states, n_choices, n_transitions, **kw) for s in stages}
    stage = max(est, key=lambda s: (est[s], -list(stages).index(s)))
    return stage, est[stage]


def trace_rows_bound(budget, n_pairs: int, n_codes: int = 1) -> int:
    """Most rows a planning trace of budget ``B`` full sweeps can have on ``n`` pairs when its smallest
    code has ``n_codes`` codes ``K``: ``ceil(B n / K) + 2`` (a fixed trace of ``K`` codes runs
    ``ceil(B n / K)`` sweeps, one row each, after its row 0, docs/method.md#fixed-traces; the adaptive
    trace has one more initial row). Before the fits exist ``K = 1``, the most sweeps any code can run;
    the base trace is ``K = n``."""
    n, K = _pos(n_pairs, "n_pairs"), _pos(n_codes, "n_codes")
    return int(math.ceil(float(budget) * n / K)) + 2


def count_maxima() -> dict[str, int]:
    """The largest value of each count of :data:`COUNT_BYTES` for which a domain of one pair fits
    :data:`MAX_LIMIT_MB`: the config schema's maxima (``budget`` is the trace rows' maximum in full
    sweeps of one pair). Each count's room is the limit less the one-pair estimate of the stage it sizes."""
    out = {k: (MAX_LIMIT_MB * MB - estimate_bytes(st, 1, 1, 1)) // per for k, (st, per) in COUNT_BYTES.items()}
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
    stage: str,
    n_states: int,
    n_choices: int,
    n_transitions: int | None = None,
    *,
    ot_laws: int | Transport = 0,
    rungs: int = 0,
    codes: int | None = None,
) -> int:
    """The ``mem_mb`` resource of a ``stage`` job: :data:`MEM_MB_FACTOR` times the estimate,
    rounded up to a multiple of 100 MB."""
    mb = MEM_MB_FACTOR * estimate_mb(
        stage, n_states, n_choices, n_transitions, ot_laws=ot_laws, rungs=rungs, codes=codes
    )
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
    ot_laws: int | Transport = 0,
    rungs: int = 0,
    codes: int | None = None,
    stages=STAGES,
    where: str = "",
    counts=None,
    metric_size: tuple[int, int] | None = None,
) -> str | None:
    """The message refusing ``domain`` if some stage's estimate exceeds ``limit_mb``, else None."""
    kw = dict(ot_laws=ot_laws, rungs=rungs, codes=codes, counts=counts, metric_size=metric_size)
    stage, mb = largest(n_states, n_choices, n_transitions, stages=stages, **kw)
    if mb <= limit_mb:
        return None
    S, n, m = _size(n_states, n_choices, n_transitions)
    d_mb = 8 * n * n / MB
    metric_text = f"the n x n pair metric d alone is {_fmt(d_mb)}"
    if metric_size is not None:
        metric_text = f"with the pair metric read at quotient level, n_q = {int(metric_size[1])}"
    ot = (
        f", {_transport_text(as_transport(ot_laws, S, m))} for exact transport" if ot_laws and stage == "metric" else ""
    )
    ot += f", {rungs} adaptive rungs" if rungs and stage == "plan" else ""
    trans = f"{m} transitions" if n_transitions is not None else f"at most {m} transitions"
    names = {"trace_rows": "trace rows", "metric_iterations": "metric iterations", "fit_iterations": "fit iterations"}
    for k, v in _counts(counts).items():
        if COUNT_BYTES[k][0] == stage and COUNT_BYTES[k][1] * v >= MB:  # the counts that matter
            ot += f", {v:,} {names[k]} ({_fmt(COUNT_BYTES[k][1] * v / MB)})"
    return (
        f"domain {domain!r} is too large{where}: |S| = {S}, n = {n} choices (state-action pairs), {trans}{ot}; "
        f"its {stage} stage needs an estimated {_fmt(mb)} ({metric_text}), "
        f"above limits.max_job_memory_mb = {limit_mb:g} MB (raise the limit or choose a smaller domain)"
    )


def quotient_first_problem(domain: str, size, limit_mb: float, *, where: str = "", **kw) -> str | None:
    """:func:`problem` before any job for a variant whose quotient is enabled: the quotient's size is
    not known yet, so each stage is checked at the least its job can hold (docs/pipeline.md#size-guard-quotient):

    * :data:`MODEL_STAGES` (``mdp``, ``quotient``) on the model's sizes ``size = (S, n, m)``;
    * ``plan`` and ``baselines`` with a metric of one class (``metric_size = (1, 1)``): they run on the
      model and read the metric at quotient level, so their model-sized parts (the sparse model, the
      encoders, the trace rows) are known;
    * ``metric``, ``rd``, ``ladder`` (the auto rule on the quotient's metric) and the reports run on
      the quotient and are checked by their jobs.

    ``kw``: :func:`problem`'s ``ot_laws``, ``rungs``, ``codes``, ``counts``."""
    S, n, m = size
    least = f"{where} even with a quotient of one class"
    return problem(domain, S, n, m, limit_mb, stages=MODEL_STAGES, where=where, **kw) or problem(
        domain, S, n, m, limit_mb, stages=("plan", "baselines"), where=least, metric_size=(1, 1), **kw
    )


def check_domain(
    domain,
    n_states,
    n_choices,
    n_transitions,
    limit_mb,
    *,
    ot_laws: int | Transport = 0,
    rungs: int = 0,
    codes: int | None = None,
    stages=STAGES,
    where: str = "",
    counts=None,
    metric_size: tuple[int, int] | None = None,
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
        codes=codes,
        stages=stages,
        where=where,
        counts=counts,
        metric_size=metric_size,
    )
    if msg:
        raise SizeError(msg)


class QuotientSize(NamedTuple):
    """The sizes of a domain before and after its bisimulation quotient (docs/method.md#quotient):
    ``n_states`` ``S_q``, ``n_choices`` ``n_q`` and ``n_transitions`` ``m_q`` of the quotient model
    (the stored entries of its ``P``), and ``n_original_states`` ``S``, ``n_original_choices`` ``n``
    of the model it was made from."""

    n_states: int
    n_choices: int
    n_transitions: int
    n_original_states: int
    n_original_choices: int


LOADED_MODEL_BYTES = (16, 24, 64)
"""Allowance in bytes per transition, choice and state for the model a job on the quotient loads from
``mdp.h5`` next to the quotient (the CSR parts; rewards, row groups and action labels; the state
labels). Measured: the metric job of the 111,294-state chain of bench/results/large_model.json peaks
3 MB above the interpreter and numba, against an allowance of 7.7 MB."""


def quotient_estimate_mb(stage: str, size: QuotientSize, **kw) -> float:
    """:func:`estimate_mb` of ``stage`` on the quotient's sizes plus the model the job loads with it
    (:data:`LOADED_MODEL_BYTES` of the original states and choices, and of at least one transition per
    original choice or the quotient's ``n_transitions`` where more)."""
    per_m, per_n, per_S = LOADED_MODEL_BYTES
    q = size
    loaded = per_n * q.n_original_choices + per_S * q.n_original_states
    loaded += per_m * max(q.n_transitions, q.n_original_choices)
    return estimate_mb(stage, q.n_states, q.n_choices, q.n_transitions, **kw) + loaded / MB


def quotient_problem(
    domain: str,
    stage: str,
    size: QuotientSize,
    limit_mb: float,
    *,
    ot_laws: int | Transport = 0,
    rungs: int = 0,
    codes: int | None = None,
    counts=None,
    where: str = "",
) -> str | None:
    """The message refusing the job of ``stage`` on the quotient of ``domain`` when its estimate on the
    quotient's sizes (``S_q``, ``n_q``, ``m_q``; ``ot_laws``, ``rungs`` and ``counts`` as
    :func:`estimate_bytes` takes them, of the quotient model) exceeds ``limit_mb``, else None. The
    message names the domain, ``n`` before and after the quotient, the stage and the estimate. Before
    any job runs only the original sizes are known, and :func:`problem` on them is the upper bound;
    this is the check of a job that has read the quotient."""
    q = QuotientSize(*(_pos(v, f) for v, f in zip(size, QuotientSize._fields)))
    if q.n_states > q.n_original_states or q.n_choices > q.n_original_choices:
        raise ValueError(
            f"quotient of {domain!r} is larger than its model: |S_q| = {q.n_states} of |S| = "
            f"{q.n_original_states}, n_q = {q.n_choices} of n = {q.n_original_choices}"
        )
    mb = quotient_estimate_mb(stage, q, ot_laws=ot_laws, rungs=rungs, codes=codes, counts=counts)
    if mb <= limit_mb:
        return None
    d_mb = 8 * q.n_choices * q.n_choices / MB
    return (
        f"domain {domain!r} is too large{where}: its bisimulation quotient has |S_q| = {q.n_states} of "
        f"|S| = {q.n_original_states} states and n_q = {q.n_choices} of n = {q.n_original_choices} choices "
        f"(state-action pairs), {q.n_transitions} transitions; its {stage} stage on the quotient needs an "
        f"estimated {_fmt(mb)} (the n_q x n_q pair metric d alone is {_fmt(d_mb)}), above "
        f"limits.max_job_memory_mb = {limit_mb:g} MB (raise the limit or choose a smaller domain)"
    )


def check_quotient(domain: str, stage: str, size: QuotientSize, limit_mb: float, **kw) -> None:
    """Raise :class:`SizeError` with :func:`quotient_problem`'s message when the job is too large."""
    msg = quotient_problem(domain, stage, size, limit_mb, **kw)
    if msg:
        raise SizeError(msg)


def quotient_size(attrs, n_transitions: int) -> QuotientSize:
    """The :class:`QuotientSize` of a ``quotient`` artifact from its attributes ``n_states``,
    ``n_choices``, ``n_original_states``, ``n_original_choices`` and its ``P``'s stored entries."""
    missing = [k for k in ("n_states", "n_choices", "n_original_states", "n_original_choices") if k not in attrs]
    if missing:
        raise ValueError(f"quotient artifact lacks the attributes {missing}")
    return QuotientSize(
        int(attrs["n_states"]),
        int(attrs["n_choices"]),
        int(n_transitions),
        int(attrs["n_original_states"]),
        int(attrs["n_original_choices"]),
    )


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


def _transport_text(t: Transport) -> str:
    orbits = "" if t.orbit_pairs is None else f", {int(t.orbit_pairs):,} orbit pairs"
    return f"counting {t.laws} next-state laws ({t.law_pairs:,} pairs{orbits})"


def _law_ids(P):
    """``(idx (n,), supports (L,))``: the id of every row's next-state law, grouped as :func:`ot_laws`
    groups them, in order of first appearance, and the support size of each law."""
    import numpy as np
    import scipy.sparse as sp

    M = sp.csr_array(P)
    M.sort_indices()
    data = np.round(M.data, 12) + 0.0
    ids: dict = {}
    idx = np.empty(M.shape[0], np.int64)
    supports = []
    for x, (a, b) in enumerate(zip(M.indptr[:-1], M.indptr[1:])):
        keep = data[a:b] != 0
        key = (M.indices[a:b][keep].tobytes(), data[a:b][keep].tobytes())
        if key not in ids:
            ids[key] = len(ids)
            supports.append(int(keep.sum()))
        idx[x] = ids[key]
    return idx, np.asarray(supports, np.int64)


def burnside_orbit_pairs(maps, n_laws: int) -> int:
    """The number of orbits of unordered pairs of distinct laws under a group acting on the laws by the
    permutations ``maps`` ``(G, L)`` (identity included; Burnside's lemma: the mean over the group of
    the pairs each element fixes, ``C(f, 2) + t`` for ``f`` fixed laws and ``t`` 2-cycles)."""
    import numpy as np

    maps = np.asarray(maps, np.int64)
    ar = np.arange(int(n_laws))
    fixed = 0
    for m in maps:
        f = int(np.sum(m == ar))
        t = int(np.sum((m != ar) & (m[m] == ar))) // 2
        fixed += f * (f - 1) // 2 + t
    return -(-fixed // len(maps))


def transport_counts(P, R, row_groups, choice_action, wasserstein: str, *, symmetry="auto") -> Transport | None:
    """The exact-OT metric's transport problems on the MDP (``P`` the ``(n, S)`` matrix, sparse or
    dense; ``R`` ``(n,)``; the layout), or None when the metric solves none (:func:`ot_laws`): the
    distinct laws, the sum of their supports and the orbit pairs of the symmetry group the metric
    verifies (``symmetry`` as :func:`rdabs.metric.symmetry.find_symmetries` takes it; the metric's
    reduction, docs/method.md#exact-ot)."""
    import numpy as np
    import scipy.sparse as sp

    from rdabs.metric.symmetry import distribution_maps, find_symmetries

    L = ot_laws(P, wasserstein)
    if not L:
        return None
    idx, supports = _law_ids(P)
    dense = P.toarray() if sp.issparse(P) else np.asarray(P, dtype=np.float64)
    group = find_symmetries(dense, np.asarray(R, dtype=np.float64), row_groups, choice_action, symmetry)
    del dense
    maps = distribution_maps(group, idx, L, row_groups, choice_action) if len(group) > 1 else None
    orbits = None if maps is None else burnside_orbit_pairs(maps, L)
    return Transport(int(L), int(supports.sum()), orbits)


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
    "OT_BUILD_BYTES",
    "OT_LAW_PAIR_BYTES",
    "OT_ORBIT_MAP_BYTES",
    "OT_PAIR_INDEX_BYTES",
    "OT_ORBIT_PAIR_BYTES",
    "OT_SUPPORT_BYTES",
    "OT_SUPPORT_BYTES_WIDE",
    "COMPILE_MB",
    "ENCODER_COPIES",
    "ADAPTIVE_RUNGS_HELD",
    "PLAN_COMPILED_PAIRS",
    "Transport",
    "as_transport",
    "transport_bytes",
    "transport_counts",
    "burnside_orbit_pairs",
    "SPARSE_COPIES",
    "STATE_BYTES",
    "BUILD_STATE_BYTES",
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
    "QuotientSize",
    "check_quotient",
    "quotient_problem",
    "quotient_size",
    "trace_rows_bound",
]
