#!/usr/bin/env python
"""Benchmark of the exact metric on random sparse MDPs of growing size: wall time, peak memory.

Model: ``rdabs.domains.from_file.random_sparse_mdp(S, 4, n_successors=3, seed)`` (``S`` states,
4 actions, every action enabled, so ``n = 4 S`` pairs; with ``rng = numpy.random.default_rng(seed)``
first the rewards ``R = rng.uniform(0, 1, (S, A))``, then for every pair in order 3 distinct
successor states drawn uniformly without replacement with flat-Dirichlet probabilities;
``gamma = 0.95``). Nearly every next-state law is distinct, so a metric iteration solves about
``n^2 / 2`` transports.

Metric settings: those of the default ``exact`` variant for a stochastic domain, read from
``config.yaml`` (``defaults.domains.sysadmin.metric`` merged with
``variant_overrides.exact.domains.sysadmin.metric``: Hausdorff ground cost, exact transport,
``iteration: rho``, ``tol: 1e-9``, ``max_iter: 100000``, so policy iteration to the fixed point).

Every run is a fresh child process (``OPENBLAS_NUM_THREADS=1``, ``--threads`` metric threads);
recorded: wall and CPU seconds of ``compute_metric``, the child's peak RSS
(``resource.getrusage(RUSAGE_SELF).ru_maxrss`` at its end), the whole child's CPU seconds and peak RSS
from its rusage (``os.wait4``: imports, model and numba compilation included), the load average, rounds, residual, ``max d``, the
transport counts and a SHA-256 of ``d`` (to compare codes). A size whose run exceeds ``--timeout``
seconds is recorded as timed out (with the peak RSS it had reached, the child's rusage after the
kill) and no larger size is tried. Growth exponents
``log(t2 / t1) / log(n2 / n1)`` between consecutive sizes are computed for wall time and peak RSS.
Results go to ``bench/results/metric_scale.json`` (merged by label, so a second code's runs can be
added with ``--label`` and ``--src``).

Side by side (``--against``): at each size the two codes' runs alternate (against, src, against, ...),
both with the Python running this script; the first run of each saves ``d`` and the two are compared
(``max |d_against - d_src|``, equal bytes). The worker uses only what both codes have: it passes the
choice layout (``row_groups``, ``choice_action``) when the model carries one and a dense ``(S, A, S)``
``P`` otherwise (the earlier full layout, the same pair order ``s * A + a`` when every action is enabled).

Usage::

    OPENBLAS_NUM_THREADS=1 python bench/bench_metric_scale.py --sizes 500,1000 --runs 3 [--label main]
    OPENBLAS_NUM_THREADS=1 python bench/bench_metric_scale.py --sizes 500 --runs 1 --label old --src /path/to/src
    # side by side: alternating runs of two codes at each size, under the same load
    OPENBLAS_NUM_THREADS=1 python bench/bench_metric_scale.py --sizes 500,250 --runs 3 --threads 1 \
        --against /old/clone/src --src /new/clone/src --label old_vs_new
"""

from __future__ import annotations

import argparse
import datetime
import json
import math
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import yaml

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent

_WORKER = r"""
import hashlib, json, resource, sys, time
import numpy as np
spec = json.loads(sys.argv[1])
from rdabs.domains.from_file import random_sparse_mdp
from rdabs.metric import compute_metric
m = random_sparse_mdp(spec["S"], 4, 3, spec["seed"])
def log(msg):
    print(msg, file=sys.stderr, flush=True)
# the choice layout (row_groups, choice_action) where the code has one; a dense (S, A, S) P before it
layout = {k: getattr(m, k) for k in ("row_groups", "choice_action") if hasattr(m, k)}
t = time.perf_counter(); c = time.process_time()
res = compute_metric(m.P, m.R, m.gamma, threads=spec["threads"], log=log, **layout, **spec["metric"])
wall = time.perf_counter() - t; cpu = time.process_time() - c
if spec.get("save_d"):
    np.save(spec["save_d"], np.ascontiguousarray(res.d))
info = {k: v for k, v in res.info.items() if k not in ("transport", "seconds")}
out = {"wall_s": wall, "cpu_s": cpu, "peak_rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
       "n": int(res.d.shape[0]), "iterations": res.iterations,
       "final_change": res.final_change, "converged": res.converged, "max_d": res.max_d,
       "d_sha256": hashlib.sha256(np.ascontiguousarray(res.d).tobytes()).hexdigest(),
       "rho_sha256": hashlib.sha256(np.ascontiguousarray(res.rho).tobytes()).hexdigest(),
       "info": info, "transport": res.info.get("transport")}
print("RESULT " + json.dumps(out, default=float))
"""


