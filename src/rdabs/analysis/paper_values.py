"""The published numbers the reproduction is compared with, in one place.

* :data:`PAPER_TABLE1` - the paper's Table 1 ("Compression diagnostics", Sec. 6.1): per domain the
  number of state-action pairs, the state-bisimulation and MDP-homomorphism rates and the adaptive
  rate with its state and action factors (``0.318 = 0.368 x 0.864``), all normalised as in the
  table's caption.
* :data:`PAPER_TABLE1_LABELS` - the domain names as that table prints them.
* :data:`PAPER_TABLE2` - the paper's Table 2 ("Representative SysAdmin factor probes", Sec. 6.2):
  the four state and four action representatives with their mean raw mutual information (bits) and
  mean relevance over N = 2..7, in the paper's order.
* :data:`SYSADMIN_MAX_D` - ``max_{x,y} d(x, y)`` of the SysAdmin metric for N = 2, 3, 4: the
  normaliser of the distortion axis of Figure 2 (paper App. G, "Scaling sweep"). These values are
  not printed in the paper; they are those of the metric behind the published Figure 2 (the 40th
  Picard iterate from rho = 0).

Every other module (tables, comparison, investigations, tests) reads the published values from
here.
"""

from __future__ import annotations

__all__ = [
    "PAPER_TABLE1",
    "PAPER_TABLE1_LABELS",
    "PAPER_TABLE2",
    "SYSADMIN_MAX_D",
    "TABLE1_SPLIT_DIFFERS",
    "table2_entries",
]

#: The paper's Table 1 (Sec. 6.1), keyed by domain id.
PAPER_TABLE1: dict[str, dict[str, float]] = {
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

#: Domain names as the paper's Table 1 prints them, keyed by domain id.
PAPER_TABLE1_LABELS: dict[str, str] = {"four_rooms": "FourRooms", "taxi": "Taxi", "doorkey": "DoorKey"}

#: The rows of the published Table 1 whose adaptive state/action split the `paper` variant does not
#: reproduce (docs/findings.md; studied by the investigations table1_split_ties and table1_warm_mode).
TABLE1_SPLIT_DIFFERS: tuple[str, ...] = ("taxi", "doorkey")

#: The paper's Table 2 (Sec. 6.2): ``(side, factor id, label, bits, relevance)`` in the paper's
#: order (rank 1..4 per side). Factor ids are those of :data:`rdabs.analysis.factor_probes.FACTOR_SPECS`.
PAPER_TABLE2: tuple[tuple[str, str, str, float, float], ...] = (
    ("state", "triplet_hist", "Triplet hist.", 1.196, 0.442),
    ("state", "pair_hist", "Pair hist.", 1.153, 0.447),
    ("state", "failed_count", "Failed count", 0.968, 0.466),
    ("state", "max_fail_run", "Max fail run", 0.818, 0.402),
    ("action", "target_5bit", "Target 5-bit", 0.430, 0.156),
    ("action", "target_run_size", "Target run size", 0.301, 0.155),
    ("action", "target_index", "Target index", 0.289, 0.140),
    ("action", "isolated_target", "Isolated target", 0.205, 0.180),
)

#: ``max d`` of the SysAdmin metric behind the published Figure 2, per N (module docstring).
SYSADMIN_MAX_D: dict[int, float] = {2: 6.885, 3: 7.988, 4: 8.203}


def table2_entries(side: str) -> list[tuple[str, str, float, float]]:
    """The published Table 2 entries of ``side`` ('state' or 'action') in rank order:
    ``[(factor id, label, bits, relevance), ...]``."""
    if side not in ("state", "action"):
        raise ValueError(f"side must be 'state' or 'action', got {side!r}")
    return [(fid, label, bits, rel) for s, fid, label, bits, rel in PAPER_TABLE2 if s == side]
