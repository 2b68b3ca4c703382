"""Benchmark of the rd stage: flat Blahut-Arimoto fits of the `paper` variant.

Targets (median of >= 3 runs, OPENBLAS_NUM_THREADS=1):

* one Taxi fit (n = 3006, 10 outer x 100 inner) <= 20 s;
* one Four Rooms fit (n = 1664, up to 500 x 50) <= 30 s;
* the whole rd stage of the `paper` variant (cold, independent fits; Four Rooms and Taxi 5 rungs
  each with the adaptive ladder reusing the fixed fits, DoorKey 5 fixed + 5 adaptive rungs,
  SysAdmin N = 2..7 with 11 fixed + 101 adaptive rungs each; 200 x 50 for DoorKey and SysAdmin)
  <= 6 minutes wall with two jobs in parallel. Every job = one fit + its information diagnostics
  (``information_diagnostics``) + the per-process start-up (measured separately: a fresh Python
  process importing rdabs.stages.rd / h5py and running a tiny fit). The wall estimate is an LPT
  schedule of the jobs' median times on 2 workers.

Metrics: the paper-profile metric of each domain from ``results/paper/<domain>/metric.h5`` if it
exists, else computed with ``rdabs.metric.compute_metric`` (paper-profile settings, docs/method.md#metric-choices) and
cached as .npy under ``$TMPDIR/rdabs_bench_rd`` (SysAdmin N = 7 takes minutes the first time).

Run:  OPENBLAS_NUM_THREADS=1 python bench/bench_rd.py [--repeats 3] [--quick]
Writes bench/results/rd.json.

Memory (``--memory [--sizes 2000,4000,8000] [--label after]``): the peak RSS of one cold fit
(``fit_flat``, ``rdabs.stages.rd.compact_fit`` where it exists, then ``information_diagnostics`` with 4
actions per state, as the rd stage runs them without ``store_full_encoder``) on a random Euclidean metric
of n points in the unit cube, in a fresh process per size (``VmHWM`` of the child), less the RSS just
before the fit (the metric and the interpreter). The extra peak divided by ``8 n^2`` bytes is the
number of ``n x n`` float64 arrays the fit holds at its peak beyond ``D``. Updates the key ``memory``
of bench/results/rd.json (one entry per ``--label``) and leaves the timings alone.
"""

from __future__ import annotations

import argparse
import heapq
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np

from rdabs.conventions import full_layout
from rdabs.rd import dense_ladder, fit_flat, information_diagnostics

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "bench" / "results" / "rd.json"
CACHE = Path(tempfile.gettempdir()) / "rdabs_bench_rd"

METRIC_SETTINGS = {
    "four_rooms": dict(
        ground_cost="matching", tol=1e-4, max_iter=200, iteration="joint", wasserstein="four_rooms_published"
    ),
    "taxi": dict(ground_cost="same_action", tol=1e-8, max_iter=2000, iteration="rho", wasserstein="deterministic"),
    "doorkey": dict(ground_cost="same_action", tol=1e-4, max_iter=200, iteration="rho", wasserstein="deterministic"),
    "sysadmin": dict(
        ground_cost="same_action", tol=1e-6, max_iter=40, iteration="rho", wasserstein="exact_ot", solver="picard"
    ),
}

# (domain id, builder kwargs, fixed ladder, adaptive ladder or None if reused, max_outer, max_inner)
JOBS = [
    ("four_rooms", {}, [0.0, 5.0, 10.0, 15.0, 20.0], None, 500, 50),
    ("taxi", {}, [0.02, 0.04, 0.06, 0.08, 0.10], None, 10, 100),
    ("doorkey", {}, [6.0, 7.0, 7.5, 8.0, 10.0], dense_ladder(6, 10, 1), 200, 50),
] + [(f"sysadmin_n{N}", {"n": N}, dense_ladder(0, 10, 1), dense_ladder(0, 10, 0.1), 200, 50) for N in range(2, 8)]


def load_metric(domain, kwargs, log=print):
    """(d, S, A) for a domain id, from results/ if present, else computed (and cached)."""
    from rdabs.domains import build

    name = "sysadmin" if domain.startswith("sysadmin") else domain
    mdp = build(name, **kwargs)
    S, A = mdp.n_states, mdp.n_actions
    art = ROOT / "results" / "paper" / domain / "metric.h5"
    if art.exists():
        try:
            from rdabs.store import read_artifact

            d = np.asarray(read_artifact(art, "metric")["d"])
            return d, S, A, f"results/paper/{domain}/metric.h5"
        except Exception as exc:  # pragma: no cover - fall back to computing it
            log(f"  could not read {art}: {exc}; computing")
    CACHE.mkdir(parents=True, exist_ok=True)
    path = CACHE / f"{domain}.npy"
    if path.exists():
        return np.load(path), S, A, f"computed (cache {path})"
    from rdabs.metric import compute_metric

    t = time.perf_counter()
    res = compute_metric(
        mdp.P, mdp.R, mdp.gamma, row_groups=mdp.row_groups, choice_action=mdp.choice_action, **METRIC_SETTINGS[name]
    )
    log(f"  metric {domain}: {time.perf_counter() - t:.1f}s, max d {res.max_d:.4f}")
    np.save(path, res.d)
    return res.d, S, A, "computed"


