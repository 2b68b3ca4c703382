"""Cost of the Theorem 1 certificate per checkpoint (docs/method.md#certificate,
docs/method.md#pair-certificate) on SysAdmin rings up to N = 9 (n = 5120 pairs).

For each N: the SysAdmin MDP, a synthetic symmetric pair distortion ``d`` ``(n, n)`` (so no metric
has to be computed: uniform entries plus ``|b(x) - b(y)|`` for the checkpoint's ``b = B W``, so the
hypothesis holds there with slack, as at most checkpoints of the default run) and a soft encoder over ``U`` distinct
representatives, dense rows as in a Blahut-Arimoto fit. One checkpoint's certificate is
``RungCertifier.evaluate``; it is timed whole at a settled checkpoint (the same vector as the call
before, so the all-pairs test reads no row of ``d``: docs/method.md#certificate-pruning) and split into
the one-pass all-pairs Bellman-compatibility test (``bellman_excess``, what a rung's first checkpoint
pays), the pruned test at its first and at a settled call (``BellmanExcessTracker``), the pair-support
pass and the rest (the Lipschitz proxy, backups, norms).

Run:  OPENBLAS_NUM_THREADS=1 python bench/bench_certificate.py [--repeats 7] [--max-n 9]
Writes bench/results/certificate.json (medians in milliseconds, machine, date).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from rdabs.domains import build  # noqa: E402
from rdabs.plan import CertificateInputs, value_iteration  # noqa: E402
from rdabs.plan.certificate import (  # noqa: E402
    NUMPY_MAX_PAIRS,
    BellmanExcessTracker,
    RungCertifier,
    bellman_excess,
    same_law_groups,
)
from rdabs.plan.soft_mdp import flat_state_projection  # noqa: E402

OUT = Path(__file__).resolve().parent / "results" / "certificate.json"


def median_ms(fn, repeats):
    fn()  # warm up (numba compile, caches)
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return 1e3 * statistics.median(ts)


def case(N, U, repeats, seed=0):
    m = build("sysadmin", n=N)
    S, A, n = m.n_states, m.n_actions, m.n_choices  # every action enabled: n = S * A
    rng = np.random.default_rng(seed)
    d = rng.random((n, n)) * 5.0
    d = d + d.T
    np.fill_diagonal(d, 0.0)
    reps = np.sort(rng.choice(n, size=U, replace=False))
    enc = np.exp(-2.0 * d[:, reps])
    enc /= enc.sum(axis=1, keepdims=True)
    V, Q = value_iteration(m.P, m.R, m.gamma, row_groups=m.row_groups)
    rep_states, nu_S = flat_state_projection(enc, reps, m.row_groups)
    D_H = rng.random((S, S))
    D_H = D_H + D_H.T
    first = RungCertifier(m.P, m.R, m.gamma, m.row_groups, rep_states, nu_S, CertificateInputs(D_H, D_H, d), V, Q)
    Q_gr = enc @ rng.random(U) * 10
    V_gr = Q_gr.reshape(S, A).max(axis=1)
    BW = first.backup(first.nu_S @ V_gr[rep_states])
    d += np.abs(BW[:, None] - BW[None, :])  # Bellman-compatible for BW with slack d: the hypothesis holds
    ci = CertificateInputs(D_H=D_H, rho=np.zeros((S, S)), d=d)
    t0 = time.perf_counter()
    cert = RungCertifier(m.P, m.R, m.gamma, m.row_groups, rep_states, nu_S, ci, V, Q, pair=(enc, reps))
    setup = time.perf_counter() - t0
    Q_next = enc @ cert.backup(V_gr)[reps]
    FQ = cert.backup(V_gr)
    groups = same_law_groups(cert.P_all)
    settled = BellmanExcessTracker(d, True, groups)
    settled(BW)
    return {
        "N": N,
        "n_pairs": n,
        "distinct_representatives": U,
        "support_nnz": int(np.count_nonzero(enc)),
        "all_pairs_path": "numpy blocks" if n <= NUMPY_MAX_PAIRS else "compiled",
        "setup_ms": 1e3 * setup,
        "evaluate_ms": median_ms(lambda: cert.evaluate(V_gr, Q_gr, Q_next), repeats),
        "bellman_excess_all_pairs_ms": median_ms(lambda: bellman_excess(BW, d, symmetric=True), repeats),
        "tracker_first_call_ms": median_ms(lambda: BellmanExcessTracker(d, True, groups)(BW), repeats),
        "tracker_settled_call_ms": median_ms(lambda: settled(BW), repeats),
        "pair_support_ms": median_ms(lambda: cert.support_excess(FQ), repeats),
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--max-n", type=int, default=9)
    ap.add_argument("--reps", type=int, default=64, help="distinct representatives U of the synthetic encoder")
    args = ap.parse_args()
    rows = []
    for N in range(4, args.max_n + 1):
        r = case(N, min(args.reps, 2**N), args.repeats)
        print(
            f"N={N} n={r['n_pairs']}: evaluate {r['evaluate_ms']:.2f} ms (all-pairs test "
            f"{r['bellman_excess_all_pairs_ms']:.2f} ms one pass, {r['tracker_settled_call_ms']:.3f} ms settled, "
            f"pair support {r['pair_support_ms']:.2f} ms)",
            flush=True,
        )
        rows.append(r)
    lscpu = subprocess.run(["lscpu"], capture_output=True, text=True).stdout.splitlines()
    out = {
        "date": time.strftime("%Y-%m-%d"),
        "machine": {
            "nproc": os.cpu_count(),
            "cpu": next((ln.split(":", 1)[1].strip() for ln in lscpu if ln.startswith("Model name")), ""),
            "python": platform.python_version(),
            "OPENBLAS_NUM_THREADS": os.environ.get("OPENBLAS_NUM_THREADS"),
            "load_average_at_start": os.getloadavg()[0],
        },
        "repeats": args.repeats,
        "cases": rows,
    }
    OUT.write_text(json.dumps(out, indent=2) + "\n")
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