def exact_metric_settings():
    """The ``exact`` variant's metric block for a stochastic domain (SysAdmin's, from config.yaml)."""
    cfg = yaml.safe_load((ROOT / "config.yaml").read_text())
    base = dict(cfg["defaults"]["domains"]["sysadmin"]["metric"])
    base.update(cfg["variant_overrides"]["exact"]["domains"]["sysadmin"]["metric"])
    base.pop("certify", None)  # deterministic path only
    return base


def run_one(S, seed, threads, metric, src, timeout, save_d=None):
    """One fresh child process; its own CPU time and peak RSS from ``os.wait4`` (the child's rusage)."""
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
    env["PYTHONPATH"] = str(src)
    spec = {"S": S, "seed": seed, "threads": threads, "metric": metric, "save_d": save_d}
    load = os.getloadavg()
    t = time.perf_counter()
    with tempfile.TemporaryFile("w+") as fo, tempfile.TemporaryFile("w+") as fe:
        p = subprocess.Popen([sys.executable, "-c", _WORKER, json.dumps(spec)], stdout=fo, stderr=fe, env=env)
        timer = threading.Timer(timeout, p.kill)
        timer.start()
        _, status, ru = os.wait4(p.pid, 0)
        timer.cancel()
        p.returncode = os.waitstatus_to_exitcode(status)
        fo.seek(0)
        fe.seek(0)
        stdout, stderr = fo.read(), fe.read()
    child = {
        "process_wall_s": time.perf_counter() - t,
        "child_cpu_s": ru.ru_utime + ru.ru_stime,
        "child_peak_rss_mib": ru.ru_maxrss / 1024,
        "load_at_start": load,
    }
    if p.returncode != 0 and child["process_wall_s"] >= timeout:
        return {
            "timed_out_after_s": timeout,
            "peak_rss_mib_until_stopped": ru.ru_maxrss / 1024,
            "log_tail": stderr.splitlines()[-20:],
            **child,
        }
    if p.returncode != 0:
        return {"failed": p.returncode, "log_tail": stderr.splitlines()[-20:], **child}
    out = json.loads([ln for ln in stdout.splitlines() if ln.startswith("RESULT ")][-1][len("RESULT ") :])
    out.update(child)
    out["log"] = stderr.splitlines()[-40:]
    return out


def summary(runs):
    ok = [r for r in runs if "wall_s" in r]
    if not ok:
        return {"runs": runs}
    first = ok[0]
    return {
        "n": first["n"],
        "runs": len(ok),
        "median_wall_s": statistics.median(r["wall_s"] for r in ok),
        "median_cpu_s": statistics.median(r["cpu_s"] for r in ok),
        "wall_s": [round(r["wall_s"], 2) for r in ok],
        "cpu_s": [round(r["cpu_s"], 2) for r in ok],
        "peak_rss_mib": max(r["peak_rss_mib"] for r in ok),
        "peak_rss_mib_runs": [round(r["peak_rss_mib"], 1) for r in ok],
        "median_child_cpu_s": statistics.median(r["child_cpu_s"] for r in ok),
        "median_process_wall_s": statistics.median(r["process_wall_s"] for r in ok),
        "median_child_peak_rss_mib": statistics.median(r["child_peak_rss_mib"] for r in ok),
        "child_cpu_s": [round(r["child_cpu_s"], 2) for r in ok],
        "process_wall_s": [round(r["process_wall_s"], 2) for r in ok],
        "child_peak_rss_mib": [round(r["child_peak_rss_mib"], 1) for r in ok],
        "load_at_start": [r["load_at_start"] for r in ok],
        "iterations": first["iterations"],
        "final_change": first["final_change"],
        "max_d": first["max_d"],
        "d_sha256": first["d_sha256"],
        "rho_sha256": first["rho_sha256"],
        "same_d_every_run": len({r["d_sha256"] for r in ok}) == 1,
        "info": first["info"],
        "transport": first["transport"],
        "log": first["log"],
    }


