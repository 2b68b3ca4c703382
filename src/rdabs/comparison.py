"""What the published-numbers choices change: every published number under the `paper` and the
`exact` variant, and - measured - which single choice causes each difference.

Pure functions on the per-variant tables (Table 1, SysAdmin scaling, Table 2 summary, certificate
summary) and the variants' resolved configurations (docs/method.md#choices).

Attribution. Besides ``paper`` and ``exact`` the run may hold *ablation* variants: ``paper`` with
one group of choices switched (config.yaml ``variant_overrides.ablate_*``). What each one switches
is derived from the resolved configurations, never from its name:

* a **candidate** switches only options where ``paper`` and ``exact`` differ, each to its ``exact``
  value - it can explain a paper-vs-exact difference;
* a **sensitivity** ablation switches an option to a value ``exact`` does not use (e.g. warm fits,
  when ``exact`` is cold) - shown, never named as a cause;
* an **inactive** one switches nothing that enters the compared numbers of this run.

For a number with paper value p, exact value e and candidate value a_k (only candidates that switch
something in that number's domain), :func:`attribute` names the candidate that moves the number
most toward e (largest |p - e| - |a_k - e|). It *accounts* for the difference when
|a_k - e| <= max(atol, rel * |e - p|) (defaults: atol 5e-4 = half a unit in the third decimal the
tables show, rel 0.25, i.e. it alone reproduces 75-125% of it). Otherwise the cause is an
*interaction* (no single switch accounts for it). When |e - p| <= atol the cause is *none*.
Categorical numbers (Table 2 factor names) compare by equality.
"""

from __future__ import annotations

import math

import pandas as pd

from rdabs.tables import PAPER_TABLE1, PAPER_TABLE2

PRIMARY = ("paper", "exact")
ABLATION_PREFIX = "ablate_"
ATOL = 5e-4
REL = 0.25

