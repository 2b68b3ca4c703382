"""Beta ladders (docs/method.md#ladders)."""

from __future__ import annotations

import math

from rdabs import checks

#: Largest number of rungs a ladder may have (a dense ladder is refused before it is generated,
#: so a tiny step cannot exhaust memory; the config schema states the same limit).
MAX_RUNGS = 10_000


def dense_ladder(beta_min: float, beta_max: float, step: float) -> list[float]:
    """The dense-ladder rule of docs/method.md#ladders.

    Start at ``b = beta_min``; while ``b < beta_max - 1e-9`` include ``round(b, 12)`` and add
    ``step`` (accumulated); then append ``beta_max``, sort and de-duplicate. Step 5 on [0, 20] gives
    {0, 5, 10, 15, 20}; step 1 on [6, 10] gives {6, 7, 8, 9, 10}; step 0.1 on [0, 10] gives 101 rungs.

    Raises ``ValueError`` naming the argument for a non-finite or negative ``beta_min`` /
    ``beta_max``, ``beta_max < beta_min``, a ``step`` that is not > 0 or that does not advance
    ``beta_max`` in floating point (``beta_max + step == beta_max``, so the accumulation could
    stall), and a ladder of more than :data:`MAX_RUNGS` rungs (checked before any rung is made).
    """
    for name, v in (("beta_min", beta_min), ("beta_max", beta_max), ("step", step)):
        if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v):
            raise ValueError(f"{name} must be a finite number, got {v!r}")
    if beta_min < 0:
        raise ValueError(f"beta_min must be >= 0 (betas are inverse temperatures), got {beta_min!r}")
    if step <= 0:
        raise ValueError(f"step must be > 0, got {step!r}")
    if beta_max < beta_min:
        raise ValueError(f"beta_max ({beta_max!r}) must be >= beta_min ({beta_min!r})")
    if float(beta_max) + float(step) == float(beta_max):
        raise ValueError(
            f"step {step!r} does not advance beta_max = {beta_max!r} in floating point "
            f"({beta_max!r} + {step!r} == {beta_max!r}); use a larger step"
        )
    # rungs: beta_min + k step for k = 0 .. ceil((beta_max - beta_min) / step) - 1, then beta_max
    n_rungs = (float(beta_max) - float(beta_min)) / float(step) + 1.0  # may be inf for a tiny step
    if not n_rungs <= MAX_RUNGS:
        raise ValueError(
            f"the ladder {{min: {beta_min!r}, max: {beta_max!r}, step: {step!r}}} has about {n_rungs:.3g} rungs, "
            f"more than the limit of {MAX_RUNGS}; use a larger step"
        )
    out = []
    b = float(beta_min)
    while b < beta_max - 1e-9:
        out.append(round(b, 12))
        b += step
    out.append(float(beta_max))
    return sorted(set(out))


def soft_distortion(d, beta: float, *, chunk: int = 1024, weights=None) -> float:
    """The mu-average distortion of the soft assignment with every pair as a code under a uniform
    marginal (docs/method.md#auto-ladder):

    ``D_soft(beta) = (1/n) sum_x sum_z q(z|x) d(x, z)`` with ``q(z|x) ∝ exp(-beta d(x, z))``.

    It is the distortion of the Blahut-Arimoto encoder update (paper App. F, Algorithm 2) from the
    uniform marginal over all pairs. ``D_soft(0)`` is the mean of ``d``; ``D_soft`` decreases in
    ``beta`` (its derivative is minus the mean conditional variance of ``d``) and tends to 0.
    ``d`` is ``(n, n)``, non-negative with zero diagonal; rows are processed ``chunk`` at a time.

    ``weights``: the same quantity for the lift of a metric on a bisimulation quotient
    (docs/method.md#auto-ladder-quotient): ``d`` is then the quotient's ``(n_q, n_q)`` and
    ``weights`` ``(n_q,)`` the number of original pairs of each class (all >= 1), and
    ``D_soft(beta) = (1/n) sum_i w_i sum_j w_j e_ij d_ij / sum_j w_j e_ij`` with
    ``e_ij = exp(-beta d_ij)`` and ``n = sum_i w_i``, equal in exact arithmetic to the formula on
    the ``(n, n)`` lift, which is never formed.
    """
    import numpy as np

    d = _distance_matrix("soft_distortion: d", d)
    beta = checks.real("soft_distortion: beta", beta, minimum=0.0)
    chunk = checks.count("soft_distortion: chunk", chunk)
    if weights is not None:
        return _weighted_soft_distortion(d, beta, chunk, _class_weights("soft_distortion: weights", weights, d))
    n = d.shape[0]
    total = 0.0
    for i in range(0, n, chunk):
        x = d[i : i + chunk]
        shift = x.min(axis=1, keepdims=True)  # 0 for a metric (zero diagonal); keeps exp in range
        w = np.exp(-beta * (x - shift))
        total += float(((w * x).sum(axis=1) / w.sum(axis=1)).sum())
    return total / n


def _weighted_soft_distortion(d, beta: float, chunk: int, w) -> float:
    """:func:`soft_distortion` of the lift of the quotient metric ``d`` with class sizes ``w``."""
    import numpy as np

    total = 0.0
    for i in range(0, d.shape[0], chunk):
        x = d[i : i + chunk]
        shift = x.min(axis=1, keepdims=True)
        e = w * np.exp(-beta * (x - shift))
        total += float((w[i : i + chunk] * ((e * x).sum(axis=1) / e.sum(axis=1))).sum())
    return total / float(w.sum())


