"""Table 1's adaptive split (Taxi, DoorKey) under alternative medoid tie rules and rung choices
(paper Sec. 6.1, Table 1; docs/method.md#medoid-ties, docs/method.md#table1-selection).

The paper variant reproduces the published totals (Taxi 0.159, DoorKey 0.133) but not the
state/action splits. This investigation measures, for the fit of the selected rung of each domain
(nothing is tuned; every rule is fixed before looking at the result):

1. a refit with the run's parameters, checked against the stored artifact bit for bit;
2. the tied medoid candidates at the final medoid step of each kept code: within the run's
   ``tie_rtol`` of the minimum, exactly equal floating-point minima, and the code's class of
   bitwise-identical columns of D (the pairs at zero distance), and how many states they span;
3. the projected split (docs/method.md#information) under tie rules
   * inside the solver (:func:`rdabs.rd.fit_flat` ``tie_break``): lowest index (the published
     rule), highest index, sticky (keep the present representative when tied), plain float argmin
     (``tie_rtol = 0``) and a looser ``tie_rtol = 1e-3``;
   * after the fit, relabelling each representative inside its identical-column class (exact, checked
     against the in-solver 'highest' run): action-major lowest index, uniform random per distinct
     representative and per code (seeds 0-9), and a random relabelling of a fraction f of the classes
     (a sensitivity scan);
   * plain argmin of the final cost under five floating-point evaluation orders;
4. other rung / checkpoint readings of docs/method.md#table1-selection: the rung of the next checkpoint, the nearest fixed row,
   the neighbouring rungs of both ladders, the nearest-final-beta rule (raw-I total), the unpruned
   encoder, and the action-first chain rule I(X;Abar) + I(X;Sbar|Abar) of the same total.
"""

from __future__ import annotations

import numpy as np

from rdabs.analysis import selection
from rdabs.analysis.investigations.common import Report, RunArtifacts, identical_column_classes, relabel
from rdabs.analysis.paper_values import PAPER_TABLE1
from rdabs.conventions import full_layout
from rdabs.rd import fit_flat, plogp_bits, projected_joint, projected_split_bits, raw_rate_bits
from rdabs.store import read_artifact

__all__ = ["table1_split_ties", "run", "split", "action_first_split", "evaluation_orders"]

SEEDS = range(10)
FRACTIONS = (0.02, 0.05, 0.1, 0.25, 0.5, 1.0)


def split(nu, g, S: int, A: int) -> dict:
    """Projected split of ``(nu, g)``: fractions, total and bits (docs/method.md#information)."""
    s, a = projected_split_bits(nu, g, full_layout(S, A)[0])
    return {
        "state_frac": 2**s / S,
        "action_frac": 2**a / A,
        "total": 2 ** (s + a) / (S * A),
        "state_bits": s,
        "action_bits": a,
    }


def action_first_split(nu, g, S: int, A: int) -> dict:
    """Same total, the other chain rule: 'action' = I(X;Abar), 'state' = I(X;Sbar|Abar)."""
    n = S * A
    J = projected_joint(nu, g, *full_layout(S, A), A)
    HX = np.log2(n)
    pa, pxa, pua = J.sum(axis=(0, 1)), J.sum(axis=1), J.sum(axis=0)
    I_xa = -plogp_bits(pa) + plogp_bits(pxa) + HX
    I_xua = -plogp_bits(pua) + plogp_bits(J) + HX
    return {
        "state_frac": 2 ** (I_xua - I_xa) / S,
        "action_frac": 2**I_xa / A,
        "total": 2**I_xua / n,
        "state_bits": I_xua - I_xa,
        "action_bits": I_xa,
    }


