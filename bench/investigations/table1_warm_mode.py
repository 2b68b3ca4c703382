"""Table 1 split under the other fitting mode (docs/method.md#warm-vs-cold, docs/method.md#choice-fitting-mode: sequential warm starts).

The published fitting mode is not certain (docs/method.md#warm-vs-cold). This refits the Taxi ladder 0.02 -> 0.10 and the
DoorKey fixed ladder 6 -> 7 -> 7.5 -> 8 -> 10 and the adaptive ladder 6 -> 7 -> 8 -> 9 -> 10 as
warm-started chains (docs/method.md#ba-initialisation diversification) and prints the projected split of every rung next to
the cold fit stored in results/paper. Only the split at the selected stage is compared with the paper
(the warm adaptive *trace* would select its own stage; that needs the planner and is not rerun here;
docs/method.md#warm-vs-cold reports that the warm DoorKey trace never reaches the optimum).

Run: ``python bench/investigations/table1_warm_mode.py`` (about 40 s).
``--converged`` adds the Taxi chain 0.02 -> 0.08 and the cold beta = 0.08 fit with the inner cap raised to
5000 (BA run to convergence, as behind the docs/method.md#warm-vs-cold warm check values; about 90 s more).
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import common  # noqa: E402
import pandas as pd  # noqa: E402

from rdabs.rd import fit_flat, projected_split_bits, warm_start_init  # noqa: E402

PAPER = {"taxi": (0.665, 0.239, 0.159), "doorkey": (0.373, 0.357, 0.133)}
CHAINS = [
    ("taxi", "fixed = adaptive", [0.02, 0.04, 0.06, 0.08, 0.10], 10, 100, 0.08),
    ("doorkey", "fixed", [6, 7, 7.5, 8, 10], 200, 50, 8),
    ("doorkey", "adaptive", [6, 7, 8, 9, 10], 200, 50, 8),
]


def fr(nu, g, S, A):
    s, a = projected_split_bits(nu, g, S, A)
    return 2**s / S, 2**a / A, 2 ** (s + a) / (S * A)


def main():
    rep = common.Report("table1_warm_mode")
    rep.add("# Table 1 split: sequential warm fits vs the stored cold fits")
    rep.add("")
    rows = []
    for dom, fam, ladder, mo, mi, sel in CHAINS:
        mdp = common.load_mdp("paper", dom)
        S, A = int(mdp.attrs["n_states"]), int(mdp.attrs["n_actions"])
        D = common.load_metric("paper", dom)["d"]
        prev = None
        for b in ladder:
            init = None if prev is None else warm_start_init(prev.encoder_full, prev.decoder_full, D)
            f = fit_flat(D, float(b), max_outer=mo, max_inner=mi, init=init)
            prev = f
            cold = common.load_rd("paper", dom, b, "adaptive" if fam == "adaptive" else "fixed")
            ws, wa, wt = fr(f.encoder, f.decoder, S, A)
            cs, ca, ct = fr(cold["encoder"], cold["decoder"], S, A)
            rows.append(
                {
                    "domain": dom,
                    "ladder": fam,
                    "beta": float(b),
                    "selected stage": b == sel,
                    "warm K": f.decoder.size,
                    "warm split": f"{ws:.3f} x {wa:.3f} = {wt:.4f}",
                    "cold K": int(cold.attrs["n_active"]),
                    "cold split": f"{cs:.3f} x {ca:.3f} = {ct:.4f}",
                    "paper (selected)": ("{:.3f} x {:.3f} = {:.3f}".format(*PAPER[dom]) if b == sel else ""),
                }
            )
    rep.table(pd.DataFrame(rows), digits=3)
    if "--converged" in sys.argv:
        rows = []
        D = common.load_metric("paper", "taxi")["d"]
        prev = None
        for b in (0.02, 0.04, 0.06, 0.08):
            init = None if prev is None else warm_start_init(prev.encoder_full, prev.decoder_full, D)
            prev = fit_flat(D, b, max_outer=10, max_inner=5000, init=init)
            rows.append(
                {
                    "fit": f"warm, inner cap 5000, beta {b:g}",
                    "K": prev.decoder.size,
                    "split": "{:.4f} x {:.4f} = {:.4f}".format(*fr(prev.encoder, prev.decoder, 501, 6)),
                }
            )
        cold = fit_flat(D, 0.08, max_outer=10, max_inner=5000)
        rows.append(
            {
                "fit": "cold, inner cap 5000, beta 0.08",
                "K": cold.decoder.size,
                "split": "{:.4f} x {:.4f} = {:.4f}".format(*fr(cold.encoder, cold.decoder, 501, 6)),
            }
        )
        rep.section("Taxi, BA run to convergence (inner cap 5000)", rows)
    rep.save()


if __name__ == "__main__":
    main()
