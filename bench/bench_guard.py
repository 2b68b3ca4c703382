"""The size guard against measured peaks: each stage's estimate (``rdabs.sizing``) beside its peak RSS.

    python bench/bench_guard.py --tree DIR           # tree, default, random, sysadmin_n8 (DIR: a default run)
    python bench/bench_guard.py --parts plan --label before --code /tmp/old/src
    python bench/bench_guard.py --parts recompute    # after a change of the estimates
    python bench/bench_guard.py --parts default --kinds plan_adaptive --tree DIR   # one kind again

Parts:

* ``tree``: a finished default run (``--tree DIR``, the directory holding ``results/`` and
  ``benchmarks/``): every job's ``max_rss`` from its Snakemake benchmark file (MiB, converted to
  MB) beside the estimate of its stage from the artifacts' sizes (without the job's counts). Snakemake
  samples the memory every 0.5 s and then every 30 s, so a short job's ``max_rss`` misses its peak:
  these rows are shown, not checked;
* ``default``: the same jobs run again, one of each kind per domain of the ``paper`` variant, by their
  stage runners in fresh processes from a copy of the tree's inputs (:func:`default_part`);
* ``random``: seeded random sparse MDPs (``from_file.random_sparse_mdp``, 4 actions, 3 successors)
  with S = 250, 500, 1000 states; each stage runner (metric on the exact-OT path, one fit, a fixed and
  an adaptive plan of three rungs, the baselines) in a fresh process, peak ``VmHWM``;
* ``plan``: fixed-beta and adaptive plans at n = 2000, 4000, 8000 (:func:`plan_part`), under a
  ``--label`` (``--code`` runs another commit's ``src``, e.g. ``before``);
* ``recompute``: today's estimates of the stored rows, without measuring again;
* ``sysadmin_n8``: the ``paper`` metric of SysAdmin N = 8 (the default parameters, 3 iterations:
  the transport store is allocated before the first one) in a fresh process.

Each row: stage, model, S, n, m, the counts the job's guard uses, the estimate (``estimate_mb``), the
peak and their ratio; ``tests/test_sizing.py`` recomputes every estimate from the row and checks it
lies between the peak and twice it (the ``default``, ``random``, ``sysadmin_n8`` and ``plan`` rows).
Written to ``bench/results/guard.json`` (each part's rows replaced, the others kept) with the date,
the machine and the load.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import subprocess
import sys
import tempfile
import time
from datetime import UTC, datetime
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "bench" / "results" / "guard.json"
MIB = 2**20

CHILD = r"""
import json, sys
stage, root, spec = sys.argv[1], sys.argv[2], json.loads(sys.argv[3])
import importlib
module = "plan" if stage.startswith("plan") else stage
globals()[module] = importlib.import_module(f"rdabs.stages.{module}")  # only the stage's own imports, as in its job
log = lambda m: None
base = f"{root}/v/d"
inp = {"mdp": f"{base}/mdp.h5", "metric": f"{base}/metric.h5"}
FIT = {"family": "fixed", "max_outer": spec.get("max_outer", 5), "max_inner": 20, "tol": 1e-6, "prune_threshold": 1e-4,
       "q_floor": 1e-15, "tie_rtol": 1e-9, "outer_stop": "decoder", "objective_eps": 1e-6, "warm_start": False,
       "store_full_encoder": False}
PLAN = {"budget": spec.get("budget", 2), "residual": "grounded", "switch_error": "mu_average", "value_iteration_tol": 1e-12,
        "value_iteration_max_iter": 20000, "merge_duplicates": False, "tie_rtol": 1e-9}
betas = spec.get("betas", [0.5, 1.0, 2.0])
fits = [f"{base}/rd/fixed/beta={b}.h5" for b in betas]
if stage == "mdp":
    mdp.run({}, {"h5": inp["mdp"]}, spec["mdp"], variant="v", domain="d", log=log, results_root=root)
elif stage == "metric":
    metric.run({"mdp": inp["mdp"]}, {"h5": inp["metric"]}, spec["metric"], variant="v", domain="d", log=log,
               results_root=root, **({"threads": 1} if "threads" in metric.run.__code__.co_varnames else {}))
