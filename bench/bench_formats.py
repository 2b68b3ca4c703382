"""Read time and peak memory of the model-file readers (docs/usage.md#model-files) against the
number of transitions: PRISM's explicit files (``.tra`` + ``.lab`` + ``.trew``, PRISM's dialect)
and Storm's DRN, on generated MDPs up to 10^6 transitions.

The generated MDP has ``S`` states, two choices per state (action labels ``a``, ``b``), five
successors per choice (``m = 10 S`` transitions), a label on every tenth state and one reward
structure with a choice reward. Each file is written once with rdabs's writers; each read runs in a
fresh subprocess (imports done before the clock starts), which reports

* ``read_s``: wall time of ``read_explicit`` / ``read_drn``, and of ``peek_*`` (``peek_s``);
* ``peak_traced_bytes``: the peak of ``tracemalloc`` during the read (every Python and numpy
  allocation), in a separate run (tracing slows the read);
* ``max_rss_bytes``: the process's maximum resident set size at the end, and ``rss_growth_bytes``
  that maximum minus the one after the imports (0 where the read fits in memory the imports had
  already touched and freed: the resident set is a coarse measure of small reads).

Medians of ``--repeats`` runs (default 3). The growth exponent is the least-squares slope of
``log(value)`` against ``log(m)`` over the sizes; 1 means linear in the number of transitions (an
``S x S`` array would show up as exponent 2 in memory: at S = 10^5 it would be 80 GB).

Run:  OPENBLAS_NUM_THREADS=1 python bench/bench_formats.py [--repeats 3] [--max-transitions 1000000]
Writes bench/results/formats.json. The traced runs of the largest files dominate its run time
(about 60 minutes at load 10 on 2 cores).
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import scipy.sparse as sp  # noqa: E402

OUT = Path(__file__).resolve().parent / "results" / "formats.json"
SUCCESSORS, CHOICES = 5, 2

CHILD = r"""
import json, resource, sys, time, tracemalloc
from rdabs.formats import peek_drn, peek_explicit, read_drn, read_explicit
fmt, stem, traced = sys.argv[1], sys.argv[2], sys.argv[3] == "1"
if fmt == "explicit":
    read = lambda: read_explicit(stem + ".tra", stem + ".lab", (), stem + ".trew")
    peek = lambda: peek_explicit(stem + ".tra")
else:
    read = lambda: read_drn(stem + ".drn")
    peek = lambda: peek_drn(stem + ".drn")
out = {}
rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
t0 = time.perf_counter(); counts = peek(); out["peek_s"] = time.perf_counter() - t0
if traced:
    tracemalloc.start()
t0 = time.perf_counter()
m = read()
out["read_s"] = time.perf_counter() - t0
if traced:
    out["peak_traced_bytes"] = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
