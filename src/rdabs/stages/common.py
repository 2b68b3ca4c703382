"""Helpers shared by the stage runners: job logs with elapsed time, Snakemake I/O unpacking, the
in-job size guard."""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path


class StageLog:
    """A callable logger: ``log("iteration 3 change 1e-3")`` writes ``[   1.2s] iteration 3 ...``.

    Lines go to the job's log file (and stderr when no file is given), flushed at once so that a
    long job shows its progress while it runs.
    """

    def __init__(self, path=None, stage: str = ""):
        self.path = Path(path) if path else None
        self.stage = stage
        self._fh = None
        self.t0 = time.perf_counter()

    def __enter__(self):
        if self.path is not None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._fh = open(self.path, "w")
        self(f"stage {self.stage} started (pid {os.getpid()})")
        return self

    def __exit__(self, exc_type, exc, tb):
        if exc is None:
            self(f"stage {self.stage} finished")
        else:
            self(f"stage {self.stage} FAILED: {exc_type.__name__}: {exc}")
        if self._fh:
            self._fh.close()
        return False

    @property
    def elapsed(self) -> float:
        return time.perf_counter() - self.t0

    def __call__(self, msg: str):
        line = f"[{self.elapsed:8.1f}s] {msg}"
        out = self._fh or sys.stderr
        print(line, file=out, flush=True)


def snakemake_io(smk):
    """``(inputs, outputs, params)`` dicts from a Snakemake script object (named entries only)."""
    inputs = {k: (list(v) if not isinstance(v, str) else v) for k, v in smk.input.items()}
    outputs = {k: v for k, v in smk.output.items()}
    params = dict(smk.params.get("p") or {})
    return inputs, outputs, params


def as_path_list(v) -> list:
    """A Snakemake input entry as a list of paths (a single path arrives as a plain string)."""
    return [v] if isinstance(v, (str, Path)) else list(v)


def deterministic(values: dict, log=None) -> dict:
    """``values`` without wall-clock timings (keys ``seconds`` or ``*_seconds``), which differ between
    identical runs and must not enter artifact bytes; they are written to the job log instead."""
    out = {}
    for k, v in values.items():
        if k == "seconds" or k.endswith("_seconds"):
            if log is not None:
                log(f"{k}: {v:.3f}" if isinstance(v, float) else f"{k}: {v}")
            continue
        out[k] = v
    return out


def guard_size(
    domain: str,
    n_states: int,
    n_choices: int,
    n_transitions: int | None = None,
    *,
    stage: str | None = None,
    ot_laws: int = 0,
    rungs: int = 0,
    codes: int | None = None,
    counts=None,
    metric_size=None,
    stages=None,
    log=None,
):
    """The size guard inside a job (:mod:`rdabs.sizing`): raise :class:`rdabs.sizing.SizeError`
    before allocating when the domain's estimate exceeds the limit handed to the job
    (:data:`rdabs.sizing.LIMIT_ENV`, default :data:`rdabs.sizing.DEFAULT_LIMIT_MB`). ``stage``:
    check that stage only; ``stages``: these stages (the ``mdp`` job checks
    :data:`rdabs.sizing.MODEL_STAGES`); neither: every stage.
    ``counts``: the job's counts of :data:`rdabs.sizing.COUNT_BYTES` (trace rows, iterations); ``codes``:
    the codes of the encoders a plan job holds; ``metric_size``: ``(S_q, n_q)`` of a metric read at
    quotient level (:func:`rdabs.sizing.estimate_bytes`)."""
    from rdabs import sizing

    limit = sizing.limit_mb()
    if stages is None:
        stages = sizing.STAGES if stage is None else (stage,)
    kw = dict(ot_laws=ot_laws, rungs=rungs, codes=codes, counts=counts, metric_size=metric_size)
    name, mb = sizing.largest(n_states, n_choices, n_transitions, stages=stages, **kw)
    if log is not None:
        log(f"size guard: largest estimate {name} {mb:.0f} MB (limit {limit:g} MB)")
    sizing.check_domain(
        domain,
        n_states,
        n_choices,
        n_transitions,
        limit,
        stages=stages,
        where=" for this job",
        **kw,
    )