elif stage == "rd":
    for b, out in zip(betas, fits):
        rd.run(inp, {"h5": out}, {**FIT, "beta": b}, variant="v", domain="d", log=log, results_root=root)
elif stage == "plan_fixed":
    plan.run({**inp, "fit": fits[1]}, {"h5": f"{base}/plan/fixed.h5"}, {**PLAN, "kind": "fixed"}, variant="v",
             domain="d", log=log, results_root=root)
elif stage == "plan_adaptive":
    plan.run({**inp, "fits": fits}, {"h5": f"{base}/plan/adaptive.h5"}, {**PLAN, "kind": "adaptive", "betas": betas},
             variant="v", domain="d", log=log, results_root=root)
elif stage == "baselines":
    baselines.run(inp, {"h5": f"{base}/baselines.h5"}, {"bisimulation_decimals": 9, "homomorphism_rel_tol": 1e-8},
                  variant="v", domain="d", log=log, results_root=root)
hwm = [l for l in open("/proc/self/status") if l.startswith("VmHWM:")]
print(json.dumps(int(hwm[0].split()[1])))
"""

METRIC_RANDOM = {"ground_cost": "hausdorff", "wasserstein": "auto", "iteration": "rho", "tol": 1e-6, "max_iter": 2,
                 "certify": False}  # fmt: skip
METRIC_N8 = {"ground_cost": "same_action", "wasserstein": "exact_ot", "iteration": "rho", "tol": 1e-6, "max_iter": 3,
             "certify": False}  # fmt: skip
RANDOM_SIZES = (250, 500, 1000)
STAGES = ("mdp", "metric", "rd", "plan_fixed", "plan_adaptive", "baselines")


def machine() -> dict:
    lscpu = subprocess.run(["lscpu"], capture_output=True, text=True).stdout.splitlines()[:8]
    return {"nproc": os.cpu_count(), "lscpu": [" ".join(line.split()) for line in lscpu]}


CODE = {"src": None}  # --code: the package source the children import (default: the installed one)


def child_env(limit_env: str) -> dict:
    """A child's environment: one BLAS thread, the size guard's limit raised out of the way, and
    ``PYTHONPATH`` at ``--code`` when given (a checkout of another commit's ``src``)."""
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", **{limit_env: str(10**7)})
    if CODE["src"]:
        env["PYTHONPATH"] = str(CODE["src"])
    return env


def run_child(stage: str, root: Path, spec: dict) -> dict:
    """Run one stage in a fresh process; its peak (MB) and wall time."""
    from rdabs import sizing

    env = child_env(sizing.LIMIT_ENV)
    load = os.getloadavg()[0]
    t0 = time.perf_counter()
    out = subprocess.run(
        [sys.executable, "-c", CHILD, stage, str(root), json.dumps(spec)], capture_output=True, text=True, env=env
    )
    if out.returncode:
        raise SystemExit(f"{stage} {spec}: {out.stderr[-3000:]}")
    kb = json.loads(out.stdout.strip().splitlines()[-1])
    return {"peak_mb": round(kb * 1024 / 1e6, 1), "wall_s": round(time.perf_counter() - t0, 1), "load": round(load, 2)}


def sizes_of(root: Path) -> dict:
    """S, n, m of the mdp artifact under ``root`` and the metric's distinct laws (0 when none)."""
    import h5py

    with h5py.File(root / "v" / "d" / "mdp.h5", "r") as f:
        S, n, m = (int(f.attrs[k]) for k in ("n_states", "n_choices", "n_transitions"))
    laws = 0
    met = root / "v" / "d" / "metric.h5"
    if met.exists():
        with h5py.File(met, "r") as f:
            laws = int(json.loads(f.attrs["info_json"]).get("distinct_distributions", 0) or 0)
    return {"S": S, "n": n, "m": m, "ot_laws": laws}


def transport_of(mdp_path: Path, wasserstein: str) -> dict:
    """The metric's transport problems as the job's guard counts them (:func:`rdabs.sizing.transport_counts`)."""
    from rdabs import sizing
    from rdabs.store import load_mdp

    mdp = load_mdp(mdp_path)
    t = sizing.transport_counts(mdp.P, mdp.R, mdp.row_groups, mdp.choice_action, wasserstein)
    return {} if t is None else {"ot_laws": t.laws, "ot_support_sum": t.support_sum, "ot_orbit_pairs": t.orbit_pairs}


def row_estimate_mb(row: dict) -> float:
    """The guard's estimate for a row of the table (its stage, sizes, transport counts and rungs)."""
    from rdabs import sizing

    stage = "plan" if row["stage"].startswith("plan") else row["stage"]
    ot = 0
    if stage == "metric" and row.get("ot_laws"):
        ot = sizing.Transport(row["ot_laws"], row["ot_support_sum"], row.get("ot_orbit_pairs"))
    return sizing.estimate_mb(
        stage,
        row["S"],
        row["n"],
        row["m"],
        ot_laws=ot,
        rungs=row.get("rungs", 0),
        codes=row.get("codes"),
        counts=row.get("counts"),
    )


def estimates(root: Path, stage: str, spec: dict) -> dict:
    """Sizes, the metric's transport counts, the rungs and the guard's estimate of ``stage`` on the
    model under ``root``."""
    sz = sizes_of(root)
    row = {"stage": stage, "S": sz["S"], "n": sz["n"], "m": sz["m"]}
    if stage == "metric":
        row.update(transport_of(root / "v" / "d" / "mdp.h5", spec["metric"]["wasserstein"]))
    row["rungs"] = len(spec.get("betas", [0.5, 1.0, 2.0])) if stage == "plan_adaptive" else 0
    base = root / "v" / "d"
    fits = [str(base / "rd" / "fixed" / f"beta={b}.h5") for b in spec.get("betas", [0.5, 1.0, 2.0])]
    kind = {"plan_fixed": "fixed", "plan_adaptive": "adaptive"}.get(stage)
    params = {"max_iter": spec["metric"]["max_iter"], "max_outer": spec.get("max_outer", 5),
              "budget": spec.get("budget", 2), "kind": kind}  # fmt: skip
    row.update(job_counts(stage, params, sz["n"], {"fit": fits[1], "fits": fits}))
    row["estimate_mb"] = round(row_estimate_mb(row), 1)
    del row["stage"]
    return row


def random_part(work: Path) -> list[dict]:
    from rdabs.domains import from_file

    rows = []
    for S in RANDOM_SIZES:
        root = work / f"random_{S}"
        m = from_file.random_sparse_mdp(S, 4, n_successors=3, seed=0)
        path = from_file.write_mdp_file(work / f"random_{S}.npz", m, layout="triplets")
        spec = {"mdp": {"kind": "file", "spec": {"path": str(path)}, "gamma": 0.95}, "metric": METRIC_RANDOM}
        for stage in STAGES:
            got = run_child(stage, root, spec)
            row = {"model": f"random S={S} A=4 k=3", "stage": stage, **estimates(root, stage, spec), **got}
            row["ratio"] = round(row["estimate_mb"] / row["peak_mb"], 2)
            print(json.dumps(row), flush=True)
            rows.append(row)
    return rows


def sysadmin_part(work: Path) -> list[dict]:
    root = work / "sysadmin_n8"
    mdp = {"kind": "sysadmin", "build": {"n": 8, "p_base": 0.95, "rho": 0.15, "p_recover": 0.05, "p_reboot": 0.95,
                                         "c_reboot": 0.2, "gamma": 0.95}}  # fmt: skip
    spec = {"mdp": mdp, "metric": METRIC_N8}
    rows = []
    for stage in ("mdp", "metric"):
        got = run_child(stage, root, spec)
        row = {"model": "sysadmin N=8", "stage": stage, **estimates(root, stage, spec), **got}
        row["ratio"] = round(row["estimate_mb"] / row["peak_mb"], 2)
        print(json.dumps(row), flush=True)
        rows.append(row)
    return rows


PLAN_SIZES = (500, 1000, 2000)
METRIC_DET = {"ground_cost": "hausdorff", "wasserstein": "auto", "iteration": "rho", "tol": 1e-6, "max_iter": 3,
              "certify": False}  # fmt: skip


def plan_part(work: Path, label: str) -> list[dict]:
    """Fixed-beta and adaptive plans (three rungs) at n = 2000, 4000, 8000: random MDPs with one
    successor per choice (the metric's deterministic path, so that the inputs are cheap), fits of at
    most two outer iterations; the inputs are made once in ``work`` and kept for a later ``label``."""
    from rdabs.domains import from_file

    rows = []
    for S in PLAN_SIZES:
        root = work / f"plan_{S}"
        spec = {"metric": METRIC_DET, "max_outer": 2, "budget": 1}
        if not (root / "v" / "d" / "rd" / "fixed" / "beta=2.0.h5").exists():
            m = from_file.random_sparse_mdp(S, 4, n_successors=1, seed=0)
            path = from_file.write_mdp_file(work / f"plan_{S}.npz", m, layout="triplets")
            spec["mdp"] = {"kind": "file", "spec": {"path": str(path)}, "gamma": 0.95}
            for stage in ("mdp", "metric", "rd"):
                run_child(stage, root, spec)
        for stage in ("plan_fixed", "plan_adaptive"):
            got = run_child(stage, root, spec)
            row = {
                "model": f"random S={S} A=4 k=1",
                "stage": stage,
                "code": label,
                **estimates(root, stage, spec),
                **got,
            }
            row["ratio"] = round(row["estimate_mb"] / row["peak_mb"], 2)
            print(json.dumps(row), flush=True)
            rows.append(row)
    return rows


JOB_CHILD = r"""
import importlib, json, sys
stage, spec = sys.argv[1], json.loads(sys.argv[2])
mod = importlib.import_module(f"rdabs.stages.{stage}")
mod.run(spec["inputs"], spec["outputs"], spec["params"], variant=spec["variant"], domain=spec["domain"],
        log=lambda m: None, results_root=spec["root"])
hwm = [l for l in open("/proc/self/status") if l.startswith("VmHWM:")]
print(json.dumps(int(hwm[0].split()[1])))
"""

# (the job's row name, its stage module, one artifact it writes, relative to the domain's directory)
DEFAULT_JOBS = (
    ("metric", "metric", "metric.h5"),
    ("rd", "rd", "rd/fixed/*.h5"),
    ("plan_fixed", "plan", "plan/base.h5"),
    ("plan_fixed", "plan", "plan/fixed/*.h5"),
    ("plan_adaptive", "plan", "plan/adaptive.h5"),
    ("baselines", "baselines", "baselines.h5"),
)


def job_counts(stage: str, params: dict, n: int, inputs: dict | None = None) -> dict:
    """The counts of :data:`rdabs.sizing.COUNT_BYTES` the job's own guard passes and, for a plan, the
    codes of its ladder (``rdabs.stages.plan.job_counts``)."""
    if stage == "metric":
        return {"counts": {"metric_iterations": int(params["max_iter"])}}
    if stage == "rd":
        return {"counts": {"fit_iterations": int(params["max_outer"])}}
    if stage.startswith("plan"):
        from rdabs.stages.plan import job_counts as plan_counts

        codes, rows = plan_counts(inputs, params, n)
        return {"codes": codes, "counts": {"trace_rows": rows}}
    return {"counts": {}}


def default_part(tree: Path, work: Path, variant: str = "paper", kinds=None) -> list[dict]:
    """Each kind of job of every ``variant`` domain of a finished default tree, run again by its stage
    runner in a fresh process from a copy of the tree's inputs, with the params its artifact records;
    peak ``VmHWM`` (Snakemake's ``max_rss`` samples every 0.5 s and then every 30 s, so it misses the
    peak of a short job). ``kinds``: only the jobs of these kinds (:data:`DEFAULT_JOBS` names)."""
    import shutil

    import h5py

    rows = []
    for dom in sorted((tree / "results" / variant).iterdir()):
        if not (dom / "mdp.h5").exists():
            continue
        root = work / "default"
        shutil.rmtree(root, ignore_errors=True)
        shutil.copytree(dom, root / variant / dom.name)
        for name, module, pattern in DEFAULT_JOBS:
            if kinds is not None and name not in kinds:
                continue
            found = sorted((dom).glob(pattern))
            if not found:
                continue
            art = found[0]
            with h5py.File(art, "r") as f:
                params, inputs_rec = json.loads(f.attrs["params_json"]), json.loads(f.attrs["inputs_json"])
            inputs = {
                k: ([str(root / x["artifact"]) for x in v] if isinstance(v, list) else str(root / v["artifact"]))
                for k, v in inputs_rec.items()
            }
            out = root / "out" / art.relative_to(dom)
            spec = {"inputs": inputs, "outputs": {"h5": str(out)}, "params": params, "variant": variant,
                    "domain": dom.name, "root": str(root)}  # fmt: skip
            got = run_job(module, spec)
            with h5py.File(dom / "mdp.h5", "r") as f:
                S, n, m = (int(f.attrs[k]) for k in ("n_states", "n_choices", "n_transitions"))
            row = {"model": f"{variant}/{dom.name}", "job": str(art.relative_to(dom)), "stage": name,
                   "S": S, "n": n, "m": m, "rungs": len(params.get("betas", [])) if name == "plan_adaptive" else 0,
                   **job_counts(name, params, n, inputs)}  # fmt: skip
            if name == "metric":
                row.update(transport_of(dom / "mdp.h5", params["wasserstein"]))
            est = row_estimate_mb(row)
            row.update(estimate_mb=round(est, 1), **got, ratio=round(est / got["peak_mb"], 2))
            print(json.dumps(row), flush=True)
            rows.append(row)
    return rows


def run_job(module: str, spec: dict) -> dict:
    from rdabs import sizing

    env = child_env(sizing.LIMIT_ENV)
    load = os.getloadavg()[0]
    t0 = time.perf_counter()
    out = subprocess.run(
        [sys.executable, "-c", JOB_CHILD, module, json.dumps(spec)], capture_output=True, text=True, env=env
    )
    if out.returncode:
        raise SystemExit(f"{module} {spec['outputs']}: {out.stderr[-3000:]}")
    kb = json.loads(out.stdout.strip().splitlines()[-1])
    return {"peak_mb": round(kb * 1024 / 1e6, 1), "wall_s": round(time.perf_counter() - t0, 1), "load": round(load, 2)}


def tree_stage(rel: Path) -> tuple[str, str, str] | None:
    """(variant, domain, stage) of a benchmark file ``<variant>/<domain>/<what>.tsv``, None for tables."""
    parts = rel.with_suffix("").parts
    if len(parts) < 3 or parts[1] in ("tables", "figures"):
        return None
    what = parts[2]
    stage = {"mdp": "mdp", "metric": "metric", "baselines": "baselines", "rd": "rd", "plan": "plan"}.get(what)
    if stage is None:
        return None
    if stage == "plan":
        stage = "plan_adaptive" if parts[3] == "adaptive" else "plan_fixed"
    return parts[0], parts[1], stage


def tree_part(tree: Path) -> list[dict]:
    import h5py

    rows = []
    for bench in sorted((tree / "benchmarks").rglob("*.tsv")):
        key = tree_stage(bench.relative_to(tree / "benchmarks"))
        if key is None:
            continue
        variant, domain, stage = key
        art = tree / "results" / variant / domain
        with h5py.File(art / "mdp.h5", "r") as f:
            S, n, m = (int(f.attrs[k]) for k in ("n_states", "n_choices", "n_transitions"))
        row = {"model": f"{variant}/{domain}", "job": str(bench.relative_to(tree / "benchmarks")), "stage": stage,
               "S": S, "n": n, "m": m, "rungs": 0}  # fmt: skip
        if stage == "metric":
            with h5py.File(art / "metric.h5", "r") as f:
                wass = json.loads(f.attrs["params_json"])["wasserstein"]
            row.update(transport_of(art / "mdp.h5", wass))
        if stage == "plan_adaptive":
            with h5py.File(art / "plan" / "adaptive.h5", "r") as f:
                row["rungs"] = len(json.loads(f.attrs["params_json"])["betas"])
        with open(bench) as fh:
            rss = [float(r["max_rss"]) for r in csv.DictReader(fh, delimiter="\t") if r["max_rss"] not in ("", "-")]
        if not rss:
            continue
        est, peak = row_estimate_mb(row), max(rss) * MIB / 1e6
        row.update(estimate_mb=round(est, 1), peak_mb=round(peak, 1), ratio=round(est / peak, 2))
        rows.append(row)
    return rows


def table_parts(res: dict) -> list[list[dict]]:
    """The row lists of a results file whose rows carry the job's sizes and counts (not the tree's)."""
    parts = [res.get("default", {}).get("rows", []), res.get("random", []), res.get("sysadmin_n8", [])]
    return [p for p in parts + list(res.get("plan", {}).values()) if p]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--parts", nargs="+", default=["tree", "default", "random", "sysadmin_n8"])
    ap.add_argument("--tree", type=Path, default=None, help="a finished default run (results/ and benchmarks/)")
    ap.add_argument("--label", default="this code", help="the name of the plan part's rows (the code measured)")
    ap.add_argument("--plan-work", type=Path, default=Path(tempfile.gettempdir()) / "rdabs-guard-plan")
    ap.add_argument("--code", type=Path, default=None, help="the src directory the stage runs import")
    ap.add_argument("--kinds", nargs="+", default=None, choices=[k for k, _, _ in DEFAULT_JOBS],
                    help="the default part: measure only these kinds of job again, keep the other rows")  # fmt: skip
    args = ap.parse_args()
    CODE["src"] = args.code
    res = json.loads(OUT.read_text()) if OUT.exists() else {}
    res.update({"date": datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC"), "machine": machine()})
    res["load_before"] = round(os.getloadavg()[0], 2)
    with tempfile.TemporaryDirectory(prefix="rdabs-guard-") as tmp:
        work = Path(tmp)
        if "tree" in args.parts:
            if args.tree is None:
                raise SystemExit("--parts tree needs --tree DIR (a finished default run)")
            res["tree"] = {"dir": str(args.tree), "rows": tree_part(args.tree)}
        if "default" in args.parts:
            if args.tree is None:
                raise SystemExit("--parts default needs --tree DIR (a finished default run)")
            if args.kinds is None:
                res["default"] = {"dir": str(args.tree), "rows": default_part(args.tree, work)}
            else:  # these kinds' rows measured again, the others kept
                new = {(r["model"], r["job"]): r for r in default_part(args.tree, work, kinds=args.kinds)}
                rows = [new.pop((r["model"], r["job"]), r) for r in res["default"]["rows"]]
                res["default"]["rows"] = rows + list(new.values())
                res["default"].setdefault("measured_again", {})[",".join(args.kinds)] = res["date"]
        if "random" in args.parts:
            res["random"] = random_part(work)
        if "plan" in args.parts:
            args.plan_work.mkdir(parents=True, exist_ok=True)
            res.setdefault("plan", {})[args.label] = plan_part(args.plan_work, args.label)
        if "sysadmin_n8" in args.parts:
            res["sysadmin_n8"] = sysadmin_part(work)
        if "recompute" in args.parts:  # today's estimates of the stored rows (the peaks are not measured again)
            for rows in table_parts(res):
                for row in rows:
                    row["estimate_mb"] = round(row_estimate_mb(row), 1)
                    row["ratio"] = round(row["estimate_mb"] / row["peak_mb"], 2)
            res["estimates_recomputed"] = datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")
    res["load_after"] = round(os.getloadavg()[0], 2)
    OUT.write_text(json.dumps(res, indent=1) + "\n")
    print("wrote", OUT)


if __name__ == "__main__":
    main()
