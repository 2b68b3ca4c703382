"""The SysAdmin scaling table and RD frontier behind Figure 2 (paper Sec. 6.2, Figure 2; App. G
"Scaling sweep"; docs/method.md#sysadmin-selection, docs/method.md#sysadmin-quantities, docs/method.md#choice-sysadmin-star).

For each ring size N: the reference return is the exact return of the final base checkpoint, the
selected checkpoint the first adaptive checkpoint in (cost, sweep) order whose return is at least
``fraction`` (0.99) x the reference. Its numbers are reported twice:

* the **nearest fixed row** (:data:`SCALING_COLUMNS`): the fixed-family RD row at the integer beta
  nearest the selected beta (ties to the lower), the published choice;
* the **rung in use** (:data:`IN_USE_COLUMNS`, prefix ``in_use_``): the adaptive rung actually in use
  at the selected checkpoint.

The **star** of Figure 2 and the selected numbers the comparison quotes are one of the two, chosen
by the ``star`` rule (config ``selection.sysadmin_star``: ``nearest_fixed`` or ``in_use``) and
written once, here, as :data:`STAR_COLUMNS` (``star_*``); the figure and the comparison read them.

Rates follow :mod:`rdabs.analysis.rates`: ``rate_bits`` is the raw I(X;Z), ``projected_bits`` the
projected sum, ``total_rate = 2^projected_bits / n``; normalised distortion = distortion / max d of
the metric in use.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping

import pandas as pd

from rdabs.analysis import selection as sel
from rdabs.analysis.rates import positive_int, projected_rates

__all__ = [
    "SCALING_COLUMNS",
    "IN_USE_COLUMNS",
    "STAR_COLUMNS",
    "STAR_QUANTITIES",
    "STAR_RULES",
    "sysadmin_scaling_row",
    "sysadmin_scaling_table",
    "rd_frontier_rows",
]

SCALING_COLUMNS = (
    "N",
    "n_states",
    "n_actions",
    "n_pairs",
    "reference_return",
    "selected_beta",
    "selected_sweep",
    "fixed_beta",
    "projected_bits",
    "state_bits",
    "action_bits",
    "total_rate",
    "state_rate",
    "action_rate",
    "normalised_distortion",
    "max_d",
)

IN_USE_COLUMNS = (
    "in_use_projected_bits",
    "in_use_state_bits",
    "in_use_action_bits",
    "in_use_total_rate",
    "in_use_state_rate",
    "in_use_action_rate",
    "in_use_normalised_distortion",
)

#: The quantities of a star (Figure 2 panels B and C).
STAR_QUANTITIES = ("total_rate", "state_rate", "action_rate", "normalised_distortion")

#: ``star`` (the rule), ``star_beta`` (beta of the row it reads) and ``star_<q>`` for each q of
#: :data:`STAR_QUANTITIES`.
STAR_COLUMNS = ("star", "star_beta") + tuple(f"star_{q}" for q in STAR_QUANTITIES)

#: Values of ``star`` (and of the config key ``selection.sysadmin_star``); the first is the published one.
STAR_RULES = ("nearest_fixed", "in_use")

_NAN = float("nan")


def _check_max_d(max_d) -> float:
    try:
        v = float(max_d)
    except (TypeError, ValueError):
        raise ValueError(f"max_d must be a positive finite number, got {max_d!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise ValueError(f"max_d must be a positive finite number, got {max_d!r}")
    return v


def sysadmin_scaling_row(
    N: int,
    *,
    n_states: int,
    n_actions: int,
    n_choices: int | None = None,
    adaptive_trace: pd.DataFrame,
    fixed_rd: pd.DataFrame,
    adaptive_rd: pd.DataFrame | None,
    max_d: float,
    reference_return: float | None = None,
    base_trace: pd.DataFrame | None = None,
    fraction: float = 0.99,
    star: str = "nearest_fixed",
    log: Callable[[str], None] | None = None,
) -> dict:
    """One row of ``sysadmin_scaling.csv`` (module docstring).

    ``n_states``, ``n_actions``, ``n_choices``: the ring's size as its ``mdp`` artifact records it
    (never recomputed from ``N``; ``n_choices`` defaults to ``n_states * n_actions``). The reference is ``reference_return`` or, if not given, the final base checkpoint's return
    (:func:`rdabs.analysis.selection.reference_return`). ``adaptive_rd`` holds the RD rows of the
    adaptive ladder (None: the ``in_use_*`` columns are NaN, and ``star='in_use'`` is refused).

    Besides :data:`SCALING_COLUMNS`, :data:`IN_USE_COLUMNS` and :data:`STAR_COLUMNS` the row has
    ``selected_return, selected_cost, selected_rung, threshold, rate_bits, distortion, n_active``
    (nearest fixed row), ``in_use_beta, in_use_rate_bits, in_use_distortion, in_use_n_active`` and
    ``note``. No qualifying checkpoint -> NaN numbers and a ``note`` saying so (no exception).
    """
    N = positive_int(N, "N")
    if N < 2:
        raise ValueError(f"N must be >= 2, got {N}")
    if star not in STAR_RULES:
        raise ValueError(f"star must be one of {list(STAR_RULES)}, got {star!r}")
    if star == "in_use" and adaptive_rd is None:
        raise ValueError("star='in_use' needs adaptive_rd (the RD rows of the adaptive ladder)")
    S, A = positive_int(n_states, "n_states"), positive_int(n_actions, "n_actions")
    n = S * A if n_choices is None else positive_int(n_choices, "n_choices")
    max_d = _check_max_d(max_d)
    if reference_return is None:
        if base_trace is None:
            raise ValueError("give reference_return or base_trace")
        reference_return = sel.reference_return(base_trace)
    ref = float(reference_return)
    row = _empty_row(N, S, A, n, ref, max_d, star, fraction)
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
    r = _nearest_fixed_columns(row, pick, beta, fb, fixed_rd, S, A, n, max_d)
    if adaptive_rd is not None:
        _in_use_columns(row, beta, adaptive_rd, S, A, n, max_d)
    prefix = "in_use_" if star == "in_use" else ""
    row["star_beta"] = row[f"{prefix}beta" if prefix else "fixed_beta"]
    for q in STAR_QUANTITIES:
        row[f"star_{q}"] = row[prefix + q]
    if log is not None:
        log(
            f"sysadmin N={N}: selected sweep {int(pick['sweep'])} beta {beta:g} -> fixed beta {fb:g}, "
            f"total {r['total_rate']:.3f} = {r['state_rate']:.3f} x {r['action_rate']:.3f}; "
            f"star ({star}) at beta {row['star_beta']:g}"
        )
    return row


def _empty_row(N: int, S: int, A: int, n: int, ref: float, max_d: float, star: str, fraction: float) -> dict:
    """The row before selection: sizes, reference return and threshold ``fraction x ref``, the rest NaN."""
    row = {c: _NAN for c in SCALING_COLUMNS + IN_USE_COLUMNS + STAR_COLUMNS}
    row.update(N=N, n_states=S, n_actions=A, n_pairs=n, reference_return=ref, max_d=max_d, star=star)
    row.update(
        selected_return=_NAN,
        selected_cost=_NAN,
        selected_rung=_NAN,
        threshold=fraction * ref,
        rate_bits=_NAN,
        distortion=_NAN,
        n_active=_NAN,
        in_use_beta=_NAN,
        in_use_rate_bits=_NAN,
        in_use_distortion=_NAN,
        in_use_n_active=_NAN,
        note="",
    )
    return row


def _nearest_fixed_columns(row: dict, pick, beta: float, fb: float, fixed_rd, S: int, A: int, n: int, max_d: float):
    """Fill the selected checkpoint ``pick`` and the fixed row at beta ``fb`` nearest its beta (the
    published numbers: projected rates, eps / max D); returns that row's projected rates."""
    frow = sel.rd_row_for_beta(fixed_rd, fb, what="fixed_rd")
    r = projected_rates(frow, S, A, n)
    row.update(
        selected_beta=beta,
        selected_sweep=int(pick["sweep"]),
        fixed_beta=fb,
        selected_return=float(pick["policy_return"]),
        selected_cost=float(pick["cost"]),
        selected_rung=float(pick["rung"]) if "rung" in pick and pd.notna(pick["rung"]) else _NAN,
        projected_bits=r["projected_bits"],
        state_bits=r["state_bits"],
        action_bits=r["action_bits"],
        total_rate=r["total_rate"],
        state_rate=r["state_rate"],
        action_rate=r["action_rate"],
        rate_bits=r["rate_bits"],
        distortion=float(frow["distortion"]),
        normalised_distortion=float(frow["distortion"]) / max_d,
        n_active=float(frow["n_active"]) if "n_active" in frow else _NAN,
    )
    return r


