"""Table 1: compression diagnostics of the toy domains (paper Sec. 6.1, Table 1; App. G "Exact
bisimulation baselines"; docs/method.md#table1-selection, docs/method.md#choice-table1-point).

Inputs are pure DataFrames / numbers (no I/O):

* the **adaptive trace**: one row per checkpoint with columns ``sweep, beta, rung, cost,
  policy_return`` (the other trace columns are unused here), with its extra first row ``sweep = -1``;
* **RD fits**: one row per beta with ``beta, distortion, rate_bits, state_bits_projected,
  action_bits_projected, n_active`` (:mod:`rdabs.analysis.rates` for the vocabulary).

The adaptive point is the first checkpoint, in (cost, sweep) order, whose grounded policy reaches
the optimal return (:func:`rdabs.analysis.selection.first_optimal_checkpoint`); its rung's projected
split gives ``adaptive_rate = adaptive_state_rate x adaptive_action_rate``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping

import numpy as np
import pandas as pd

from rdabs.analysis import selection as sel
from rdabs.analysis.paper_values import PAPER_TABLE1, PAPER_TABLE1_LABELS
from rdabs.analysis.rates import positive_int, projected_rates
from rdabs.outputs import format_number

__all__ = [
    "TABLE1_COLUMNS",
    "TABLE1_RULES",
    "table1_row",
    "table1_frame",
    "table1_paper_layout",
    "compare_table1_with_paper",
]

TABLE1_COLUMNS = (
    "domain",
    "n_pairs",
    "state_bisimulation_rate",
    "homomorphism_rate",
    "adaptive_rate",
    "adaptive_state_rate",
    "adaptive_action_rate",
    "adaptive_beta",
    "adaptive_sweep",
)

#: Values of ``rule`` (and of the config key ``selection.table1_rule``); the first is the published one.
TABLE1_RULES = ("first_optimal", "nearest_final_beta")

_NAN = float("nan")


def _count(v, what: str) -> int:
    if v is None:
        raise ValueError(f"{what} is required")
    if np.isscalar(v):
        return positive_int(v, what)
    return int(np.unique(np.asarray(v)).size)


def table1_row(
    domain: str,
    *,
    n_states: int,
    n_actions: int,
    n_choices: int | None = None,
    bisimulation,
    homomorphism,
    adaptive_trace: pd.DataFrame,
    optimal_return: float,
    adaptive_rd: pd.DataFrame | None = None,
    fixed_rd: pd.DataFrame | None = None,
    rule: str = "first_optimal",
    nearest_fixed: bool = False,
    tol: float = 1e-9,
    log: Callable[[str], None] | None = None,
) -> dict:
    """One row of Table 1 (docs/method.md#table1-selection).

    Parameters
    ----------
    bisimulation : state-bisimulation labels (S,) or the block count.
    homomorphism : homomorphism component labels (n,) or the component count.
    adaptive_trace : the adaptive trace (with its sweep -1 row).
    optimal_return : ``(1/|S|) sum_s V*(s)``.
    adaptive_rd, fixed_rd : RD rows of the adaptive and the fixed family.
    rule : ``'first_optimal'`` (paper profile, default): the first checkpoint in (cost, sweep) order
        with return >= optimal - tol; its rung's projected split. ``'nearest_final_beta'`` (option
        13, non-default): the fixed row nearest the adaptive run's final beta, total from the raw
        I(X;Z). (The config key ``selection.table1_rule`` takes the same values.)
    nearest_fixed : for ``'first_optimal'``: False (default) reads the rung's own adaptive fit; True
        the fixed row nearest the rung's beta, ties to the lower beta (``selection.table1_nearest_fixed``).

    Returns a dict with :data:`TABLE1_COLUMNS` plus ``n_states, n_actions, n_bisimulation_blocks,
    n_homomorphism_components, adaptive_rung, adaptive_cost, adaptive_return, optimal_return,
    source_beta, rule, note``. If no checkpoint qualifies the adaptive columns are NaN and ``note`` says
    so (no exception).
    """
    S = positive_int(n_states, "n_states")
    A = positive_int(n_actions, "n_actions")
    n = S * A if n_choices is None else positive_int(n_choices, "n_choices")
    nb = _count(bisimulation, "bisimulation")
    nh = _count(homomorphism, "homomorphism")
    if rule not in TABLE1_RULES:
        raise ValueError(f"rule must be one of {list(TABLE1_RULES)}, got {rule!r}")
    if not isinstance(nearest_fixed, (bool, np.bool_)):
        raise ValueError(f"nearest_fixed must be a bool, got {nearest_fixed!r}")
    row = _empty_row(domain, S, A, n, nb, nh, optimal_return, rule)
    if rule == "nearest_final_beta":
        return _nearest_final_beta_row(row, adaptive_trace, fixed_rd, S, A, n, log)
    pick = sel.first_optimal_checkpoint(adaptive_trace, optimal_return, tol)
    if pick is None:
        best = pd.to_numeric(adaptive_trace["policy_return"], errors="coerce").max()
        row["note"] = (
            f"no adaptive checkpoint reaches the optimal return {optimal_return:.9g} - {tol:g} (best {best:.9g})"
        )
        if log is not None:
            log(f"table1 {domain}: {row['note']}")
        return row
    rd_row, src = _selected_rd_row(float(pick["beta"]), adaptive_rd, fixed_rd, nearest_fixed)
    return _first_optimal_row(row, pick, rd_row, src, S, A, n, log)


def _empty_row(domain: str, S: int, A: int, n: int, nb: int, nh: int, optimal_return, rule: str) -> dict:
    """The row before selection: the baseline rates nb/|S| and nh/n, the adaptive columns NaN."""
    return {
        "domain": domain,
        "n_pairs": n,
        "state_bisimulation_rate": nb / S,
        "homomorphism_rate": nh / n,
        "adaptive_rate": _NAN,
        "adaptive_state_rate": _NAN,
        "adaptive_action_rate": _NAN,
        "adaptive_beta": _NAN,
        "adaptive_sweep": _NAN,
        "n_states": S,
        "n_actions": A,
        "n_bisimulation_blocks": nb,
        "n_homomorphism_components": nh,
        "adaptive_rung": _NAN,
        "adaptive_cost": _NAN,
        "adaptive_return": _NAN,
        "optimal_return": float(optimal_return),
        "source_beta": _NAN,
        "rule": rule,
        "note": "",
    }


def _nearest_final_beta_row(row: dict, adaptive_trace, fixed_rd, S: int, A: int, n: int, log) -> dict:
    """``rule='nearest_final_beta'``: the fixed row nearest the final beta, total 2^{I(X;Z)} / n."""
    if fixed_rd is None:
        raise ValueError("rule='nearest_final_beta' needs fixed_rd")
    fb = sel.nearest_final_beta_rule(adaptive_trace, fixed_rd, log=log)
    last = sel.final_checkpoint(adaptive_trace)
    r = projected_rates(fb["rd_row"], S, A, n)
    row.update(
        adaptive_rate=r["raw_total_rate"],
        adaptive_state_rate=r["state_rate"],
        adaptive_action_rate=r["action_rate"],
        adaptive_beta=fb["final_beta"],
        adaptive_sweep=fb["final_sweep"],
        source_beta=fb["fixed_beta"],
        adaptive_rung=_opt(last, "rung"),
        adaptive_cost=float(last["cost"]),
        adaptive_return=float(last["policy_return"]),
        note=f"final-beta rule: fixed row beta={fb['fixed_beta']:g}; total from raw I(X;Z)",
    )
    return row


def _selected_rd_row(beta: float, adaptive_rd, fixed_rd, nearest_fixed) -> tuple:
    """The RD row read at the selected rung's beta and its source beta: the rung's own adaptive fit,
    or the fixed row nearest beta (ties to the lower) when ``nearest_fixed``."""
    if not nearest_fixed:
        if adaptive_rd is None:
            raise ValueError("nearest_fixed=False needs adaptive_rd")
        return sel.rd_row_for_beta(adaptive_rd, beta, what="adaptive_rd"), beta
    if fixed_rd is None:
        raise ValueError("nearest_fixed=True needs fixed_rd")
    src = sel.nearest_fixed_beta(beta, fixed_rd["beta"].to_numpy())
    return sel.rd_row_for_beta(fixed_rd, src, what="fixed_rd"), src


def _first_optimal_row(row: dict, pick, rd_row, src: float, S: int, A: int, n: int, log) -> dict:
    """``rule='first_optimal'``: the projected split of ``rd_row`` at the first optimal checkpoint
    ``pick``, adaptive_rate = adaptive_state_rate x adaptive_action_rate."""
    beta = float(pick["beta"])
    r = projected_rates(rd_row, S, A, n)
    row.update(
        adaptive_rate=r["total_rate"],
        adaptive_state_rate=r["state_rate"],
        adaptive_action_rate=r["action_rate"],
        adaptive_beta=beta,
        adaptive_sweep=int(pick["sweep"]),
        source_beta=src,
        adaptive_rung=_opt(pick, "rung"),
        adaptive_cost=float(pick["cost"]),
        adaptive_return=float(pick["policy_return"]),
    )
    if log is not None:
        log(
            f"table1 {row['domain']}: first optimal checkpoint sweep {int(pick['sweep'])} beta {beta:g} -> "
            f"{r['total_rate']:.3f} = {r['state_rate']:.3f} x {r['action_rate']:.3f}"
        )
    return row


def _opt(row, key):
    return float(row[key]) if key in row and pd.notna(row[key]) else _NAN


def table1_frame(rows: Iterable[Mapping]) -> pd.DataFrame:
    """Table 1 from :func:`table1_row` dicts: :data:`TABLE1_COLUMNS` first, then the other keys."""
    df = pd.DataFrame(list(rows))
    missing = [c for c in TABLE1_COLUMNS if c not in df.columns]
    if missing:
        raise ValueError(f"table1 rows are missing column(s) {missing}")
    rest = [c for c in df.columns if c not in TABLE1_COLUMNS]
    return df[list(TABLE1_COLUMNS) + rest].reset_index(drop=True)


def table1_paper_layout(df: pd.DataFrame, digits: int = 3) -> pd.DataFrame:
    """Table 1 in the paper's layout (strings): Domain, |S|x|A|, State bisimulation, MDP homomorphism,
    Adaptive (state x action) as ``"0.318 = 0.368 x 0.864"``."""
    out = []
    for _, r in df.iterrows():
        out.append(
            {
                "Domain": PAPER_TABLE1_LABELS.get(r["domain"], str(r["domain"])),
                "|S|x|A|": str(int(r["n_pairs"])),
                "State bisimulation": format_number(r["state_bisimulation_rate"], digits),
                "MDP homomorphism": format_number(r["homomorphism_rate"], digits),
                "Adaptive (state x action)": (
                    f"{format_number(r['adaptive_rate'], digits)} = {format_number(r['adaptive_state_rate'], digits)} x "
                    f"{format_number(r['adaptive_action_rate'], digits)}"
                ),
            }
        )
    return pd.DataFrame(out)


def compare_table1_with_paper(df: pd.DataFrame, *, adaptive_tol: float = 0.005) -> pd.DataFrame:
    """Side by side with :data:`PAPER_TABLE1`: one row per (domain, quantity) with ``ours, paper,
    diff, criterion, ok``. Baseline columns must match to 3 decimals (``round(ours, 3) == paper``), the
    adaptive columns within ``adaptive_tol``."""
    rows = []
    for _, r in df.iterrows():
        paper = PAPER_TABLE1.get(r["domain"])
        if paper is None:
            continue
        for q, pv in paper.items():
            ours = float(r[q]) if pd.notna(r[q]) else _NAN
            if q in ("n_pairs",):
                ok, crit = ours == pv, "exact"
            elif q in ("state_bisimulation_rate", "homomorphism_rate"):
                ok, crit = math.isfinite(ours) and abs(round(ours, 3) - pv) < 1e-12, "3 decimals"
            else:
                ok, crit = math.isfinite(ours) and abs(ours - pv) <= adaptive_tol + 1e-12, f"|diff| <= {adaptive_tol:g}"
            rows.append(
                {
                    "domain": r["domain"],
                    "quantity": q,
                    "ours": ours,
                    "paper": pv,
                    "diff": ours - pv,
                    "criterion": crit,
                    "ok": bool(ok),
                }
            )
    return pd.DataFrame(rows, columns=["domain", "quantity", "ours", "paper", "diff", "criterion", "ok"])
