#!/usr/bin/env python
"""Benchmark of a PRISM model of more than 10^5 states through every stage (mdp, quotient, metric,
rd ladder, planning, baselines): per-stage wall time, CPU time and peak memory, and the total wall
time of the run; target: at most 15 minutes on 2 cores.

The model: ``dtmcs/crowds/crowds.pm`` of the PRISM benchmark collection
(github.com/prismmodelchecker/prism-benchmarks; ``--benchmarks`` = a checkout, or the environment
variable ``RDABS_PRISM_BENCHMARKS``) at ``TotalRuns = 5``, ``CrowdSize = 10``: a Markov chain of
111,294 states (one choice per state), whose bisimulation quotient under the reward below has 109
classes. The collection's file has no labels and no reward structure; the benchmark appends the
label of its property ``positive`` (``label "positive" = observe0 > 1;``) and takes ``R = 1`` where
it holds (``reward: {label: positive}``).

Each run copies the workflow and a snapshot of the package into a fresh folder
(``whole_paper.copy_workflow``), writes the model there as ``models/crowds_positive.pm`` next to the
overlay ``bench/config.large.yaml`` (variant ``exact``; domain ``crowds`` with explicit ladders of a
few betas and a planning budget of 5 sweeps, domain ``crowds_auto`` the same model with ``auto``
ladders) and runs::

    snakemake --cores 2 --keep-going --configfile config.yaml config.large.yaml

``--keep-going`` lets every job that can run do so when another fails. Recorded per job from its
Snakemake ``benchmark:`` file (written only for a job that succeeded): wall seconds ``s``, CPU seconds
``cpu_time``, peak RSS ``max_rss`` (MB); per stage (``whole_paper.stage_of``) the sum of the jobs'
wall and CPU seconds and the largest peak; for every job that failed, its rule, output and the
last lines of its log (the error message); the sizes of the RD fits (the encoders stored in the
original pairs, ``(n, K)``: their shapes and the file bytes); the total wall time of the Snakemake
call (the preflight, which builds the model once before any job, included). Medians over
``--runs`` runs of the per-stage numbers and the total. The header records the date, ``nproc``, the
CPU model, the memory, the load average before and after, and the git commit.

Usage::

    OPENBLAS_NUM_THREADS=1 python bench/bench_large_model.py --benchmarks PATH [--runs 1] [--keep DIR]

Written to ``bench/results/large_model.json`` (docs/performance.md#large-model).
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from whole_paper import ROOT, benchmark_rows, copy_workflow, stage_of  # noqa: E402

OUT = ROOT / "bench" / "results" / "large_model.json"
CONFIG = ROOT / "bench" / "config.large.yaml"
MODEL = "dtmcs/crowds/crowds.pm"
MODEL_AS = "models/crowds_positive.pm"
LABEL = '\nlabel "positive" = observe0 > 1;\n'
TARGET_S = 900.0
CMD = ["snakemake", "--cores", "2", "--keep-going", "--configfile", "config.yaml", "config.large.yaml"]
ENV_VAR = "RDABS_PRISM_BENCHMARKS"


def model_text(benchmarks: Path) -> str:
    """The collection's crowds model with the label of its property ``positive`` appended."""
    src = benchmarks / "models" / MODEL
    if not src.is_file():
        src = benchmarks / MODEL
    if not src.is_file():
        raise SystemExit(f"{MODEL} not found under {benchmarks} (a checkout of the PRISM benchmark collection)")
    return src.read_text() + LABEL


def machine() -> dict:
    cpu = ""
    try:
        cpu = next(
            (line.split(":", 1)[1].strip() for line in open("/proc/cpuinfo") if line.startswith("model name")), ""
        )
        mem_gb = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 1e9
    except (OSError, ValueError):
        mem_gb = None
    git = ["git", "-C", str(ROOT)]
    commit = subprocess.run([*git, "rev-parse", "HEAD"], capture_output=True, text=True).stdout.strip()
    dirty = bool(
        subprocess.run([*git, "status", "--porcelain", "src", "workflow"], capture_output=True, text=True).stdout
    )
    return {
        "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "nproc": os.cpu_count(),
        "cpu": cpu,
        "memory_gb": round(mem_gb, 1) if mem_gb else None,
        "python": platform.python_version(),
        "git_commit": commit,
        "git_dirty": dirty,
    }


def failed_jobs(stderr: str, work: Path) -> list[dict]:
    """Rule, output and the log's last lines of every job Snakemake reports as failed."""
    out = []
    for block in re.split(r"\n(?=Error in rule )", stderr):
        m = re.match(r"Error in rule (\w+):", block)
        if not m:
            continue
        job = {"rule": m.group(1)}
        for key in ("output", "log"):
            k = re.search(rf"^\s+{key}: (\S+)", block, re.M)
            if k:
                job[key] = k.group(1).rstrip(",")
        log = work / job.get("log", "")
        if job.get("log") and log.is_file():
            lines = [ln for ln in log.read_text(errors="replace").splitlines() if ln.strip()]
            job["log_tail"] = lines[-6:]
        out.append(job)
    return out


