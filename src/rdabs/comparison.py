"""What the published-numbers choices change: every published number under two variants.

Pure functions on the per-variant tables (Table 1, SysAdmin scaling, Table 2 summary, certificate
summary) and the two variants' resolved configurations. The "choices" column of each row lists the
method options (reproduction spec, section 9) that differ between the variants *and* can affect that
number, so a reader sees which choice is responsible for a difference.
"""

from __future__ import annotations

import math

import pandas as pd

from rdabs.tables import PAPER_TABLE1, PAPER_TABLE2

CHOICE_TEXT = {
    "metric.ground_cost": "metric ground cost",
    "metric.wasserstein": "Four Rooms W formula",
    "metric.iteration": "metric iteration scheme",
    "metric.tol": "metric tolerance",
    "metric.max_iter": "metric iteration cap (SysAdmin: the 40-iterate truncation)",
    "rd.warm_start": "warm vs cold fits",
    "rd.outer_stop": "BA outer stop rule",
    "rd.merge_duplicates": "duplicate representatives merged",
    "plan.residual": "residual definition",
    "plan.switch_error": "switching error",
    "selection.table1_rule": "Table 1 selection rule",
    "selection.table1_nearest_fixed": "Table 1 nearest-fixed lookup",
    "selection.sysadmin_star": "SysAdmin selection rule (nearest fixed row vs rung in use)",
    "selection.sysadmin_fraction": "SysAdmin near-optimal threshold",
}


def _get(d, dotted):
    for k in dotted.split("."):
        d = d[k]
    return d


def differing_choices(a: dict, b: dict, kind: str, *, table: str) -> list[str]:
    """Spec-9 options that differ between resolved variants ``a`` and ``b`` for domain ``kind``
    and can affect a number of ``table`` ('table1', 'scaling', 'table2', 'certificate')."""
    out = []
    for key, text in CHOICE_TEXT.items():
        head = key.split(".")[0]
        if head == "metric":
            va, vb = _get(a["domains"][kind], key), _get(b["domains"][kind], key)
        else:
            va, vb = _get(a, key), _get(b, key)
        if head == "selection":
            relevant = {"table1": key.startswith("selection.table1"), "scaling": key.startswith("selection.sysadmin"),
                        "table2": key == "selection.sysadmin_fraction", "certificate": False}[table]
            if not relevant:
                continue
        if va != vb:
            out.append(f"{text} ({va} -> {vb})")
    return out


def _row(section, item, quantity, published, va, vb, choices):
    def num(x):
        try:
            x = float(x)
        except (TypeError, ValueError):
            return float("nan")
        return x

    pa, pb = num(va), num(vb)
    return {"section": section, "item": item, "quantity": quantity, "published": published,
            "paper_variant": va, "exact_variant": vb,
            "difference": pb - pa if math.isfinite(pa) and math.isfinite(pb) else float("nan"),
            "choices": "; ".join(choices) if choices else "none (the variants agree on every choice that enters)"}


