"""Two commits side by side: each built in its own fresh clone from an empty ``results/``, timed in one session.

    python bench/side_by_side.py --baseline a4fa0a3                       # default config, both variants
    python bench/side_by_side.py --baseline a4fa0a3 --configfile config.n8.yaml --key n8
    python bench/side_by_side.py --baseline a4fa0a3 --variants paper,exact,ablate_ground_cost,... --key seven
    python bench/side_by_side.py --baseline 6eeddac --new main --repo <repository> --concurrent --cores 1 --keep --key k

With ``--concurrent`` the two runs of a repeat are started at the same time (each with ``--cores``, so
with ``--cores 1`` on 2 cores they share the machine equally) and each one's CPU time is its own process
tree's (``os.wait4``); the summary then also holds the jobs' CPU seconds (``cpu_time`` of the benchmark
files) summed per stage, the stage being the benchmark file's path below ``benchmarks/<variant>/<domain>/``
without the file name of a fixed-beta or adaptive job (``rd/fixed``, ``plan/base``, ``metric``, ...).
``--warm`` then runs both clones again at the same time, with ``results/``, ``logs/``, ``benchmarks/``
and ``.snakemake/`` emptied but the compiled numba kernels of the first run kept (the cost of a rerun
from scratch once the kernels are compiled; summary under ``warm``).

Each repeat clones the repository twice (``git clone``, then ``git checkout`` of the baseline and of the new
commit, HEAD by default), so that neither run profits from a warm cache (numba's compiled kernels live in the
clone's ``__pycache__``; ``results/``, ``logs/`` and ``.snakemake/`` start empty). The runs of a repeat are
made one after the other in alternating order, and each imports its own clone's package (``PYTHONPATH``);
both use the Python environment this script runs in, which must have the newer ``requirements.txt``
installed. After each run a second ``snakemake`` call with nothing to do is timed (the no-op rerun).

Recorded per run: wall seconds, CPU seconds of Snakemake and every job, the number of jobs and their summed
job seconds (Snakemake ``benchmark:`` files), the no-op rerun's wall seconds. The summary holds medians over
repeats and the ratio new / baseline. Results go to ``bench/results/side_by_side.json`` under ``--key``, with
the date, machine and both commits.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import platform
import resource
import shutil
import statistics
import subprocess
import tempfile
import time
from datetime import date
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "bench" / "results" / "side_by_side.json"


def git(*args, cwd=ROOT) -> str:
    return subprocess.run(["git", *args], cwd=cwd, check=True, capture_output=True, text=True).stdout.strip()


def clone_at(commit: str, dest: Path, repo: Path = ROOT) -> Path:
    subprocess.run(["git", "clone", "--quiet", "--no-local", str(repo), str(dest)], check=True)
    git("checkout", "--quiet", commit, cwd=dest)
    return dest


def job_stats(work: Path) -> tuple[int, float]:
    n, total = 0, 0.0
    for f in (work / "benchmarks").rglob("*.tsv"):
        rows = list(csv.DictReader(open(f), delimiter="\t"))
        if rows:
            n += 1
            total += float(rows[0]["s"])
    return n, total


def stage_of(rel: Path) -> str:
    """The stage of a benchmark file ``benchmarks/<rel>``: ``<variant>/<domain>/<stage...>/<job>.tsv`` -> stage."""
    parts = list(rel.with_suffix("").parts)
    if len(parts) <= 1:
        return parts[0]
    rest = parts[2:] if len(parts) > 2 else parts[1:]
    if len(rest) > 1 and rest[-2] in ("fixed", "adaptive"):
        rest = rest[:-1]
    return "/".join(rest)


def stage_cpu(work: Path) -> dict:
    """Jobs and their summed ``cpu_time`` and ``s`` (benchmark files) per stage, and in total."""
    out: dict[str, dict] = {}
    for f in sorted((work / "benchmarks").rglob("*.tsv")):
        rows = list(csv.DictReader(open(f), delimiter="\t"))
        if not rows:
            continue
        st = out.setdefault(stage_of(f.relative_to(work / "benchmarks")), {"jobs": 0, "cpu_s": 0.0, "s": 0.0})
        st["jobs"] += 1
        st["cpu_s"] += float(rows[0]["cpu_time"])
        st["s"] += float(rows[0]["s"])
    out["total"] = {k: sum(v[k] for v in list(out.values())) for k in ("jobs", "cpu_s", "s")}
    return {k: {kk: round(vv, 2) for kk, vv in v.items()} for k, v in out.items()}


def snakemake_cmd(args) -> list[str]:
    cmd = ["snakemake", "--cores", str(args.cores)]
    if args.variants:
        cmd += ["--config", f"variants=[{args.variants}]"]
    if args.configfile:
        cmd += ["--configfile", "config.yaml", *args.configfile]
    return cmd


def run_concurrent(works: dict[str, Path], args) -> dict:
    """Start one ``snakemake`` per clone at the same time; wall, own CPU (``os.wait4``), peak RSS, stages."""
    procs, t0, res = {}, time.perf_counter(), {}
    for which, work in works.items():
        env = dict(os.environ, OPENBLAS_NUM_THREADS="1", PYTHONPATH=str(work / "src"))
        env.pop("SNAKEMAKE_PROFILE", None)
        log = open(work / "snakemake.out", "w")
        procs[which] = (subprocess.Popen(snakemake_cmd(args), cwd=work, env=env, stdout=log, stderr=log), log)
    load = [os.getloadavg()]
    pending = {p.pid: which for which, (p, _) in procs.items()}
    while pending:
        pid, status, ru = os.wait4(-1, 0)
        if pid not in pending:
            continue
        which = pending.pop(pid)
        procs[which][1].close()
        load.append(os.getloadavg())
        res[which] = {
            "returncode": os.waitstatus_to_exitcode(status),
            "wall_s": round(time.perf_counter() - t0, 1),
            "cpu_s": round(ru.ru_utime + ru.ru_stime, 1),
            "peak_rss_mib_any_process": round(ru.ru_maxrss / 1024, 1),
            "stages": stage_cpu(works[which]),
        }
    for which, r in res.items():
        if r["returncode"] != 0:
            raise SystemExit(f"snakemake failed in {works[which]} (see its snakemake.out)")
        r["load_at_start_and_each_end"] = [list(x) for x in load]
    return res


def run_once(work: Path, args) -> dict:
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", PYTHONPATH=str(work / "src"))
    env.pop("SNAKEMAKE_PROFILE", None)
    cmd = snakemake_cmd(args)
    t0, ru0 = time.perf_counter(), resource.getrusage(resource.RUSAGE_CHILDREN)
    proc = subprocess.run(cmd, cwd=work, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    ru1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise SystemExit(f"snakemake failed in {work}:\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}")
    t1 = time.perf_counter()
    noop = subprocess.run(cmd, cwd=work, env=env, capture_output=True, text=True)
    noop_wall = time.perf_counter() - t1
    n_jobs, job_s = job_stats(work)
    return {
        "wall_s": round(wall, 1),
        "cpu_s": round((ru1.ru_utime - ru0.ru_utime) + (ru1.ru_stime - ru0.ru_stime), 1),
        "n_jobs": n_jobs,
        "job_seconds": round(job_s, 1),
        "noop_wall_s": round(noop_wall, 2),
        "noop_nothing_to_do": "Nothing to be done" in (noop.stdout + noop.stderr),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--baseline", required=True, help="commit to compare against")
    ap.add_argument("--new", default="HEAD", help="commit measured against the baseline (default HEAD)")
    ap.add_argument("--configfile", nargs="*", default=[], help="overlays after config.yaml, e.g. config.n8.yaml")
    ap.add_argument("--variants", default="", help="comma-separated variants (default: the config's)")
    ap.add_argument("--cores", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--key", default="default", help="name of this measurement in the results file")
    ap.add_argument("--keep", action="store_true", help="keep the clones (printed) instead of deleting them")
    ap.add_argument("--repo", type=Path, default=ROOT, help="repository to clone (default this one)")
    ap.add_argument("--concurrent", action="store_true", help="run the two commits at the same time")
    ap.add_argument(
        "--warm",
        action="store_true",
        help="with --concurrent: after each fresh-clone pair, empty results/, logs/, benchmarks/ and .snakemake/ "
        "of both clones (their compiled numba kernels stay) and run the pair again",
    )
    args = ap.parse_args()
    if args.concurrent:
        return main_concurrent(args)
    commits = {"baseline": git("rev-parse", args.baseline), "new": git("rev-parse", args.new)}
    runs = {"baseline": [], "new": []}
    for rep in range(args.repeats):
        order = ["baseline", "new"] if rep % 2 == 0 else ["new", "baseline"]
        for which in order:
            tmp = Path(tempfile.mkdtemp(prefix=f"rdabs-{which}-"))
            try:
                res = run_once(clone_at(commits[which], tmp / "repo"), args)
            finally:
                if args.keep:
                    print(f"kept {tmp}")
                else:
                    shutil.rmtree(tmp, ignore_errors=True)
            runs[which].append(res)
            print(f"repeat {rep} {which} {commits[which][:8]}: {json.dumps(res)}", flush=True)
    med = {
        w: {k: statistics.median(r[k] for r in runs[w]) for k in ("wall_s", "cpu_s", "job_seconds", "noop_wall_s")}
        for w in runs
    }
    summary = {
        "date": date.today().isoformat(),
        "machine": f"{platform.machine()}, {os.cpu_count()} cpus, {platform.processor() or platform.node()}",
        "commits": commits,
        "command": {"configfile": args.configfile, "variants": args.variants or "config", "cores": args.cores},
        "repeats": args.repeats,
        "runs": runs,
        "median": med,
        "ratio_new_over_baseline": {
            k: round(med["new"][k] / med["baseline"][k], 3) for k in med["new"] if med["baseline"][k]
        },
    }
    data = json.loads(OUT.read_text()) if OUT.exists() else {}
    data[args.key] = summary
    OUT.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")
    print(json.dumps({k: summary[k] for k in ("median", "ratio_new_over_baseline")}, indent=1))


def main_concurrent(args) -> None:
    """``--repeats`` repeats of both commits at the same time, each in a fresh clone of ``--repo``."""
    commits = {w: git("rev-parse", c, cwd=args.repo) for w, c in (("baseline", args.baseline), ("new", args.new))}
    runs = {"baseline": [], "new": []}
    warm_runs = {"baseline": [], "new": []}
    for rep in range(args.repeats):
        tmp = Path(tempfile.mkdtemp(prefix="rdabs-concurrent-"))
        works = {w: clone_at(commits[w], tmp / w, args.repo) for w in commits}
        for w in works:  # the jobs import the clone's package: its code is the commit's
            print(f"{w} {commits[w][:8]} -> {works[w]}", flush=True)
        try:
            res = run_concurrent(works, args)
            if args.warm:
                for work in works.values():
                    for sub in ("results", "logs", "benchmarks", ".snakemake"):
                        shutil.rmtree(work / sub, ignore_errors=True)
                warm = run_concurrent(works, args)
        finally:
            if args.keep:
                print(f"kept {tmp}")
            else:
                shutil.rmtree(tmp, ignore_errors=True)
        for w in runs:
            runs[w].append(res[w])
            print(f"repeat {rep} {w}: wall {res[w]['wall_s']} cpu {res[w]['cpu_s']}", flush=True)
            if args.warm:
                warm_runs[w].append(warm[w])
                print(f"repeat {rep} {w} warm: wall {warm[w]['wall_s']} cpu {warm[w]['cpu_s']}", flush=True)
    summary = {
        "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
        "machine": f"{platform.machine()}, {os.cpu_count()} cpus, {platform.processor() or platform.node()}",
        "commits": commits,
        "command": {"configfile": args.configfile, "variants": args.variants or "config", "cores": args.cores},
        "mode": "concurrent: both commits started at the same time",
        "repeats": args.repeats,
        **concurrent_summary(runs),
    }
    if args.warm:
        summary["warm"] = {
            "mode": "the same clones again, with results/, logs/, benchmarks/ and .snakemake/ emptied and the "
            "compiled numba kernels of the first run kept",
            **concurrent_summary(warm_runs),
        }
    data = json.loads(OUT.read_text()) if OUT.exists() else {}
    data[args.key] = summary
    OUT.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")
    show = {k: summary[k] for k in ("median", "ratio_baseline_over_new")}
    if args.warm:
        show["warm"] = {k: summary["warm"][k] for k in ("median", "ratio_baseline_over_new")}
    print(json.dumps(show, indent=1))


def concurrent_summary(runs: dict) -> dict:
    """``runs``, their medians (wall, CPU, jobs' CPU per stage) and the ratios baseline / new."""
    stages = sorted(set().union(*(r["stages"] for rs in runs.values() for r in rs)))
    med = {
        w: {
            "wall_s": statistics.median(r["wall_s"] for r in runs[w]),
            "cpu_s": statistics.median(r["cpu_s"] for r in runs[w]),
            "stage_cpu_s": {
                st: statistics.median(r["stages"].get(st, {}).get("cpu_s", 0.0) for r in runs[w]) for st in stages
            },
        }
        for w in runs
    }
    ratio = {
        "wall_s": round(med["baseline"]["wall_s"] / med["new"]["wall_s"], 3),
        "cpu_s": round(med["baseline"]["cpu_s"] / med["new"]["cpu_s"], 3),
        "stage_cpu_s": {
            st: round(med["baseline"]["stage_cpu_s"][st] / med["new"]["stage_cpu_s"][st], 3)
            for st in stages
            if med["new"]["stage_cpu_s"][st] and med["baseline"]["stage_cpu_s"][st]
        },
    }
    return {"runs": runs, "median": med, "ratio_baseline_over_new": ratio}


if __name__ == "__main__":
    main()
