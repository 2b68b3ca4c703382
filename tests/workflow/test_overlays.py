"""The shipped config overlays build the DAGs they promise (dry runs: no job is executed)."""

import json
import re
import shutil
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def dry_run(workdir, snakemake_run, overlay):
    shutil.copy(ROOT / overlay, workdir / overlay)
    proc = snakemake_run(workdir, "-n", "--configfile", str(workdir / "config.yaml"), str(workdir / overlay))
    text = proc.stdout + proc.stderr
    outputs = {o for line in re.findall(r"output: (.*)", text) for o in line.split(", ")}
    return text, outputs


def test_n8_overlay_extends_the_sysadmin_sweep_for_both_variants(workdir, snakemake_run):
    text, outputs = dry_run(workdir, snakemake_run, "config.n8.yaml")
    for variant in ("paper", "exact"):
        for n in range(2, 9):
            assert f"results/{variant}/sysadmin_n{n}/metric.h5" in outputs
            assert f"results/{variant}/sysadmin_n{n}/plan/adaptive.h5" in outputs
        # N = 2..8 is not the paper's N = 2..7: the aggregates name it, so no later run overwrites them
        sub = "subsets/domains=sysadmin_n2-8/"
        for table in ("sysadmin_scaling.csv", "table2_factor_probes.csv", "certificate_summary.csv"):
            assert f"results/{variant}/tables/{sub}{table}" in outputs
            assert f"results/{variant}/tables/{table}" not in outputs
        assert f"results/{variant}/figures/{sub}figure2.pdf" in outputs
    assert "results/subsets/domains=sysadmin_n2-8/comparison.md" in outputs
    assert not [o for o in outputs if re.search(r"/(taxi|doorkey|four_rooms)/", o)]
    # the N = 8 metric jobs ask a cluster for more than they were measured to need (bench/results/n8.json)
    measured = json.loads((ROOT / "bench" / "results" / "n8.json").read_text())["runs"]
    for variant in ("paper", "exact"):
        runs = [r for m in measured.values() for r in m["runs"].values() if f"{variant}/sysadmin_n8" in r["by_n"]]
        assert runs, f"no measured N = 8 run of {variant}"
        seconds = max(r["by_n"][f"{variant}/sysadmin_n8"]["metric"] for r in runs)
        peak_mb = max(r["peak_rss_mb"] for r in runs)
        block = text[text.index(f"output: results/{variant}/sysadmin_n8/metric.h5") :]
        res = re.search(r"resources: (.*)", block).group(1)
        assert int(re.search(r"mem_mb=(\d+)", res).group(1)) >= 2 * peak_mb
        assert int(re.search(r"runtime=(\d+)", res).group(1)) * 60 >= 3 * seconds


def test_quick_overlay_is_small(workdir, snakemake_run):
    text, outputs = dry_run(workdir, snakemake_run, "config.quick.yaml")
    total = int(re.search(r"^total\s+(\d+)", text, re.M).group(1))
    assert 0 < total < 200
    assert not [o for o in outputs if "sysadmin_n7" in o or "/taxi/" in o]
