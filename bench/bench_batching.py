"""The RD stage with and without batched ladders: SysAdmin N = 2..7, `paper` variant.

    python bench/bench_batching.py --before 6b37322 [--repeats 2]

For each code tree (the commit ``--before``, one RD job per fit; and the working tree, one job per
ladder), a fresh copy of the workflow first builds the MDPs and metrics, then runs the RD stage alone
(every fit of the fixed and adaptive ladders as targets) ``--repeats`` times, deleting the fits in
between, alternating the two trees so that both see the same machine load. Recorded per run: wall
seconds, CPU seconds of Snakemake and all its jobs (rusage of children), job seconds summed from the
benchmark files and the number of jobs; medians go to ``bench/results/batching.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "bench" / "results" / "batching.json"
SELECT = ["--config", "variants=[paper]", "domains=[sysadmin]"]


def tree(src_commit: str | None, dest: Path) -> dict:
    """A copy of the workflow at ``src_commit`` (None: the working tree) in ``dest``; its environment."""
    dest.mkdir(parents=True)
    if src_commit is None:
        for name in ("Snakefile", "config.yaml"):
            shutil.copy(ROOT / name, dest / name)
        for name in ("workflow", "profiles", "src"):
            shutil.copytree(ROOT / name, dest / name, ignore=shutil.ignore_patterns("__pycache__", "*.egg-info"))
    else:
        archive = subprocess.run(["git", "archive", src_commit], cwd=ROOT, capture_output=True, check=True).stdout
        subprocess.run(["tar", "-x", "-C", str(dest)], input=archive, check=True)
    return dict(os.environ, OPENBLAS_NUM_THREADS="1", PYTHONPATH=str(dest / "src"))


def rd_targets(work: Path, env: dict) -> list[str]:
    """Every fit of the `paper` SysAdmin ladders, from the working tree's plan (ids are the same in both)."""
    code = (
        "import sys, yaml; from rdabs.config import validate_config; from rdabs.pipeline import Plan\n"
        "cfg = yaml.safe_load(open('config.yaml')); cfg.update(variants=['paper'], domains=['sysadmin'])\n"
        "p = Plan(validate_config(cfg))\n"
        "print('\\n'.join(a.path for d in p.domains for a in p.artifacts('paper', d).values() if a.name == 'rd'))"
    )
    env = dict(env, PYTHONPATH=str(ROOT / "src"))
    out = subprocess.run([sys.executable, "-c", code], cwd=work, env=env, capture_output=True, text=True, check=True)
    return out.stdout.split()


def snakemake(work: Path, env: dict, targets: list[str]) -> tuple[float, float, str]:
    ru0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    p = subprocess.run(
        ["snakemake", "--cores", "2", *targets, *SELECT], cwd=work, env=env, capture_output=True, text=True
    )
    wall = time.perf_counter() - t0
    ru1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    if p.returncode != 0:
        raise SystemExit(f"snakemake failed in {work}:\n{p.stdout[-3000:]}\n{p.stderr[-3000:]}")
    return wall, (ru1.ru_utime - ru0.ru_utime) + (ru1.ru_stime - ru0.ru_stime), p.stdout + p.stderr


def rd_job_seconds(work: Path) -> tuple[float, int]:
    import csv

    files = sorted((work / "benchmarks").rglob("rd/*/*.tsv"))
    total = sum(float(next(csv.DictReader(open(f), delimiter="\t"))["s"]) for f in files)
    return total, len(files)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--before", required=True, help="commit of the code without batching")
    ap.add_argument("--repeats", type=int, default=2)
    args = ap.parse_args()
    runs = {"before": [], "after": []}
    with tempfile.TemporaryDirectory(prefix="rdabs-batching-") as tmp:
        works = {}
        for key, commit in (("before", args.before), ("after", None)):
            work = Path(tmp) / key
            env = tree(commit, work)
            targets = rd_targets(work, env)
            metrics = sorted({t.split("/rd/")[0] + "/metric.h5" for t in targets})
            snakemake(work, env, metrics)
            works[key] = (work, env, targets)
        for _ in range(args.repeats):
            for key, (work, env, targets) in works.items():
                for d in (work / "results" / "paper").glob("sysadmin_n*/rd"):
                    shutil.rmtree(d)
                if (work / "benchmarks").exists():
                    for f in (work / "benchmarks").rglob("rd"):
                        shutil.rmtree(f)
                wall, cpu, _ = snakemake(work, env, targets)
                job_s, jobs = rd_job_seconds(work)
                runs[key].append(
                    {
                        "wall_s": round(wall, 1),
                        "cpu_s": round(cpu, 1),
                        "rd_job_seconds": round(job_s, 1),
                        "rd_jobs": jobs,
                        "fits": len(targets),
                        "load_average": [round(x, 2) for x in os.getloadavg()],
                    }
                )
                print(key, runs[key][-1], flush=True)
    res = {
        "command": "python bench/bench_batching.py " + " ".join(sys.argv[1:]),
        "what": "RD stage alone: every fit of the paper variant's SysAdmin ladders (N = 2..7), 2 cores",
        "config_batch": yaml.safe_load((ROOT / "config.yaml").read_text()).get("batch"),
        "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
        "machine": f"{platform.machine()}, {os.cpu_count()} cpus",
        "runs": runs,
        "median": {
            k: {m: statistics.median(r[m] for r in v) for m in ("wall_s", "cpu_s", "rd_job_seconds", "rd_jobs")}
            for k, v in runs.items()
        },
    }
    OUT.write_text(json.dumps(res, indent=2) + "\n")
    print(json.dumps(res["median"], indent=2))


if __name__ == "__main__":
    main()
