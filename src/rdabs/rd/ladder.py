"""Beta ladders (docs/method.md#ladders)."""

from __future__ import annotations

import math


def dense_ladder(beta_min: float, beta_max: float, step: float) -> list[float]:
    """The dense-ladder rule of docs/method.md#ladders.

    Start at ``b = beta_min``; while ``b < beta_max - 1e-9`` include ``round(b, 12)`` and add
    ``step`` (accumulated); then append ``beta_max``, sort and de-duplicate. Step 5 on [0, 20] gives
    {0, 5, 10, 15, 20}; step 1 on [6, 10] gives {6, 7, 8, 9, 10}; step 0.1 on [0, 10] gives 101 rungs.
    """
    for name, v in (("beta_min", beta_min), ("beta_max", beta_max), ("step", step)):
        if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v):
            raise ValueError(f"{name} must be a finite number, got {v!r}")
    if step <= 0:
        raise ValueError(f"step must be > 0, got {step!r}")
    if beta_max < beta_min:
        raise ValueError(f"beta_max ({beta_max!r}) must be >= beta_min ({beta_min!r})")
    out = []
    b = float(beta_min)
    while b < beta_max - 1e-9:
        out.append(round(b, 12))
        b += step
    out.append(float(beta_max))
    return sorted(set(out))
