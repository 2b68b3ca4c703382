"""Figure runners: Figure 1 (toy domains) and Figure 2 (SysAdmin scaling), PDF + PNG."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from rdabs.analysis.scaling import STAR_QUANTITIES
from rdabs.domains.registry import default_title, kind_of, order_domains
from rdabs.figures import figure1 as make_figure1
from rdabs.figures import figure2 as make_figure2
from rdabs.figures import save_figure
from rdabs.figures.figure1 import plotted_trace
from rdabs.stages.common import as_path_list
from rdabs.stages.tables import rd_rows
from rdabs.store import load_mdp, read_artifact


def figure1(inputs, outputs, params, *, variant, domain, log, results_root):
    """Figure 1, one column per domain in the registry's order; titles (the kind's display name)
    and schematics (the kind's drawer) from :mod:`rdabs.domains.registry`."""
    rd_df = rd_rows(inputs["fixed_fits"])
    mdps, mdp_params = {}, {}
    for p in as_path_list(inputs["mdp"]):
        m = load_mdp(p)
        art = read_artifact(p, "mdp")
        mdps[art.attrs["domain"]] = m
        mdp_params[art.attrs["domain"]] = art.params
    traces = {d: {"fixed": {}} for d in mdps}
    optimal = {}
    for p in as_path_list(inputs["plans"]):
        a = read_artifact(p, "plan")
        dom, kind = a.attrs["domain"], a.attrs["kind"]
        df = plotted_trace(a.group("trace"))  # the figure's columns only
        optimal[dom] = float(a.attrs["optimal_return"])
        if kind == "fixed":
            traces[dom]["fixed"][float(a.params["beta"])] = df
        else:
            traces[dom][kind] = df
    panels = []
    for dom in order_domains(mdp_params):
        fr = rd_df[rd_df["domain"] == dom].sort_values("beta").reset_index(drop=True).copy()
        fr["projected_bits"] = fr["state_bits_projected"] + fr["action_bits_projected"]
        fr["n_pairs"] = mdps[dom].n_pairs
        panels.append(
            {
                "name": dom,
                "title": default_title(mdp_params[dom], dom),
                "schematic": kind_of(mdp_params[dom]).schematic,
                "mdp": mdps[dom],
                "frontier": fr,
                "traces": traces[dom],
                "optimal_return": optimal[dom],
            }
        )
    fig = make_figure1(
        panels,
        compute_axis=params["compute_axis"],
        frontier_rate=params["frontier_rate"],
        max_sweep=params["max_sweep"],
    )
    save_figure(fig, str(Path(outputs["pdf"]).with_suffix("")))
    log(f"figure 1 with {len(panels)} panels -> {outputs['pdf']}, {outputs['png']}")


def figure2(inputs, outputs, params, *, variant, domain, log, results_root):
    """Figure 2 from the scaling table and the frontier rows. The stars and panel C are the
    ``star_*`` columns of the scaling table (the variant's ``selection.sysadmin_star`` rule is applied
    once, by :func:`rdabs.analysis.scaling.sysadmin_scaling_row`)."""
    scaling_df = pd.read_csv(inputs["scaling"])
    frontier = pd.read_csv(inputs["frontier"])
    # sizes as the mdp artifacts give them (the scaling table's n_pairs), never recomputed
    pairs = dict(zip(scaling_df["N"].astype(int), scaling_df["n_pairs"].astype(int)))
    frontier["n_pairs"] = [pairs[int(N)] for N in frontier["N"]]
    N = scaling_df["N"].astype(int)
    selected = pd.DataFrame({"N": N, "x": scaling_df["star_normalised_distortion"], "y": scaling_df["star_total_rate"]})
    sc = pd.DataFrame({"N": N, **{q: scaling_df[f"star_{q}"] for q in STAR_QUANTITIES}})
    fig = make_figure2(frontier, selected, sc)
    save_figure(fig, str(Path(outputs["pdf"]).with_suffix("")))
    rules = sorted(set(scaling_df["star"].astype(str)))
    log(f"figure 2 (star: {', '.join(rules)}) -> {outputs['pdf']}")