def compare(tables: dict, resolved: dict, variants=("paper", "exact")) -> pd.DataFrame:
    """Long table of every published number: ``tables[v]`` holds DataFrames ``table1``, ``scaling``,
    ``table2`` (the summary) and ``certificates`` for variant ``v``."""
    va, vb = variants
    ra, rb = resolved[va], resolved[vb]
    rows = []
    t1a, t1b = tables[va].get("table1"), tables[vb].get("table1")
    if t1a is not None and t1b is not None:
        for dom in t1a["domain"]:
            pub = PAPER_TABLE1.get(dom, {})
            a = t1a[t1a["domain"] == dom].iloc[0]
            b = t1b[t1b["domain"] == dom].iloc[0]
            ch = differing_choices(ra, rb, dom, table="table1")
            for q in ("state_bisimulation_rate", "homomorphism_rate", "adaptive_rate", "adaptive_state_rate",
                      "adaptive_action_rate", "adaptive_beta", "adaptive_sweep"):
                rows.append(_row("Table 1", dom, q, pub.get(q, float("nan")), a[q], b[q],
                                 [] if q == "state_bisimulation_rate" else ch))
    sa, sb = tables[va].get("scaling"), tables[vb].get("scaling")
    if sa is not None and sb is not None:
        for N in sa["N"]:
            a = sa[sa["N"] == N].iloc[0]
            b = sb[sb["N"] == N].iloc[0]
            ch = differing_choices(ra, rb, "sysadmin", table="scaling")
            for q in ("max_d", "reference_return", "selected_beta", "selected_sweep", "fixed_beta", "total_rate",
                      "state_rate", "action_rate", "normalised_distortion", "in_use_total_rate", "in_use_state_rate",
                      "in_use_action_rate", "in_use_normalised_distortion"):
                pub = {2: 6.885, 3: 7.988, 4: 8.203}.get(int(N), float("nan")) if q == "max_d" else float("nan")
                rows.append(_row("SysAdmin scaling", f"N={int(N)}", q, pub, a[q], b[q],
                                 [c for c in ch if not (q.startswith("in_use") and c.startswith("SysAdmin selection"))]))
    ta, tb2 = tables[va].get("table2"), tables[vb].get("table2")
    if ta is not None and tb2 is not None:
        ch = differing_choices(ra, rb, "sysadmin", table="table2")
        pub = {(p[0], i): p for i, p in enumerate([p for p in PAPER_TABLE2 if p[0] == "state"], 1)}
        pub.update({(p[0], i): p for i, p in enumerate([p for p in PAPER_TABLE2 if p[0] == "action"], 1)})
        for side in ("state", "action"):
            for rank in sorted(set(ta["rank"]) | set(tb2["rank"])):
                a = ta[ta["rank"] == rank].iloc[0] if (ta["rank"] == rank).any() else None
                b = tb2[tb2["rank"] == rank].iloc[0] if (tb2["rank"] == rank).any() else None
                p = pub.get((side, rank))
                label = f"{side} #{rank}"
                rows.append(_row("Table 2", label, "factor", p[2] if p else "",
                                 a[f"{side}_factor"] if a is not None else "", b[f"{side}_factor"] if b is not None else "", ch))
                for q, pi in (("bits", 3), ("relevance", 4)):
                    rows.append(_row("Table 2", label, q, p[pi] if p else float("nan"),
                                     a[f"{side}_{q}"] if a is not None else float("nan"),
                                     b[f"{side}_{q}"] if b is not None else float("nan"), ch))
    ca, cb = tables[va].get("certificates"), tables[vb].get("certificates")
    if ca is not None and cb is not None:
        for dom in ca[ca["kind"] == "all_abstract"]["domain"]:
            a = ca[(ca["domain"] == dom) & (ca["kind"] == "all_abstract")].iloc[0]
            m = cb[(cb["domain"] == dom) & (cb["kind"] == "all_abstract")]
            if m.empty:
                continue
            b = m.iloc[0]
            kind = "sysadmin" if dom.startswith("sysadmin") else dom
            ch = differing_choices(ra, rb, kind, table="certificate")
            for q in ("max_ratio", "violations", "hypothesis_share"):
                rows.append(_row("Theorem 1 certificate", dom, q, float("nan"), a[q], b[q], ch))
    return pd.DataFrame(rows)


def comparison_markdown(df: pd.DataFrame, variants=("paper", "exact")) -> str:
    from rdabs.tables import to_markdown

    lines = ["# Published numbers under the `paper` and the `exact` variant", "",
             f"`{variants[0]}`: the choices that produced the published numbers; `{variants[1]}`: the principled "
             "choices (reproduction spec, section 9). `difference` = exact - paper. `choices` lists the options "
             "that differ between the two variants and enter that number.", ""]
    for section, g in df.groupby("section", sort=False):
        lines += [f"## {section}", "", to_markdown(g.drop(columns=["section"]).reset_index(drop=True)), ""]
    return "\n".join(lines)