def _in_use_columns(row: dict, beta: float, adaptive_rd, S: int, A: int, n: int, max_d: float) -> None:
    """Fill the ``in_use_*`` columns from the adaptive rung at the selected beta."""
    arow = sel.rd_row_for_beta(adaptive_rd, beta, what="adaptive_rd")
    q = projected_rates(arow, S, A, n)
    row.update(
        in_use_beta=beta,
        in_use_projected_bits=q["projected_bits"],
        in_use_state_bits=q["state_bits"],
        in_use_action_bits=q["action_bits"],
        in_use_total_rate=q["total_rate"],
        in_use_state_rate=q["state_rate"],
        in_use_action_rate=q["action_rate"],
        in_use_rate_bits=q["rate_bits"],
        in_use_distortion=float(arow["distortion"]),
        in_use_normalised_distortion=float(arow["distortion"]) / max_d,
        in_use_n_active=float(arow["n_active"]) if "n_active" in arow else _NAN,
    )


def sysadmin_scaling_table(rows: Iterable[Mapping]) -> pd.DataFrame:
    """Scaling table sorted by N: :data:`SCALING_COLUMNS`, :data:`IN_USE_COLUMNS`,
    :data:`STAR_COLUMNS`, then the rest."""
    df = pd.DataFrame(list(rows))
    first = list(SCALING_COLUMNS + IN_USE_COLUMNS + STAR_COLUMNS)
    missing = [c for c in first if c not in df.columns]
    if missing:
        raise ValueError(f"scaling rows are missing column(s) {missing}")
    df = df[first + [c for c in df.columns if c not in first]]
    return df.sort_values("N", kind="mergesort").reset_index(drop=True)