def _class_weights(name: str, weights, d):
    """``weights`` as a float64 ``(n_q,)`` array of class sizes (finite, >= 1) matching ``d``."""
    import numpy as np

    w = checks.array(name, weights, ndim=1, allow_empty=False)
    if w.shape[0] != d.shape[0]:
        raise ValueError(f"{name} must have one entry per row of d ({d.shape[0]}), got shape {w.shape}")
    if not np.all(w >= 1.0):
        raise ValueError(f"{name} must be class sizes >= 1, got minimum {w.min()!r}")
    return w


def _distance_matrix(name: str, d):
    """``d`` as a non-empty square ``(n, n)`` float64 array of finite, non-negative distances."""
    d = checks.array(name, d, ndim=2, nonnegative=True, allow_empty=False)
    if d.shape[0] != d.shape[1]:
        raise ValueError(f"{name} must be a square (n, n) array, got shape {d.shape}")
    return d


AUTO_BISECTION_RTOL = 1e-7
"""Relative width at which the bisection for beta* stops (docs/method.md#auto-ladder)."""


def _ceil_two_digits(x: float) -> float:
    """The smallest number with two significant decimal digits that is >= ``x * (1 - 1e-6)``
    (so that a beta* a hair below such a number, within the bisection's tolerance, rounds to it)."""
    x = x * (1.0 - 1e-6)
    e = math.floor(math.log10(x)) - 1
    m = math.ceil(round(x / 10.0**e, 9))
    if m >= 100:
        m, e = 10, e + 1
    return float(f"{m}e{e}")


def auto_beta_max(d, distortion_fraction: float = 0.01, *, weights=None) -> tuple[float, dict]:
    """beta_max of the auto ladder rule (docs/method.md#auto-ladder) and what it was derived from.

    ``beta* = min {beta : D_soft(beta) <= f D_soft(0)}`` (``f = distortion_fraction``; unique
    since ``D_soft`` is continuous and decreasing) is bracketed by doubling from ``1 / mean(d)``
    and bisected to a relative width of :data:`AUTO_BISECTION_RTOL`; ``beta_max`` is the upper end
    of the final bracket rounded up to two significant digits (:func:`_ceil_two_digits`). It scales
    as ``1 / scale`` of ``d`` (up to that rounding). Returns ``(beta_max, info)``; ``beta_max = 0``
    when ``d`` is identically 0 (every pair at distance 0: one code suffices at any beta).
    ``weights``: ``d`` is a bisimulation quotient's metric and ``weights`` its class sizes
    (:func:`soft_distortion`; docs/method.md#auto-ladder-quotient): the rule on the lift, without it.
    """
    distortion_fraction = checks.real(
        "auto_beta_max: distortion_fraction",
        distortion_fraction,
        minimum=0.0,
        maximum=1.0,
        exclusive_minimum=True,
        exclusive_maximum=True,
    )
    d = _distance_matrix("auto_beta_max: d", d)
    if weights is not None:
        weights = _class_weights("auto_beta_max: weights", weights, d)

    def soft(beta):
        return soft_distortion(d, beta, weights=weights)

    d0 = soft(0.0)
    info = {"mean_d": d0, "max_d": float(d.max()), "distortion_fraction": float(distortion_fraction)}
    if d0 <= 0.0:
        return 0.0, {**info, "beta_star": 0.0, "soft_distortion_at_beta_max": 0.0}
    target = distortion_fraction * d0
    hi = 1.0 / d0
    while soft(hi) > target:
        hi *= 2.0
    lo = hi / 2.0 if hi > 1.0 / d0 else 0.0
    while hi - lo > AUTO_BISECTION_RTOL * hi:
        mid = 0.5 * (lo + hi)
        if soft(mid) > target:
            lo = mid
        else:
            hi = mid
    beta_max = _ceil_two_digits(hi)
    return beta_max, {**info, "beta_star": hi, "soft_distortion_at_beta_max": soft(beta_max)}


def auto_ladder(beta_max: float, points: int) -> list[float]:
    """``points`` evenly spaced betas from 0 to ``beta_max``: ``round(k * beta_max / (points - 1),
    12)`` for ``k = 0 .. points - 1`` (``[0.0]`` when ``beta_max = 0``). With ``(p_a - 1)`` a
    multiple of ``(p_f - 1)`` every beta of the ``p_f``-point ladder is on the ``p_a``-point one.
    ``points`` is at most :data:`MAX_RUNGS`; every beta is finite for any finite ``beta_max``."""
    points = checks.count("auto_ladder: points", points, minimum=2)
    if points > MAX_RUNGS:
        raise ValueError(f"auto_ladder: points = {points} is more than the limit of {MAX_RUNGS} rungs of a ladder")
    beta_max = checks.real("auto_ladder: beta_max", beta_max, minimum=0.0)
    if beta_max == 0.0:
        return [0.0]
    m = int(points) - 1

    def rung(k):  # k * beta_max / m, without the overflow of k * beta_max near the largest float
        v = k * beta_max
        return round(v / m if math.isfinite(v) else beta_max * (k / m), 12)

    return sorted({rung(k) for k in range(m + 1)})
