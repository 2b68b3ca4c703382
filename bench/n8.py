"""SysAdmin at N = 8: how long the ``config.n8.yaml`` overlay takes and where the time goes.

    python bench/n8.py                      # snakemake --cores 2 --configfile config.yaml config.n8.yaml
    python bench/n8.py --split              # one snakemake per variant, --cores 1 each, concurrently
    python bench/n8.py --from DIR [DIR ...] # summarise runs that already happened in those directories

Runs happen in a fresh copy of the workflow (see ``whole_paper.copy_workflow``). The summary goes to
``bench/results/n8.json`` under ``runs.<key>``: wall seconds, per-stage job seconds summed from the
Snakemake benchmark files (also split by SysAdmin N), and, for every SysAdmin metric job, the solver,
iterations or policy-iteration rounds, exact transport solves, orbit pairs, seconds per iteration
(median, from the job's progress log) and the seconds spent after the last iteration (the final
table over all orbit pairs and the lift to the pair metric ``d``).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import statistics
import subprocess
import tempfile
import time
from collections import defaultdict
from datetime import datetime
from pathlib import Path

from whole_paper import ROOT, benchmark_rows, copy_workflow, stage_of, summarise

from rdabs.store import read_artifact

OUT = ROOT / "bench" / "results" / "n8.json"
CMD = ["snakemake", "--configfile", "config.yaml", "config.n8.yaml"]
_STEP = re.compile(r"metric: (?:iteration|policy-iteration round) (\d+) .* elapsed ([0-9.]+)s")
_DONE = re.compile(r"metric: done .* elapsed ([0-9.]+)s")
_STAMP = re.compile(r"^\[(\w{3} \w{3} +\d+ \d\d:\d\d:\d\d \d{4})\]$")


def metric_detail(work: Path) -> dict:
    """Solver statistics and timing of every SysAdmin metric job of the run in ``work``."""
    out = {}
    for h5 in sorted((work / "results").glob("*/sysadmin_n*/metric.h5")):
        variant, domain = h5.parts[-3], h5.parts[-2]
        attrs = read_artifact(h5, "metric").attrs  # validated: complete, uncorrupted, a metric artifact
        info, iterations = json.loads(attrs["info_json"]), int(attrs["iterations"])
        log = work / "logs" / variant / domain / "metric.log"
        steps, done = [], None
        for line in log.read_text().splitlines() if log.exists() else []:
            if m := _STEP.search(line):
                steps.append(float(m.group(2)))
            elif m := _DONE.search(line):
                done = float(m.group(1))
        per_step = [b - a for a, b in zip(steps, steps[1:])]
        out[f"{variant}/{domain}"] = {
            "solver": info.get("solver"),
            "ground_cost": info.get("ground_cost"),
            "iterations_or_rounds": iterations,
            "lp_solves": info.get("lp_solves"),
            "distinct_distributions": info.get("distinct_distributions"),
            "symmetry_group_size": info.get("symmetry_group_size"),
            "orbit_pairs": info.get("orbit_pairs"),
            "orbit_pairs_per_iteration": info.get("orbit_pairs_iteration"),
            "seconds": round(done, 1) if done is not None else None,
            "first_step_s": round(steps[0], 1) if steps else None,
            "median_step_s": round(statistics.median(per_step), 1) if per_step else None,
            "after_last_step_s": round(done - steps[-1], 1) if done is not None and steps else None,
            "ms_per_lp_solve": (round(1000 * done / info["lp_solves"], 3) if done and info.get("lp_solves") else None),
        }
    return out


def by_n(work: Path) -> dict:
    """Job seconds per SysAdmin N and stage."""
    acc = defaultdict(lambda: defaultdict(float))
    for rel, row in benchmark_rows(work):
        if len(rel.parts) > 2 and rel.parts[1].startswith("sysadmin_n"):
            acc[f"{rel.parts[0]}/{rel.parts[1]}"][stage_of(rel)] += float(row["s"])
    return {k: {s: round(v, 1) for s, v in sorted(st.items(), key=lambda kv: -kv[1])} for k, st in sorted(acc.items())}


def log_wall(work: Path) -> float:
    """Wall seconds of the newest Snakemake log in ``work`` (its first to last timestamp, 1 s resolution)."""
    log = sorted((work / ".snakemake" / "log").glob("*.snakemake.log"))[-1]
    stamps = [
        datetime.strptime(m.group(1), "%a %b %d %H:%M:%S %Y")
        for line in log.read_text().splitlines()
        if (m := _STAMP.match(line.strip()))
    ]
    return (stamps[-1] - stamps[0]).total_seconds()


def describe(works, wall, command) -> dict:
    res = {"command": command, "total_wall_s": round(wall, 1), "runs": {}}
    for w in works:
        res["runs"][w.name] = {**summarise(w), "by_n": by_n(w), "metric": metric_detail(w)}
    res["machine"] = f"{platform.machine()}, {os.cpu_count()} cpus"
    return res


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--split", action="store_true", help="one snakemake per variant, --cores 1 each, concurrently")
    ap.add_argument("--from", dest="existing", nargs="+", type=Path, help="summarise finished runs in these dirs")
    ap.add_argument("--key", default=None, help="name of this run in n8.json (default: from the mode)")
    args = ap.parse_args()
    data = json.loads(OUT.read_text()) if OUT.exists() else {}
    data.setdefault("runs", {})
    if args.existing:
        works = [p.resolve() for p in args.existing]
        res = describe(works, max(log_wall(w) for w in works), "summarised from existing runs; wall from their logs")
        key = args.key or "existing"
    else:
        with tempfile.TemporaryDirectory(prefix="rdabs-n8-") as tmp:
            variants = ["paper", "exact"] if args.split else [None]
            works, procs = [], []
            t0 = time.perf_counter()
            for v in variants:
                work = Path(tmp) / (v or "both")
                env = copy_workflow(work)
                cmd = CMD + (["--cores", "1", "--config", f"variants=[{v}]"] if v else ["--cores", "2"])
                procs.append(
                    subprocess.Popen(
                        cmd, cwd=work, env=env, stdout=subprocess.DEVNULL, stderr=open(work / "snakemake.err", "w")
                    )
                )
                works.append(work)
            codes = [p.wait() for p in procs]
            wall = time.perf_counter() - t0
            if any(codes):
                raise SystemExit(f"snakemake failed ({codes}); see snakemake.err in {tmp}")
            res = describe(
                works, wall, " ".join(CMD) + (" --cores 1 per variant, concurrently" if args.split else " --cores 2")
            )
        key = args.key or ("split" if args.split else "cores2")
    data["runs"][key] = res
    OUT.write_text(json.dumps(data, indent=2) + "\n")
    print(json.dumps(res, indent=2))


if __name__ == "__main__":
    main()