def evaluation_orders(nu_kept, D) -> dict:
    """Plain argmin of the final medoid cost under several floating-point evaluation orders."""
    W = nu_kept / nu_kept.sum(axis=0, keepdims=True)
    out = {"W.T @ D (BLAS)": np.argmin(W.T @ D, axis=1), "(D @ W).T (D symmetric)": np.argmin((D @ W).T, axis=1)}
    blk = np.empty((W.shape[1], D.shape[1]))
    for j in range(0, D.shape[1], 97):  # odd block width: different kernel tails per block
        blk[:, j : j + 97] = W.T @ D[:, j : j + 97]
    out["column blocks of 97"] = np.argmin(blk, axis=1)
    U = nu_kept / D.shape[0]  # unnormalised mu*nu, then divided
    out["(mu nu).T @ D / q"] = np.argmin((U.T @ D) / U.sum(axis=0)[:, None], axis=1)
    out["float32 W"] = np.argmin(W.astype(np.float32).T.astype(np.float64) @ D, axis=1)
    return out


def _neighbours(beta: float, ladder) -> list[float]:
    lad = sorted(float(b) for b in ladder)
    below = [b for b in lad if b < beta - selection.BETA_ATOL]
    above = [b for b in lad if b > beta + selection.BETA_ATOL]
    return ([below[-1]] if below else []) + ([above[0]] if above else [])


def _paper_text(dom: str) -> str:
    p = PAPER_TABLE1[dom]
    return f"{p['adaptive_state_rate']:.3f}x{p['adaptive_action_rate']:.3f}={p['adaptive_rate']:.3f}"


def table1_split_ties(arts: RunArtifacts, params: dict, *, variant: str = "paper", log=None) -> Report:
    """The report (module docstring). ``params``: ``rd`` (the variant's global rd block),
    ``domains`` ({domain: its rd block with the ladders expanded to lists}), ``table1_tol``."""
    rd = params["rd"]
    fit_kw = {k: rd[k] for k in ("tol", "outer_stop", "objective_eps", "prune_threshold", "q_floor")}
    tie_rtol = float(rd["tie_rtol"])
    rep = Report("Table 1 split under medoid tie rules and rung choices")
    rows = {"cand": [], "summary": [], "order": [], "frac": [], "rung": []}
    for dom, block in params["domains"].items():
        _domain_rows(arts, variant, dom, block, params["table1_tol"], fit_kw, tie_rtol, rep, rows, log)

    rep.section("Tied medoid candidates at the final medoid step (selected fits)", rows["cand"])
    paper = ", ".join(f"{d} {_paper_text(d)}" for d in params["domains"])
    rep.section(f"Projected split of the selected fit under tie rules (paper: {paper})", rows["summary"])
    rep.section("Plain argmin of the final medoid cost under floating-point evaluation orders", rows["order"])
    rep.section(
        f"Sensitivity: a random fraction of the representative classes relabelled uniformly ({len(SEEDS)} seeds)",
        rows["frac"],
        digits=3,
    )
    rep.section("Rung / checkpoint readings (lowest-index tie rule)", rows["rung"])
    return rep


