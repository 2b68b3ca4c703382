"""Entropy and mutual information of discrete distributions, in bits (log2).

Generic functions on probability arrays, shared by the abstraction diagnostics
(:mod:`rdabs.rd.info`: the raw rate and the projected split of paper App. G) and the SysAdmin factor
probes (:mod:`rdabs.analysis.factor_probes`, Table 2). Zero-mass entries contribute nothing
(``0 log 0 = 0``); information quantities are floored at 0 (they are non-negative exactly, and
rounding can only make them slightly negative).

* :func:`plogp_bits` - ``sum_i p_i log2 p_i`` over the positive entries of an array of any shape
  (= ``-H(p)`` for a distribution); the building block of entropy differences.
* :func:`entropy_bits` - ``H(p) = -sum_i p_i log2 p_i``.
* :func:`mutual_information_bits` - ``I(F; U)`` of a 2-D joint table ``p[f, u]``.
* :func:`conditional_mutual_information_bits` - ``I(F; A | U)`` of a 3-D joint table ``p[f, u, a]``.

The joint tables need not be normalised to 1 for :func:`plogp_bits`; the information functions
use the marginals of the table they are given (a table of total mass 1 is a joint law). Every
entry must be finite and non-negative (``ValueError`` naming the argument, the index and the value
otherwise); an empty table gives 0 (an empty sum), except for :func:`entropy_bits`, whose
argument must be a probability array (total mass 1).
"""

from __future__ import annotations

import numpy as np

from rdabs import checks

__all__ = ["plogp_bits", "entropy_bits", "mutual_information_bits", "conditional_mutual_information_bits"]


def plogp_bits(p) -> float:
    """``sum p log2 p`` over the positive entries of ``p`` (any shape; ``0 log 0 = 0``)."""
    p = checks.array("p", p, nonnegative=True)
    t = np.where(p > 0, p, 1.0)  # one temporary of p's shape, transformed in place
    np.log2(t, out=t)
    t *= p
    return float(np.sum(t))


def entropy_bits(p) -> float:
    """Shannon entropy ``H(p) = -sum p log2 p`` (bits) of a probability array of any shape (zero
    entries skipped, floored at 0); its entries must sum to 1 within :data:`rdabs.checks.ROW_SUM_ATOL`."""
    a = checks.array("p", p, nonnegative=True)
    total = float(a.sum())
    if abs(total - 1.0) > checks.ROW_SUM_ATOL:
        raise ValueError(f"p sums to {total!r}, not 1 (tolerance {checks.ROW_SUM_ATOL:g}): not a probability array")
    return float(max(0.0, -plogp_bits(a)))


def mutual_information_bits(p_fu) -> float:
    """``I(F; U) = sum p(f,u) log2 [p(f,u) / (p(f) p(u))]`` for a 2-D joint ``p_fu`` (zero-mass terms
    skipped, floored at 0)."""
    p = checks.array("p_fu", p_fu, ndim=2, nonnegative=True)
    pf = p.sum(axis=1, keepdims=True)
    pu = p.sum(axis=0, keepdims=True)
    nz = p > 0
    val = np.sum(p[nz] * np.log2(p[nz] / (pf * pu)[nz]))
    return float(max(0.0, val))


def conditional_mutual_information_bits(p_fua) -> float:
    """``I(F; A | U) = sum p(f,u,a) log2 [p(f,u,a) p(u) / (p(f,u) p(u,a))]`` for a 3-D joint indexed
    ``[f, u, a]`` (zero-mass terms skipped, floored at 0)."""
    p = checks.array("p_fua", p_fua, ndim=3, nonnegative=True)
    pfu = p.sum(axis=2, keepdims=True)
    pua = p.sum(axis=0, keepdims=True)
    pu = p.sum(axis=(0, 2), keepdims=True)
    nz = p > 0
    num = (p * pu)[nz]
    den = (pfu * pua)[nz]
    val = np.sum(p[nz] * np.log2(num / den))
    return float(max(0.0, val))
