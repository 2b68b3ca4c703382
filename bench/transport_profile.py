"""Benchmark: where a SysAdmin metric iteration (N = 8 by default) spends its time - cProfile of exact
W1 solves.

Draws ``--pairs`` random pairs of distinct next-state laws of the N = 8 ring (the metric's
distribution table), solves each exactly with the pipeline's ``PairSolver`` under a fixed pseudometric
(the Hamming distance between machine states), and reports the reduced support sizes, milliseconds
per solve, and the share of time inside POT's network simplex (``_emd``) versus the Python around it.
Writes ``bench/results/transport_profile_n<N>.json`` (``--n``, default 8).

Run: ``OPENBLAS_NUM_THREADS=1 python bench/transport_profile.py [--n 7]`` (a few seconds).
"""

from __future__ import annotations

import argparse
import cProfile
import json
import pstats
import time
from pathlib import Path

import numpy as np

from rdabs.domains import build
from rdabs.metric.fixed_point import dedupe_distributions
from rdabs.metric.wasserstein import PairSolver

OUT_DIR = Path(__file__).resolve().parent / "results"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--pairs", type=int, default=1500)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--n", type=int, default=8)
    args = ap.parse_args()
    mdp = build("sysadmin", n=args.n)
    P = mdp["P"] if isinstance(mdp, dict) else mdp.P
    rows, _ = dedupe_distributions(P)
    rng = np.random.default_rng(args.seed)
    pi, pj = rng.integers(0, len(rows), args.pairs), rng.integers(0, len(rows), args.pairs)
    keep = pi != pj
    solver = PairSolver(rows, pi[keep], pj[keep])
    S = P.shape[0]
    bits = (np.arange(S)[:, None] >> np.arange(args.n)) & 1
    rho = np.abs(bits[:, None, :] - bits[None, :, :]).sum(-1).astype(np.float64)
    solver.solve(rho)  # warm-up
    t0 = time.perf_counter()
    solver.solve(rho)
    per_solve_ms = 1000 * (time.perf_counter() - t0) / int(keep.sum())
    prof = cProfile.Profile()
    prof.enable()
    solver.solve(rho)
    prof.disable()
    stats = pstats.Stats(prof).stats
    total = sum(v[2] for v in stats.values())  # tottime over all functions
    emd = sum(v[2] for k, v in stats.items() if k[2] == "_emd")
    res = {
        "n": args.n,
        "distinct_distributions": len(rows),
        "pairs": int(keep.sum()),
        "mean_support": [round(float(x), 1) for x in solver.sizes.mean(0)],
        "max_support": [int(x) for x in solver.sizes.max(0)],
        "ms_per_solve": round(per_solve_ms, 3),
        "network_simplex_share": round(emd / total, 3),
    }
    OUT_DIR.mkdir(exist_ok=True)
    (OUT_DIR / f"transport_profile_n{args.n}.json").write_text(json.dumps(res, indent=2) + "\n")
    print(json.dumps(res, indent=2))


if __name__ == "__main__":
    main()