def exponents(cases):
    """``log(y2 / y1) / log(n2 / n1)`` between consecutive finished sizes, for wall time and peak RSS."""
    done = sorted((c for c in cases.values() if "median_wall_s" in c), key=lambda c: c["n"])
    out = []
    for a, b in zip(done, done[1:]):
        r = math.log(b["n"] / a["n"])
        out.append(
            {
                "n": [a["n"], b["n"]],
                "wall": math.log(b["median_wall_s"] / a["median_wall_s"]) / r,
                "peak_rss": math.log(b["peak_rss_mib"] / a["peak_rss_mib"]) / r,
            }
        )
    return out


def commit_of(src) -> str:
    return subprocess.run(
        ["git", "-C", str(Path(src).parent), "rev-parse", "HEAD"], capture_output=True, text=True
    ).stdout.strip()


def compare_d(path_a, path_b):
    """``max |d_a - d_b|`` and whether the two arrays are equal byte for byte."""
    import numpy as np

    da, db = np.load(path_a), np.load(path_b)
    if da.shape != db.shape:
        return {"shapes": [list(da.shape), list(db.shape)]}
    return {"max_abs_difference": float(np.max(np.abs(da - db))), "bytes_equal": da.tobytes() == db.tobytes()}


def side_by_side_case(S, args, metric, tmp):
    """``--runs`` alternating runs (against, src, against, src, ...) at one size."""
    res = {"against": [], "src": []}
    for r in range(args.runs):
        for key, src in (("against", args.against), ("src", args.src)):
            print(f"[side by side] S={S} {key} run {r + 1}/{args.runs} load {os.getloadavg()[0]:.2f}", flush=True)
            save = str(Path(tmp) / f"d_{key}_S{S}.npy") if r == 0 else None
            res[key].append(run_one(S, args.seed, args.threads, metric, src, args.timeout, save))
            print(f"  cpu {res[key][-1].get('cpu_s')} s wall {res[key][-1].get('wall_s')} s", flush=True)
    case = {"S": S, "against": summary(res["against"]), "src": summary(res["src"])}
    a, b = case["against"], case["src"]
    if "median_wall_s" in a and "median_wall_s" in b:
        for k in ("wall_s", "cpu_s", "child_cpu_s", "process_wall_s", "child_peak_rss_mib"):
            case[f"ratio_against_over_src_{k}"] = a[f"median_{k}"] / b[f"median_{k}"]
        case["wall_ratio_src_over_against"] = b["median_wall_s"] / a["median_wall_s"]
        case["cpu_ratio_src_over_against"] = b["median_cpu_s"] / a["median_cpu_s"]
        case["peak_rss_ratio_src_over_against"] = b["peak_rss_mib"] / a["peak_rss_mib"]
        case["same_d"] = a["d_sha256"] == b["d_sha256"] and a["rho_sha256"] == b["rho_sha256"]
        case["d_against_vs_src"] = compare_d(Path(tmp) / f"d_against_S{S}.npy", Path(tmp) / f"d_src_S{S}.npy")
    return case


