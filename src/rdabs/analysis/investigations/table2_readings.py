"""Table 2 (SysAdmin factor probes) under each reading of the factor-probe protocol (paper Sec. 6.2,
Table 2; App. G, "Factor probes"; docs/method.md#factor-probes).

The paper variant's state bits are ~5% and its action bits and relevances ~20-40% below the
published values, with the same ranking. This investigation recomputes Table 2 from the stored
artifacts under each reading, one dimension at a time (plus a source x denominator grid), and
reports how close each comes (nothing is tuned: each reading is a fixed rule, evaluated once):

* source abstraction per N: the adaptive rung in use at the near-optimal checkpoint (the pipeline's
  reading); the rung of the next checkpoint; the nearest fixed integer-beta row (the Figure 2
  star); the final adaptive rung; the fixed row nearest the final beta; a sequential warm fit of the
  rung in use; (context only) the `exact` variant's rung in use;
* action-relevance denominator: H(F) under uniform mu on pairs (ours); H(F | Sbar) under the
  projected joint; H(F | S) under uniform mu;
* action information: I(F; Abar | Sbar) (ours); I(F; (Sbar, Abar)) (the whole abstract pair);
* averaging: mean over all N of bits and of per-N relevance (ours); without the smallest or the
  largest N; relevance as a ratio of means;
* medoid tie rule: lowest index (ours); highest index; uniform random within the identical-column
  class per distinct representative / per code (mean of 5 seeds);
* a sensitivity scan: the dense rung k steps above / below the rung in use.

The factors, groups and ranking are those of :mod:`rdabs.analysis.factor_probes`.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import scipy.sparse as sp

from rdabs.analysis import factor_probes, selection
from rdabs.analysis.investigations.common import Report, RunArtifacts, identical_column_classes, relabel
from rdabs.analysis.paper_values import PAPER_TABLE2
from rdabs.conventions import full_layout
from rdabs.rd import (
    conditional_mutual_information_bits,
    entropy_bits,
    fit_flat,
    mutual_information_bits,
    projected_joint,
    warm_start_init,
)
from rdabs.store import read_artifact

__all__ = ["table2_readings", "run", "factor_quantities", "aggregate", "score"]

PAPER = {(side, name): (b, r) for side, name, _label, b, r in PAPER_TABLE2}
LABEL = {name: label for _side, name, label, _b, _r in PAPER_TABLE2}
PAPER_ORDER = [(s, n) for s, n, *_ in PAPER_TABLE2]
TIE_SEEDS = range(5)
OFFSETS = (-2, -1, 1, 2, 3)
_GROUP_OF = {spec[0]: spec[3] for spec in factor_probes.FACTOR_SPECS}
PAPER_GROUP = {k: _GROUP_OF[k[1]] for k in PAPER_ORDER}


# ------------------------------------------------------------------------------------------------
# information quantities (bits) for one projected joint p(x, ubar, abar), shape (n, S, A)


def _H(p):
    return entropy_bits(p)


def _group(codes, M):
    k = int(codes.max()) + 1
    G = sp.csr_matrix((np.ones(codes.size), (codes, np.arange(codes.size))), shape=(k, codes.size))
    return np.asarray(G @ M)


def factor_quantities(J, N, factors):
    """Per factor: bits (ours), alternative informations and entropies. J is (n, S, A)."""
    n, S, A = J.shape
    pxu = J.sum(axis=2)  # (n, S)
    H_u = _H(pxu.sum(axis=0))
    rows = []
    for f in factors:
        c = f.codes
        if f.side == "state":
            cx = np.repeat(c, A)
            p_fu = _group(cx, pxu)
            bits = mutual_information_bits(p_fu)
            H = _H(np.bincount(c) / S)
            rows.append(
                {
                    "N": N,
                    "side": "state",
                    "factor": f.name,
                    "group": f.group,
                    "label": f.label,
                    "bits": bits,
                    "bits_full": bits,
                    "H": H,
                    "H_given_Sbar": _H(p_fu) - H_u,
                    "H_given_S": 0.0,
                }
            )
        else:
            p_fua = _group(c, J.reshape(n, S * A)).reshape(-1, S, A)
            bits = conditional_mutual_information_bits(p_fua)
            full = mutual_information_bits(p_fua.reshape(p_fua.shape[0], S * A))
            H = _H(np.bincount(c) / n)
            H_fu = _H(p_fua.sum(axis=2))
            # H(F | S) under uniform mu: joint of (F, s) with p = 1/n per pair
            fs = np.zeros((int(c.max()) + 1, S))
            np.add.at(fs, (c, np.arange(n) // A), 1.0 / n)
            rows.append(
                {
                    "N": N,
                    "side": "action",
                    "factor": f.name,
                    "group": f.group,
                    "label": f.label,
                    "bits": bits,
                    "bits_full": full,
                    "H": H,
                    "H_given_Sbar": H_fu - H_u,
                    "H_given_S": _H(fs) - np.log2(S),
                }
            )
    return pd.DataFrame(rows)


# ------------------------------------------------------------------------------------------------
# sources


def source_fits(arts: RunArtifacts, variant: str, domains: dict, fixed_ladder, fraction: float):
    """N -> {source name: rd artifact} plus the selection facts (``domains``: N -> domain id)."""
    out, facts = {}, []
    for N, dom in domains.items():
        trace, plan = arts.trace(variant, dom)
        base, _ = arts.trace(variant, dom, "base")
        ref = selection.reference_return(base)
        pick = selection.near_optimal_checkpoint(trace, ref, fraction)
        if pick is None:
            raise ValueError(f"{variant} {dom}: no adaptive checkpoint reaches {fraction:g} x the reference return")
        last = selection.final_checkpoint(trace)
        fits = arts.rung_fit_paths(variant, dom)
        fixed = list(fixed_ladder)
        fb = selection.nearest_fixed_beta(float(pick["beta"]), fixed)
        ffb = selection.nearest_fixed_beta(float(last["beta"]), fixed)
        nxt = trace[
            (trace["cost"] > pick["cost"]) | ((trace["cost"] == pick["cost"]) & (trace["sweep"] > pick["sweep"]))
        ]
        nxt = selection.ordered_checkpoints(nxt).iloc[0]
        d = {
            "in_use": read_artifact(fits[int(pick["rung"])], "rd"),
            "next_row_rung": read_artifact(fits[int(nxt["rung"])], "rd"),
            "nearest_fixed": arts.rd(variant, dom, fb, "fixed"),
            "final_rung": read_artifact(fits[int(last["rung"])], "rd"),
            "fixed_nearest_final": arts.rd(variant, dom, ffb, "fixed"),
        }
        for k, a in d.items():
            facts.append(
                {
                    "variant": variant,
                    "N": N,
                    "source": k,
                    "beta": float(a.attrs["beta"]),
                    "rung": int(pick["rung"]) if k == "in_use" else -1,
                    "n_active": int(a.attrs["n_active"]),
                    "sweep": int(pick["sweep"])
                    if k == "in_use"
                    else (int(last["sweep"]) if k == "final_rung" else np.nan),
                }
            )
        out[N] = d
    return out, pd.DataFrame(facts)


# ------------------------------------------------------------------------------------------------
# aggregation


def aggregate(q: pd.DataFrame, *, denominator="H", information="bits", Ns=None, relevance="mean_of_ratios"):
    """Table-2 numbers of one reading from the per-N quantities ``q``.

    ``denominator`` and ``information`` apply to action factors only (state factors always use
    I(F;Sbar)/H(F) as in docs/method.md#factor-probes). Returns (summary of the 8 paper factors, top-4 ranking per side).
    """
    d = q[q["N"].isin(Ns)].copy() if Ns is not None else q.copy()
    act = d["side"] == "action"
    d["I"] = np.where(act, d[information], d["bits"])
    d["Hd"] = np.where(act, d[denominator], d["H"])
    with np.errstate(divide="ignore", invalid="ignore"):
        d["rel"] = np.where(d["Hd"] > 0, d["I"] / d["Hd"], np.nan)
    per = d.assign(bits=d["I"], relevance=d["rel"])[["N", "side", "factor", "group", "label", "bits", "relevance"]]
    ft = factor_probes.factor_table(per)
    if relevance == "ratio_of_means":
        g = d.groupby(["side", "factor"])[["I", "Hd"]].mean()
        ft["relevance"] = [g.loc[(s, f), "I"] / g.loc[(s, f), "Hd"] for s, f in zip(ft["side"], ft["factor"])]
    top = factor_probes.table2_summary(ft)
    vals = {(r.side, r.factor): (r.bits, r.relevance) for r in ft.itertuples()}
    # compare the ranked *groups* (failed and alive count carry identical information, so which of the
    # two represents 'global_load' is decided by rounding noise)
    ranking_ok = top["state_group"].tolist() == [PAPER_GROUP[k] for k in PAPER_ORDER if k[0] == "state"] and top[
        "action_group"
    ].tolist() == [PAPER_GROUP[k] for k in PAPER_ORDER if k[0] == "action"]
    return vals, ranking_ok, top


def score(vals):
    """Relative differences from the paper, by block."""
    out = {}
    for side in ("state", "action"):
        keys = [k for k in PAPER_ORDER if k[0] == side]
        rb = np.array([vals[k][0] / PAPER[k][0] - 1 for k in keys])
        rr = np.array([vals[k][1] / PAPER[k][1] - 1 for k in keys])
        out[f"{side}_bits_rel"] = rb.mean()
        out[f"{side}_rel_rel"] = rr.mean()
        out[f"{side}_max_abs_rel"] = max(np.abs(rb).max(), np.abs(rr).max())
    return out


def table2_readings(arts: RunArtifacts, params: dict, *, log=None) -> Report:
    """The report (module docstring). ``params``: ``domains`` (the SysAdmin rings: ``[N, domain id]``
    pairs), ``sysadmin_fraction``,
    ``rd`` (the paper variant's global rd block), ``ladders`` (the rd block of the rings' config entry
    with the ladders expanded to lists), ``variants`` (the variant read and the one shown for context)."""
    domains = {int(N): str(dom) for N, dom in params["domains"]}
    NS = sorted(domains)
    paper_v, context_v = params.get("variants", ("paper", "exact"))
    block, rd = params["ladders"], params["rd"]
    fit_kw = {k: rd[k] for k in ("tol", "outer_stop", "objective_eps", "prune_threshold", "q_floor", "tie_rtol")}
    rep = Report("Table 2 under the readings of the factor-probe protocol")
    fits, facts = source_fits(arts, paper_v, domains, block["fixed_betas"], params["sysadmin_fraction"])
    fits_exact, _ = source_fits(arts, context_v, domains, block["fixed_betas"], params["sysadmin_fraction"])
    rep.add(f"Source abstractions per N ({paper_v} variant; in_use = the rung in use at the selected checkpoint):")
    rep.add("")
    piv = facts.pivot_table(index="N", columns="source", values="beta")
    rep.table(piv.reset_index(), digits=1)

    # per-N quantities for every source and tie rule
    Q = {}
    for N in NS:
        _ring_quantities(Q, arts, paper_v, N, domains[N], fits[N], fits_exact[N], facts, block, fit_kw, log)
    Q = {k: pd.concat(v, ignore_index=True) for k, v in Q.items()}

    # sanity: ours equals the pipeline's table2_factor_probes.csv
    ours_vals, _, _ = aggregate(Q[("in_use", "stored")])
    csv = arts.table(paper_v, "table2_factor_probes.csv")
    dev = max(
        abs(ours_vals[(r.side, r.factor)][0] - r.bits) + abs(ours_vals[(r.side, r.factor)][1] - r.relevance)
        for r in csv.itertuples()
    )
    rep.add(f"Check: the 'ours' reading reproduces {paper_v}/tables/table2_factor_probes.csv (max |diff| = {dev:.2e}).")
    rep.add("")

    rows, tops = _reading_rows(Q, _readings(NS, context_v))
    _add_reading_tables(rep, rows, tops)
    rep.section(
        "Per N: Target 5-bit information by source, its entropies, and the triplet histogram",
        _per_n_rows(Q, NS),
        digits=3,
    )
    return rep


def _ring_quantities(Q: dict, arts, paper_v, N: int, dom: str, fits_N, fits_exact_N, facts, block, fit_kw, log):
    """Append to ``Q`` the per-factor quantities of ring N under every source, tie rule, rung offset
    and the warm fit (:func:`factor_quantities` of each projected joint)."""
    mdp = arts.mdp(paper_v, dom).attrs
    S, A = int(mdp["n_states"]), int(mdp["n_actions"])
    factors = factor_probes.sysadmin_factors(N)
    D = arts.metric(paper_v, dom)["d"][()]
    cls = identical_column_classes(D)
    members = [np.flatnonzero(cls == c) for c in range(cls.max() + 1)]

    def add(key, nu, g):
        Q.setdefault(key, []).append(factor_quantities(projected_joint(nu, g, *full_layout(S, A), A), N, factors))

    for src, art in fits_N.items():
        nu, g = art["encoder"], art["decoder"]
        add((src, "stored"), nu, g)
        if src != "in_use":
            continue
        for how in ("lowest", "highest", "random_rep", "random_code"):
            seeds = [0] if how in ("lowest", "highest") else TIE_SEEDS
            for s in seeds:
                g2 = relabel(g, cls, members, how, np.random.default_rng(s))
                add((src, how if how in ("lowest", "highest") else f"{how}:{s}"), nu, g2)
    art = fits_exact_N["in_use"]
    add(("exact_in_use", "stored"), art["encoder"], art["decoder"])
    # sensitivity: the dense rung k steps (0.1 in beta) above/below the rung in use
    paths = arts.rung_fit_paths(paper_v, dom)
    st = int(facts[(facts["N"] == N) & (facts["source"] == "in_use")]["rung"].iloc[0])
    for k in OFFSETS:
        a = read_artifact(paths[min(max(st + k, 0), len(paths) - 1)], "rd")
        add((f"offset{k:+d}", "stored"), a["encoder"], a["decoder"])
    b_use = float(fits_N["in_use"].attrs["beta"])
    prev = _warm_fit(D, b_use, block, fit_kw)
    if log is not None:
        log(f"N={N}: quantities of every source computed (warm chain to beta {b_use:g})")
    add(("warm_in_use", "stored"), prev.encoder, prev.decoder)


def _warm_fit(D, b_use: float, block, fit_kw):
    """Sequential warm fits up the adaptive ladder to the rung in use ``b_use`` (docs/method.md#warm-vs-cold,
    docs/method.md#choice-fitting-mode); returns the fit of that rung."""
    prev = None
    for b in block["adaptive_betas"]:
        init = None if prev is None else warm_start_init(prev.encoder_full, prev.decoder_full, D)
        prev = fit_flat(D, float(b), max_outer=block["max_outer"], max_inner=block["max_inner"], init=init, **fit_kw)
        if abs(b - b_use) <= selection.BETA_ATOL:
            break
    return prev


def _readings(NS, context_v) -> list:
    """Every reading: (label, dimension, quantities key(s), :func:`aggregate` kwargs)."""
    readings = []
    readings.append(
        (
            f"ours: in_use, H(F), I(F;Abar|Sbar), N={NS[0]}..{NS[-1]} mean, lowest tie",
            "baseline",
            [("in_use", "stored")],
            {},
        )
    )
    for src, lab in (
        ("nearest_fixed", "nearest fixed integer-beta row (Fig. 2 star)"),
        ("next_row_rung", "rung of the checkpoint after the selected one"),
        ("final_rung", "final adaptive rung"),
        ("fixed_nearest_final", "fixed row nearest the final beta"),
        ("warm_in_use", "sequential warm fit of the rung in use (fit mode option 1)"),
        ("exact_in_use", f"{context_v} variant, rung in use (context)"),
    ):
        readings.append((f"source = {lab}", "source", [(src, "stored")], {}))
    readings.append(
        ("denominator = H(F | Sbar)", "denominator", [("in_use", "stored")], {"denominator": "H_given_Sbar"})
    )
    readings.append(("denominator = H(F | S)", "denominator", [("in_use", "stored")], {"denominator": "H_given_S"}))
    readings.append(
        ("information = I(F; Sbar, Abar)", "information", [("in_use", "stored")], {"information": "bits_full"})
    )
    if len(NS) > 2:
        readings.append((f"average over N = {NS[1]}..{NS[-1]}", "averaging", [("in_use", "stored")], {"Ns": NS[1:]}))
        readings.append((f"average over N = {NS[0]}..{NS[-2]}", "averaging", [("in_use", "stored")], {"Ns": NS[:-1]}))
    readings.append(
        ("relevance = mean bits / mean H", "averaging", [("in_use", "stored")], {"relevance": "ratio_of_means"})
    )
    readings.append(("tie = highest index", "tie rule", [("in_use", "highest")], {}))
    readings.append(
        ("tie = random per rep (5 seeds, mean)", "tie rule", [("in_use", f"random_rep:{s}") for s in TIE_SEEDS], {})
    )
    readings.append(
        ("tie = random per code (5 seeds, mean)", "tie rule", [("in_use", f"random_code:{s}") for s in TIE_SEEDS], {})
    )
    return readings + _combination_readings()


def _combination_readings() -> list:
    """The source x denominator grid and the rung-offset sensitivity readings."""
    readings = []
    for src in ("next_row_rung", "nearest_fixed", "final_rung"):
        for den, dl in (("H_given_Sbar", "H(F|Sbar)"), ("H_given_S", "H(F|S)")):
            readings.append(
                (f"source = {src} + denominator = {dl}", "combination", [(src, "stored")], {"denominator": den})
            )

    for k in OFFSETS:
        for den, dl in (("H", "H(F)"), ("H_given_Sbar", "H(F|Sbar)"), ("H_given_S", "H(F|S)")):
            readings.append(
                (
                    f"sensitivity: rung in use {k:+d} (beta {k * 0.1:+.1f}), denominator {dl}",
                    "sensitivity",
                    [(f"offset{k:+d}", "stored")],
                    {"denominator": den},
                )
            )
    return readings


def _reading_rows(Q: dict, readings: list):
    """Per reading: the eight entries (mean over its keys), the ranking check and :func:`score`;
    plus the top-4 of each reading whose groups are not ranked as the paper's."""
    rows, tops = [], []
    for label, dim, keys, kw in readings:
        vs = [aggregate(Q[k], **kw) for k in keys]
        vals = {k: tuple(np.mean([v[0][k][i] for v in vs]) for i in (0, 1)) for k in vs[0][0]}
        rank_ok = all(v[1] for v in vs)
        row = {"reading": label, "dimension": dim, "groups ranked as paper": rank_ok}
        for k in PAPER_ORDER:
            row[f"{LABEL[k[1]]}"] = f"{vals[k][0]:.3f}/{vals[k][1]:.3f}"
        row.update(score(vals))
        rows.append(row)
        if not rank_ok:
            t = vs[0][2]
            tops.append(
                {
                    "reading": label,
                    "state top-4": ", ".join(t["state_factor"]),
                    "action top-4": ", ".join(t["action_factor"]),
                }
            )
    return rows, tops


def _add_reading_tables(rep: Report, rows: list, tops: list) -> None:
    """The eight published entries under each reading (after the paper's row), their scores and the
    readings whose top-4 differs."""
    paper_row = {"reading": "PAPER", "dimension": "", "groups ranked as paper": True}
    for k in PAPER_ORDER:
        paper_row[LABEL[k[1]]] = f"{PAPER[k][0]:.3f}/{PAPER[k][1]:.3f}"
    df = pd.DataFrame([paper_row] + rows)
    rep.add("## The eight published entries (bits/relevance) under each reading")
    rep.add("")
    rep.add(
        "`*_bits_rel` / `*_rel_rel`: mean relative difference from the paper over the four factors of that side "
        "(0 = match); `*_max_abs_rel`: the largest |relative difference| of that side."
    )
    rep.add("")
    show = ["reading", "groups ranked as paper"] + [LABEL[k[1]] for k in PAPER_ORDER]
    rep.table(df[show], digits=3)
    sc = [
        "reading",
        "state_bits_rel",
        "state_rel_rel",
        "state_max_abs_rel",
        "action_bits_rel",
        "action_rel_rel",
        "action_max_abs_rel",
    ]
    rep.table(df[sc].iloc[1:], digits=3)
    if tops:
        rep.add("Readings whose top-4 differs from the paper's:")
        rep.add("")
        rep.table(pd.DataFrame(tops))


def _per_n_rows(Q: dict, NS) -> list[dict]:
    """Per N, the action entries' sources: Target 5-bit bits by source and its entropies H(F),
    H(F|Sbar), H(F|S); the triplet histogram's bits and H(F)."""
    per = Q[("in_use", "stored")]
    pivot_rows = []
    for N in NS:
        r = {"N": N}
        for src in ("in_use", "next_row_rung", "nearest_fixed"):
            qq = Q[(src, "stored")]
            sel = qq[(qq["N"] == N) & (qq["factor"] == "target_5bit")]
            r[f"T5 bits {src}"] = float(sel["bits"].iloc[0])
        sel = per[(per["N"] == N) & (per["factor"] == "target_5bit")].iloc[0]
        r["T5 H(F)"] = sel["H"]
        r["T5 H(F|Sbar)"] = sel["H_given_Sbar"]
        r["T5 H(F|S)"] = sel["H_given_S"]
        sel = per[(per["N"] == N) & (per["factor"] == "triplet_hist")].iloc[0]
        r["Trip bits in_use"] = sel["bits"]
        qn = Q[("next_row_rung", "stored")]
        r["Trip bits next_row_rung"] = float(qn[(qn["N"] == N) & (qn["factor"] == "triplet_hist")]["bits"].iloc[0])
        r["Trip H(F)"] = sel["H"]
        pivot_rows.append(r)
    return pivot_rows


def run(inputs, outputs, params, *, variant, domain, log, results_root):
    """Snakemake entry (workflow/rules/investigations.smk): output ``md``."""
    table2_readings(RunArtifacts(results_root, tables=params.get("tables")), params, log=log).save(outputs["md"])
