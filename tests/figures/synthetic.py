"""Synthetic, plausibly shaped inputs for the figure builders (no pipeline artifacts needed).

Shapes follow docs/method.md: ladders of docs/method.md#ladders, traces of docs/method.md#base-trace to
docs/method.md#adaptive-controller (the adaptive
trace starts with a ``sweep = -1`` row identical to the sweep-0 row, cost = sum of |Z| of past sweeps),
returns are mean exact values, the frontier y is 2^bits / n.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

LADDERS = {
    "four_rooms": [0.0, 5.0, 10.0, 15.0, 20.0],
    "taxi": [0.02, 0.04, 0.06, 0.08, 0.10],
    "doorkey": [6.0, 7.0, 7.5, 8.0, 10.0],
}
ADAPTIVE_LADDERS = {
    "four_rooms": LADDERS["four_rooms"],
    "taxi": LADDERS["taxi"],
    "doorkey": [6.0, 7.0, 8.0, 9.0, 10.0],
}
# optimal mean values (1/|S|) sum_s V*(s) and the all-action-0 return at Q = 0 of the real MDPs (gamma 0.95)
OPTIMAL = {"four_rooms": 2.0298, "taxi": 5.4413, "doorkey": 0.773640}
START = {"four_rooms": 0.0299, "taxi": -19.9601, "doorkey": 0.0}
SCALE = {"four_rooms": 1.2, "taxi": 9.0, "doorkey": 0.9}  # distortion scale (raw units)


def _trace(n_sweeps, z, start, plateau, tau, beta, rung=0):
    k = np.arange(n_sweeps + 1)
    ret = plateau + (start - plateau) * np.exp(-k / tau)
    return pd.DataFrame(
        {
            "sweep": k,
            "beta": float(beta),
            "rung": rung,
            "cost": k * float(z),
            "policy_return": ret,
            "residual": np.exp(-k / tau),
        }
    )


def make_panel(
    name: str, mdp, *, rng_seed: int = 0, reach_optimum: bool = True, empty_fixed: bool = False, fixed_sweeps: int = 400
):
    rng = np.random.default_rng(rng_seed)
    n = mdp.n_pairs
    betas = np.array(LADDERS[name])
    t = (betas - betas.min()) / (betas.max() - betas.min())
    y = np.clip(1.0 / n + (0.05 + 0.45 * t**0.8) * (t > 0) + 0.02 * rng.random(len(t)) * (t > 0), 1.0 / n, 1)
    y[0] = 1.0 / n if name == "four_rooms" else 0.03
    rate = np.log2(y * n)
    proj = np.maximum(rate - 0.3 * rng.random(len(t)), 0)
    dist = SCALE[name] * (0.05 + 0.95 * np.exp(-3.0 * t))
    frontier = pd.DataFrame(
        {
            "beta": betas,
            "distortion": dist,
            "rate_bits": rate,
            "projected_bits": proj,
            "n_pairs": n,
            "n_active": np.maximum(np.round(y * n), 1).astype(int),
        }
    )
    opt = OPTIMAL[name]
    start = START[name]
    span = opt - start
    base = _trace(100, n, start, opt, 3.5, np.nan)
    fixed = {}
    if not empty_fixed:
        for i, b in enumerate(betas):
            z = max(int(round(y[i] * n)), 1)
            plateau = opt - 0.45 * span * (1 - t[i]) ** 2
            fixed[float(b)] = _trace(min(int(np.ceil(100 * n / z)), fixed_sweeps), z, start, plateau, 2.0 + 3 * t[i], b)
    # adaptive: rungs of the adaptive ladder, switches at updates 1, 8, 20, 41
    lad = ADAPTIVE_LADDERS[name]
    switch_at = [1, 8, 20, 41][: len(lad) - 1]
    rows, rung, cost = [], 0, 0.0
    zs = [max(int(round(np.interp(b, betas, y) * n)), 1) for b in lad]
    ret = start
    target = opt if reach_optimum else opt - 0.06 * span
    for k in range(0, 60):
        if rung + 1 < len(lad) and k in switch_at:
            rung += 1
            # skip a rung (candidate accepted later), as in docs/method.md#adaptive-controller
            if name == "doorkey" and rung == 1:
                rung = 2
        rows.append({"sweep": k, "beta": lad[rung], "rung": rung, "cost": cost, "policy_return": ret})
        cost += zs[rung]
        ret = target + (ret - target) * 0.72
        if reach_optimum and abs(ret - target) < 1e-3:
            ret = target
    ada = pd.DataFrame(rows)
    ada = pd.concat([ada.iloc[[0]].assign(sweep=-1), ada], ignore_index=True)
    return {
        "name": name,
        "title": None,
        "mdp": mdp,
        "frontier": frontier,
        "traces": {"base": base, "fixed": fixed, "adaptive": ada},
        "optimal_return": opt,
    }


def make_sysadmin(ns=range(2, 8), *, rng_seed: int = 0):
    """(frontier, selected, scaling) for Figure 2, shapes as in docs/method.md#sysadmin-selection, docs/method.md#sysadmin-quantities."""
    rng = np.random.default_rng(rng_seed)
    rows, sel, sca = [], [], []
    for N in ns:
        S, A = 2**N, N + 1
        n = S * A
        max_d = 2.0 + 0.1 * N
        betas = np.arange(0, 11, dtype=float)
        t = betas / 10
        steep = 1.0 + 0.6 * N
        y = np.clip(1.0 / n + (1 - np.exp(-steep * t**1.5)) * (0.25 + 0.6 / N) + 0.01 * rng.random(11), 1.0 / n, 1)
        nd = 0.9 * np.exp(-steep * t) + 0.01
        for b, yy, dd in zip(betas, y, nd):
            rows.append(
                {
                    "N": N,
                    "beta": b,
                    "distortion": dd * max_d,
                    "max_d": max_d,
                    "projected_bits": np.log2(yy * n),
                    "n_pairs": n,
                }
            )
        k = min(10, 2 + N // 2)
        sel.append({"N": N, "x": nd[k], "y": y[k], "beta": betas[k]})
        st = min(1.0, y[k] * 1.6)
        sca.append(
            {
                "N": N,
                "total_rate": y[k],
                "state_rate": st,
                "action_rate": min(1.0, y[k] / st),
                "normalised_distortion": nd[k],
            }
        )
    return pd.DataFrame(rows), pd.DataFrame(sel), pd.DataFrame(sca)
