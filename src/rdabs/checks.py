"""Argument checks at the public boundary of the numeric functions (metric, rd, plan, analysis).

Each check returns the value in canonical form (a float, or a C-contiguous float64 / int64 array)
or raises ``ValueError`` naming the argument, the problem and, for arrays, the first offending
index and its value: ``"encoder[3, 1] is not finite: nan"``, ``"p[2] is negative: -0.5"``, ``"encoder row 4
sums to 1.5, not 1 (tolerance 1e-09)"``, ``"D must have shape (6, 6), got (6, 5)"``, ``"encoder is
empty"``. The checks are single vectorised passes over their argument; they run once per public
call, never inside the solvers' loops.

Tolerance: a probability vector or a row of a conditional law (an encoder ``nu(z|x)``, a
decoder law ``eta``, a next-state law) must sum to 1 within :data:`ROW_SUM_ATOL` (absolute). The
MDP transition rows have their own, stricter tolerance
(:data:`rdabs.conventions.STOCHASTIC_ATOL` = 1e-12, checked by :func:`rdabs.conventions.validate_mdp`).
"""

from __future__ import annotations

import math
import numbers

import numpy as np

__all__ = [
    "ROW_SUM_ATOL",
    "real",
    "count",
    "array",
    "index_array",
    "stochastic_rows",
    "probability_vector",
]

#: Absolute tolerance of ``|sum - 1|`` for probability vectors and rows of conditional laws.
ROW_SUM_ATOL = 1e-9


def _index(idx) -> str:
    return "[" + ", ".join(str(int(i)) for i in idx) + "]"


def real(
    name: str,
    v,
    *,
    minimum: float | None = None,
    maximum: float | None = None,
    exclusive_minimum: bool = False,
    exclusive_maximum: bool = False,
    finite: bool = True,
) -> float:
    """``v`` as a finite float within the given bounds (``ValueError`` naming ``name`` otherwise).

    NaN is always refused, infinities unless ``finite=False`` (then the bounds still apply). Bools
    are refused (``True`` is not a tolerance)."""
    if isinstance(v, (bool, np.bool_)):
        raise ValueError(f"{name} must be a number, got {v!r}")
    try:
        x = float(v)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {v!r}") from None
    if math.isnan(x) or (finite and math.isinf(x)):
        raise ValueError(f"{name} must be a finite number, got {x!r}")
    if minimum is not None and (x <= minimum if exclusive_minimum else x < minimum):
        raise ValueError(f"{name} must be {'>' if exclusive_minimum else '>='} {minimum:g}, got {v!r}")
    if maximum is not None and (x >= maximum if exclusive_maximum else x > maximum):
        raise ValueError(f"{name} must be {'<' if exclusive_maximum else '<='} {maximum:g}, got {v!r}")
    return x


def count(name: str, v, *, minimum: int = 1) -> int:
    """``v`` as an int ``>= minimum`` (bools and non-integral values refused)."""
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, (numbers.Integral, float, np.floating)):
        raise ValueError(f"{name} must be an integer >= {minimum}, got {v!r}")
    if isinstance(v, (float, np.floating)) and not (math.isfinite(v) and v == int(v)):
        raise ValueError(f"{name} must be an integer >= {minimum}, got {v!r}")
    if int(v) < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {v!r}")
    return int(v)


