"""Beta ladders (docs/method.md#ladders)."""

from __future__ import annotations

import math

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
