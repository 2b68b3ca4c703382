"""The example MDPs from outside the paper (config.examples.yaml) through every stage: wall time.

    python bench/examples.py                 # 3 repeats of each run, medians
    python bench/examples.py --repeats 1

Two runs, each from an empty results/ in a fresh copy of the workflow (``whole_paper.copy_workflow``
plus ``examples/``), with ``--cores 2``:

* ``all``: ``snakemake --configfile config.yaml config.examples.yaml`` (every example domain, every
  stage, the per-domain reports); target <= 180 s;
* ``frozenlake8``: the same with ``--config domains=[frozenlake8]``; target <= 60 s.

Written to ``bench/results/examples.json``: per run the wall seconds of every repeat and their
median, the number of jobs and the job seconds per stage (from Snakemake's benchmark files, of the
last repeat), with the date, the machine (``nproc``, ``lscpu``) and the load average before each
repeat (the machine may be shared).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import tempfile
import time
from datetime import UTC, datetime
from pathlib import Path

from whole_paper import ROOT, copy_workflow, summarise

OUT = ROOT / "bench" / "results" / "examples.json"
BASE = ["snakemake", "--cores", "2", "--configfile", "config.yaml", "config.examples.yaml"]
RUNS = {"all": (BASE, 180.0), "frozenlake8": (BASE + ["--config", "domains=[frozenlake8]"], 60.0)}


def machine() -> dict:
    lscpu = subprocess.run(["lscpu"], capture_output=True, text=True).stdout.splitlines()[:8]
    return {"nproc": os.cpu_count(), "lscpu": [" ".join(line.split()) for line in lscpu]}


def one_run(cmd: list[str]) -> dict:
    with tempfile.TemporaryDirectory(prefix="rdabs-examples-") as tmp:
        work = Path(tmp) / "w"
        env = copy_workflow(work)
        shutil.copy(ROOT / "config.examples.yaml", work / "config.examples.yaml")
        shutil.copytree(ROOT / "examples", work / "examples")
        load = os.getloadavg()[0]
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, cwd=work, env=env, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        if proc.returncode:
            raise SystemExit(f"{' '.join(cmd)} failed:\n{proc.stderr[-3000:]}")
        return {"wall_s": round(wall, 1), "load_before": round(load, 2), **summarise(work)}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--only", choices=sorted(RUNS), default=None)
    args = ap.parse_args()
    res = {
        "date": datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC"),
        "machine": machine(),
        "runs": {},
    }
    for name, (cmd, target) in RUNS.items():
        if args.only and name != args.only:
            continue
        reps = []
        for _ in range(args.repeats):
            reps.append(one_run(cmd))
            print(name, reps[-1]["wall_s"], "s", flush=True)
        med = statistics.median(r["wall_s"] for r in reps)
        last = reps[-1]
        res["runs"][name] = {
            "command": " ".join(cmd),
            "target_s": target,
            "wall_s": [r["wall_s"] for r in reps],
            "median_wall_s": med,
            "meets_target": med <= target,
            "load_before": [r["load_before"] for r in reps],
            "n_jobs": last["n_jobs"],
            "job_seconds_by_stage": last["stages"],
            "jobs_by_stage": last["jobs"],
        }
    OUT.write_text(json.dumps(res, indent=2) + "\n")
    print(json.dumps(res, indent=2))


if __name__ == "__main__":
    main()
