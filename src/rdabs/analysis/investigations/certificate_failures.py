"""Where the Theorem 1 certificate fails (bound violated) or its hypothesis fails, per domain and
variant (paper Sec. 4.2, Theorem 1).

Reads ``<variant>/tables/certificate_summary.csv`` and, for every trace whose bound is violated or
whose hypothesis fails somewhere, the plan artifact's trace: the sweeps where Gamma Vbar is not
1-Lipschitz w.r.t. rho_ground, by how much (``lipschitz_excess = max_{s,s'} |W(s) - W(s')| -
rho(s, s')``), and where the true error comes closest to the bound.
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
                    "share": r.hypothesis_share,
                    "max true/bound": r.max_ratio,
                }
            )
        for r in cs[cs["kind"] != "all_abstract"].itertuples():
            if not (r.violations > 0 or r.hypothesis_share < 1):
                continue
            beta = r.beta if r.kind == "fixed" else None
            t, plan = arts.trace(var, r.domain, r.kind, beta)
            bad = t[t["hypothesis_holds"] == 0]
            detail_rows.append(
                {
                    "variant": var,
                    "domain": r.domain,
                    "trace": r.kind + ("" if beta is None else f" beta={beta:g}"),
                    "violations": r.violations,
                    "hypothesis fails": f"{len(bad)}/{len(t)}",
                    "failing sweeps": f"{int(bad['sweep'].min())}-{int(bad['sweep'].max())}" if len(bad) else "",
                    "excess min": f"{bad['lipschitz_excess'].min():.3g}" if len(bad) else "",
                    "excess max": f"{bad['lipschitz_excess'].max():.3g}" if len(bad) else "",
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
        note="`excess` = max_{s,s'} |Gamma Vbar(s) - Gamma Vbar(s')| - rho_ground(s,s') at the failing "
        "checkpoints (> 0 means Gamma Vbar is outside the Lipschitz value class).",
    )
    rep.section("Closest approach of the true error to the bound", tight_rows)
    return rep


def run(inputs, outputs, params, *, variant, domain, log, results_root):
    """Snakemake entry (workflow/rules/investigations.smk): ``params['variants']``, output ``md``."""
    arts = RunArtifacts(results_root, tables=params.get("tables"))
    certificate_failures(arts, params.get("variants", ("paper", "exact")), log=log).save(outputs["md"])