rss1 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
out["max_rss_bytes"] = rss1 * 1024
out["rss_growth_bytes"] = (rss1 - rss0) * 1024
out["n_transitions"] = m.n_transitions
out["peek"] = counts
print(json.dumps(out))
"""


def generated_model(S: int, seed: int = 0):
    """The benchmark MDP (module docstring), built sparse: ``CHOICES`` choices per state, each
    with ``SUCCESSORS`` distinct successors ``(b + k * (S // SUCCESSORS)) mod S``."""
    from rdabs.formats import LabelledModel, RewardStructure

    rng = np.random.default_rng(seed)
    n = CHOICES * S
    base = rng.integers(0, S, size=(n, 1))
    cols = np.sort((base + np.arange(SUCCESSORS) * max(1, S // SUCCESSORS)) % S, axis=1)
    w = rng.random((n, SUCCESSORS)) + 0.05
    p = w / w.sum(axis=1, keepdims=True)
    p[:, -1] = 1.0 - p[:, :-1].sum(axis=1)
    P = sp.csr_array((p.ravel(), cols.ravel(), np.arange(0, n * SUCCESSORS + 1, SUCCESSORS)), shape=(n, S))
    return LabelledModel(
        "mdp",
        np.arange(0, n + 1, CHOICES),
        P,
        ("a", "b") * S,
        labels={"goal": np.arange(S) % 10 == 0},
        rewards={"cost": RewardStructure(choice=np.round(rng.random(n), 3))},
    )


def child(fmt: str, stem: str, traced: bool) -> dict:
    r = subprocess.run(
        [sys.executable, "-c", CHILD, fmt, stem, "1" if traced else "0"],
        capture_output=True,
        text=True,
        check=True,
        env={**os.environ, "OPENBLAS_NUM_THREADS": "1"},
    )
    return json.loads(r.stdout)


def slope(x, y) -> float | None:
    """Least-squares slope of log y against log x; None (JSON null) where a value is not positive."""
    if min(y) <= 0:
        return None
    return float(np.polyfit(np.log(np.asarray(x, float)), np.log(np.asarray(y, float)), 1)[0])


def machine() -> dict:
    cpu = "unknown"
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {
        "nproc": os.cpu_count(),
        "cpu": cpu,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "OPENBLAS_NUM_THREADS": os.environ.get("OPENBLAS_NUM_THREADS"),
    }


def main():
    from rdabs.formats import write_drn, write_explicit

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--max-transitions", type=int, default=1_000_000)
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args()
    sizes = [m for m in (10_000, 30_000, 100_000, 300_000, 1_000_000, 3_000_000) if m <= args.max_transitions]
    load0 = os.getloadavg()
    commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, cwd=Path(__file__).parent)
    cases = []
    with tempfile.TemporaryDirectory() as tmp:
        for m in sizes:
            S = m // (CHOICES * SUCCESSORS)
            model = generated_model(S)
            assert model.n_transitions == m
            stem = str(Path(tmp) / f"m{m}")
            write_explicit(model, stem, dialect="prism")
            write_drn(model, stem + ".drn")
            file_bytes = {
                "explicit": sum(os.path.getsize(stem + e) for e in (".tra", ".lab", ".trew")),
                "drn": os.path.getsize(stem + ".drn"),
            }
            for fmt in ("explicit", "drn"):
                timed = [child(fmt, stem, traced=False) for _ in range(args.repeats)]
                traced = [child(fmt, stem, traced=True) for _ in range(args.repeats)]
                assert all(r["n_transitions"] == m for r in timed + traced)
                case = {
                    "format": fmt,
                    "n_states": S,
                    "n_choices": model.n_choices,
                    "n_transitions": m,
                    "file_bytes": file_bytes[fmt],
                    "read_s": statistics.median(r["read_s"] for r in timed),
                    "peek_s": statistics.median(r["peek_s"] for r in timed),
                    "peak_traced_bytes": statistics.median(r["peak_traced_bytes"] for r in traced),
                    "max_rss_bytes": statistics.median(r["max_rss_bytes"] for r in timed),
                    "rss_growth_bytes": statistics.median(r["rss_growth_bytes"] for r in timed),
                }
                case["peak_traced_bytes_per_transition"] = case["peak_traced_bytes"] / m
                case["read_us_per_transition"] = 1e6 * case["read_s"] / m
                cases.append(case)
                print(json.dumps(case), flush=True)
            os.remove(stem + ".drn")
    exponents = {}
    for fmt in ("explicit", "drn"):
        cs = [c for c in cases if c["format"] == fmt]
        x = [c["n_transitions"] for c in cs]
        big = [c for c in cs if c["n_transitions"] >= 300_000]
        exponents[fmt] = {
            "read_s": slope(x, [c["read_s"] for c in cs]),
            "peak_traced_bytes": slope(x, [c["peak_traced_bytes"] for c in cs]),
            "rss_growth_bytes_from_3e5": slope([c["n_transitions"] for c in big], [c["rss_growth_bytes"] for c in big])
            if len(big) >= 2 and all(c["rss_growth_bytes"] > 0 for c in big)
            else None,
        }
    result = {
        "benchmark": "model-file readers: read time and peak memory against the number of transitions",
        "date": datetime.date.today().isoformat(),
        "commit": commit.stdout.strip() or None,
        "machine": {**machine(), "load_average_at_start": load0[0], "load_average_at_end": os.getloadavg()[0]},
        "repeats": args.repeats,
        "statistic": "median of repeats; each read in a fresh subprocess",
        "model": f"MDP, {CHOICES} choices per state, {SUCCESSORS} successors per choice, one label, one choice reward",
        "growth_exponent": exponents,
        "cases": cases,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1) + "\n")
    print(json.dumps(exponents, indent=1))


if __name__ == "__main__":
    main()