def rd_frontier_rows(
    N: int,
    fixed_rd: pd.DataFrame,
    max_d: float,
    *,
    n_states: int,
    n_actions: int,
    n_choices: int | None = None,
    selected_fixed_beta: float | None = None,
) -> pd.DataFrame:
    """Full RD frontier of the fixed family for one N (Figure 2B): one row per beta with ``N, beta,
    distortion, normalised_distortion, projected_bits, rate_bits, state_bits, action_bits,
    effective_size (= 2^projected_bits), total_rate, state_rate, action_rate, n_active, selected``
    (True on the row at ``selected_fixed_beta``, the nearest fixed row of the selected checkpoint)
    and ``max_d``. ``n_states``, ``n_actions``: the ring's size from its ``mdp`` artifact."""
    N = positive_int(N, "N")
    S = positive_int(n_states, "n_states")
    A = positive_int(n_actions, "n_actions")
    n = S * A if n_choices is None else positive_int(n_choices, "n_choices")
    max_d = _check_max_d(max_d)
    sel.require_columns(fixed_rd, ["beta", "distortion", "state_bits_projected", "action_bits_projected"], "fixed_rd")
    rows = []
    for _, fr in fixed_rd.sort_values("beta", kind="mergesort").iterrows():
        r = projected_rates(fr, S, A, n)
        rows.append(
            {
                "N": N,
                "beta": float(fr["beta"]),
                "distortion": float(fr["distortion"]),
                "normalised_distortion": float(fr["distortion"]) / max_d,
                "projected_bits": r["projected_bits"],
                "rate_bits": r["rate_bits"],
                "state_bits": r["state_bits"],
                "action_bits": r["action_bits"],
                "effective_size": 2.0 ** r["projected_bits"],
                "total_rate": r["total_rate"],
                "state_rate": r["state_rate"],
                "action_rate": r["action_rate"],
                "n_active": float(fr["n_active"]) if "n_active" in fr else _NAN,
                "selected": bool(
                    selected_fixed_beta is not None
                    and math.isfinite(selected_fixed_beta)
                    and abs(float(fr["beta"]) - selected_fixed_beta) <= sel.BETA_ATOL
                ),
                "max_d": max_d,
            }
        )
    return pd.DataFrame(rows)
