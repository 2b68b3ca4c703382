#!/usr/bin/env python
"""Benchmark of the exact transport engine of the metric stage (rdabs.metric.transport).

Parts (``--parts``, comma separated; each part's results are merged into ``--out``):

* ``solves``: per-solve time on the reduced SysAdmin supports at N = 7 and N = 8 - the new engine
  cold, warm after one Picard step, and warm with unchanged costs, against POT's network simplex
  (``ot.lp.emd_wrap.emd_c``, on the same precomputed marginals and cost matrices, so the Python
  around it is not counted) cold and warm-started with the dual potentials of its own solve of the
  previous iterate (``alpha_init`` / ``beta_init``, what ``ot.emd(..., potentials_init=(u, v))``
  passes down). The costs are the `paper` metric's Picard iterates 29 and 30 (same-action ground
  cost), the pairs 1000 random orbit pairs with >= 2 atoms on each side; both warm variants time
  the step from iterate 29 to 30.
* ``metric``: ``rdabs.metric.compute_metric`` on the built SysAdmin MDP with exactly the parameters
  of ``config.yaml``'s `paper` and `exact` sysadmin blocks, N = 7 and N = 8, the new engine with 1
  and 2 threads and the previous code (``--old-src``, POT inside) side by side in the same session.
  Each run is a fresh process (one untimed N = 3 warm-up first, which loads or compiles the numba
  cache); medians of ``--runs`` runs (one run of the previous code at N = 8: about 15-22 minutes
  each). The new metric ``d`` is compared with the previous code's (max absolute difference).
* ``random``: a seeded random MDP, 500 states x 4 actions x 3 successors per pair (successor states
  uniform without replacement, probabilities Dirichlet(1), rewards uniform in [0, 1], gamma 0.95;
  ``random_mdp`` below, seed 0), exact metric (hausdorff ground cost, policy iteration to its fixed
  point) on one thread. Target: <= 300 s.
* ``n9``: SysAdmin N = 9 (512 states x 10 actions), both variants, 2 threads, time and peak RSS;
  a run is stopped after ``--n9-timeout`` seconds, and the per-iteration progress lines it logged
  are kept for a projection.

Every run records wall and CPU seconds and the process's peak RSS. The header records the date,
``nproc``, the CPU model, the load average before and after, and the git commit.

Usage::

    OPENBLAS_NUM_THREADS=1 python bench/bench_transport.py --parts solves,metric,random,n9
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
SCRATCH = Path(os.environ.get("RDABS_BENCH_SCRATCH", tempfile.gettempdir())) / "rdabs-bench-transport"

_WORKER = r"""
import json, resource, sys, time
import numpy as np
spec = json.loads(sys.argv[1])

def random_mdp(S=500, A=4, succ=3, seed=0):
    rng = np.random.default_rng(seed)
    P = np.zeros((S, A, S))
    for s in range(S):
        for a in range(A):
            P[s, a, rng.choice(S, size=succ, replace=False)] = rng.dirichlet(np.ones(succ))
    return P, rng.random((S, A))

from rdabs.conventions import from_dense
from rdabs.domains import build
from rdabs.metric import compute_metric
lines = []
def log(msg):
    lines.append(msg)
    print(msg, file=sys.stderr, flush=True)
kw = dict(spec["metric"])
if spec.get("threads") is not None:
    kw["threads"] = spec["threads"]
if spec["warmup"]:
    w = build("sysadmin", n=3, **spec["mdp"])
    compute_metric(w.P, w.R, w.gamma, row_groups=w.row_groups, choice_action=w.choice_action, **kw)
if spec["domain"] == "random":
    lay = from_dense(*random_mdp(seed=spec.get("seed", 0)))
    P, R, gamma, rg, ca = lay["P"], lay["R"], 0.95, lay["row_groups"], lay["choice_action"]
else:
    m = build("sysadmin", n=spec["n"], **spec["mdp"])
    P, R, gamma, rg, ca = m.P, m.R, m.gamma, m.row_groups, m.choice_action
t = time.perf_counter(); c = time.process_time()
res = compute_metric(P, R, gamma, row_groups=rg, choice_action=ca, log=log, **kw)
wall = time.perf_counter() - t; cpu = time.process_time() - c
if spec.get("save_d"):
    np.save(spec["save_d"], res.d)
info = {k: v for k, v in res.info.items() if k not in ("transport", "seconds")}
out = {"wall_s": wall, "cpu_s": cpu, "peak_rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
       "iterations": res.iterations, "final_change": res.final_change, "converged": res.converged,
       "max_d": res.max_d, "info": info}
if "transport" in res.info:
    out["transport"] = res.info["transport"]