def _domain_rows(arts, variant, dom, block, table1_tol, fit_kw, tie_rtol, rep, rows, log) -> None:
    """One domain: refit the selected rung under every tie rule, append its rows to each table of ``rows``."""
    mdp = arts.mdp(variant, dom)
    S, A = int(mdp.attrs["n_states"]), int(mdp.attrs["n_actions"])
    D = np.asarray(arts.metric(variant, dom)["d"])
    trace, plan = arts.trace(variant, dom)
    pick = selection.first_optimal_checkpoint(trace, float(plan.attrs["optimal_return"]), table1_tol)
    if pick is None:
        rep.add(f"**{dom}**: no adaptive checkpoint reaches the optimum; skipped.")
        rep.add("")
        return
    beta, rung = float(pick["beta"]), int(pick["rung"])
    rung_fits = arts.rung_fit_paths(variant, dom)  # the adaptive plan's recorded rung fits
    art = read_artifact(rung_fits[rung], "rd")
    kw = dict(max_outer=block["max_outer"], max_inner=block["max_inner"], **fit_kw)
    fits = _tie_rule_fits(D, beta, tie_rtol, kw, dom, log)
    ours = fits[("lowest", tie_rtol)]
    same = np.array_equal(ours.decoder, art["decoder"]) and np.array_equal(ours.encoder, art["encoder"])
    cls = identical_column_classes(D)
    members = [np.flatnonzero(cls == c) for c in range(cls.max() + 1)]
    hi = fits[("highest", tie_rtol)]
    hi_post = relabel(ours.decoder, cls, members, "highest")
    rep.add(
        f"**{dom}**: the first optimal checkpoint is sweep {int(pick['sweep'])} at rung {rung} (beta {beta:g}). "
        f"Refit equals the stored artifact bit for bit: {same}; K = {ours.decoder.size} kept codes, "
        f"{np.unique(ours.decoder).size} distinct representatives, {cls.max() + 1} classes of identical D "
        f"columns. In-solver 'highest' run: encoder bitwise equal to ours: "
        f"{np.array_equal(hi.encoder, ours.encoder)}; decoder equal to the post-hoc relabelling of ours: "
        f"{np.array_equal(hi.decoder, hi_post)} (so relabelling inside identical-column classes is exact)."
    )
    rep.add("")
    row, nu_k, cand = _candidate_row(dom, beta, ours, D, cls, members, A, tie_rtol)
    rows["cand"].append(row)
    rows["summary"] += _tie_rule_rows(dom, fits, cls, members, S, A, tie_rtol)
    rows["frac"] += _fraction_rows(dom, ours, cls, members, S, A)
    rows["order"] += _order_rows(dom, ours, nu_k, D, cand, cls, S, A)
    rows["rung"] += _rung_rows(arts, variant, dom, block, trace, pick, rung_fits, ours, S, A)


def _tie_rule_fits(D, beta: float, tie_rtol: float, kw: dict, dom: str, log) -> dict:
    """{(tie_break, tie_rtol): fit} of the selected beta under the in-solver tie rules."""
    fits = {}
    for rule, rtol in (
        ("lowest", tie_rtol),
        ("highest", tie_rtol),
        ("sticky", tie_rtol),
        ("lowest", 0.0),
        ("lowest", 1e-3),
    ):
        if log is not None:
            log(f"{dom} beta={beta:g}: fitting with tie_break={rule}, tie_rtol={rtol:g}")
        fits[(rule, rtol)] = fit_flat(D, beta, tie_rtol=rtol, tie_break=rule, **kw)
    return fits


