"""The exact quotient of an MDP by its coarsest state bisimulation, on the choice layout
(docs/method.md#quotient).

* :func:`bisimulation_partition` -- the coarsest state bisimulation (action-labelled,
  reward-respecting, optionally refining an initial partition) by splitter-based refinement in
  ``O(m log n)`` (:mod:`rdabs.quotient.refine`);
* :func:`quotient` / :func:`quotient_model` -- the quotient MDP with the maps between quotient and
  original states and choices, and the lifting functions (:mod:`rdabs.quotient.model`);
* :class:`LiftedMatrix` -- a quotient matrix read as its lift without forming it
  (:mod:`rdabs.lifted`);
* :func:`check_layout`, :func:`from_dense` -- the choice layout (:mod:`rdabs.quotient.layout`).
"""

from rdabs.lifted import LiftedMatrix
from rdabs.quotient.layout import Layout, check_layout, choice_state, from_dense
from rdabs.quotient.model import (
    Quotient,
    iter_lifted_pair_blocks,
    lift_choice_values,
    lift_pair_matrix,
    lift_scheduler,
    lift_state_values,
    quotient,
    quotient_model,
)
from rdabs.quotient.refine import DEFAULT_ATOL, Partition, bisimulation_partition, canonical_labels

__all__ = [
    "DEFAULT_ATOL",
    "Layout",
    "LiftedMatrix",
    "Partition",
    "Quotient",
    "bisimulation_partition",
    "canonical_labels",
    "check_layout",
    "choice_state",
    "from_dense",
    "iter_lifted_pair_blocks",
    "lift_choice_values",
    "lift_pair_matrix",
    "lift_scheduler",
    "lift_state_values",
    "quotient",
    "quotient_model",
]