def timed_job(d, S, A, beta, max_outer, max_inner):
    t0 = time.perf_counter()
    fit = fit_flat(d, beta, max_outer=max_outer, max_inner=max_inner)
    t1 = time.perf_counter()
    info = information_diagnostics(
        fit.encoder, fit.decoder, d, full_layout(S, A)[0]
    )  # the paper's domains: every action enabled
    t2 = time.perf_counter()
    return {
        "beta": beta,
        "fit_s": t1 - t0,
        "info_s": t2 - t1,
        "outer": fit.outer_iterations,
        "inner": fit.inner_iterations,
        "converged": fit.converged,
        "n_active": fit.n_active,
        "distortion": info["distortion"],
        "rate_bits": info["rate_bits"],
        "state_fraction": info["state_fraction"],
        "action_fraction": info["action_fraction"],
    }


def process_overhead(repeats):
    code = (
        "import time; t=time.perf_counter()\n"
        "import numpy as np, h5py\n"
        "import rdabs.stages.rd\n"
        "from rdabs.conventions import full_layout\n"
        "from rdabs.rd import fit_flat, information_diagnostics\n"
        "d=np.abs(np.subtract.outer(np.arange(12.), np.arange(12.)))\n"
        "f=fit_flat(d, 1.0, max_outer=200, max_inner=50); information_diagnostics(f.encoder, f.decoder, d, full_layout(4, 3)[0])\n"
        "print(time.perf_counter()-t)\n"
    )
    out = []
    for _ in range(repeats):
        t = time.perf_counter()
        subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, env=dict(os.environ))
        out.append(time.perf_counter() - t)
    return out


MEMORY_CHILD = r"""
import json, sys, time
import numpy as np
from rdabs.conventions import full_layout
from rdabs.rd import fit_flat, information_diagnostics

def status(key):
    return int([ln for ln in open("/proc/self/status") if ln.startswith(key)][0].split()[1]) * 1024

n, beta, mo, mi = int(sys.argv[1]), float(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
pts = np.random.default_rng(0).random((n, 3))
D = np.empty((n, n))
for i in range(0, n, 256):  # row blocks: no n x n x 3 temporary
    D[i:i + 256] = np.sqrt(((pts[i:i + 256, None, :] - pts[None, :, :]) ** 2).sum(axis=2))
before = status("VmRSS:")
t = time.perf_counter()
fit = fit_flat(D, beta, max_outer=mo, max_inner=mi)
try:  # what the rd stage does with the fit before the diagnostics (absent in older versions)
    from rdabs.stages.rd import compact_fit
    fit = compact_fit(fit, keep_full=False)
except ImportError:
    pass
info = information_diagnostics(fit.encoder, fit.decoder, D, full_layout(n // 4, 4)[0])  # 4 actions per state
print(json.dumps({"before": before, "peak": status("VmHWM:"), "seconds": time.perf_counter() - t,
                  "outer": fit.outer_iterations, "inner": fit.inner_iterations, "n_active": fit.n_active,
                  "objective_last": float(fit.objective[-1]), "distortion": info["distortion"]}))
"""


def memory(sizes, label, beta=20.0, max_outer=3, max_inner=20):
    """Peak RSS of one fit per size (module docstring); updates ``memory[label]`` of rd.json."""
    rows = []
    load = os.getloadavg()
    for n in sizes:
        out = subprocess.run(
            [sys.executable, "-c", MEMORY_CHILD, str(n), str(beta), str(max_outer), str(max_inner)],
            check=True, capture_output=True, text=True, env=dict(os.environ, OPENBLAS_NUM_THREADS="1"),
        )  # fmt: skip
        r = json.loads(out.stdout.strip().splitlines()[-1])
        extra = r["peak"] - r["before"]
        r.update(n=n, extra_peak_mb=extra / 2**20, n_by_n_arrays_at_peak=extra / (8.0 * n * n))
        rows.append(r)
        print(
            f"memory n={n}: extra peak {extra / 2**20:.0f} MB = {r['n_by_n_arrays_at_peak']:.2f} n x n arrays",
            flush=True,
        )
    result = json.loads(OUT.read_text()) if OUT.exists() else {}
    result.setdefault("memory", {})[label] = {
        "date": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "machine": {
            "node": platform.node(),
            "cpus": os.cpu_count(),
            "python": platform.python_version(),
            "numpy": np.__version__,
        },  # fmt: skip
        "loadavg_start": load,
        "loadavg_end": os.getloadavg(),
        "fit": {"beta": beta, "max_outer": max_outer, "max_inner": max_inner, "metric": "random Euclidean, unit cube"},
        "rows": rows,
    }
    OUT.write_text(json.dumps(result, indent=1, default=float) + "\n")
    print(f"wrote {OUT} (memory.{label})")


