"""Argument checks shared by the rate-distortion solvers (:mod:`rdabs.rd.flat`,
:mod:`rdabs.rd.structured`). Each returns the validated value in canonical form or raises a
``ValueError`` naming the argument and the offending value."""

from __future__ import annotations

import numpy as np

__all__ = ["check_distortion", "check_beta", "check_positive_int"]


def check_distortion(D, name: str = "D") -> np.ndarray:
    """A square ``(n, n)`` distortion matrix, finite and non-negative, as C-contiguous float64
    (``name``: the argument's name in the messages)."""
    D = np.asarray(D)
    if D.ndim != 2 or D.shape[0] != D.shape[1] or D.shape[0] < 1:
        raise ValueError(f"{name} must be a square (n, n) distortion matrix, got shape {D.shape}")
    if not np.issubdtype(D.dtype, np.floating) and not np.issubdtype(D.dtype, np.integer):
        raise ValueError(f"{name} must be numeric, got dtype {D.dtype}")
    D = np.ascontiguousarray(D, dtype=np.float64)
    if not np.isfinite(D).all():
        idx = tuple(int(i) for i in np.argwhere(~np.isfinite(D))[0])
        raise ValueError(f"{name}{list(idx)} is not finite: {D[idx]!r}")
    if (D < 0).any():
        idx = tuple(int(i) for i in np.argwhere(D < 0)[0])
        raise ValueError(f"{name} must be non-negative, {name}{list(idx)} = {D[idx]!r}")
    return D


def check_beta(beta) -> float:
    """The inverse temperature ``beta`` as a finite float >= 0."""
    try:
        b = float(beta)
    except (TypeError, ValueError):
        raise ValueError(f"beta must be a number, got {beta!r}") from None
    if not np.isfinite(b) or b < 0:
        raise ValueError(f"beta must be finite and >= 0, got {beta!r}")
    return b


def check_positive_int(name: str, v) -> int:
    """``v`` as an int >= 1 (bools, non-numbers, NaN, infinities and non-integral values are
    rejected); ``name`` is the argument named in the error."""
    try:
        ok = not isinstance(v, (bool, np.bool_)) and int(v) == v and int(v) >= 1
    except (TypeError, ValueError, OverflowError):
        ok = False
    if not ok:
        raise ValueError(f"{name} must be a positive integer, got {v!r}")
    return int(v)
