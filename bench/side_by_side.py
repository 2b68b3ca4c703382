"""Two commits side by side: each built in its own fresh clone from an empty ``results/``, timed in one session.

    python bench/side_by_side.py --baseline a4fa0a3                       # default config, both variants
    python bench/side_by_side.py --baseline a4fa0a3 --configfile config.n8.yaml --key n8
    python bench/side_by_side.py --baseline a4fa0a3 --variants paper,exact,ablate_ground_cost,... --key seven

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


def clone_at(commit: str, dest: Path) -> Path:
    subprocess.run(["git", "clone", "--quiet", "--no-local", str(ROOT), str(dest)], check=True)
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


def run_once(work: Path, args) -> dict:
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", PYTHONPATH=str(work / "src"))
    env.pop("SNAKEMAKE_PROFILE", None)
    cmd = ["snakemake", "--cores", str(args.cores)]
    if args.variants:
        cmd += ["--config", f"variants=[{args.variants}]"]
    if args.configfile:
        cmd += ["--configfile", "config.yaml", *args.configfile]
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
    args = ap.parse_args()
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


if __name__ == "__main__":
    main()