def fits(work: Path) -> list[dict]:
    """Shape and bytes of the stored encoders of every RD fit of the run."""
    import h5py

    rows = []
    for f in sorted((work / "results").rglob("rd/*/beta=*.h5")):
        if f.is_symlink():
            continue
        with h5py.File(f, "r") as h:
            enc = {k: list(h[k].shape) for k in ("encoder", "encoder_full") if k in h}
        rows.append({"file": str(f.relative_to(work)), "bytes": f.stat().st_size, "shapes": enc})
    return rows


def jobs_of(work: Path) -> list[dict]:
    rows = []
    for rel, row in benchmark_rows(work):
        job = {"benchmark": str(rel), "stage": stage_of(rel), "wall_s": float(row["s"])}
        for key, name in (("cpu_time", "cpu_s"), ("max_rss", "peak_rss_mb")):
            try:
                job[name] = float(row[key])
            except (KeyError, ValueError):
                job[name] = None
        rows.append(job)
    return rows


def by_stage(jobs: list[dict]) -> dict:
    st = defaultdict(lambda: {"jobs": 0, "wall_s": 0.0, "cpu_s": 0.0, "peak_rss_mb": 0.0})
    for j in jobs:
        s = st[j["stage"]]
        s["jobs"] += 1
        s["wall_s"] += j["wall_s"]
        s["cpu_s"] += j["cpu_s"] or 0.0
        s["peak_rss_mb"] = max(s["peak_rss_mb"], j["peak_rss_mb"] or 0.0)
    return {k: {kk: round(vv, 2) if isinstance(vv, float) else vv for kk, vv in v.items()} for k, v in st.items()}


def one_run(text: str, keep: Path | None) -> dict:
    """One run of the crowds overlay (the model file written from ``text``)."""

    def write_model(work: Path) -> None:
        (work / MODEL_AS).parent.mkdir(parents=True, exist_ok=True)
        (work / MODEL_AS).write_text(text)

    return run_overlay(CONFIG, write_model, keep, CMD)


def run_overlay(config: Path, write_model, keep: Path | None, cmd: list[str]) -> dict:
    """Run ``cmd`` in a fresh copy of the workflow holding the overlay ``config`` (under its own
    name) and the model files ``write_model(work)`` writes; the per-job benchmark rows, per-stage
    sums, failed jobs and RD fit sizes of the run. ``keep``: run in this folder (emptied first)."""
    tmp = None
    if keep is None:
        tmp = tempfile.TemporaryDirectory(prefix="rdabs-large-")
        work = Path(tmp.name) / "w"
    else:
        work = keep
        if work.exists():
            shutil.rmtree(work)
    try:
        env = copy_workflow(work)
        shutil.copy(config, work / config.name)
        write_model(work)
        load = os.getloadavg()
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, cwd=work, env=env, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        (work / "snakemake.stderr").write_text(proc.stderr)
        jobs = jobs_of(work)
        return {
            "total_wall_s": round(wall, 1),
            "returncode": proc.returncode,
            "loadavg_start": [round(x, 2) for x in load],
            "loadavg_end": [round(x, 2) for x in os.getloadavg()],
            "stages": by_stage(jobs),
            "jobs": jobs,
            "failed": failed_jobs(proc.stderr, work),
            "rd_fits": fits(work),
        }
    finally:
        if tmp is not None:
            tmp.cleanup()


def medians(runs: list[dict]) -> dict:
    stages = sorted({s for r in runs for s in r["stages"]})
    med = {}
    for s in stages:
        rows = [r["stages"][s] for r in runs if s in r["stages"]]
        med[s] = {k: statistics.median(x[k] for x in rows) for k in ("wall_s", "cpu_s", "peak_rss_mb")}
        med[s]["jobs"] = rows[-1]["jobs"]
    return {"total_wall_s": statistics.median(r["total_wall_s"] for r in runs), "stages": med}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--benchmarks", type=Path, default=os.environ.get(ENV_VAR), help=f"collection checkout (${ENV_VAR})"
    )
    ap.add_argument("--runs", type=int, default=1)
    ap.add_argument("--keep", type=Path, default=None, help="run in this folder (emptied first) and keep it")
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args()
    if args.benchmarks is None:
        raise SystemExit(f"give --benchmarks PATH or set {ENV_VAR}")
    text = model_text(Path(args.benchmarks))
    head = machine()
    runs = []
    for i in range(args.runs):
        runs.append(one_run(text, args.keep))
        print(f"run {i}: {runs[-1]['total_wall_s']} s, exit {runs[-1]['returncode']}", flush=True)
    res = {
        "benchmark": "a PRISM model of more than 10^5 states through every stage (bench/bench_large_model.py)",
        "target": f"every stage in at most {TARGET_S:g} s",
        "model": {"file": MODEL, "label": LABEL.strip(), "constants": {"TotalRuns": 5, "CrowdSize": 10}},
        "command": " ".join(CMD),
        "machine": head,
        "median": medians(runs),
        "runs": runs,
    }
    args.out.write_text(json.dumps(res, indent=1) + "\n")
    print(json.dumps(res["median"], indent=1))


if __name__ == "__main__":
    main()
