"""Where the Theorem 1 certificate fails (bound violated) or its hypothesis fails, per domain and
variant (paper Sec. 4.2, Theorem 1).

Reads ``<variant>/tables/certificate_summary.csv`` and, for every trace whose bound is violated or
whose hypothesis (or its Lipschitz proxy) fails somewhere, the plan artifact's trace: the sweeps where
d is not Bellman-compatible for W = Gamma Vbar, by how much (``bellman_excess = max_{x,y} |B W(x) -
B W(y)| - d(x, y)``), where the Lipschitz proxy (``lipschitz_excess = max_{s,s'} |W(s) - W(s')| -
rho(s, s')``) disagrees with it, and where the true error comes closest to the bound; plus the share
of checkpoints at which each bound is informative (below its trivial cap).
"""

from __future__ import annotations

import numpy as np

from rdabs.analysis.investigations.common import Report, RunArtifacts

__all__ = ["certificate_failures", "run"]


def certificate_failures(arts: RunArtifacts, variants=("paper", "exact"), *, log=None) -> Report:
    """The report (module docstring) for ``variants`` of the run behind ``arts``."""
    rep = Report("Theorem 1 certificate: bound violations and hypothesis failures")
    agg_rows, detail_rows, tight_rows = [], [], []
    for var in variants:
        cs = arts.table(var, "certificate_summary.csv")
        for r in cs[cs["kind"] == "all_abstract"].itertuples():
            agg_rows.append(
                {
                    "variant": var,
                    "domain": r.domain,
                    "checkpoints": r.checkpoints,
                    "violations": r.violations,
                    "hypothesis holds": f"{r.hypothesis_count}/{r.checkpoints}",
                    "Lipschitz proxy holds": f"{r.lipschitz_count}/{r.checkpoints}",
                    "informative": f"{r.informative_count}/{r.checkpoints}",
                    "max true/bound": r.max_ratio,
                    "pair: informative": f"{r.pair_informative_count}/{r.checkpoints}",
                    "pair: violations": r.pair_violations,
                }
            )
        for r in cs[cs["kind"] != "all_abstract"].itertuples():
            if not (r.violations > 0 or r.hypothesis_share < 1 or r.lipschitz_share < 1):
                continue
            beta = r.beta if r.kind == "fixed" else None
            t, plan = arts.trace(var, r.domain, r.kind, beta)
            bad = t[t["hypothesis_holds"] == 0]
            disagree = int(np.sum(t["hypothesis_holds"] != t["lipschitz_holds"]))
            detail_rows.append(
                {
                    "variant": var,
                    "domain": r.domain,
                    "trace": r.kind + ("" if beta is None else f" beta={beta:g}"),
                    "violations": r.violations,
                    "hypothesis fails": f"{len(bad)}/{len(t)}",
                    "failing sweeps": f"{int(bad['sweep'].min())}-{int(bad['sweep'].max())}" if len(bad) else "",
                    "Bellman excess max": f"{bad['bellman_excess'].max():.3g}" if len(bad) else "",
                    "proxy disagrees": f"{disagree}/{len(t)}",
                    "Lipschitz excess max": f"{t['lipschitz_excess'].max():.3g}",
                    "max |V*|": f"{np.abs(plan['V_star']).max():.3g}",
                    "max true/bound": r.max_ratio,
                }
            )
        per = cs[cs["kind"] != "all_abstract"]
        for dom, g in per.groupby("domain", sort=False):
            gi = g[g["kind"] != "base"]
            r = gi.loc[gi["max_ratio"].idxmax()]
            tight_rows.append(
                {
                    "variant": var,
                    "domain": dom,
                    "tightest abstract trace": f"{r['kind']}"
                    + ("" if r["kind"] != "fixed" else f" beta={r['beta']:g}"),
                    "max true/bound": r["max_ratio"],
                    "base max true/bound": float(g[g["kind"] == "base"]["max_ratio"].iloc[0]),
                }
            )
        if log is not None:
            log(f"{var}: {len(cs)} certificate rows read")
    rep.section("Per domain (all abstract traces: fixed + adaptive)", agg_rows)
    rep.section(
        "Traces where the bound is violated or the hypothesis fails somewhere",
        detail_rows,
        note="`Bellman excess` = max_{x,y} |B W(x) - B W(y)| - d(x,y) for W = Gamma Vbar at the failing "
        "checkpoints (> 0: d is not Bellman-compatible for W, the hypothesis of Theorem 1 fails); `proxy "
        "disagrees` counts checkpoints where the Lipschitz test w.r.t. rho_ground says otherwise.",
    )
    rep.section("Closest approach of the true error to the bound", tight_rows)
    return rep


def run(inputs, outputs, params, *, variant, domain, log, results_root):
    """Snakemake entry (workflow/rules/investigations.smk): ``params['variants']``, output ``md``."""
    arts = RunArtifacts(results_root, tables=params.get("tables"))
    certificate_failures(arts, params.get("variants", ("paper", "exact")), log=log).save(outputs["md"])
