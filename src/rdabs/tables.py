"""Assembly of Table 1, the SysAdmin scaling table, the RD-frontier rows and Markdown rendering
(paper Sec. 6, App. G; docs/method.md#information, docs/method.md#table1-selection, docs/method.md#table1-evidence, docs/method.md#sysadmin-selection, docs/method.md#sysadmin-quantities, docs/method.md#choice-sysadmin-star, docs/method.md#choice-table1-point).

Inputs (pure DataFrames / numbers, no I/O):

* a **trace**: one row per checkpoint with columns ``sweep, beta, stage, cost, policy_return`` (and the
  other trace columns, unused here); the adaptive trace has an extra first row ``sweep = -1``;
* **RD fits**: one row per beta with ``beta, distortion, rate_bits, state_bits_projected,
  action_bits_projected, n_active``. ``rate_bits`` is read as the **raw** code rate I(X;Z) (docs/method.md#information);
  the decoder-projected sum ``state_bits_projected + action_bits_projected`` is computed here.

Rates (docs/method.md#information, docs/method.md#sysadmin-quantities): state fraction ``2^{state bits} / |S|``, action fraction ``2^{action bits} /
|A|``, total ``2^{state bits + action bits} / n`` (= their product).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence

import numpy as np
import pandas as pd

from . import selection as sel

__all__ = [
    "TABLE1_COLUMNS",
    "SCALING_COLUMNS",
    "IN_USE_COLUMNS",
    "PAPER_TABLE1",
    "PAPER_TABLE2",
    "projected_rates",
    "table1_row",
    "table1",
    "table1_paper_layout",
    "compare_table1_with_paper",
    "sysadmin_scaling_row",
    "sysadmin_scaling_table",
    "rd_frontier_rows",
    "compare_table2_with_paper",
    "table2_markdown",
    "to_markdown",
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

SCALING_COLUMNS = (
    "N",
    "n_states",
    "n_actions",
    "n_pairs",
    "reference_return",
    "selected_beta",
    "selected_sweep",
    "fixed_beta",
    "rate_bits",
    "state_bits",
    "action_bits",
    "total_rate",
    "state_rate",
    "action_rate",
    "normalised_distortion",
    "max_d",
)

IN_USE_COLUMNS = (
    "in_use_rate_bits",
    "in_use_state_bits",
    "in_use_action_bits",
    "in_use_total_rate",
    "in_use_state_rate",
    "in_use_action_rate",
    "in_use_normalised_distortion",
)

#: The paper's Table 1 (Sec. 6.1).
PAPER_TABLE1 = {
    "four_rooms": dict(
        n_pairs=1664,
        state_bisimulation_rate=1.0,
        homomorphism_rate=0.952,
        adaptive_rate=0.318,
        adaptive_state_rate=0.368,
        adaptive_action_rate=0.864,
    ),
    "taxi": dict(
        n_pairs=3006,
        state_bisimulation_rate=1.0,
        homomorphism_rate=0.333,
        adaptive_rate=0.159,
        adaptive_state_rate=0.665,
        adaptive_action_rate=0.239,
    ),
    "doorkey": dict(
        n_pairs=1165,
        state_bisimulation_rate=1.0,
        homomorphism_rate=0.201,
        adaptive_rate=0.133,
        adaptive_state_rate=0.373,
        adaptive_action_rate=0.357,
    ),
}

#: The paper's Table 2 (Sec. 6.2): (side, factor id, label, bits, relevance), in the paper's order.
PAPER_TABLE2 = (
    ("state", "triplet_hist", "Triplet hist.", 1.196, 0.442),
    ("state", "pair_hist", "Pair hist.", 1.153, 0.447),
    ("state", "failed_count", "Failed count", 0.968, 0.466),
    ("state", "max_fail_run", "Max fail run", 0.818, 0.402),
    ("action", "target_5bit", "Target 5-bit", 0.430, 0.156),
    ("action", "target_run_size", "Target run size", 0.301, 0.155),
    ("action", "target_index", "Target index", 0.289, 0.140),
    ("action", "isolated_target", "Isolated target", 0.205, 0.180),
)

_NAN = float("nan")


def _pos_int(v, what: str) -> int:
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v <= 0:
        raise ValueError(f"{what} must be a positive integer, got {v!r}")
    return int(v)


def projected_rates(rd_row, n_states: int, n_actions: int) -> dict:
    """Projected-split diagnostics of one RD row (docs/method.md#information, docs/method.md#sysadmin-quantities).

    Returns ``state_bits, action_bits, rate_bits`` (= projected sum), ``raw_rate_bits`` (the row's
    ``rate_bits`` if present), ``state_rate = 2^state_bits / |S|``, ``action_rate = 2^action_bits /
    |A|``, ``total_rate = 2^rate_bits / n`` and ``raw_total_rate = 2^raw / n``.
    """
    S = _pos_int(n_states, "n_states")
    A = _pos_int(n_actions, "n_actions")
    for c in ("state_bits_projected", "action_bits_projected"):
        if c not in rd_row:
            raise ValueError(f"rd row is missing {c!r}; has {list(rd_row.keys())}")
    sb = float(rd_row["state_bits_projected"])
    ab = float(rd_row["action_bits_projected"])
    raw = float(rd_row["rate_bits"]) if "rate_bits" in rd_row else _NAN
    return {
        "state_bits": sb,
        "action_bits": ab,
        "rate_bits": sb + ab,
        "raw_rate_bits": raw,
        "state_rate": 2.0**sb / S,
        "action_rate": 2.0**ab / A,
        "total_rate": 2.0 ** (sb + ab) / (S * A),
        "raw_total_rate": 2.0**raw / (S * A) if math.isfinite(raw) else _NAN,
    }


# ----------------------------------------------------------------------------------------------
# Table 1
# ----------------------------------------------------------------------------------------------


def _count(v, what: str) -> int:
    if v is None:
        raise ValueError(f"{what} is required")
    if np.isscalar(v):
        return _pos_int(v, what)
    return int(np.unique(np.asarray(v)).size)


def table1_row(
    domain: str,
    *,
    n_states: int,
    n_actions: int,
    bisimulation,
    homomorphism,
    adaptive_trace: pd.DataFrame,
    optimal_return: float,
    adaptive_rd: pd.DataFrame | None = None,
    fixed_rd: pd.DataFrame | None = None,
    rule: str = "first_optimal",
    stage_source: str = "adaptive_family",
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
        with return >= optimal - tol; its stage's projected split. ``'final_beta'`` (option 13,
        non-default): the fixed row nearest the adaptive run's final beta, total from the raw I(X;Z).
    stage_source : for ``'first_optimal'``: ``'adaptive_family'`` (default, the stage's own adaptive
        fit) or ``'nearest_fixed'`` (the fixed row nearest the stage's beta, ties to the lower beta).

    Returns a dict with :data:`TABLE1_COLUMNS` plus ``n_states, n_actions, n_bisimulation_blocks,
    n_homomorphism_components, adaptive_stage, adaptive_cost, adaptive_return, optimal_return,
    source_beta, rule, note``. If no checkpoint qualifies the adaptive columns are NaN and ``note`` says
    so (no exception).
    """
    S = _pos_int(n_states, "n_states")
    A = _pos_int(n_actions, "n_actions")
    n = S * A
    nb = _count(bisimulation, "bisimulation")
    nh = _count(homomorphism, "homomorphism")
    if rule not in ("first_optimal", "final_beta"):
        raise ValueError(f"rule must be 'first_optimal' or 'final_beta', got {rule!r}")
    if stage_source not in ("adaptive_family", "nearest_fixed"):
        raise ValueError(f"stage_source must be 'adaptive_family' or 'nearest_fixed', got {stage_source!r}")
    row = {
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
        "adaptive_stage": _NAN,
        "adaptive_cost": _NAN,
        "adaptive_return": _NAN,
        "optimal_return": float(optimal_return),
        "source_beta": _NAN,
        "rule": rule,
        "note": "",
    }
    if rule == "final_beta":
        if fixed_rd is None:
            raise ValueError("rule='final_beta' needs fixed_rd")
        fb = sel.final_beta_rule(adaptive_trace, fixed_rd, log=log)
        last = sel.final_checkpoint(adaptive_trace)
        r = projected_rates(fb["rd_row"], S, A)
        row.update(
            adaptive_rate=r["raw_total_rate"],
            adaptive_state_rate=r["state_rate"],
            adaptive_action_rate=r["action_rate"],
            adaptive_beta=fb["final_beta"],
            adaptive_sweep=fb["final_sweep"],
            source_beta=fb["fixed_beta"],
            adaptive_stage=_opt(last, "stage"),
            adaptive_cost=float(last["cost"]),
            adaptive_return=float(last["policy_return"]),
            note=f"final-beta rule: fixed row beta={fb['fixed_beta']:g}; total from raw I(X;Z)",
        )
        return row
    pick = sel.first_optimal_checkpoint(adaptive_trace, optimal_return, tol)
    if pick is None:
        best = pd.to_numeric(adaptive_trace["policy_return"], errors="coerce").max()
        row["note"] = (
            f"no adaptive checkpoint reaches the optimal return {optimal_return:.9g} - {tol:g} (best {best:.9g})"
        )
        if log is not None:
            log(f"table1 {domain}: {row['note']}")
        return row
    beta = float(pick["beta"])
    if stage_source == "adaptive_family":
        if adaptive_rd is None:
            raise ValueError("stage_source='adaptive_family' needs adaptive_rd")
        rd_row = sel.rd_row_for_beta(adaptive_rd, beta, what="adaptive_rd")
        src = beta
    else:
        if fixed_rd is None:
            raise ValueError("stage_source='nearest_fixed' needs fixed_rd")
        src = sel.nearest_fixed_beta(beta, fixed_rd["beta"].to_numpy())
        rd_row = sel.rd_row_for_beta(fixed_rd, src, what="fixed_rd")
    r = projected_rates(rd_row, S, A)
    row.update(
        adaptive_rate=r["total_rate"],
        adaptive_state_rate=r["state_rate"],
        adaptive_action_rate=r["action_rate"],
        adaptive_beta=beta,
        adaptive_sweep=int(pick["sweep"]),
        source_beta=src,
        adaptive_stage=_opt(pick, "stage"),
        adaptive_cost=float(pick["cost"]),
        adaptive_return=float(pick["policy_return"]),
    )
    if log is not None:
        log(
            f"table1 {domain}: first optimal checkpoint sweep {int(pick['sweep'])} beta {beta:g} -> "
            f"{r['total_rate']:.3f} = {r['state_rate']:.3f} x {r['action_rate']:.3f}"
        )
    return row


def _opt(row, key):
    return float(row[key]) if key in row and pd.notna(row[key]) else _NAN


def table1(rows: Iterable[Mapping], *, extras: bool = True) -> pd.DataFrame:
    """Table 1 from :func:`table1_row` dicts; :data:`TABLE1_COLUMNS` first (only those if not
    ``extras``)."""
    df = pd.DataFrame(list(rows))
    missing = [c for c in TABLE1_COLUMNS if c not in df.columns]
    if missing:
        raise ValueError(f"table1 rows are missing column(s) {missing}")
    rest = [c for c in df.columns if c not in TABLE1_COLUMNS] if extras else []
    return df[list(TABLE1_COLUMNS) + rest].reset_index(drop=True)


_DOMAIN_LABEL = {"four_rooms": "FourRooms", "taxi": "Taxi", "doorkey": "DoorKey"}


def _fmt(v, digits: int = 3) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "n/a"
    return f"{float(v):.{digits}f}"


def table1_paper_layout(df: pd.DataFrame, digits: int = 3) -> pd.DataFrame:
    """Table 1 in the paper's layout (strings): Domain, |S|x|A|, State bisimulation, MDP homomorphism,
    Adaptive (state x action) as ``"0.318 = 0.368 x 0.864"``."""
    out = []
    for _, r in df.iterrows():
        out.append(
            {
                "Domain": _DOMAIN_LABEL.get(r["domain"], str(r["domain"])),
                "|S|x|A|": str(int(r["n_pairs"])),
                "State bisimulation": _fmt(r["state_bisimulation_rate"], digits),
                "MDP homomorphism": _fmt(r["homomorphism_rate"], digits),
                "Adaptive (state x action)": (
                    f"{_fmt(r['adaptive_rate'], digits)} = {_fmt(r['adaptive_state_rate'], digits)} x "
                    f"{_fmt(r['adaptive_action_rate'], digits)}"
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


# ----------------------------------------------------------------------------------------------
# SysAdmin scaling
# ----------------------------------------------------------------------------------------------


def sysadmin_scaling_row(
    N: int,
    *,
    adaptive_trace: pd.DataFrame,
    fixed_rd: pd.DataFrame,
    adaptive_rd: pd.DataFrame | None,
    max_d: float,
    reference_return: float | None = None,
    base_trace: pd.DataFrame | None = None,
    fraction: float = 0.99,
    log: Callable[[str], None] | None = None,
) -> dict:
    """One row of ``sysadmin_scaling.csv`` (docs/method.md#sysadmin-selection, docs/method.md#sysadmin-quantities).

    The reference is ``reference_return`` or, if not given, the final base checkpoint's return
    (:func:`rdabs.selection.reference_return`). The selected checkpoint is the first adaptive row in
    (cost, sweep) order with return >= ``fraction`` x reference. Published numbers (option 12, paper
    profile): the fixed-family row at the nearest integer beta (ties to the lower), columns
    :data:`SCALING_COLUMNS`. In-use numbers: the adaptive rung actually in use at that checkpoint,
    columns :data:`IN_USE_COLUMNS` (NaN if ``adaptive_rd`` is None).

    ``rate_bits`` is the projected sum (docs/method.md#sysadmin-quantities); ``raw_rate_bits`` keeps the RD row's raw I(X;Z).
    Normalised distortion = distortion / ``max_d``. No qualifying checkpoint -> NaN and a ``note``.
    """
    N = _pos_int(N, "N")
    if N < 2:
        raise ValueError(f"N must be >= 2, got {N}")
    S, A = 2**N, N + 1
    if not (math.isfinite(max_d) and max_d > 0):
        raise ValueError(f"max_d must be a positive finite number, got {max_d!r}")
    if reference_return is None:
        if base_trace is None:
            raise ValueError("give reference_return or base_trace")
        reference_return = sel.reference_return(base_trace)
    ref = float(reference_return)
    row = {c: _NAN for c in SCALING_COLUMNS + IN_USE_COLUMNS}
    row.update(N=N, n_states=S, n_actions=A, n_pairs=S * A, reference_return=ref, max_d=float(max_d))
    row.update(
        selected_return=_NAN,
        selected_cost=_NAN,
        selected_stage=_NAN,
        threshold=fraction * ref,
        raw_rate_bits=_NAN,
        distortion=_NAN,
        n_active=_NAN,
        in_use_beta=_NAN,
        in_use_raw_rate_bits=_NAN,
        in_use_distortion=_NAN,
        in_use_n_active=_NAN,
        note="",
    )
    pick = sel.near_optimal_checkpoint(adaptive_trace, ref, fraction)
    if pick is None:
        best = pd.to_numeric(adaptive_trace["policy_return"], errors="coerce").max()
        row["note"] = (
            f"no adaptive checkpoint reaches {fraction:g} x reference = {fraction * ref:.9g} (best {best:.9g})"
        )
        if log is not None:
            log(f"sysadmin N={N}: {row['note']}")
        return row
    beta = float(pick["beta"])
    fb = sel.nearest_fixed_beta(beta, fixed_rd["beta"].to_numpy())
    frow = sel.rd_row_for_beta(fixed_rd, fb, what="fixed_rd")
    r = projected_rates(frow, S, A)
    row.update(
        selected_beta=beta,
        selected_sweep=int(pick["sweep"]),
        fixed_beta=fb,
        selected_return=float(pick["policy_return"]),
        selected_cost=float(pick["cost"]),
        selected_stage=_opt(pick, "stage"),
        rate_bits=r["rate_bits"],
        state_bits=r["state_bits"],
        action_bits=r["action_bits"],
        total_rate=r["total_rate"],
        state_rate=r["state_rate"],
        action_rate=r["action_rate"],
        raw_rate_bits=r["raw_rate_bits"],
        distortion=float(frow["distortion"]),
        normalised_distortion=float(frow["distortion"]) / float(max_d),
        n_active=float(frow["n_active"]) if "n_active" in frow else _NAN,
    )
    if adaptive_rd is not None:
        arow = sel.rd_row_for_beta(adaptive_rd, beta, what="adaptive_rd")
        q = projected_rates(arow, S, A)
        row.update(
            in_use_beta=beta,
            in_use_rate_bits=q["rate_bits"],
            in_use_state_bits=q["state_bits"],
            in_use_action_bits=q["action_bits"],
            in_use_total_rate=q["total_rate"],
            in_use_state_rate=q["state_rate"],
            in_use_action_rate=q["action_rate"],
            in_use_raw_rate_bits=q["raw_rate_bits"],
            in_use_distortion=float(arow["distortion"]),
            in_use_normalised_distortion=float(arow["distortion"]) / float(max_d),
            in_use_n_active=float(arow["n_active"]) if "n_active" in arow else _NAN,
        )
    if log is not None:
        log(
            f"sysadmin N={N}: selected sweep {int(pick['sweep'])} beta {beta:g} -> fixed beta {fb:g}, "
            f"total {r['total_rate']:.3f} = {r['state_rate']:.3f} x {r['action_rate']:.3f}"
        )
    return row


def sysadmin_scaling_table(rows: Iterable[Mapping]) -> pd.DataFrame:
    """Scaling table sorted by N: :data:`SCALING_COLUMNS`, then :data:`IN_USE_COLUMNS`, then the rest."""
    df = pd.DataFrame(list(rows))
    missing = [c for c in SCALING_COLUMNS + IN_USE_COLUMNS if c not in df.columns]
    if missing:
        raise ValueError(f"scaling rows are missing column(s) {missing}")
    first = list(SCALING_COLUMNS + IN_USE_COLUMNS)
    df = df[first + [c for c in df.columns if c not in first]]
    return df.sort_values("N", kind="mergesort").reset_index(drop=True)


def rd_frontier_rows(
    N: int,
    fixed_rd: pd.DataFrame,
    max_d: float,
    *,
    selected_fixed_beta: float | None = None,
    n_states: int | None = None,
    n_actions: int | None = None,
) -> pd.DataFrame:
    """Full RD frontier of the fixed family for one N (Figure 2B): one row per beta with ``N, beta,
    distortion, normalised_distortion, rate_bits`` (projected sum), ``raw_rate_bits, state_bits,
    action_bits, effective_size (= 2^rate_bits), total_rate, state_rate, action_rate, n_active,
    selected`` (True on the star's row). ``n_states``/``n_actions`` default to the SysAdmin sizes."""
    N = _pos_int(N, "N")
    S = 2**N if n_states is None else _pos_int(n_states, "n_states")
    A = N + 1 if n_actions is None else _pos_int(n_actions, "n_actions")
    if not (math.isfinite(max_d) and max_d > 0):
        raise ValueError(f"max_d must be a positive finite number, got {max_d!r}")
    sel._require(fixed_rd, ["beta", "distortion", "state_bits_projected", "action_bits_projected"], "fixed_rd")
    rows = []
    for _, fr in fixed_rd.sort_values("beta", kind="mergesort").iterrows():
        r = projected_rates(fr, S, A)
        rows.append(
            {
                "N": N,
                "beta": float(fr["beta"]),
                "distortion": float(fr["distortion"]),
                "normalised_distortion": float(fr["distortion"]) / float(max_d),
                "rate_bits": r["rate_bits"],
                "raw_rate_bits": r["raw_rate_bits"],
                "state_bits": r["state_bits"],
                "action_bits": r["action_bits"],
                "effective_size": 2.0 ** r["rate_bits"],
                "total_rate": r["total_rate"],
                "state_rate": r["state_rate"],
                "action_rate": r["action_rate"],
                "n_active": float(fr["n_active"]) if "n_active" in fr else _NAN,
                "selected": bool(
                    selected_fixed_beta is not None
                    and math.isfinite(selected_fixed_beta)
                    and abs(float(fr["beta"]) - selected_fixed_beta) <= sel.BETA_ATOL
                ),
            }
        )
    return pd.DataFrame(rows)


# ----------------------------------------------------------------------------------------------
# Table 2 helpers
# ----------------------------------------------------------------------------------------------


def compare_table2_with_paper(summary: pd.DataFrame) -> pd.DataFrame:
    """Side by side of :func:`rdabs.probes.table2_summary` output and :data:`PAPER_TABLE2`: per side and
    rank, the paper's factor/bits/relevance next to ours, plus ours for the paper's factor if it is
    a different rank (``bits_diff`` compares the same rank)."""
    rows = []
    for side in ("state", "action"):
        paper = [p for p in PAPER_TABLE2 if p[0] == side]
        for rank, (_, pid, plabel, pbits, prel) in enumerate(paper, start=1):
            ours = summary[summary["rank"] == rank]
            o = ours.iloc[0] if len(ours) else None
            rows.append(
                {
                    "side": side,
                    "rank": rank,
                    "paper_factor": plabel,
                    "paper_bits": pbits,
                    "paper_relevance": prel,
                    "our_factor": o[f"{side}_factor"] if o is not None else np.nan,
                    "our_bits": float(o[f"{side}_bits"]) if o is not None else _NAN,
                    "our_relevance": float(o[f"{side}_relevance"]) if o is not None else _NAN,
                    "same_factor": bool(o is not None and o[f"{side}_id"] == pid),
                    "bits_diff": (float(o[f"{side}_bits"]) - pbits) if o is not None else _NAN,
                    "relevance_diff": (float(o[f"{side}_relevance"]) - prel) if o is not None else _NAN,
                }
            )
    return pd.DataFrame(rows)


def table2_markdown(summary: pd.DataFrame, digits: int = 3) -> str:
    """The paper's Table 2 layout (Factor, Type, Bits, Relevance | Factor, Type, Bits, Relevance) as
    Markdown from :func:`rdabs.probes.table2_summary` output."""
    headers = ["Factor", "Type", "Bits", "Relevance", "Factor", "Type", "Bits", "Relevance"]
    body = []
    for _, r in summary.iterrows():
        line = []
        for side, typ in (("state", "State"), ("action", "Action")):
            f = r[f"{side}_factor"]
            if isinstance(f, str):
                line += [f, typ, _fmt(r[f"{side}_bits"], digits), _fmt(r[f"{side}_relevance"], digits)]
            else:
                line += ["", "", "", ""]
        body.append(line)
    return _render(headers, body, ["l", "l", "r", "r", "l", "l", "r", "r"])


# ----------------------------------------------------------------------------------------------
# Markdown
# ----------------------------------------------------------------------------------------------


def _cell(v, digits: int, fmt: str | None, na: str) -> str:
    if v is None:
        return na
    if isinstance(v, (bool, np.bool_)):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return fmt.format(v) if fmt else str(int(v))
    if isinstance(v, (float, np.floating)):
        if not math.isfinite(float(v)):
            return na
        if fmt:
            return fmt.format(float(v))
        return f"{float(v):.{digits}f}"
    try:
        if pd.isna(v):
            return na
    except (TypeError, ValueError):
        pass
    return str(v)


def _escape(s: str) -> str:
    return s.replace("|", "\\|").replace("\n", " ")


def _render(headers: Sequence[str], body: Sequence[Sequence[str]], align: Sequence[str]) -> str:
    headers = [_escape(str(h)) for h in headers]
    body = [[_escape(c) for c in r] for r in body]
    widths = [max([len(h)] + [len(r[j]) for r in body] + [3]) for j, h in enumerate(headers)]

    def line(cells, is_header=False):
        out = []
        for j, c in enumerate(cells):
            out.append(c.ljust(widths[j]) if (align[j] == "l" or is_header) else c.rjust(widths[j]))
        return "| " + " | ".join(out) + " |"

    sep = (
        "| "
        + " | ".join(("-" * (widths[j] - 1) + ":") if align[j] == "r" else "-" * widths[j] for j in range(len(headers)))
        + " |"
    )
    return "\n".join([line(headers, True), sep] + [line(r) for r in body]) + "\n"


def to_markdown(
    df: pd.DataFrame, *, digits: int = 3, formats: Mapping[str, str] | None = None, na: str = "n/a", index: bool = False
) -> str:
    """Render a DataFrame as a GitHub-flavoured Markdown pipe table (no tabulate dependency).

    Floats get ``digits`` decimals unless ``formats[col]`` (a ``str.format`` pattern such as
    ``"{:.4f}"``) is given; NaN/None -> ``na``; booleans -> true/false; ``|`` in cells is escaped.
    Numeric columns are right-aligned.
    """
    if not isinstance(df, pd.DataFrame):
        raise ValueError(f"df must be a pandas DataFrame, got {type(df).__name__}")
    formats = dict(formats or {})
    d = df.reset_index() if index else df
    headers = [str(c) for c in d.columns]
    align = [
        "r" if (pd.api.types.is_numeric_dtype(d[c]) and not pd.api.types.is_bool_dtype(d[c])) else "l"
        for c in d.columns
    ]
    body = []
    for row in d.itertuples(index=False, name=None):
        body.append([_cell(v, digits, formats.get(str(c)), na) for c, v in zip(d.columns, row)])
    return _render(headers, body, align)
