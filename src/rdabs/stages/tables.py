"""Table runners: Table 1, the SysAdmin scaling table and RD frontier, Table 2 (factor probes) and
the Theorem 1 certificate summary. Each reads artifacts (grouped by their recorded domain and
kind), calls the pure builders of :mod:`rdabs.analysis` (``table1``, ``scaling``,
``factor_probes``, ``selection``), and writes CSV + Markdown atomically (:mod:`rdabs.outputs`).
Config values (``params``) are passed to the builders unchanged."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from rdabs.analysis import factor_probes, scaling, selection
from rdabs.analysis.ranking import below
from rdabs.analysis.table1 import (
    TABLE1_COLUMNS,
    compare_table1_with_paper,
    table1_frame,
    table1_paper_layout,
    table1_row,
)
from rdabs.domains.registry import order_domains, size_of
from rdabs.outputs import to_markdown, write_csv, write_text
from rdabs.plan import trace_to_dataframe
from rdabs.rd import projected_joint
from rdabs.stages.common import as_path_list
from rdabs.store import read_artifact

RD_COLUMNS = (
    "beta",
    "distortion",
    "rate_bits",
    "state_bits_projected",
    "action_bits_projected",
    "n_active",
    "state_bits_joint",
    "action_bits_joint",
    "n_distinct_representatives",
)


def rd_rows(paths) -> pd.DataFrame:
    """One row per ``rd`` artifact: domain, family, path and the diagnostics of :data:`RD_COLUMNS`."""
    rows = []
    for p in as_path_list(paths):
        a = read_artifact(p, "rd").attrs
        rows.append({"domain": a["domain"], "family": a["family"], "path": str(p), **{c: a[c] for c in RD_COLUMNS}})
    return pd.DataFrame(rows)


def by_domain(paths, stage):
    """Artifacts of ``stage`` read from ``paths``, grouped by their recorded domain (input order kept)."""
    out = {}
    for p in as_path_list(paths):
        art = read_artifact(p, stage)
        out.setdefault(art.attrs["domain"], []).append(art)
    return out


def rung_fit_paths(plan_art, root) -> list[str]:
    """The rd artifacts of the rungs of an adaptive plan, in ladder order (from its recorded provenance)."""
    return [str(Path(root) / r["artifact"]) for r in plan_art.inputs["fits"]]


def family_frame(rd_df, paths):
    """The rows of :func:`rd_rows` ``rd_df`` of the fits at ``paths``, in that order (a ladder)."""
    want = [str(p) for p in paths]
    idx = {p: i for i, p in enumerate(rd_df["path"])}
    return rd_df.iloc[[idx[p] for p in want]].reset_index(drop=True)


def fixed_frame(rd_df, domain):
    """The fixed-ladder rows of ``domain`` in :func:`rd_rows` ``rd_df``, by beta."""
    f = rd_df[(rd_df["domain"] == domain) & (rd_df["family"] == "fixed")]
    return f.sort_values("beta").reset_index(drop=True)


def table1(inputs, outputs, params, *, variant, domain, log, results_root):
    """Table 1 (docs/method.md#table1-selection): baselines and the first adaptive checkpoint reaching the optimum."""
    rd_df = rd_rows(inputs["fits"])
    mdps = by_domain(inputs["mdp"], "mdp")
    base = by_domain(inputs["baselines"], "baselines")
    adapt = by_domain(inputs["adaptive"], "plan")
    rows = []
    for dom in order_domains({d: arts[0].params for d, arts in mdps.items()}):
        m, b, a = mdps[dom][0], base[dom][0], adapt[dom][0]
        trace = trace_to_dataframe(a.group("trace"))
        adaptive_rd = family_frame(rd_df, rung_fit_paths(a, results_root))
        rows.append(
            table1_row(
                dom,
                n_states=int(m.attrs["n_states"]),
                n_actions=int(m.attrs["n_actions"]),
                n_choices=int(m.attrs["n_choices"]),
                bisimulation=int(b.attrs["state_blocks"]),
                homomorphism=int(b.attrs["homomorphism_components"]),
                adaptive_trace=trace,
                optimal_return=float(a.attrs["optimal_return"]),
                adaptive_rd=adaptive_rd,
                fixed_rd=fixed_frame(rd_df, dom),
                rule=params["table1_rule"],
                nearest_fixed=params["table1_nearest_fixed"],
                tol=params["table1_tol"],
                log=log,
            )
        )
    df = table1_frame(rows)
    write_csv(df, outputs["csv"])
    md = [
        f"# Table 1 ({variant} variant)",
        "",
        to_markdown(df[list(TABLE1_COLUMNS)]),
        "",
        "Paper layout:",
        "",
        to_markdown(table1_paper_layout(df)),
        "",
        "Against the published Table 1:",
        "",
        to_markdown(compare_table1_with_paper(df)),
        "",
    ]
    write_text(outputs["md"], "\n".join(md))


def _sysadmin_inputs(inputs):
    mdps = by_domain(inputs["mdp"], "mdp")
    metric = {d: arts[0].attrs for d, arts in by_domain(inputs["metric"], "metric").items()}
    base = by_domain(inputs["base"], "plan")
    adapt = by_domain(inputs["adaptive"], "plan")
    doms = sorted(mdps, key=lambda d: size_of(mdps[d][0].params))
    return doms, mdps, metric, base, adapt


def sysadmin_scaling(inputs, outputs, params, *, variant, domain, log, results_root):
    """SysAdmin scaling table (docs/method.md#sysadmin-selection, docs/method.md#sysadmin-quantities) and the full fixed-family RD frontier of every N."""
    rd_df = rd_rows(inputs["fits"])
    doms, mdps, metric, base, adapt = _sysadmin_inputs(inputs)
    rows, frontier = [], []
    for dom in doms:
        N = size_of(mdps[dom][0].params)
        a = adapt[dom][0]
        fixed_rd = fixed_frame(rd_df, dom)
        S, A = int(mdps[dom][0].attrs["n_states"]), int(mdps[dom][0].attrs["n_actions"])
        n = int(mdps[dom][0].attrs["n_choices"])
        row = scaling.sysadmin_scaling_row(
            N,
            n_states=S,
            n_actions=A,
            n_choices=n,
            adaptive_trace=trace_to_dataframe(a.group("trace")),
            fixed_rd=fixed_rd,
            adaptive_rd=family_frame(rd_df, rung_fit_paths(a, results_root)),
            max_d=float(metric[dom]["max_d"]),
            base_trace=trace_to_dataframe(base[dom][0].group("trace")),
            fraction=params["sysadmin_fraction"],
            star=params["sysadmin_star"],
            log=log,
        )
        rows.append(row)
        frontier.append(
            scaling.rd_frontier_rows(
                N,
                fixed_rd,
                float(metric[dom]["max_d"]),
                n_states=S,
                n_actions=A,
                n_choices=n,
                selected_fixed_beta=row["fixed_beta"],
            )
        )
    df = scaling.sysadmin_scaling_table(rows)
    write_csv(df, outputs["csv"])
    write_csv(pd.concat(frontier, ignore_index=True), outputs["frontier"])
    show = list(scaling.SCALING_COLUMNS) + list(scaling.IN_USE_COLUMNS) + list(scaling.STAR_COLUMNS[1:])
    md = [
        f"# SysAdmin scaling ({variant} variant)",
        "",
        f"Star / selected numbers (`star_*`): `{params['sysadmin_star']}` (nearest_fixed = the nearest fixed "
        f"integer-beta row, the published choice; in_use = the adaptive rung in use). Both are listed; "
        f"`in_use_*` columns are the rung in use. `projected_bits` = state_bits + action_bits (the projected "
        f"split); `total_rate` = 2^projected_bits / n.",
        "",
        to_markdown(df[show]),
        "",
    ]
    write_text(outputs["md"], "\n".join(md))


def table2(inputs, outputs, params, *, variant, domain, log, results_root):
    """Table 2 (docs/method.md#factor-probes): factor probes of the adaptive abstraction in use at the near-optimal
    checkpoint, averaged over N."""
    doms, mdps, metric, base, adapt = _sysadmin_inputs(inputs)
    per_N = []
    for dom in doms:
        N = size_of(mdps[dom][0].params)
        a = adapt[dom][0]
        trace = trace_to_dataframe(a.group("trace"))
        ref = selection.reference_return(trace_to_dataframe(base[dom][0].group("trace")))
        pick = selection.near_optimal_checkpoint(trace, ref, params["sysadmin_fraction"])
        if pick is None:
            log(f"N={N}: no adaptive checkpoint reaches {params['sysadmin_fraction']} x reference; skipped")
            continue
        fits = rung_fit_paths(a, results_root)
        fit = read_artifact(fits[int(pick["rung"])], "rd")
        if abs(float(fit.attrs["beta"]) - float(pick["beta"])) > selection.BETA_ATOL:
            raise ValueError(
                f"{dom}: rung {int(pick['rung'])} fit has beta {fit.attrs['beta']}, trace says {pick['beta']}"
            )
        m = mdps[dom][0]
        joint = projected_joint(
            fit["encoder"], fit["decoder"], m["row_groups"], m["choice_action"], m.attrs["n_actions"]
        )
        res = factor_probes.probe_abstraction(joint, N)
        res["beta"] = float(pick["beta"])
        per_N.append(res)
        log(f"N={N}: probes at sweep {int(pick['sweep'])}, beta {float(pick['beta']):g}")
    allN = pd.concat(per_N, ignore_index=True)
    ft = factor_probes.factor_table(allN)
    summary = factor_probes.table2_summary(ft)
    write_csv(ft, outputs["csv"])
    write_csv(summary, outputs["summary"])
    md = [
        f"# Table 2: SysAdmin factor probes ({variant} variant)",
        "",
        factor_probes.table2_markdown(summary),
        "",
        "Against the published Table 2:",
        "",
        to_markdown(factor_probes.compare_table2_with_paper(summary)),
        "",
        "All probes (mean over N of raw MI in bits and of per-N relevance):",
        "",
        to_markdown(ft),
        "",
        "Per N:",
        "",
        to_markdown(allN),
        "",
    ]
    write_text(outputs["md"], "\n".join(md))


#: flag columns of a trace counted by the certificate summary: (trace column, summary prefix)
CERTIFICATE_FLAGS = (
    ("hypothesis_holds", "hypothesis"),
    ("lipschitz_holds", "lipschitz"),
    ("bound_informative", "informative"),
    ("pair_hypothesis_holds", "pair_hypothesis"),
    ("pair_bound_informative", "pair_informative"),
)


INFORMATIVE = {
    "bound_informative": ("bound", "trivial_cap"),
    "pair_bound_informative": ("pair_bound", "pair_trivial_cap"),
}
"""Informative checkpoints are counted from these columns: the bound below the trivial cap by more
than a tie (:func:`rdabs.analysis.ranking.below`; docs/method.md#table-ties)."""


def _ratio_and_violations(err, bound):
    ratio = np.where(bound > 0, err / np.where(bound > 0, bound, 1), np.where(err > 0, np.inf, 0))
    return (float(ratio.max()) if ratio.size else np.nan), int(np.sum(err > bound * (1 + 1e-9) + 1e-12))


def certificate_rows(plan_arts) -> pd.DataFrame:
    """Per trace and per domain (``kind = all_abstract``: the fixed and adaptive traces together):
    checkpoints, largest true-error / bound ratio and bound violations of Theorem 1 and of the
    pair-level certificate (docs/method.md#certificate, docs/method.md#pair-certificate), and for
    each flag of :data:`CERTIFICATE_FLAGS` the count and share of checkpoints where it is 1:
    ``hypothesis`` (Bellman compatibility of d for Gamma Vbar on all pairs), ``lipschitz`` (the
    Lipschitz proxy), ``informative`` (bound below the trivial cap ||Gamma Vbar|| + ||V*||) and the
    pair-level ``pair_hypothesis`` and ``pair_informative``. ``plan_arts`` is any iterable of plan
    artifacts, gone through once (a generator reading one file at a time keeps one in memory)."""
    rows = []
    for a in plan_arts:
        t = a.group("trace")
        kind = a.attrs["kind"]
        bound, err = np.asarray(t["bound"], float), np.asarray(t["true_error"], float)
        ok = np.isfinite(bound) & np.isfinite(err)
        max_ratio, violations = _ratio_and_violations(err[ok], bound[ok])
        row = {
            "domain": a.attrs["domain"],
            "kind": kind,
            "beta": float(a.params.get("beta", np.nan)),
            "checkpoints": int(ok.sum()),
            "max_ratio": max_ratio,
            "violations": violations,
        }
        for col, name in CERTIFICATE_FLAGS:
            flag = np.asarray(t[col], float)[ok] if col in t else np.full(int(ok.sum()), np.nan)
            if col in INFORMATIVE and all(c in t for c in INFORMATIVE[col]):  # the tie rule of the table
                b, cap = (np.asarray(t[c], float)[ok] for c in INFORMATIVE[col])
                flag = np.array([1.0 if below(x, y) else 0.0 for x, y in zip(b, cap)])
            row[f"{name}_share"] = float(np.mean(flag)) if flag.size and np.isfinite(flag).all() else np.nan
            row[f"{name}_count"] = int(np.nansum(flag))
        pair_bound = np.asarray(t["pair_bound"], float)[ok] if "pair_bound" in t else np.full(int(ok.sum()), np.nan)
        q_err = np.asarray(t["q_error"], float)[ok]
        row["pair_max_ratio"], row["pair_violations"] = _ratio_and_violations(q_err, pair_bound)
        row["max_learning_term"] = float(np.nanmax(t["learning_term"])) if ok.any() else np.nan
        row["max_abstraction_term"] = float(np.nanmax(t["abstraction_term"])) if ok.any() else np.nan
        pa = t.get("pair_abstraction_term")
        row["max_pair_abstraction_term"] = float(np.nanmax(pa)) if ok.any() and pa is not None else np.nan
        rows.append(row)
    df = pd.DataFrame(rows)
    agg = []
    for dom, g in df[df["kind"] != "base"].groupby("domain", sort=False):
        n = g["checkpoints"].sum()
        row = {
            "domain": dom,
            "kind": "all_abstract",
            "beta": np.nan,
            "checkpoints": int(n),
            "max_ratio": float(g["max_ratio"].max()),
            "violations": int(g["violations"].sum()),
        }
        for _, name in CERTIFICATE_FLAGS:
            row[f"{name}_share"] = float(g[f"{name}_count"].sum() / n) if n else np.nan
            row[f"{name}_count"] = int(g[f"{name}_count"].sum())
        row["pair_max_ratio"] = float(g["pair_max_ratio"].max())
        row["pair_violations"] = int(g["pair_violations"].sum())
        for c in ("max_learning_term", "max_abstraction_term", "max_pair_abstraction_term"):
            row[c] = float(g[c].max())
        agg.append(row)
    return pd.concat([pd.DataFrame(agg), df], ignore_index=True)


def certificate_summary(inputs, outputs, params, *, variant, domain, log, results_root):
    paths = as_path_list(inputs.get("plans", []))
    if not paths:
        raise ValueError(f"certificate summary of {variant}: no plan artifacts given (an empty domain selection?)")
    df = certificate_rows(read_artifact(p, "plan") for p in paths)  # one plan artifact in memory at a time
    for _, r in df[df["kind"] == "all_abstract"].iterrows():
        log(
            f"{r['domain']}: {r['checkpoints']} checkpoints, max true/bound {r['max_ratio']:.4g}, "
            f"violations {r['violations']}, hypothesis share {r['hypothesis_share']:.3f} "
            f"(Lipschitz proxy {r['lipschitz_share']:.3f}), informative {r['informative_share']:.3f}; pair "
            f"certificate: violations {r['pair_violations']}, hypothesis {r['pair_hypothesis_share']:.3f}, "
            f"informative {r['pair_informative_share']:.3f}"
        )
    write_csv(df, outputs["csv"])
