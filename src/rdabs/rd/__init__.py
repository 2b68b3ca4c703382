"""Rate-distortion stage: Blahut-Arimoto abstractions per beta (paper Sec. 5.1, App. F; docs/method.md#flat-ba, docs/method.md#information).

Pure functions on arrays (no I/O):

* :func:`fit_flat` - flat pairwise BA (Algorithm 2) as in the published runs, :class:`FlatFit`;
  :func:`warm_start_init` (docs/method.md#ba-initialisation diversification), :func:`cold_start`, :func:`prune`,
  :func:`medoid_tie_break` (the medoid tie rules of ``fit_flat(tie_break=...)``).
* :func:`fit_flat_weighted` - the same fit on a bisimulation quotient (weighted pairs, grouped
  codes), :class:`WeightedFit`; :func:`lift_weighted_fit` lifts it to the full problem's
  :class:`FlatFit`, :func:`quotient_warm_start` (docs/method.md#flat-ba-quotient).
* :func:`fit_structured` - structured BA (Algorithm 1), :class:`StructuredFit`.
* :func:`information_diagnostics`, :func:`projected_joint`, :func:`merge_duplicate_codes`,
  :func:`medoid_tie_range` (sensitivity of the split to medoid ties) and the individual rate
  functions (bits, mu uniform); the generic :func:`entropy_bits`, :func:`mutual_information_bits`,
  :func:`conditional_mutual_information_bits` and :func:`plogp_bits` (:mod:`rdabs.rd.entropy`).
* :func:`dense_ladder` - the beta-ladder rule; :func:`auto_beta_max`, :func:`auto_ladder` - the auto ladder
  rule (docs/method.md#auto-ladder).
"""

from rdabs.rd.entropy import conditional_mutual_information_bits, entropy_bits, mutual_information_bits, plogp_bits
from rdabs.rd.flat import (
    TIE_BREAKS,
    FlatFit,
    WeightedFit,
    check_choice_class,
    cold_start,
    fit_flat,
    fit_flat_weighted,
    medoid_tie_break,
    prune,
    representative_pairs,
    warm_start_init,
)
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
from rdabs.rd.ladder import auto_beta_max, auto_ladder, dense_ladder, soft_distortion
from rdabs.rd.quotient_fit import lift_weighted_fit, lifted_distortion, quotient_warm_start
from rdabs.rd.structured import StructuredFit, fit_structured, structured_objective

__all__ = [
    "TIE_BREAKS",
    "FlatFit",
    "WeightedFit",
    "check_choice_class",
    "fit_flat_weighted",
    "lift_weighted_fit",
    "lifted_distortion",
    "quotient_warm_start",
    "representative_pairs",
    "StructuredFit",
    "cold_start",
    "auto_beta_max",
    "auto_ladder",
    "conditional_mutual_information_bits",
    "dense_ladder",
    "entropy_bits",
    "soft_distortion",
    "fit_flat",
    "fit_structured",
    "information_diagnostics",
    "joint_split_bits",
    "mean_distortion",
    "medoid_tie_break",
    "medoid_tie_range",
    "merge_duplicate_codes",
    "mutual_information_bits",
    "plogp_bits",
    "projected_joint",
    "projected_split_bits",
    "prune",
    "raw_rate_bits",
    "structured_objective",
    "warm_start_init",
]
