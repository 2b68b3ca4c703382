"""End-to-end benchmark: the default config from an empty results/ with --cores 2.

    python bench/whole_paper.py                 # paper variant, then both variants
    python bench/whole_paper.py --only paper    # one run

Each run happens in a fresh copy of the workflow (so the repository's own results/ are untouched),
and its figures are written to bench/results/whole_paper.json under "runs": total wall seconds,
variants, cores, per-stage seconds summed from Snakemake's benchmark files, job counts and the peak
RSS of any job (MB).
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import platform
import shutil
import subprocess
import tempfile
import time
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "bench" / "results" / "whole_paper.json"


def stage_of(rel: Path) -> str:
    """Stage name from a benchmark path benchmarks/<variant>/<domain>/<stage>[/...]."""
    parts = rel.parts
    if parts[0] == "comparison.tsv":
        return "comparison"
    if parts[1] == "tables" or parts[1] == "figures":
        return Path(parts[2]).stem
    stage = Path(parts[2]).stem
    if stage == "plan":
        return "plan_" + Path(parts[3]).stem if parts[3] in ("base.tsv", "adaptive.tsv") else "plan_fixed"
    return stage


def run(variants, cores, keep=None):
    with tempfile.TemporaryDirectory(prefix="rdabs-bench-") as tmp:
        work = Path(keep) if keep else Path(tmp)
        work.mkdir(parents=True, exist_ok=True)
        for name in ("Snakefile", "config.yaml"):
            shutil.copy(ROOT / name, work / name)
        for name in ("workflow", "profiles", "src"):
            shutil.copytree(ROOT / name, work / name, dirs_exist_ok=True,
                            ignore=shutil.ignore_patterns("*.egg-info"))
        # the run imports this snapshot of the package, so editing src/ meanwhile cannot affect it
        env = dict(os.environ, OPENBLAS_NUM_THREADS="1", PYTHONPATH=str(work / "src"))
        cmd = ["snakemake", "--cores", str(cores), "--config", f"variants=[{','.join(variants)}]"]
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, cwd=work, env=env, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        if proc.returncode != 0:
            raise SystemExit(f"snakemake failed:\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}")
        stages, counts, peak = defaultdict(float), defaultdict(int), 0.0
        for f in sorted((work / "benchmarks").rglob("*.tsv")):
            rows = list(csv.DictReader(open(f), delimiter="\t"))
            if not rows:
                continue
            st = stage_of(f.relative_to(work / "benchmarks"))
            stages[st] += float(rows[0]["s"])
            counts[st] += 1
            try:
                peak = max(peak, float(rows[0]["max_rss"]))
            except (KeyError, ValueError):
                pass
        return {"total_wall_s": round(wall, 1), "variant": "+".join(variants), "cores": cores,
                "stages": {k: round(v, 1) for k, v in sorted(stages.items(), key=lambda kv: -kv[1])},
                "jobs": dict(sorted(counts.items())), "n_jobs": sum(counts.values()),
                "job_seconds_total": round(sum(stages.values()), 1), "peak_rss_mb": round(peak, 1)}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--only", choices=["paper", "both"], default=None)
    ap.add_argument("--cores", type=int, default=2)
    args = ap.parse_args()
    plans = {"paper": ["paper"], "both": ["paper", "exact"]}
    todo = [args.only] if args.only else ["paper", "both"]
    data = json.loads(OUT.read_text()) if OUT.exists() else {}
    data.setdefault("runs", {})
    for key in todo:
        res = run(plans[key], args.cores)
        res["machine"] = f"{platform.machine()}, {os.cpu_count()} cpus"
        data["runs"][key] = res
        print(json.dumps(res, indent=2))
        OUT.write_text(json.dumps(data, indent=2) + "\n")


if __name__ == "__main__":
    main()
