#!/usr/bin/env python
"""Benchmark of a random sparse MDP of ``n = 4 S`` pairs through every stage (mdp, quotient,
metric, rd ladder, planning, baselines): per-stage wall time, CPU time and peak memory, and the
total wall time of the run; target at ``n = 10^4``: at most one hour on 2 cores within 16 GB.

The model: ``rdabs.domains.from_file.random_sparse_mdp(S, 4, 3, seed)`` (``--states S``,
``--seed``, default 0; every action enabled, 3 distinct successors per pair with Dirichlet(1, 1, 1)
probabilities, rewards uniform on [0, 1), gamma = 0.95), written as sparse triplets to
``models/random_sparse.npz`` (``rdabs.domains.from_file.write_mdp_file``). Every next-state law is
distinct and the quotient is the model itself, the hardest case for the exact metric.

Each run copies the workflow and a snapshot of the package into a fresh folder
(``whole_paper.copy_workflow``), writes the model there next to the overlay
``bench/config.random.yaml`` (variant ``exact``, ``auto`` ladders, a planning budget of 100 sweeps)
and runs::

    snakemake --cores 2 --keep-going --configfile config.yaml config.random.yaml

What is recorded per job and per stage is that of ``bench/bench_large_model.py`` (the jobs'
Snakemake ``benchmark:`` files; failed jobs with their log's last lines; the RD fit sizes), with
medians over ``--runs`` runs and a header of the date, machine, load and git commit.

Usage::

    OPENBLAS_NUM_THREADS=1 python bench/bench_random_pipeline.py [--states 2500] [--runs 1] [--keep DIR]

Written to ``bench/results/random_pipeline.json`` under the key ``S=<states>``
(docs/performance.md#random-pipeline).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_large_model import machine, medians, run_overlay  # noqa: E402
from whole_paper import ROOT  # noqa: E402

from rdabs.domains.from_file import random_sparse_mdp, write_mdp_file  # noqa: E402

OUT = ROOT / "bench" / "results" / "random_pipeline.json"
CONFIG = ROOT / "bench" / "config.random.yaml"
MODEL_AS = "models/random_sparse.npz"
N_ACTIONS, N_SUCCESSORS, GAMMA = 4, 3, 0.95
TARGET_S = 3600.0
CMD = ["snakemake", "--cores", "2", "--keep-going", "--configfile", "config.yaml", "config.random.yaml"]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--states", type=int, default=2500, help="S (n = 4 S pairs)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--runs", type=int, default=1)
    ap.add_argument("--keep", type=Path, default=None, help="run in this folder (emptied first) and keep it")
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args()
    mdp = random_sparse_mdp(args.states, N_ACTIONS, N_SUCCESSORS, args.seed, gamma=GAMMA)

    def write_model(work: Path) -> None:
        (work / MODEL_AS).parent.mkdir(parents=True, exist_ok=True)
        write_mdp_file(work / MODEL_AS, mdp, layout="triplets", labels=False)

    head = machine()
    runs = []
    for i in range(args.runs):
        runs.append(run_overlay(CONFIG, write_model, args.keep, CMD))
        print(f"run {i}: {runs[-1]['total_wall_s']} s, exit {runs[-1]['returncode']}", flush=True)
    res = json.loads(args.out.read_text()) if args.out.is_file() else {}
    res[f"S={args.states}"] = {
        "benchmark": "a random sparse MDP through every stage (bench/bench_random_pipeline.py)",
        "target": f"n = 10^4 pairs through every stage in at most {TARGET_S:g} s on 2 cores within 16 GB",
        "model": {
            "generator": "rdabs.domains.from_file.random_sparse_mdp",
            "n_states": args.states,
            "n_actions": N_ACTIONS,
            "n_successors": N_SUCCESSORS,
            "seed": args.seed,
            "gamma": GAMMA,
            "n_pairs": args.states * N_ACTIONS,
        },
        "command": " ".join(CMD),
        "machine": head,
        "median": medians(runs),
        "runs": runs,
    }
    args.out.write_text(json.dumps(res, indent=1) + "\n")
    print(json.dumps(res[f"S={args.states}"]["median"], indent=1))


if __name__ == "__main__":
    main()