def guard_mdp(
    domain: str,
    mdp,
    *,
    stage: str,
    ot_laws: int = 0,
    rungs: int = 0,
    codes: int | None = None,
    counts=None,
    metric_size=None,
    log=None,
):
    """:func:`guard_size` for a loaded :class:`rdabs.model.MDP` (its states, choices, transitions)."""
    kw = dict(ot_laws=ot_laws, rungs=rungs, codes=codes, counts=counts, metric_size=metric_size)
    guard_size(domain, mdp.n_states, mdp.n_choices, mdp.n_transitions, stage=stage, log=log, **kw)


def stored_metric_size(path):
    """``(S_q, n_q)`` of a ``metric`` artifact stored on a bisimulation quotient (its attributes
    ``n_quotient_states``, ``n_quotient_choices``), or None when it is stored on the model; read from
    the attributes only, before the job reads the metric."""
    from rdabs.store import read_attrs

    attrs = read_attrs(path, ("on_quotient", "n_quotient_states", "n_quotient_choices"))
    if not attrs.get("on_quotient", False):
        return None
    return int(attrs["n_quotient_states"]), int(attrs["n_quotient_choices"])


def guard_quotient(domain: str, q, *, stage: str, ot_laws: int = 0, counts=None, log=None):
    """The size guard inside a job that computes on the bisimulation quotient ``q`` (a
    :class:`rdabs.quotient.Quotient`; docs/method.md#quotient-stage): :func:`guard_quotient_size` on
    the quotient's sizes (``S_q``, ``n_q``, the stored entries of its ``P``)."""
    from rdabs import sizing

    size = sizing.QuotientSize(q.n_states, q.n_choices, int(q.P.nnz), q.n_original_states, q.n_original_choices)
    guard_quotient_size(domain, size, stage=stage, ot_laws=ot_laws, counts=counts, log=log)


def guard_quotient_size(domain: str, size, *, stage: str, ot_laws: int = 0, counts=None, log=None):
    """The estimate of ``stage`` on the sizes of a bisimulation quotient (a
    :class:`rdabs.sizing.QuotientSize`), refused with :func:`rdabs.sizing.check_quotient`'s message
    (the model, ``n`` before and after the quotient, the stage, the estimate). Before any job runs only
    the model's sizes are known, and the pre-run check on them is the upper bound."""
    from rdabs import sizing

    limit = sizing.limit_mb()
    if log is not None:
        mb = sizing.quotient_estimate_mb(stage, size, ot_laws=ot_laws, counts=counts)
        log(
            f"size guard on the quotient (n_q = {size.n_choices} of n = {size.n_original_choices}): "
            f"{stage} {mb:.0f} MB (limit {limit:g} MB)"
        )
    sizing.check_quotient(domain, stage, size, limit, ot_laws=ot_laws, counts=counts, where=" for this job")


def warn_degenerate(domain: str, R=None, *, max_d=None, log=None) -> list[str]:
    """Log (and warn, :class:`rdabs.analysis.degenerate.DegenerateAbstractionWarning`) the reasons
    why ``domain`` is a degenerate abstraction problem (constant rewards ``R``, an identically zero
    metric of maximum ``max_d``; :func:`rdabs.analysis.degenerate.degenerate_reasons`). Returns them."""
    import warnings

    from rdabs.analysis.degenerate import DEGENERATE, DegenerateAbstractionWarning, degenerate_reasons

    reasons = degenerate_reasons(R=R, max_d=max_d)
    for r in reasons:
        msg = f"WARNING: {DEGENERATE}: domain {domain!r}: {r}"
        if log is not None:
            log(msg)
        warnings.warn(msg, DegenerateAbstractionWarning, stacklevel=2)
    return reasons
