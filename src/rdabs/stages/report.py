"""The per-domain report runner: ``results/<variant>/<domain>/report/`` for a domain outside the
paper's tables (:mod:`rdabs.analysis.domain_report`).

Writes ``row.csv`` / ``row.md`` (the Table-1-style row and the frontier), ``frontier.csv``,
``traces.pdf`` / ``.png`` (the lower three panels of a Figure 1 column: the fixed ladder's
frontier, the adaptive beta schedule and the exact returns) and, when the job is asked for them
(:func:`grid_map`, for a domain whose state labels carry grid tokens) ``grid_map.pdf`` / ``.png``:
the abstract states at the selected beta over the grid.
"""

from __future__ import annotations

from pathlib import Path

from rdabs.analysis.domain_report import frontier_frame, report_row, row_frame, row_markdown, selected_fit
from rdabs.figures import figure1 as make_figure1
from rdabs.figures import save_figure
from rdabs.figures.figure1 import plotted_trace
from rdabs.figures.grid_map import abstract_states, grid_map_figure
from rdabs.outputs import write_csv, write_text
from rdabs.plan import trace_to_dataframe
from rdabs.stages.common import as_path_list, warn_degenerate
from rdabs.stages.tables import family_frame, fixed_frame, rd_rows, rung_fit_paths
from rdabs.store import load_mdp, read_artifact, read_metric_quotient


def domain_report(inputs, outputs, params, *, variant, domain, log, results_root):
    """inputs: ``mdp``, ``metric``, ``baselines``, ``base``, ``adaptive`` (plans), ``fixed_plans``
    (list), ``fits`` (every rd artifact of both ladders). params: ``title``, ``selection`` (the
    variant's block), ``figures`` (the variant's block). outputs: ``row_csv``, ``row_md``,
    ``frontier``, ``traces_pdf``, ``traces_png``."""
    mdp = load_mdp(inputs["mdp"])
    met = read_metric_quotient(inputs["metric"]).attrs  # the attributes only: nothing lifted
    base_art = read_artifact(inputs["baselines"], "baselines").attrs
    adaptive = read_artifact(inputs["adaptive"], "plan")
    base = read_artifact(inputs["base"], "plan")
    rd_df = rd_rows(inputs["fits"])
    fixed_rd = fixed_frame(rd_df, domain)
    adaptive_rd = family_frame(rd_df, rung_fit_paths(adaptive, results_root))
    trace = trace_to_dataframe(adaptive.group("trace"))
    choice = params["selection"]
    row = report_row(
        domain,
        title=params["title"],
        n_states=mdp.n_states,
        n_actions=mdp.n_actions,
        n_choices=mdp.n_choices,
        bisimulation=int(base_art["state_blocks"]),
        homomorphism=int(base_art["homomorphism_components"]),
        adaptive_trace=trace,
        optimal_return=float(adaptive.attrs["optimal_return"]),
        adaptive_rd=adaptive_rd,
        fixed_rd=fixed_rd,
        max_d=float(met["max_d"]),
        rule=choice["table1_rule"],
        nearest_fixed=choice["table1_nearest_fixed"],
        tol=choice["table1_tol"],
        log=log,
    )
    _, _, note = selected_fit(row, adaptive_rd, fixed_rd, trace)
    frontier = frontier_frame(
        fixed_rd,
        n_states=mdp.n_states,
        n_actions=mdp.n_actions,
        n_choices=mdp.n_choices,
        max_d=float(met["max_d"]),
        selected_beta=row["source_beta"],  # marked where the fixed ladder has the selected beta
    )
    write_csv(row_frame(row), outputs["row_csv"])
    write_csv(frontier, outputs["frontier"])
    warnings = warn_degenerate(domain, mdp.R, max_d=float(met["max_d"]), log=log)
    write_text(outputs["row_md"], row_markdown(row, frontier, variant=variant, notes=[note], warnings=warnings))

    fixed_traces = {}
    for p in as_path_list(inputs["fixed_plans"]):
        a = read_artifact(p, "plan")
        fixed_traces[float(a.params["beta"])] = plotted_trace(a.group("trace"))  # the figure's columns only
    fr = fixed_rd.copy()
    fr["projected_bits"] = fr["state_bits_projected"] + fr["action_bits_projected"]
    fr["n_pairs"] = mdp.n_pairs
    panel = {
        "name": domain,
        "title": params["title"],
        "mdp": mdp,
        "frontier": fr,
        "traces": {"base": plotted_trace(base.group("trace")), "fixed": fixed_traces, "adaptive": trace},
        "optimal_return": float(adaptive.attrs["optimal_return"]),
    }
    fig = params["figures"]
    traces = make_figure1(
        [panel],
        compute_axis=fig["compute_axis"],
        frontier_rate=fig["frontier_rate"],
        max_sweep=fig["max_sweep"],
        schematic=False,
    )
    save_figure(traces, str(Path(outputs["traces_pdf"]).with_suffix("")))
    log(f"{domain}: row, frontier ({len(frontier)} betas) and traces written")


def grid_map(inputs, outputs, params, *, variant, domain, log, results_root):
    """The abstract states of ``domain`` on its grid at the beta its report row's adaptive numbers
    come from (``row.csv``: ``source_family``, ``source_beta``; the final rung when no checkpoint
    reaches the optimum). inputs: ``mdp``, ``row``, ``adaptive`` (plan), ``fits``; params:
    ``title``; outputs: ``pdf``, ``png``."""
    import pandas as pd

    mdp = load_mdp(inputs["mdp"])
    row = pd.read_csv(inputs["row"]).iloc[0].to_dict()
    adaptive = read_artifact(inputs["adaptive"], "plan")
    rd_df = rd_rows(inputs["fits"])
    adaptive_rd = family_frame(rd_df, rung_fit_paths(adaptive, results_root))
    fit_row, beta, note = selected_fit(
        row, adaptive_rd, fixed_frame(rd_df, domain), trace_to_dataframe(adaptive.group("trace"))
    )
    fit = read_artifact(fit_row["path"], "rd")
    abstract = abstract_states(fit["encoder"], fit["decoder"], mdp.row_groups)
    fig = grid_map_figure(
        list(mdp.state_labels),
        abstract,
        grid_shape=mdp.meta.get("grid_shape"),
        title=f"{params['title']}: abstract states",
        beta=beta,
    )
    save_figure(fig, str(Path(outputs["pdf"]).with_suffix("")))
    log(
        f"{domain}: grid map at beta = {beta:g} ({len(set(abstract.tolist()))} abstract states){'; ' + note if note else ''}"
    )