def side_by_side(args):
    """``--runs`` alternating runs of ``--against`` and ``--src`` at each size; medians, ratios, d compared."""
    sizes = [int(x) for x in args.sizes.split(",")]
    metric = exact_metric_settings()
    block = {
        "date": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC"),
        "machine": {"nproc": os.cpu_count(), "cpu": platform.processor() or platform.machine()},
        "python": f"{platform.python_version()}, the interpreter running this script, for both",
        "commits": {"against": commit_of(args.against), "src": commit_of(args.src)},
        "load_before": os.getloadavg(),
        "threads": args.threads,
        "metric": metric,
        "order": "per size: against, src, against, src, ... (each run a fresh child process)",
        "cases": {},
    }
    out = Path(args.out)
    with tempfile.TemporaryDirectory() as tmp:
        for S in sizes:
            block["cases"][f"S{S}"] = case = side_by_side_case(S, args, metric, tmp)
            block["load_after"] = os.getloadavg()
            data = json.loads(out.read_text()) if out.exists() else {}
            data[f"{args.label}_side_by_side"] = block  # written after every size: nothing measured is lost
            out.write_text(json.dumps(data, indent=1, default=float) + "\n")
            print({k: v for k, v in case.items() if "ratio" in k or k in ("same_d", "d_against_vs_src")}, flush=True)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="500,1000,2000,4000", help="numbers of states S (n = 4 S pairs)")
    ap.add_argument("--runs", type=int, default=3, help="runs per size (median); 1 for the largest is fine")
    ap.add_argument("--runs-largest", type=int, default=None, help="runs of the largest size (default --runs)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--timeout", type=float, default=900.0, help="seconds per run; larger sizes are skipped after")
    ap.add_argument("--label", default="current", help="name of the code measured (key in the results)")
    ap.add_argument("--src", default=str(ROOT / "src"), help="the package source directory to measure")
    ap.add_argument("--out", default=str(HERE / "results" / "metric_scale.json"))
    ap.add_argument(
        "--against",
        default=None,
        help="another package source directory: runs of it and of --src alternate at each size "
        "(side by side under the same load), stored under '<label>_side_by_side'",
    )
    args = ap.parse_args(argv)
    if args.against:
        return side_by_side(args)
    sizes = [int(s) for s in args.sizes.split(",")]
    metric = exact_metric_settings()
    commit = subprocess.run(
        ["git", "-C", str(Path(args.src).parent), "rev-parse", "--short", "HEAD"], capture_output=True, text=True
    ).stdout.strip()
    block = {
        "date": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC"),
        "machine": {"nproc": os.cpu_count(), "cpu": platform.processor() or platform.machine()},
        "load_before": os.getloadavg(),
        "commit": commit,
        "threads": args.threads,
        "metric": metric,
        "cases": {},
    }
    for S in sizes:
        runs = args.runs_largest if (S == max(sizes) and args.runs_largest) else args.runs
        res = []
        for r in range(runs):
            print(f"[{args.label}] S={S} run {r + 1}/{runs} load {os.getloadavg()[0]:.2f}", flush=True)
            res.append(run_one(S, args.seed, args.threads, metric, args.src, args.timeout))
            w = res[-1].get("wall_s")
            print(f"  wall {w} s, peak {res[-1].get('peak_rss_mib')} MiB" if w else f"  {res[-1]}", flush=True)
            if "wall_s" not in res[-1]:
                break
        block["cases"][f"S{S}"] = summary(res)
        if "wall_s" not in res[-1]:
            break
    block["load_after"] = os.getloadavg()
    block["exponents"] = exponents(block["cases"])
    out = Path(args.out)
    data = json.loads(out.read_text()) if out.exists() else {}
    data.setdefault(
        "model",
        "random_sparse_mdp(S, 4 actions, 3 successors, seed): uniform successors without replacement, "
        "flat-Dirichlet probabilities, rewards uniform in [0, 1], gamma 0.95; n = 4 S pairs",
    )
    data[args.label] = block
    out.write_text(json.dumps(data, indent=1, default=float) + "\n")
    print(json.dumps({k: v.get("median_wall_s") for k, v in block["cases"].items()}), block["exponents"])


if __name__ == "__main__":
    main()
