"""Table 1 adaptive split (Taxi, DoorKey) under alternative medoid tie rules and stage choices.

Question (docs/method.md#medoid-ties, docs/method.md#table1-selection): ours Taxi 0.692 x 0.230 = 0.159 (paper 0.665 x 0.239 = 0.159),
DoorKey 0.375 x 0.354 = 0.133 (paper 0.373 x 0.357 = 0.133). The totals match, the splits do not.

What this script measures (nothing is tuned; every rule is fixed before looking at the result):

1. Refits the cold paper-profile fits (Taxi beta = 0.08: 10/100; DoorKey beta = 8: 200/50) and checks
   that they equal the stored artifacts bit for bit.
2. Tied medoid candidates at the final medoid step of each kept code: within relative 1e-9 of the
   minimum, exactly equal floating-point minimum, and the size of the code's class of bitwise-identical
   columns of D (the pairs at zero distance); how many distinct *states* the candidates span.
3. The projected split (docs/method.md#information) under tie rules:
   * in the solver (monkeypatched ``rdabs.rd.flat._tolerant_argmin`` at run time; src/ is untouched):
     lowest index within rtol 1e-9 (ours), highest index, plain float argmin (tie_rtol = 0), "sticky"
     (keep the current representative when it is among the candidates, else lowest), lowest within
     the looser tolerance rtol 1e-3;
   * after the fit, by relabelling each code's representative inside its identical-column class (exact:
     identical columns give identical kernels, so the BA trajectory, the encoder, the distortion and the
     total are unchanged - checked against the in-solver 'highest' run): action-major lowest index
     (x' = a*|S| + s), uniform random per distinct representative (seeds 0-9), uniform random per code
     (seeds 0-9), and a random relabelling of a fraction f of the representative classes (sensitivity);
   * plain argmin of the final cost under five floating-point evaluation orders (to see whether rounding
     noise breaks the exact ties in this environment).
4. Other stage/checkpoint readings of docs/method.md#table1-selection: neighbouring fixed betas, the nearest fixed row, the
   adaptive rung 9 (DoorKey), the final-beta rule (fixed row nearest the final beta, raw-I total), the
   unpruned encoder, and the action-first chain rule I(X;Abar) + I(X;Sbar|Abar) of the same total.

Run: ``python bench/investigations/table1_split_ties.py`` (about 1 minute, one core).
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import common  # noqa: E402  (sets OPENBLAS_NUM_THREADS before numpy)
import numpy as np  # noqa: E402

import rdabs.rd.flat as flat  # noqa: E402
from rdabs import selection  # noqa: E402
from rdabs.rd import fit_flat, projected_joint, projected_split_bits, raw_rate_bits  # noqa: E402

PAPER = {"taxi": (0.665, 0.239, 0.159), "doorkey": (0.373, 0.357, 0.133)}
CASES = {  # domain: (selected beta, max_outer, max_inner, other betas to show, fixed ladder)
    "taxi": (0.08, 10, 100, [0.06, 0.10], [0.02, 0.04, 0.06, 0.08, 0.10]),
    "doorkey": (8.0, 200, 50, [7.5, 9.0, 10.0], [6, 7, 7.5, 8, 10]),
}
SEEDS = range(10)


# ------------------------------------------------------------------------------------------------
# tie rules inside the solver (run-time monkeypatch of the two private helpers; src/ is not edited)

_ORIG_ARGMIN = flat._tolerant_argmin
_ORIG_COSTS = flat._medoid_costs
_STATE = {"classes": None, "rule": "lowest", "n_states": None, "n_actions": None}


def _costs_spy(Kmat, b, mu, D, g, update):
    classes, inverse, cost = _ORIG_COSTS(Kmat, b, mu, D, g, update)
    _STATE["classes"] = classes  # current representative of each cost row
    return classes, inverse, cost


def _rule_argmin(cost, rtol):
    rule = _STATE["rule"]
    if rule == "lowest":
        return _ORIG_ARGMIN(cost, rtol)
    mn = cost.min(axis=1)
    cand = cost <= (mn + rtol * np.abs(mn))[:, None]
    n = cost.shape[1]
    if rule == "highest":
        return (n - 1 - np.argmax(cand[:, ::-1], axis=1)).astype(np.int64)
    if rule == "sticky":
        low = np.argmax(cand, axis=1)
        cur = _STATE["classes"]
        keep = cand[np.arange(cost.shape[0]), cur]
        return np.where(keep, cur, low).astype(np.int64)
    raise ValueError(f"unknown rule {rule!r}")


def fit_with_rule(D, beta, mo, mi, rule="lowest", tie_rtol=1e-9):
    flat._tolerant_argmin = _rule_argmin
    flat._medoid_costs = _costs_spy
    _STATE["rule"] = rule
    try:
        return fit_flat(D, beta, max_outer=mo, max_inner=mi, tie_rtol=tie_rtol)
    finally:
        flat._tolerant_argmin = _ORIG_ARGMIN
        flat._medoid_costs = _ORIG_COSTS


# ------------------------------------------------------------------------------------------------


def split(nu, g, S, A):
    s, a = projected_split_bits(nu, g, S, A)
    return {
        "state_frac": 2**s / S,
        "action_frac": 2**a / A,
        "total": 2 ** (s + a) / (S * A),
        "state_bits": s,
        "action_bits": a,
    }


def action_first_split(nu, g, S, A):
    """Same total, other chain rule: 'action' = I(X;Abar), 'state' = I(X;Sbar|Abar)."""
    n = S * A
    J = projected_joint(nu, g, S, A)

    def xl(p):
        p = p[p > 0]
        return float(np.sum(p * np.log2(p)))

    HX = np.log2(n)
    pa, pxa, pua = J.sum(axis=(0, 1)), J.sum(axis=1), J.sum(axis=0)
    I_xa = -xl(pa) + xl(pxa) + HX
    I_xua = -xl(pua) + xl(J) + HX
    return {
        "state_frac": 2 ** (I_xua - I_xa) / S,
        "action_frac": 2**I_xa / A,
        "total": 2**I_xua / n,
        "state_bits": I_xua - I_xa,
        "action_bits": I_xa,
    }


def evaluation_orders(nu_kept, D):
    """Plain argmin of the final medoid cost under several float evaluation orders."""
    W = nu_kept / nu_kept.sum(axis=0, keepdims=True)
    out = {}
    out["W.T @ D (BLAS)"] = np.argmin(W.T @ D, axis=1)
    out["(D @ W).T (D symmetric)"] = np.argmin((D @ W).T, axis=1)
    blk = np.empty((W.shape[1], D.shape[1]))
    for j in range(0, D.shape[1], 97):  # odd block width: different kernel tails per block
        blk[:, j : j + 97] = W.T @ D[:, j : j + 97]
    out["column blocks of 97"] = np.argmin(blk, axis=1)
    U = nu_kept / D.shape[0]  # unnormalised mu*nu, then divided
    out["(mu nu).T @ D / q"] = np.argmin((U.T @ D) / U.sum(axis=0)[:, None], axis=1)
    out["float32 W"] = np.argmin(W.astype(np.float32).T.astype(np.float64) @ D, axis=1)
    return out


def main():
    rep = common.Report("table1_split_ties")
    rep.add("# Table 1 split under medoid tie rules and stage choices")
    rep.add("")
    summary_rows, stage_rows, cand_rows, frac_rows, order_rows = [], [], [], [], []
    for dom, (beta, mo, mi, others, ladder) in CASES.items():
        mdp = common.load_mdp("paper", dom)
        S, A = int(mdp.attrs["n_states"]), int(mdp.attrs["n_actions"])
        D = common.load_metric("paper", dom)["d"]
        cls = common.identical_column_classes(D)
        members = [np.flatnonzero(cls == c) for c in range(cls.max() + 1)]
        art = common.load_rd("paper", dom, beta)

        fits = {}
        for rule, rtol in [("lowest", 1e-9), ("highest", 1e-9), ("sticky", 1e-9), ("lowest", 0.0), ("lowest", 1e-3)]:
            fits[(rule, rtol)] = fit_with_rule(D, beta, mo, mi, rule, rtol)
        ours = fits[("lowest", 1e-9)]
        same = np.array_equal(ours.decoder, art["decoder"]) and np.array_equal(ours.encoder, art["encoder"])
        rep.add(
            f"**{dom}** beta = {beta:g}: refit equals the stored artifact bit for bit: {same}; "
            f"K = {ours.decoder.size} kept codes, {np.unique(ours.decoder).size} distinct representatives, "
            f"{cls.max() + 1} classes of identical D columns (= homomorphism components)."
        )
        hi = fits[("highest", 1e-9)]
        hi_post = common.relabel(ours.decoder, cls, members, "highest")
        rep.add(
            f"In-solver 'highest' run: encoder bitwise equal to ours: {np.array_equal(hi.encoder, ours.encoder)}; "
            f"decoder equal to the post-hoc relabelling of ours: {np.array_equal(hi.decoder, hi_post)} "
            f"(so relabelling inside identical-column classes is exact)."
        )
        rep.add("")

        # --- candidate counts at the final medoid step
        nu_k = ours.encoder_full[:, ours.kept]
        W = nu_k / nu_k.sum(axis=0, keepdims=True)
        cost = W.T @ D
        mn = cost.min(axis=1, keepdims=True)
        c9 = (cost <= mn + 1e-9 * np.abs(mn)).sum(axis=1)
        c0 = (cost == mn).sum(axis=1)
        csz = np.bincount(cls)[cls[ours.decoder]]
        nst = np.array([np.unique(members[cls[y]] // A).size for y in ours.decoder])
        hist = np.bincount(c9)
        cand_rows.append(
            {
                "domain": dom,
                "beta": beta,
                "codes": ours.decoder.size,
                "candidates (rtol 1e-9) min/median/max": f"{c9.min()}/{np.median(c9):g}/{c9.max()}",
                "histogram {count: codes}": ", ".join(f"{k}: {v}" for k, v in enumerate(hist) if v),
                "codes with >1 candidate": int(np.sum(c9 > 1)),
                "candidates = identical-column class": bool(np.array_equal(c9, csz)),
                "codes with exact-float ties != class": int(np.sum(c0 != csz)),
                "codes whose candidates span >1 state": int(np.sum(nst > 1)),
                "max states spanned": int(nst.max()),
            }
        )

        # --- tie rules
        def add(rule, where, res, spread=None):
            row = {
                "domain": dom,
                "rule": rule,
                "where": where,
                "state_frac": res["state_frac"],
                "action_frac": res["action_frac"],
                "total": res["total"],
                "d_state_vs_paper": res["state_frac"] - PAPER[dom][0],
                "d_action_vs_paper": res["action_frac"] - PAPER[dom][1],
            }
            row["spread (state; action)"] = spread or ""
            summary_rows.append(row)

        add("lowest index, rtol 1e-9 (ours)", "solver", split(ours.encoder, ours.decoder, S, A))
        add("highest index, rtol 1e-9", "solver", split(hi.encoder, hi.decoder, S, A))
        f0 = fits[("lowest", 0.0)]
        add("plain float argmin (tie_rtol = 0)", "solver", split(f0.encoder, f0.decoder, S, A))
        st = fits[("sticky", 1e-9)]
        add("sticky (keep current rep if tied)", "solver", split(st.encoder, st.decoder, S, A))
        for rt in (1e-3,):
            f = fits[("lowest", rt)]
            add(f"lowest index, rtol {rt:g} (K={f.decoder.size})", "solver", split(f.encoder, f.decoder, S, A))
        add(
            "action-major lowest (x' = a|S| + s)",
            "post-hoc",
            split(ours.encoder, common.relabel(ours.decoder, cls, members, "action_major", A=A), S, A),
        )
        for how, label in (
            ("random_rep", "uniform random per distinct rep"),
            ("random_code", "uniform random per code"),
        ):
            vals = [
                split(ours.encoder, common.relabel(ours.decoder, cls, members, how, np.random.default_rng(s)), S, A)
                for s in SEEDS
            ]
            sf = np.array([v["state_frac"] for v in vals])
            af = np.array([v["action_frac"] for v in vals])
            mean = {"state_frac": sf.mean(), "action_frac": af.mean(), "total": vals[0]["total"]}
            add(
                f"{label} (mean of 10 seeds)",
                "post-hoc",
                mean,
                f"{sf.min():.3f}-{sf.max():.3f}; {af.min():.3f}-{af.max():.3f}",
            )

        # --- fraction-f relabelling of representative classes (sensitivity, not a fit)
        reps = np.unique(ours.decoder)
        for f in (0.02, 0.05, 0.1, 0.25, 0.5, 1.0):
            sf, af = [], []
            for s in SEEDS:
                rng = np.random.default_rng(1000 + s)
                chosen = set(rng.choice(reps, size=max(1, int(round(f * reps.size))), replace=False).tolist())
                pick = {y: (rng.choice(members[cls[y]]) if y in chosen else y) for y in reps}
                r = split(ours.encoder, np.array([pick[y] for y in ours.decoder]), S, A)
                sf.append(r["state_frac"])
                af.append(r["action_frac"])
            sf, af = np.array(sf), np.array(af)
            frac_rows.append(
                {
                    "domain": dom,
                    "fraction of reps relabelled": f,
                    "state mean": sf.mean(),
                    "state min": sf.min(),
                    "state max": sf.max(),
                    "action mean": af.mean(),
                    "action min": af.min(),
                    "action max": af.max(),
                    "paper state": PAPER[dom][0],
                    "paper action": PAPER[dom][1],
                }
            )

        # --- plain argmin under evaluation orders (final step)
        low = np.argmax(cost <= mn + 1e-9 * np.abs(mn), axis=1)
        for name, pick in evaluation_orders(nu_k, D).items():
            gk = pick.astype(np.int64)
            order_rows.append(
                {
                    "domain": dom,
                    "evaluation order": name,
                    "codes picking a non-lowest candidate": int(np.sum(gk != low)),
                    "picks outside the tie class": int(np.sum(cls[gk] != cls[low])),
                    "state_frac": split(ours.encoder, gk, S, A)["state_frac"],
                    "action_frac": split(ours.encoder, gk, S, A)["action_frac"],
                }
            )

        # --- stage / checkpoint alternatives
        trace, plan = common.load_trace("paper", dom)
        pick = selection.first_optimal_checkpoint(trace, float(plan.attrs["optimal_return"]))
        last = selection.final_checkpoint(trace)
        fb = selection.nearest_fixed_beta(float(last["beta"]), ladder)
        sel_beta = float(pick["beta"])
        nf = selection.nearest_fixed_beta(sel_beta, ladder)

        def stage_row(label, b, res, total_from=None):
            row = {
                "domain": dom,
                "reading": label,
                "beta": b,
                "state_frac": res["state_frac"],
                "action_frac": res["action_frac"],
                "total": res["total"] if total_from is None else total_from,
                "paper": "x".join(f"{v:.3f}" for v in PAPER[dom][:2]) + f"={PAPER[dom][2]:.3f}",
            }
            stage_rows.append(row)

        stage_rows.append(
            {
                "domain": dom,
                "reading": f"(first optimal checkpoint: sweep {int(pick['sweep'])}, "
                f"stage beta {sel_beta:g}; final beta {float(last['beta']):g})",
                "beta": np.nan,
                "state_frac": np.nan,
                "action_frac": np.nan,
                "total": np.nan,
                "paper": "",
            }
        )
        stage_row("selected stage (ours)", sel_beta, split(ours.encoder, ours.decoder, S, A))
        rest = trace[
            (trace["cost"] > pick["cost"]) | ((trace["cost"] == pick["cost"]) & (trace["sweep"] > pick["sweep"]))
        ]
        nxt = selection.ordered_checkpoints(rest).iloc[0]
        a_n = common.load_rd("paper", dom, float(nxt["beta"]))
        stage_row(
            f"stage of the next checkpoint (sweep {int(nxt['sweep'])})",
            float(nxt["beta"]),
            split(a_n["encoder"], a_n["decoder"], S, A),
        )
        stage_row(
            f"nearest fixed row to {sel_beta:g}",
            nf,
            split(common.load_rd("paper", dom, nf)["encoder"], common.load_rd("paper", dom, nf)["decoder"], S, A),
        )
        for b in others:
            a2 = common.load_rd("paper", dom, b, family="fixed")
            stage_row(
                f"other stage beta {b:g} ({a2.attrs['family']} fit)", b, split(a2["encoder"], a2["decoder"], S, A)
            )
        a3 = common.load_rd("paper", dom, fb)
        stage_row(
            f"final-beta rule (fixed row nearest final beta {float(last['beta']):g}; total from raw I)",
            fb,
            split(a3["encoder"], a3["decoder"], S, A),
            total_from=2 ** raw_rate_bits(a3["encoder"]) / (S * A),
        )
        stage_row(
            "unpruned encoder of the selected fit (all K = n codes)",
            sel_beta,
            split(ours.encoder_full, ours.decoder_full, S, A),
        )
        stage_row(
            "action-first chain rule I(X;Abar) + I(X;Sbar|Abar)",
            sel_beta,
            action_first_split(ours.encoder, ours.decoder, S, A),
        )

    rep.section("Tied medoid candidates at the final medoid step (selected fits)", cand_rows)
    rep.section(
        "Projected split of the selected fit under tie rules (paper: Taxi 0.665 x 0.239, DoorKey 0.373 x 0.357)",
        summary_rows,
    )
    rep.section("Plain argmin of the final medoid cost under floating-point evaluation orders", order_rows)
    rep.section(
        "Sensitivity: a random fraction of the representative classes relabelled uniformly (10 seeds)",
        frac_rows,
        digits=3,
    )
    rep.section("Stage / checkpoint readings (lowest-index tie rule)", stage_rows)
    rep.save()


if __name__ == "__main__":
    main()