def _candidate_row(dom, beta, ours, D, cls, members, A: int, tie_rtol: float):
    """Tied medoid candidates at the final medoid step, cost = W^T D with W = nu / q over the kept
    codes: (the table row, nu of the kept codes, the (K, n) candidate mask)."""
    nu_k = ours.encoder_full[:, ours.kept]
    W = nu_k / nu_k.sum(axis=0, keepdims=True)
    cost = W.T @ D
    mn = cost.min(axis=1, keepdims=True)
    cand = cost <= mn + tie_rtol * np.abs(mn)
    c9, c0 = cand.sum(axis=1), (cost == mn).sum(axis=1)
    csz = np.bincount(cls)[cls[ours.decoder]]
    nst = np.array([np.unique(members[cls[y]] // A).size for y in ours.decoder])
    row = {
        "domain": dom,
        "beta": beta,
        "codes": ours.decoder.size,
        f"candidates (rtol {tie_rtol:g}) min/median/max": f"{c9.min()}/{np.median(c9):g}/{c9.max()}",
        "histogram {count: codes}": ", ".join(f"{k}: {v}" for k, v in enumerate(np.bincount(c9)) if v),
        "codes with >1 candidate": int(np.sum(c9 > 1)),
        "candidates = identical-column class": bool(np.array_equal(c9, csz)),
        "codes with exact-float ties != class": int(np.sum(c0 != csz)),
        "codes whose candidates span >1 state": int(np.sum(nst > 1)),
        "max states spanned": int(nst.max()),
    }
    return row, nu_k, cand


def _summary_row(dom: str, rule: str, where: str, res: dict, spread: str = "") -> dict:
    """One tie rule's projected split and its difference from the paper's Table 1 entries."""
    p = PAPER_TABLE1[dom]
    return {
        "domain": dom,
        "rule": rule,
        "where": where,
        "state_frac": res["state_frac"],
        "action_frac": res["action_frac"],
        "total": res["total"],
        "d_state_vs_paper": res["state_frac"] - p["adaptive_state_rate"],
        "d_action_vs_paper": res["action_frac"] - p["adaptive_action_rate"],
        "spread (state; action)": spread,
    }


def _tie_rule_rows(dom, fits, cls, members, S: int, A: int, tie_rtol: float) -> list[dict]:
    """The projected split under the in-solver tie rules, then the post-hoc relabellings."""
    ours, hi = fits[("lowest", tie_rtol)], fits[("highest", tie_rtol)]
    out = [
        _summary_row(dom, f"lowest index, rtol {tie_rtol:g} (ours)", "solver", split(ours.encoder, ours.decoder, S, A))
    ]
    out.append(_summary_row(dom, f"highest index, rtol {tie_rtol:g}", "solver", split(hi.encoder, hi.decoder, S, A)))
    f0 = fits[("lowest", 0.0)]
    out.append(_summary_row(dom, "plain float argmin (tie_rtol = 0)", "solver", split(f0.encoder, f0.decoder, S, A)))
    st = fits[("sticky", tie_rtol)]
    out.append(
        _summary_row(
            dom, "sticky (keep the present representative if tied)", "solver", split(st.encoder, st.decoder, S, A)
        )
    )
    f3 = fits[("lowest", 1e-3)]
    out.append(
        _summary_row(
            dom, f"lowest index, rtol 0.001 (K={f3.decoder.size})", "solver", split(f3.encoder, f3.decoder, S, A)
        )
    )
    out.append(
        _summary_row(
            dom,
            "action-major lowest (x' = a|S| + s)",
            "post-hoc",
            split(ours.encoder, relabel(ours.decoder, cls, members, "action_major", n_actions=A), S, A),
        )
    )
    for how, label in (
        ("random_rep", "uniform random per distinct rep"),
        ("random_code", "uniform random per code"),
    ):
        vals = [
            split(ours.encoder, relabel(ours.decoder, cls, members, how, np.random.default_rng(s)), S, A) for s in SEEDS
        ]
        sf = np.array([v["state_frac"] for v in vals])
        af = np.array([v["action_frac"] for v in vals])
        mean = {"state_frac": sf.mean(), "action_frac": af.mean(), "total": vals[0]["total"]}
        out.append(
            _summary_row(
                dom,
                f"{label} (mean of {len(SEEDS)} seeds)",
                "post-hoc",
                mean,
                f"{sf.min():.3f}-{sf.max():.3f}; {af.min():.3f}-{af.max():.3f}",
            )
        )
    return out


def _fraction_rows(dom, ours, cls, members, S: int, A: int) -> list[dict]:
    """Sensitivity, not a fit: a random fraction f of the representative classes relabelled uniformly."""
    p = PAPER_TABLE1[dom]
    out = []
    reps = np.unique(ours.decoder)
    for f in FRACTIONS:
        sf, af = [], []
        for s in SEEDS:
            rng = np.random.default_rng(1000 + s)
            chosen = set(rng.choice(reps, size=max(1, int(round(f * reps.size))), replace=False).tolist())
            pick_rep = {y: (rng.choice(members[cls[y]]) if y in chosen else y) for y in reps}
            r = split(ours.encoder, np.array([pick_rep[y] for y in ours.decoder]), S, A)
            sf.append(r["state_frac"])
            af.append(r["action_frac"])
        sf, af = np.array(sf), np.array(af)
        out.append(
            {
                "domain": dom,
                "fraction of reps relabelled": f,
                "state mean": sf.mean(),
                "state min": sf.min(),
                "state max": sf.max(),
                "action mean": af.mean(),
                "action min": af.min(),
                "action max": af.max(),
                "paper state": p["adaptive_state_rate"],
                "paper action": p["adaptive_action_rate"],
            }
        )
    return out


def _order_rows(dom, ours, nu_k, D, cand, cls, S: int, A: int) -> list[dict]:
    """Plain argmin of the final medoid cost under each evaluation order, against the lowest candidate."""
    out = []
    low = np.argmax(cand, axis=1)
    for name, pk in evaluation_orders(nu_k, D).items():
        gk = pk.astype(np.int64)
        r = split(ours.encoder, gk, S, A)
        out.append(
            {
                "domain": dom,
                "evaluation order": name,
                "codes picking a non-lowest candidate": int(np.sum(gk != low)),
                "picks outside the tie class": int(np.sum(cls[gk] != cls[low])),
                "state_frac": r["state_frac"],
                "action_frac": r["action_frac"],
            }
        )
    return out


def _rung_row(dom: str, label: str, b: float, res: dict, total=None) -> dict:
    """One rung / checkpoint reading's split (``total`` overrides the projected total)."""
    return {
        "domain": dom,
        "reading": label,
        "beta": b,
        "state_frac": res["state_frac"],
        "action_frac": res["action_frac"],
        "total": res["total"] if total is None else total,
        "paper": _paper_text(dom),
    }


def _rung_rows(arts, variant, dom, block, trace, pick, rung_fits, ours, S: int, A: int) -> list[dict]:
    """The other rung / checkpoint readings of docs/method.md#table1-selection (module docstring, item 4)."""
    beta = float(pick["beta"])
    last = selection.final_checkpoint(trace)
    fixed_ladder, adaptive_ladder = block["fixed_betas"], block["adaptive_betas"]
    nf = selection.nearest_fixed_beta(beta, fixed_ladder)
    fb = selection.nearest_fixed_beta(float(last["beta"]), fixed_ladder)
    out = [_rung_row(dom, "selected rung (ours)", beta, split(ours.encoder, ours.decoder, S, A))]
    rest = trace[(trace["cost"] > pick["cost"]) | ((trace["cost"] == pick["cost"]) & (trace["sweep"] > pick["sweep"]))]
    if len(rest):
        nxt = selection.ordered_checkpoints(rest).iloc[0]
        a_n = read_artifact(rung_fits[int(nxt["rung"])], "rd")
        out.append(
            _rung_row(
                dom,
                f"rung of the next checkpoint (sweep {int(nxt['sweep'])})",
                float(nxt["beta"]),
                split(a_n["encoder"], a_n["decoder"], S, A),
            )
        )
    a_f = arts.rd(variant, dom, nf, "fixed")
    out.append(_rung_row(dom, f"nearest fixed row to {beta:g}", nf, split(a_f["encoder"], a_f["decoder"], S, A)))
    others = [(b, "fixed") for b in _neighbours(beta, fixed_ladder)]
    others += [
        (b, "adaptive")
        for b in _neighbours(beta, adaptive_ladder)
        if all(abs(b - o) > selection.BETA_ATOL for o, _ in others)
    ]
    for b, fam in sorted(others):
        a2 = arts.rd(variant, dom, b, fam)
        out.append(_rung_row(dom, f"neighbouring {fam} rung beta {b:g}", b, split(a2["encoder"], a2["decoder"], S, A)))
    a3 = arts.rd(variant, dom, fb, "fixed")
    out.append(
        _rung_row(
            dom,
            f"nearest-final-beta rule (fixed row nearest the final beta {float(last['beta']):g}; total from raw I)",
            fb,
            split(a3["encoder"], a3["decoder"], S, A),
            total=2 ** raw_rate_bits(a3["encoder"]) / (S * A),
        )
    )
    out.append(
        _rung_row(
            dom,
            "unpruned encoder of the selected fit (all codes)",
            beta,
            split(ours.encoder_full, ours.decoder_full, S, A),
        )
    )
    out.append(
        _rung_row(
            dom,
            "action-first chain rule I(X;Abar) + I(X;Sbar|Abar)",
            beta,
            action_first_split(ours.encoder, ours.decoder, S, A),
        )
    )
    return out


def run(inputs, outputs, params, *, variant, domain, log, results_root):
    """Snakemake entry (workflow/rules/investigations.smk): output ``md``; ``params`` as
    :func:`table1_split_ties` plus ``variant``."""
    table1_split_ties(RunArtifacts(results_root), params, variant=params.get("variant", "paper"), log=log).save(
        outputs["md"]
    )