CHOICE_TEXT = {
    "metric.ground_cost": "metric ground cost",
    "metric.wasserstein": "Four Rooms W formula",
    "metric.iteration": "metric iteration scheme",
    "metric.tol": "metric tolerance",
    "metric.max_iter": "metric iteration cap (SysAdmin: the 40-iterate truncation)",
    "metric.certify": "exact fixed point solved and checked (certify)",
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

#: short name of the choice group an option belongs to (what a cause line says), where it is not
#: the option's CHOICE_TEXT; the metric convergence options form one group (group_text)
_CONVERGENCE = ("metric.tol", "metric.max_iter", "metric.certify", "metric.iteration")
GROUP_TEXT = {
    "rd.merge_duplicates": "duplicate merging",
    "selection.table1_nearest_fixed": "Table 1 selection rule",
    "selection.sysadmin_star": "SysAdmin selection rule",
}

#: which selection options can enter a number of each table
_SELECTION_RELEVANT = {
    "table1": lambda k: k.startswith("selection.table1"),
    "scaling": lambda k: k.startswith("selection.sysadmin"),
    "table2": lambda k: k == "selection.sysadmin_fraction",
    "certificate": lambda k: False,
}


def _get(d, dotted):
    for k in dotted.split("."):
        d = d[k]
    return d


def _opt(resolved: dict, key: str, kind: str | None):
    """Value of option ``key``: ``metric.*`` from domain ``kind``'s block, everything else global
    (``kind`` ignored); None if unset."""
    try:
        return _get(resolved["domains"][kind], key) if key.startswith("metric.") else _get(resolved, key)
    except (KeyError, TypeError):
        return None


def group_text(key: str, kind: str | None) -> str:
    """Short name of the choice group of option ``key`` in domain ``kind``."""
    if key in _CONVERGENCE:
        return "the SysAdmin 40-iterate truncation" if kind == "sysadmin" else "metric convergence"
    return GROUP_TEXT.get(key, CHOICE_TEXT.get(key, key))


def differing_choices(a: dict, b: dict, kind: str, *, table: str) -> list[str]:
    """Options (docs/method.md#choices) that differ between resolved variants ``a`` and ``b`` for domain ``kind``
    and can affect a number of ``table`` ('table1', 'scaling', 'table2', 'certificate')."""
    return [
        f"{CHOICE_TEXT[key]} ({va} -> {vb})"
        for _, key, va, vb in switched_options(a, b, [kind])
        if not key.startswith("selection.") or _SELECTION_RELEVANT[table](key)
    ]


def switched_options(base: dict, other: dict, kinds) -> list[tuple]:
    """``(kind, key, base value, other value)`` of every option (docs/method.md#choices) where ``other`` differs from
    ``base``: ``metric.*`` options per domain kind in ``kinds``, the others once with kind None."""
    out = []
    for key in CHOICE_TEXT:
        for kind in list(kinds) if key.startswith("metric.") else [None]:
            vb, vo = _opt(base, key, kind), _opt(other, key, kind)
            if vb != vo:
                out.append((kind, key, vb, vo))
    return out


def classify_ablation(resolved: dict, name: str, kinds, primary=PRIMARY) -> dict:
    """Role of ablation variant ``name`` relative to ``primary`` = (paper, exact): ``role`` is
    ``candidate`` / ``sensitivity`` / ``inactive`` (module docstring); ``switched`` the options it
    switches (:func:`switched_options` against paper)."""
    pa, ex = resolved[primary[0]], resolved[primary[1]]
    sw = switched_options(pa, resolved[name], kinds)
    if not sw:
        role = "inactive"
    else:

        def toward_exact(kind, key, vp, va):
            ve = _opt(ex, key, kind)
            return ve != vp and ve == va

        role = "candidate" if all(toward_exact(*s) for s in sw) else "sensitivity"
    return {"variant": name, "role": role, "switched": sw}


def ablation_label(info: dict, kind: str | None) -> str | None:
    """What ablation ``info`` switches in domain ``kind`` (plus the global options), as choice-group
    names; None when it switches nothing there."""
    groups = []
    for k, key, _, _ in info["switched"]:
        if k is None or kind is None or k == kind:
            g = group_text(key, kind if k is not None else None)
            if g not in groups:
                groups.append(g)
    return " + ".join(groups) if groups else None


def _num(x) -> float:
    try:
        return float(x)
    except (TypeError, ValueError):
        return float("nan")


def _is_categorical(*xs) -> bool:
    return any(isinstance(x, str) and x != "" and not math.isfinite(_num(x)) for x in xs)


def attribute(paper, exact, ablations: dict, *, atol: float = ATOL, rel: float = REL) -> dict:
    """Measured cause of the paper-vs-exact difference of one number.

    ``ablations`` maps a label to the number's value under that single-switch variant (candidates
    only). Returns ``{"kind": "none" | "single" | "interaction" | "n/a", "cause": label or None,
    "also": [labels that also account for it alone], "shares": {label: (a - p) / (e - p)}}``.
    A numeric share of 1 means the switch alone reproduces the whole difference.
    """
    if not (atol >= 0) or not (rel >= 0):
        raise ValueError(f"atol and rel must be >= 0, got atol={atol!r}, rel={rel!r}")
    out = {"kind": "n/a", "cause": None, "also": [], "shares": {}}
    if _is_categorical(paper, exact):

        def same(a, b):
            return (pd.isna(a) and pd.isna(b)) if (_missing(a) or _missing(b)) else str(a) == str(b)

        if same(paper, exact):
            out["kind"] = "none"
            return out
        hits = [k for k, a in ablations.items() if not _missing(a) and same(a, exact)]
        out["shares"] = {k: (1.0 if k in hits else 0.0) for k, a in ablations.items() if not _missing(a)}
        if hits:
            out.update(kind="single", cause=hits[0], also=hits[1:])
        elif out["shares"]:
            out["kind"] = "interaction"
        return out
    p, e = _num(paper), _num(exact)
    if not (math.isfinite(p) and math.isfinite(e)):
        if not math.isfinite(p) and not math.isfinite(e):
            out["kind"] = "none"
        return out
    diff = e - p
    if abs(diff) <= atol:
        out["kind"] = "none"
        return out
    vals = {k: _num(a) for k, a in ablations.items()}
    vals = {k: a for k, a in vals.items() if math.isfinite(a)}
    if not vals:
        return out
    out["shares"] = {k: (a - p) / diff for k, a in vals.items()}
    gain = {k: abs(diff) - abs(a - e) for k, a in vals.items()}
    order = sorted(vals, key=lambda k: -gain[k])
    ok = [k for k in order if abs(vals[k] - e) <= max(atol, rel * abs(diff))]
    if ok:
        out.update(kind="single", cause=ok[0], also=ok[1:])
    else:
        out["kind"] = "interaction"
    return out


def _missing(x) -> bool:
    return x is None or (isinstance(x, float) and math.isnan(x)) or (isinstance(x, str) and x == "")


def cause_text(res: dict, labels: dict) -> str:
    """One line from :func:`attribute`'s result; ``labels`` maps its keys to choice-group names."""
    lab = lambda k: f"{labels.get(k, k)} [{k}]"  # noqa: E731
    sh = res["shares"]
    pct = lambda k: f"{100 * sh[k]:.0f}%"  # noqa: E731
    if res["kind"] == "none":
        return "none (paper = exact within rounding)"
    if res["kind"] == "n/a":
        return "n/a (missing in a variant)" if not sh else "n/a"
    if res["kind"] == "single":
        txt = f"{lab(res['cause'])}: {pct(res['cause'])} of the difference alone"
        if res["also"]:
            txt += "; also alone: " + ", ".join(f"{labels.get(k, k)} {pct(k)}" for k in res["also"])
        return txt
    ranked = sorted(sh, key=lambda k: -sh[k])
    parts = ", ".join(f"{labels.get(k, k)} {pct(k)}" for k in ranked if abs(sh[k]) >= 0.005) or "every switch 0%"
    return f"interaction: no single switch accounts for it ({parts}; sum {100 * sum(sh.values()):.0f}%)"


# --------------------------------------------------------------------------------------------------
# collecting the numbers


def _lookup(df, col, key, q):
    if df is None or q not in df.columns:
        return float("nan")
    m = df[df[col] == key]
    return m.iloc[0][q] if not m.empty else float("nan")


STAR_QUANTITIES = ("total_rate", "state_rate", "action_rate", "normalised_distortion")


def _star(resolved: dict | None) -> str:
    try:
        return resolved["selection"]["sysadmin_star"]
    except (KeyError, TypeError):
        return "nearest_fixed"


def _numbers(tables: dict, variants, resolved: dict | None = None):
    """(section, item, quantity, kind, table, published, {variant: value}) of every compared number.

    SysAdmin ``star_<q>`` = the selected number each variant's ``selection.sysadmin_star`` rule
    stars (Figure 2) and quotes: column ``q`` (nearest fixed integer-beta row) or ``in_use_<q>``
    (the adaptive rung in use). The scaling table holds both, so the rule enters only here."""
    resolved = resolved or {}
    va = variants[0]
    t1 = tables[va].get("table1")
    if t1 is not None and tables[variants[1]].get("table1") is not None:
        for dom in t1["domain"]:
            pub = PAPER_TABLE1.get(dom, {})
            for q in (
                "state_bisimulation_rate",
                "homomorphism_rate",
                "adaptive_rate",
                "adaptive_state_rate",
                "adaptive_action_rate",
                "adaptive_beta",
                "adaptive_sweep",
            ):
                yield (
                    "Table 1",
                    dom,
                    q,
                    dom,
                    "table1",
                    pub.get(q, float("nan")),
                    {v: _lookup(tables[v].get("table1"), "domain", dom, q) for v in variants},
                )
    sc = tables[va].get("scaling")
    if sc is not None and tables[variants[1]].get("scaling") is not None:
        for N in sc["N"]:
            for q in (
                "max_d",
                "reference_return",
                "selected_beta",
                "selected_sweep",
                "fixed_beta",
                "total_rate",
                "state_rate",
                "action_rate",
                "normalised_distortion",
                "in_use_total_rate",
                "in_use_state_rate",
                "in_use_action_rate",
                "in_use_normalised_distortion",
            ):
                pub = {2: 6.885, 3: 7.988, 4: 8.203}.get(int(N), float("nan")) if q == "max_d" else float("nan")
                yield (
                    "SysAdmin scaling",
                    f"N={int(N)}",
                    q,
                    "sysadmin",
                    "scaling",
                    pub,
                    {v: _lookup(tables[v].get("scaling"), "N", N, q) for v in variants},
                )
            for q in STAR_QUANTITIES:
                yield (
                    "SysAdmin scaling",
                    f"N={int(N)}",
                    f"star_{q}",
                    "sysadmin",
                    "scaling",
                    float("nan"),
                    {
                        v: _lookup(
                            tables[v].get("scaling"), "N", N, f"in_use_{q}" if _star(resolved.get(v)) == "in_use" else q
                        )
                        for v in variants
                    },
                )
    t2 = tables[va].get("table2")
    if t2 is not None and tables[variants[1]].get("table2") is not None:
        pub = {}
        for side in ("state", "action"):
            pub.update({(side, i): p for i, p in enumerate([p for p in PAPER_TABLE2 if p[0] == side], 1)})
        ranks = sorted(set().union(*(set(tables[v]["table2"]["rank"]) for v in variants[:2])))
        for side in ("state", "action"):
            for rank in ranks:
                p = pub.get((side, rank))
                label = f"{side} #{rank}"
                for q, pi in (("factor", 2), ("bits", 3), ("relevance", 4)):
                    vals = {v: _lookup(tables[v].get("table2"), "rank", rank, f"{side}_{q}") for v in variants}
                    if q == "factor":
                        vals = {v: ("" if _missing(x) else x) for v, x in vals.items()}
                    yield (
                        "Table 2",
                        label,
                        q,
                        "sysadmin",
                        "table2",
                        (p[pi] if p else ("" if q == "factor" else float("nan"))),
                        vals,
                    )
    ca = tables[va].get("certificates")
    if ca is not None and tables[variants[1]].get("certificates") is not None:
        for dom in ca[ca["kind"] == "all_abstract"]["domain"]:
            kind = "sysadmin" if str(dom).startswith("sysadmin") else dom
            for q in ("max_ratio", "violations", "hypothesis_share"):
                vals = {}
                for v in variants:
                    c = tables[v].get("certificates")
                    vals[v] = _lookup(None if c is None else c[c["kind"] == "all_abstract"], "domain", dom, q)
                yield ("Theorem 1 certificate", dom, q, kind, "certificate", float("nan"), vals)


def domain_kinds(tables: dict, variant: str = "paper") -> list[str]:
    """Domain kinds whose numbers the tables of ``variant`` hold (order: four_rooms, taxi, doorkey, sysadmin)."""
    t = tables.get(variant, {})
    have = set()
    if t.get("table1") is not None:
        have |= set(t["table1"]["domain"])
    if t.get("scaling") is not None or t.get("table2") is not None:
        have.add("sysadmin")
    if t.get("certificates") is not None:
        have |= {"sysadmin" if str(d).startswith("sysadmin") else d for d in t["certificates"]["domain"]}
    return [k for k in ("four_rooms", "taxi", "doorkey", "sysadmin") if k in have]


def _describe(switched) -> str:
    """``kind: key a -> b, ...; kind2: ...`` (options grouped by domain kind, global ones first)."""
    by = {}
    for k, key, vp, vo in switched:
        by.setdefault(k, []).append(f"{key.split('.', 1)[1] if k else key} {vp} -> {vo}")
    return "; ".join(f"{(k + ': ') if k else ''}{', '.join(v)}" for k, v in by.items())


def ablation_table(resolved: dict, variants, kinds) -> pd.DataFrame:
    """One row per ablation variant in ``variants`` (everything but paper and exact): its role, the
    choice group it switches and the options (per domain kind)."""
    rows = []
    for name in [v for v in variants if v not in PRIMARY]:
        info = classify_ablation(resolved, name, kinds)
        rows.append(
            {
                "variant": name,
                "role": info["role"],
                "choice": ablation_label(info, None) or "nothing",
                "switches": _describe(info["switched"]) or "nothing that enters the compared numbers",
            }
        )
    return pd.DataFrame(rows, columns=["variant", "role", "choice", "switches"])


def uncovered_choices(resolved: dict, variants, kinds) -> list[str]:
    """Options where paper and exact differ that no candidate ablation in the run switches, one
    entry per (domain kind, choice group)."""
    covered = set()
    for name in [v for v in variants if v not in PRIMARY]:
        info = classify_ablation(resolved, name, kinds)
        if info["role"] == "candidate":
            covered |= {(k, key) for k, key, _, _ in info["switched"]}
    groups = {}
    for k, key, vp, ve in switched_options(resolved[PRIMARY[0]], resolved[PRIMARY[1]], kinds):
        if (k, key) not in covered:
            groups.setdefault((k, group_text(key, k)), []).append((k, key, vp, ve))
    return [f"{g} ({_describe(sw)})" for (k, g), sw in groups.items()]


def compare(tables: dict, resolved: dict, variants=PRIMARY, *, atol: float = ATOL, rel: float = REL) -> pd.DataFrame:
    """Long table of every published number.

    ``tables[v]`` holds DataFrames ``table1``, ``scaling``, ``table2`` (the summary) and
    ``certificates`` for variant ``v``; ``resolved[v]`` its resolved configuration; ``variants``
    starts with paper and exact, any further names are ablation variants. Columns: section, item,
    quantity, published, paper_variant, exact_variant, difference (exact - paper), one column per
    ablation (its value), cause (measured, :func:`attribute`; "not attributed" without candidate
    ablations) and choices (every option that differs between paper and exact and enters the number).
    """
    variants = list(variants)
    if len(variants) < 2 or tuple(variants[:2]) != PRIMARY:
        raise ValueError(f"variants must start with {list(PRIMARY)}, got {variants!r}")
    missing = [v for v in variants if v not in tables or v not in resolved]
    if missing:
        raise ValueError(f"variants {missing} have no tables or no resolved configuration")
    va, vb = PRIMARY
    ablations = variants[2:]
    kinds = domain_kinds(tables, va)
    infos = {n: classify_ablation(resolved, n, kinds) for n in ablations}
    candidates = [n for n in ablations if infos[n]["role"] == "candidate"]
    rows = []
    for section, item, q, kind, table, pub, vals in _numbers(tables, variants, resolved):
        a, b = vals[va], vals[vb]
        pa, pb = _num(a), _num(b)
        row = {
            "section": section,
            "item": item,
            "quantity": q,
            "published": pub,
            "paper_variant": a,
            "exact_variant": b,
            "difference": pb - pa
            if math.isfinite(pa) and math.isfinite(pb) and not _is_categorical(a, b)
            else float("nan"),
        }
        for n in ablations:
            row[n] = vals[n]
        labels = {n: ablation_label(infos[n], kind) for n in candidates}
        labels = {n: t for n, t in labels.items() if t is not None}
        if candidates:
            res = attribute(a, b, {n: vals[n] for n in labels}, atol=atol, rel=rel)
            row["cause"] = cause_text(res, labels)
            row["cause_variant"] = res["cause"] if res["kind"] == "single" else res["kind"]
        else:
            row["cause"] = "not attributed"
            row["cause_variant"] = ""
        ch = [] if q == "state_bisimulation_rate" else differing_choices(resolved[va], resolved[vb], kind, table=table)
        if table == "scaling" and not q.startswith("star_"):  # the star rule only picks the star_* numbers
            ch = [c for c in ch if not c.startswith("SysAdmin selection")]
        row["choices"] = "; ".join(ch) if ch else "none (the variants agree on every choice that enters)"
        rows.append(row)
    cols = (
        ["section", "item", "quantity", "published", "paper_variant", "exact_variant", "difference"]
        + ablations
        + ["cause", "cause_variant", "choices"]
    )
    return pd.DataFrame(rows, columns=cols)


def cause_summary(df: pd.DataFrame) -> pd.DataFrame:
    """Count of numbers per section and measured cause (``cause_variant``: an ablation name,
    ``interaction``, ``none`` or ``n/a``)."""
    if df.empty or "cause_variant" not in df.columns:
        return pd.DataFrame(columns=["section"])
    t = pd.crosstab(df["section"], df["cause_variant"]).reindex(df["section"].unique())
    front = [c for c in t.columns if c not in ("interaction", "none", "n/a")]
    t = t[front + [c for c in ("interaction", "none", "n/a") if c in t.columns]]
    t.columns.name = None
    return t.reset_index()


def comparison_markdown(
    df: pd.DataFrame,
    variants=PRIMARY,
    *,
    ablations: pd.DataFrame | None = None,
    uncovered=(),
    defined_ablations=(),
    atol: float = ATOL,
    rel: float = REL,
) -> str:
    """results/comparison.md: header, (when attributed) how the causes were measured, the ablations
    (:func:`ablation_table`), the choices left uncovered and a cause summary, then one table per
    section (Table 1, SysAdmin scaling, Table 2, Theorem 1 certificate). Without a candidate
    ablation: today's listing of the differing choices, marked *not attributed*."""
    from rdabs.tables import to_markdown

    variants = list(variants)
    attributed = ablations is not None and (ablations["role"] == "candidate").any()
    lines = [
        "# Published numbers under the `paper` and the `exact` variant",
        "",
        f"`{variants[0]}`: the choices that produced the published numbers; `{variants[1]}`: the principled "
        "choices (docs/method.md#choices). `difference` = exact - paper. SysAdmin `star_*`: the "
        "selected numbers under each variant's own `sysadmin_star` rule (nearest fixed integer-beta row, or "
        "`in_use_*` = the adaptive rung in use); the other scaling rows are the same columns in every variant.",
        "",
    ]
    if attributed:
        lines += [
            "## How the causes are measured",
            "",
            "Each ablation variant is `paper` with one group of choices switched (what it switches is read "
            "from the resolved configurations). A *candidate* switches only options where `paper` and `exact` "
            "differ, to the `exact` value; a *sensitivity* ablation switches an option `exact` does not use "
            "(its values are shown, it is never named as a cause).",
            "",
            "`cause` names the candidate that moves the number most toward the `exact` value, with its share "
            "(ablation - paper) / (exact - paper). It accounts for the difference alone when it lands within "
            f"max({atol:g}, {rel:g} x |exact - paper|) of the exact value; otherwise the cause is an "
            "*interaction* (the share of every switch is listed, and their sum: near 100% = additive "
            f"effects, far from it = a true interaction). *none*: |exact - paper| <= {atol:g}.",
            "",
            to_markdown(ablations),
            "",
        ]
        if uncovered:
            lines += [
                "Differences between `paper` and `exact` that no candidate in this run switches: "
                + "; ".join(uncovered)
                + ".",
                "",
            ]
        summ = cause_summary(df)
        if not summ.empty:
            lines += ["## Causes at a glance (count of numbers)", "", to_markdown(summ), ""]
        drop = ["section", "cause_variant", "choices"]
    else:
        run = ",".join(list(variants[:2]) + (list(defined_ablations) or ["<ablations>"]))
        lines += [
            f"**Not attributed**: run with `--config variants=[{run}]` to measure which choice causes each "
            "difference. `choices` lists the options that differ between the two variants and enter that "
            "number.",
            "",
        ]
        if ablations is not None and len(ablations):
            lines += [
                "Ablation variants in this run (none switches a paper-vs-exact choice):",
                "",
                to_markdown(ablations),
                "",
            ]
        drop = ["section", "cause_variant", "cause"]
    for section, g in df.groupby("section", sort=False):
        lines += [f"## {section}", "", to_markdown(g.drop(columns=drop).reset_index(drop=True)), ""]
    return "\n".join(lines)


def comparison_report(
    tables: dict, resolved: dict, variants=PRIMARY, *, defined_ablations=(), atol: float = ATOL, rel: float = REL
) -> tuple[pd.DataFrame, str]:
    """:func:`compare` plus its Markdown page (:func:`comparison_markdown`): ``(df, markdown)``."""
    variants = list(variants)
    df = compare(tables, resolved, variants, atol=atol, rel=rel)
    kinds = domain_kinds(tables, variants[0])
    abl = ablation_table(resolved, variants, kinds) if len(variants) > 2 else None
    unc = uncovered_choices(resolved, variants, kinds)
    md = comparison_markdown(
        df, variants, ablations=abl, uncovered=unc, defined_ablations=defined_ablations, atol=atol, rel=rel
    )
    return df, md
