"""Rate-distortion stage: Blahut-Arimoto abstractions per beta (paper Sec. 5.1, App. F; docs/method.md#flat-ba, docs/method.md#information).

Pure functions on arrays (no I/O):

* :func:`fit_flat` - flat pairwise BA (Algorithm 2) as in the published runs, :class:`FlatFit`;
  :func:`warm_start_init` (docs/method.md#ba-initialisation diversification), :func:`cold_start`, :func:`prune`.
* :func:`fit_structured` - structured BA (Algorithm 1), :class:`StructuredFit`.
* :func:`information_diagnostics`, :func:`projected_joint`, :func:`merge_duplicate_codes`,
  :func:`medoid_tie_range` (sensitivity of the split to medoid ties) and the individual rate
  functions (bits, mu uniform).
* :func:`dense_ladder` - the beta-ladder rule.
"""

from rdabs.rd.flat import FlatFit, cold_start, fit_flat, prune, warm_start_init
from rdabs.rd.info import (
    information_diagnostics,
    joint_split_bits,
    mean_distortion,
    medoid_tie_range,
    merge_duplicate_codes,
    projected_joint,
    projected_split_bits,
    raw_rate_bits,
)
from rdabs.rd.ladder import dense_ladder
from rdabs.rd.structured import StructuredFit, fit_structured, structured_objective

__all__ = [
    "FlatFit",
    "StructuredFit",
    "cold_start",
    "dense_ladder",
    "fit_flat",
    "fit_structured",
    "information_diagnostics",
    "joint_split_bits",
    "mean_distortion",
    "medoid_tie_range",
    "merge_duplicate_codes",
    "projected_joint",
    "projected_split_bits",
    "prune",
    "raw_rate_bits",
    "structured_objective",
    "warm_start_init",
]
