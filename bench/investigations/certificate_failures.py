"""Where does the Theorem 1 certificate fail (bound violated) or its hypothesis fail, per domain?

Reads results/<variant>/tables/certificate_summary.csv (paper and exact) and, for every trace whose
hypothesis fails somewhere, the plan artifact's trace (sweeps where Gamma Vbar is not 1-Lipschitz
w.r.t. rho_ground, and by how much: ``lipschitz_excess = max_{s,s'} |W(s)-W(s')| - rho(s,s')``), plus
where the true error comes closest to the bound.

Run: ``python bench/investigations/certificate_failures.py`` (a few seconds).
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import common  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from rdabs.plan import trace_to_dataframe  # noqa: E402
from rdabs.store import read_artifact  # noqa: E402


def main():
    rep = common.Report("certificate_failures")
    rep.add("# Theorem 1 certificate: bound violations and hypothesis failures")
    rep.add("")
    agg_rows, detail_rows, tight_rows = [], [], []
    for var in ("paper", "exact"):
        cs = pd.read_csv(common.RESULTS / var / "tables" / "certificate_summary.csv")
        agg = cs[cs["kind"] == "all_abstract"]
        for r in agg.itertuples():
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
        for r in cs[(cs["kind"] != "all_abstract")].itertuples():
            if r.violations > 0 or r.hypothesis_share < 1:
                fam = "fixed" if r.kind == "fixed" else None
                name = f"fixed/beta={common._fmt_beta(r.beta)}.h5" if fam else f"{r.kind}.h5"
                t = trace_to_dataframe(
                    read_artifact(common.RESULTS / var / r.domain / "plan" / name, "plan").group("trace")
                )
                bad = t[t["hypothesis_holds"] == 0]
                detail_rows.append(
                    {
                        "variant": var,
                        "domain": r.domain,
                        "trace": r.kind + ("" if fam is None else f" beta={r.beta:g}"),
                        "violations": r.violations,
                        "hypothesis fails": f"{len(bad)}/{len(t)}",
                        "failing sweeps": f"{int(bad['sweep'].min())}-{int(bad['sweep'].max())}" if len(bad) else "",
                        "excess min": f"{bad['lipschitz_excess'].min():.3g}" if len(bad) else "",
                        "excess max": f"{bad['lipschitz_excess'].max():.3g}" if len(bad) else "",
                        "max |V*|": f"{np.abs(read_artifact(common.RESULTS / var / r.domain / 'plan' / name, 'plan')['V_star']).max():.3g}",
                        "max true/bound": r.max_ratio,
                    }
                )
        # where the bound is tightest (per domain)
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
    rep.section("Per domain (all abstract traces: fixed + adaptive)", agg_rows)
    rep.add("## Traces where the bound is violated or the hypothesis fails somewhere")
    rep.add("")
    rep.add(
        "`excess` = max_{s,s'} |Gamma Vbar(s) - Gamma Vbar(s')| - rho_ground(s,s') at the failing checkpoints "
        "(> 0 means Gamma Vbar is outside the Lipschitz value class)."
    )
    rep.add("")
    rep.table(pd.DataFrame(detail_rows))
    rep.section("Closest approach of the true error to the bound", tight_rows)
    rep.save()


if __name__ == "__main__":
    main()