def lpt(times, workers=2):
    loads = [0.0] * workers
    heapq.heapify(loads)
    for t in sorted(times, reverse=True):
        heapq.heappush(loads, heapq.heappop(loads) + t)
    return max(loads)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--quick", action="store_true", help="single fits only (no whole-stage sweep)")
    ap.add_argument("--memory", action="store_true", help="peak RSS of one fit per size (module docstring)")
    ap.add_argument("--sizes", default="2000,4000,8000")
    ap.add_argument("--label", default="current")
    args = ap.parse_args()
    if args.memory:
        memory([int(v) for v in args.sizes.split(",")], args.label)
        return
    reps = max(1, args.repeats)
    result = {
        "benchmark": "rd stage, paper variant (cold fits), flat solver",
        "repeats": reps,
        "environment": {
            "python": platform.python_version(),
            "numpy": np.__version__,
            "machine": platform.machine(),
            "OPENBLAS_NUM_THREADS": os.environ.get("OPENBLAS_NUM_THREADS"),
            "cpus": os.cpu_count(),
            "loadavg_start": os.getloadavg(),
        },
    }
    metrics = {}
    for dom, kw, *_ in JOBS:
        print(f"metric {dom}", flush=True)
        metrics[dom] = load_metric(dom, kw)
    result["metric_sources"] = {k: v[3] for k, v in metrics.items()}

    # --- single-fit targets
    singles = {}
    for dom, beta, mo, mi, target in (
        ("taxi", 0.10, 10, 100, 20.0),
        ("taxi", 0.08, 10, 100, 20.0),
        ("four_rooms", 10.0, 500, 50, 30.0),
        ("four_rooms", 20.0, 500, 50, 30.0),
    ):
        d, S, A, _ = metrics[dom]
        runs = []
        for _ in range(reps):
            t = time.perf_counter()
            fit = fit_flat(d, beta, max_outer=mo, max_inner=mi)
            runs.append(time.perf_counter() - t)
        med = statistics.median(runs)
        singles[f"{dom}_beta={beta:g}"] = {
            "n": d.shape[0],
            "limits": [mo, mi],
            "seconds_median": med,
            "seconds_all": runs,
            "target_s": target,
            "meets_target": med <= target,
            "outer": fit.outer_iterations,
            "inner": fit.inner_iterations,
        }
        print(f"single {dom} beta={beta:g}: median {med:.2f}s {runs}", flush=True)
    result["single_fits"] = singles

    overhead = process_overhead(reps)
    result["process_overhead_s"] = {"median": statistics.median(overhead), "all": overhead}
    print(f"per-job process start-up: median {statistics.median(overhead):.2f}s", flush=True)

    if not args.quick:
        jobs = []
        for dom, _, fixed, adaptive, mo, mi in JOBS:
            d, S, A, _ = metrics[dom]
            fams = [("fixed", fixed)] + ([("adaptive", adaptive)] if adaptive is not None else [])
            for fam, lad in fams:
                for beta in lad:
                    rows = [timed_job(d, S, A, beta, mo, mi) for _ in range(reps)]
                    row = dict(rows[0])
                    row["fit_s"] = statistics.median(r["fit_s"] for r in rows)
                    row["info_s"] = statistics.median(r["info_s"] for r in rows)
                    row.update(domain=dom, family=fam)
                    jobs.append(row)
            sub = [j for j in jobs if j["domain"] == dom]
            print(
                f"stage {dom}: {len(sub)} jobs, {sum(j['fit_s'] + j['info_s'] for j in sub):.1f}s compute, "
                f"max outer {max(j['outer'] for j in sub)}",
                flush=True,
            )
        oh = statistics.median(overhead)
        compute = [j["fit_s"] + j["info_s"] for j in jobs]
        with_oh = [c + oh for c in compute]
        per_domain = {}
        for j in jobs:
            p = per_domain.setdefault(j["domain"], {"jobs": 0, "compute_s": 0.0, "max_outer": 0, "max_job_s": 0.0})
            p["jobs"] += 1
            p["compute_s"] += j["fit_s"] + j["info_s"]
            p["max_outer"] = max(p["max_outer"], j["outer"])
            p["max_job_s"] = max(p["max_job_s"], j["fit_s"] + j["info_s"])
        result["whole_stage"] = {
            "jobs": len(jobs),
            "compute_seconds_single_core": sum(compute),
            "estimated_wall_seconds_2_workers_compute_only": lpt(compute),
            "estimated_wall_seconds_2_workers_with_startup": lpt(with_oh),
            "startup_seconds_per_job_used": oh,
            "target_wall_seconds": 360,
            "meets_target": lpt(with_oh) <= 360,
            "per_domain": per_domain,
            "note": "DoorKey adaptive rungs 6, 7, 8, 10 equal the fixed fits in the cold mode; they are counted "
            "as separate jobs (as the DAG runs them). Snakemake's own per-job cost is not included.",
        }
        result["jobs"] = jobs
        print(json.dumps(result["whole_stage"], indent=1), flush=True)
    result["environment"]["loadavg_end"] = os.getloadavg()
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(result, indent=1, default=float) + "\n")
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