print("RESULT " + json.dumps(out))
"""

_SOLVES = r"""
import json, statistics, sys, time
import numpy as np
from ot.lp.emd_wrap import emd_c
from rdabs.domains import build
from rdabs.metric.fixed_point import _make_update, _select_backend
from rdabs.metric.ground import ground_cost_code, label_set_ids, mismatch_distance
from rdabs.metric.wasserstein import MASS_EPS, PairSolver
spec = json.loads(sys.argv[1])
m = build("sysadmin", n=spec["n"], **spec["mdp"])
rg, ca = m.row_groups, m.choice_action
be = _select_backend(m.dense_P(), m.R, rg, ca, "exact_ot", "same_action", "auto", None)
update = _make_update(be.idx, m.R, rg, label_set_ids(rg, ca), m.gamma, ground_cost_code("same_action"),
                      mismatch_distance(m.R, m.gamma))
rho = np.zeros((m.n_states,) * 2)
iterates = []
for k in range(30):
    rho = update(be.table(rho, "iter"))
    iterates.append(rho)
rho_a, rho_b = iterates[-2], iterates[-1]  # Picard iterates 29 and 30
rng = np.random.default_rng(0)
lp = np.flatnonzero(be.solver._lp)
pick = np.sort(rng.choice(lp, size=min(spec["pairs"], len(lp)), replace=False))
rows, (pi, pj) = be.solver.rows, be.solver.pair_rows(pick)
probs = []  # (a, b, cost at iterate 29, cost at iterate 30)
for i, j in zip(pi, pj):
    d = rows[i] - rows[j]
    src = np.flatnonzero(d > MASS_EPS); snk = np.flatnonzero(d < -MASS_EPS)
    a = d[src]; b = -d[snk]; b = b * (a.sum() / b.sum())
    probs.append((a, b, np.ascontiguousarray(rho_a[np.ix_(src, snk)]), np.ascontiguousarray(rho_b[np.ix_(src, snk)])))
n = len(pick)
def timed(f):
    t = time.process_time(); out = f(); return time.process_time() - t, out
res = {"pairs": n, "mean_support": [float(x) for x in be.solver.sizes[pick].mean(0)], "runs": spec["runs"]}
# POT's dual potentials of every problem at iterate 29: the warm start of its solve at iterate 30, the
# same Picard step the package's warm basis is timed on (emd_c returns G, cost, u, v, result code)
duals = [emd_c(a, b, Ca, 10**8, 1, None, None)[2:4] for a, b, Ca, _ in probs]
cold, warm_step, warm_same, pot, pot_warm = [], [], [], [], []
for r in range(spec["runs"] + 1):  # the first round compiles / warms caches and is not counted
    ps = PairSolver(rows, pi, pj)
    t_cold, v_cold = timed(lambda: ps.solve(rho_b)); st_cold = dict(ps.last)
    ps2 = PairSolver(rows, pi, pj); ps2.solve(rho_a)
    t_step, v_step = timed(lambda: ps2.solve(rho_b)); st_step = dict(ps2.last)
    t_same, _ = timed(lambda: ps2.solve(rho_b)); st_same = dict(ps2.last)
    t_pot, v_pot = timed(lambda: [emd_c(a, b, Cb, 10**8, 1, None, None)[1] for a, b, _, Cb in probs])
    t_potw, out_potw = timed(lambda: [emd_c(a, b, Cb, 10**8, 1, u, v) for (a, b, _, Cb), (u, v) in zip(probs, duals)])
    if r:
        cold.append(t_cold); warm_step.append(t_step); warm_same.append(t_same); pot.append(t_pot)
        pot_warm.append(t_potw)