def array(
    name: str,
    x,
    *,
    ndim: int | None = None,
    shape: tuple | None = None,
    nonnegative: bool = False,
    allow_empty: bool = True,
) -> np.ndarray:
    """``x`` as a C-contiguous float64 array with every entry finite (and ``>= 0`` if
    ``nonnegative``); ``ndim`` / ``shape`` (``None`` entries are free) are checked first."""
    try:
        a = np.asarray(x)
    except Exception as e:  # ragged nested sequences, ...
        raise ValueError(f"{name} is not an array of numbers: {e}") from None
    if a.dtype == object or not (np.issubdtype(a.dtype, np.number) or a.dtype == np.bool_):
        raise ValueError(f"{name} must be numeric, got dtype {a.dtype}")
    if np.iscomplexobj(a):
        raise ValueError(f"{name} must be real, got dtype {a.dtype}")
    if ndim is not None and a.ndim != ndim:
        raise ValueError(f"{name} must be {ndim}-D, got shape {a.shape}")
    if shape is not None and (
        a.ndim != len(shape) or any(want is not None and got != want for got, want in zip(a.shape, shape))
    ):
        want = "(" + ", ".join("*" if w is None else str(w) for w in shape) + ("," if len(shape) == 1 else "") + ")"
        raise ValueError(f"{name} must have shape {want}, got {a.shape}")
    if not allow_empty and a.size == 0:
        raise ValueError(f"{name} is empty (shape {a.shape})")
    a = np.ascontiguousarray(a, dtype=np.float64)
    if a.size:
        lo, hi = float(a.min()), float(a.max())  # NaN propagates into both
        if not (math.isfinite(lo) and math.isfinite(hi)):
            bad = np.argwhere(~np.isfinite(a))[0]
            v = a[tuple(bad)]
            raise ValueError(f"{name}{_index(bad)} is not finite: {float(v)!r}")
        if nonnegative and lo < 0:
            bad = np.argwhere(a < 0)[0]
            raise ValueError(f"{name}{_index(bad)} is negative: {float(a[tuple(bad)])!r}")
    return a


def index_array(name: str, g, upper: int, *, shape: tuple | None = None, kind: str = "index") -> np.ndarray:
    """``g`` as an int64 array of indices in ``[0, upper)`` (integer dtype required); ``kind`` names
    them in the error (``"pair index"``, ``"state index"``, ...)."""
    a = np.asarray(g)
    if not np.issubdtype(a.dtype, np.integer):
        raise ValueError(f"{name} must hold integer indices, got dtype {a.dtype}")
    if shape is not None and (
        a.ndim != len(shape) or any(want is not None and got != want for got, want in zip(a.shape, shape))
    ):
        raise ValueError(f"{name} must have shape {tuple('*' if w is None else w for w in shape)}, got {a.shape}")
    a = np.ascontiguousarray(a, dtype=np.int64)
    if a.size and (int(a.min()) < 0 or int(a.max()) >= upper):
        bad = np.argwhere((a < 0) | (a >= upper))[0]
        raise ValueError(f"{name}{_index(bad)} = {int(a[tuple(bad)])} is not a valid {kind} (must be in [0, {upper}))")
    return a


def stochastic_rows(
    name: str, M, *, ndim: int | None = 2, shape: tuple | None = None, atol: float = ROW_SUM_ATOL
) -> np.ndarray:
    """A finite, non-negative, non-empty array whose every slice along the last axis sums to 1
    within ``atol`` (a conditional law, e.g. an encoder ``nu(z|x)`` of shape ``(n, K)``)."""
    a = array(name, M, ndim=ndim, shape=shape, nonnegative=True, allow_empty=False)
    sums = a.sum(axis=-1)
    dev = np.abs(sums - 1.0)
    if float(dev.max()) > atol:
        bad = np.argwhere(dev > atol)[0]
        where = "" if a.ndim == 1 else f" row {int(bad[0]) if a.ndim == 2 else _index(bad)}"
        raise ValueError(f"{name}{where} sums to {float(sums[tuple(bad)])!r}, not 1 (tolerance {atol:g})")
    return a


def probability_vector(name: str, p, *, size: int | None = None, atol: float = ROW_SUM_ATOL) -> np.ndarray:
    """A finite, non-negative 1-D vector (of length ``size`` if given) summing to 1 within ``atol``."""
    return stochastic_rows(name, p, ndim=1, shape=None if size is None else (size,), atol=atol)
