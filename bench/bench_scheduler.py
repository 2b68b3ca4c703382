"""A/B benchmark of workflow/scheduler_patch.py on the default config (``paper`` variant, --cores 2).

    python bench/bench_scheduler.py [--repeats 2] [--variants paper]

Runs the whole pipeline from an empty results/ alternately with and without the patch
(``RDABS_SCHEDULER_PATCH=0``), each in a fresh copy of the workflow, and writes every run plus the
medians of wall and CPU seconds (Snakemake and all its jobs) to ``bench/results/scheduler.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics

from whole_paper import ROOT, run

OUT = ROOT / "bench" / "results" / "scheduler.json"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--variants", nargs="+", default=["paper"])
    ap.add_argument("--cores", type=int, default=2)
    args = ap.parse_args()
    runs = {"patched": [], "unpatched": []}
    for _ in range(args.repeats):
        for key in runs:  # interleaved, so slow drifts in machine load hit both arms alike
            r = run(args.variants, args.cores, scheduler_patch=(key == "patched"))
            runs[key].append({k: r[k] for k in ("total_wall_s", "cpu_s", "n_jobs", "job_seconds_total")})
            print(key, runs[key][-1], flush=True)
    med = {
        k: {m: statistics.median(x[m] for x in v) for m in ("total_wall_s", "cpu_s", "job_seconds_total")}
        for k, v in runs.items()
    }
    out = {
        "variants": args.variants,
        "cores": args.cores,
        "machine": f"{platform.machine()}, {os.cpu_count()} cpus",
        "runs": runs,
        "median": med,
        "ratio_patched_over_unpatched": {
            m: round(med["patched"][m] / med["unpatched"][m], 3) for m in ("total_wall_s", "cpu_s")
        },
    }
    OUT.write_text(json.dumps(out, indent=2) + "\n")
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