v_pot = np.array(v_pot)
v_potw = np.array([o[1] for o in out_potw])
codes_potw = sorted({int(o[4]) for o in out_potw})
ms = lambda ts: 1e3 * statistics.median(ts) / n
res.update({
    "new_cold_ms": ms(cold), "new_warm_after_picard_step_ms": ms(warm_step), "new_warm_unchanged_ms": ms(warm_same),
    "pot_cold_ms": ms(pot), "pot_warm_potentials_after_picard_step_ms": ms(pot_warm),
    "cold_pivots_per_solve": st_cold["pivots"] / n, "warm_step_pivots_per_solve": st_step["pivots"] / n,
    "warm_step_pairs_pivoted": st_step["pivoted"], "warm_unchanged_pivots": st_same["pivots"],
    "max_abs_diff_vs_pot": float(np.max(np.abs(v_cold - v_pot))),
    "max_abs_diff_pot_warm_vs_cold": float(np.max(np.abs(v_potw - v_pot))),
    "pot_warm_result_codes": codes_potw,
    "max_abs_diff_warm_vs_cold": float(np.max(np.abs(v_step - v_cold))),
})
res["speedup_cold_vs_pot"] = res["pot_cold_ms"] / res["new_cold_ms"]
res["speedup_warm_step_vs_pot"] = res["pot_cold_ms"] / res["new_warm_after_picard_step_ms"]
res["speedup_pot_warm_vs_pot_cold"] = res["pot_cold_ms"] / res["pot_warm_potentials_after_picard_step_ms"]
res["speedup_warm_step_vs_pot_warm"] = (
    res["pot_warm_potentials_after_picard_step_ms"] / res["new_warm_after_picard_step_ms"]
)
print("RESULT " + json.dumps(res))
"""


def _config_blocks():
    import yaml

    cfg = yaml.safe_load((ROOT / "config.yaml").read_text())
    sys_block = cfg["defaults"]["domains"]["sysadmin"]
    paper = dict(sys_block["metric"])
    exact = dict(paper, **cfg["variant_overrides"]["exact"]["domains"]["sysadmin"]["metric"])
    return dict(sys_block["mdp"]), {"paper": paper, "exact": exact}, float(cfg["defaults"]["gamma"])


def _env(src):
    env = dict(os.environ)
    for k in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        env[k] = "1"
    env["PYTHONPATH"] = str(src)
    if Path(src).resolve() != (ROOT / "src").resolve():
        # the previous code's tree is read-only: its numba cache and bytecode go elsewhere
        env["NUMBA_CACHE_DIR"] = str(SCRATCH / "numba-cache-old")
        env["PYTHONDONTWRITEBYTECODE"] = "1"
    return env


def _run(code, spec, src, timeout=None):
    t = time.perf_counter()
    try:
        p = subprocess.run(
            [sys.executable, "-c", code, json.dumps(spec)],
            capture_output=True,
            text=True,
            env=_env(src),
            cwd=SCRATCH,
            timeout=timeout,
        )
    except subprocess.TimeoutExpired as e:
        err = e.stderr.decode() if isinstance(e.stderr, bytes) else (e.stderr or "")
        return {"timed_out_after_s": timeout, "log_tail": err.splitlines()[-40:]}
    if p.returncode != 0:
        raise RuntimeError(f"benchmark worker failed ({spec}):\n{p.stderr[-4000:]}")
    out = json.loads([ln for ln in p.stdout.splitlines() if ln.startswith("RESULT ")][-1][len("RESULT ") :])
    out["process_wall_s"] = time.perf_counter() - t
    out["log"] = [ln for ln in p.stderr.splitlines() if "round" in ln or "iteration" in ln or "final" in ln][-60:]
    return out


def _summary(runs):
    ok = [r for r in runs if "wall_s" in r]
    if not ok:
        return {"runs": runs}
    return {
        "median_wall_s": statistics.median(r["wall_s"] for r in ok),
        "median_cpu_s": statistics.median(r["cpu_s"] for r in ok),
        "wall_s": [round(r["wall_s"], 2) for r in ok],
        "cpu_s": [round(r["cpu_s"], 2) for r in ok],
        "peak_rss_mib": max(r["peak_rss_mib"] for r in ok),
        "iterations": ok[0]["iterations"],
        "final_change": ok[0]["final_change"],
        "max_d": ok[0]["max_d"],
        "info": ok[0]["info"],
        "transport": ok[0].get("transport"),
        "log": ok[0].get("log"),
    }


def part_solves(args, mdp_kw):
    out = {}
    for n in args.solves_n:
        spec = {"n": n, "mdp": mdp_kw, "pairs": 1000, "runs": args.runs}
        print(f"solves N={n}", flush=True)
        out[f"n{n}"] = _run(_SOLVES, spec, ROOT / "src")
        out[f"n{n}"].pop("log", None)
    return out


def part_metric(args, mdp_kw, blocks):
    import numpy as np

    out = {}
    for n in args.metric_n:
        for variant in ("paper", "exact"):
            case = {}
            impls = [("old", Path(args.old_src), None)] if args.old_src else []
            impls += [("new_threads1", ROOT / "src", 1), ("new_threads2", ROOT / "src", 2)]
            for label, src, threads in impls:
                runs = 1 if (label == "old" and n >= 8) else args.runs
                res = []
                for r in range(runs):
                    d_path = SCRATCH / f"d_n{n}_{variant}_{label}.npy"
                    spec = {"domain": "sysadmin", "n": n, "mdp": mdp_kw, "metric": blocks[variant], "threads": threads}
                    spec.update({"warmup": True, "save_d": str(d_path) if r == 0 else None})
                    print(f"metric N={n} {variant} {label} run {r + 1}/{runs}", flush=True)
                    res.append(_run(_WORKER, spec, src))
                case[label] = _summary(res)
            if args.old_src:
                d_old = np.load(SCRATCH / f"d_n{n}_{variant}_old.npy")
                for label in ("new_threads1", "new_threads2"):
                    d_new = np.load(SCRATCH / f"d_n{n}_{variant}_{label}.npy")
                    case[label]["max_abs_diff_d_vs_old"] = float(np.max(np.abs(d_new - d_old)))
                    case[f"speedup_{label}_vs_old"] = case["old"]["median_wall_s"] / case[label]["median_wall_s"]
            d1 = np.load(SCRATCH / f"d_n{n}_{variant}_new_threads1.npy")
            d2 = np.load(SCRATCH / f"d_n{n}_{variant}_new_threads2.npy")
            case["threads_1_vs_2_d_identical_bytes"] = d1.tobytes() == d2.tobytes()
            out[f"n{n}_{variant}"] = case
    return out


def part_random(args, blocks):
    exact = dict(blocks["exact"])
    spec = {"domain": "random", "seed": 0, "mdp": {}, "metric": exact, "threads": 1, "warmup": False}
    res = []
    for r in range(args.random_runs):
        print(f"random MDP run {r + 1}/{args.random_runs}", flush=True)
        res.append(_run(_WORKER, spec, ROOT / "src"))
    out = _summary(res)
    out["generator"] = (
        "random_mdp(S=500, A=4, succ=3, seed=0): numpy default_rng(seed); for every (s, a) in order, "
        "succ successor states by rng.choice(S, succ, replace=False) with probabilities "
        "rng.dirichlet(ones(succ)); then R = rng.random((S, A)); gamma = 0.95"
    )
    out["target_s"] = 300.0
    out["meets_target"] = out.get("median_wall_s", float("inf")) <= 300.0
    return out


def part_n9(args, mdp_kw, blocks):
    out = {}
    for variant in ("paper", "exact"):
        spec = {"domain": "sysadmin", "n": 9, "mdp": mdp_kw, "metric": blocks[variant], "threads": 2}
        spec.update({"warmup": True, "save_d": None})
        print(f"N=9 {variant}", flush=True)
        res = _run(_WORKER, spec, ROOT / "src", timeout=args.n9_timeout)
        out[variant] = res if "timed_out_after_s" in res else _summary([res])
    return out


def _machine():
    def sh(cmd):
        try:
            return subprocess.run(cmd, capture_output=True, text=True, shell=True).stdout.strip()
        except OSError:
            return ""

    model = [ln.split(":", 1)[1].strip() for ln in sh("lscpu").splitlines() if ln.startswith("Model name")]
    return {
        "date": datetime.datetime.now().astimezone().isoformat(timespec="seconds"),
        "nproc": int(sh("nproc") or os.cpu_count()),
        "cpu": model[0] if model else platform.processor(),
        "python": platform.python_version(),
        "git_commit": sh(f"git -C {ROOT} rev-parse HEAD"),
        "git_dirty": bool(sh(f"git -C {ROOT} status --porcelain --untracked-files=no")),
        "loadavg_start": list(os.getloadavg()),
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--parts", default="solves,metric,random,n9")
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--random-runs", type=int, default=3)
    ap.add_argument("--metric-n", default="7,8")
    ap.add_argument("--solves-n", default="7,8")
    ap.add_argument(
        "--old-src",
        default=None,
        help="src/ of a checkout of the previous code (POT inside, e.g. commit a4fa0a3) to time beside the new engine",
    )
    ap.add_argument("--n9-timeout", type=float, default=3600.0)
    ap.add_argument("--out", default=str(HERE / "results" / "transport.json"))
    args = ap.parse_args()
    args.metric_n = [int(x) for x in args.metric_n.split(",")]
    args.solves_n = [int(x) for x in args.solves_n.split(",")]
    SCRATCH.mkdir(parents=True, exist_ok=True)
    out_path = Path(args.out)
    results = json.loads(out_path.read_text()) if out_path.exists() else {}
    mdp_kw, blocks, gamma = _config_blocks()
    results.setdefault("benchmark", "exact transport engine of the metric stage (bench/bench_transport.py)")
    results["config_blocks"] = {"sysadmin_mdp": mdp_kw, "metric": blocks, "gamma": gamma}
    for part in args.parts.split(","):
        header = _machine()
        t = time.perf_counter()
        if part == "solves":
            body = part_solves(args, mdp_kw)
        elif part == "metric":
            body = part_metric(args, mdp_kw, blocks)
        elif part == "random":
            body = part_random(args, blocks)
        elif part == "n9":
            body = part_n9(args, mdp_kw, blocks)
        else:
            raise SystemExit(f"unknown part {part!r}; parts: solves, metric, random, n9")
        header["loadavg_end"] = list(os.getloadavg())
        header["part_wall_s"] = time.perf_counter() - t
        results[part] = {"machine": header, "results": body}
        out_path.parent.mkdir(parents=True, exist_ok=True)
        out_path.write_text(json.dumps(results, indent=1) + "\n")
        print(f"wrote part {part} to {out_path}", flush=True)


if __name__ == "__main__":
    main()
