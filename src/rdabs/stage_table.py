"""The table of pipeline stages: each stage's runner module and, for stages that write HDF5
artifacts, the artifact schema that :mod:`rdabs.store` checks on every write and read.

Everything else that needs a list of stages derives it from :data:`STAGES`: the runner lookup
(:func:`rdabs.stages.get_stage`, through :mod:`rdabs.stages.registry`), the roots and dispatch
context of a job's code hash (:func:`rdabs.provenance.source_hash`) and the store's schemas. It sits
below both the store and provenance: it imports neither them nor any stage runner (runner modules
are named by string), so the lower layers read it without loading :mod:`rdabs.stages`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from rdabs.conventions import TRACE_COLUMNS


@dataclass(frozen=True)
class PipelineStage:
    """One pipeline stage.

    ``runner``: the module whose functions the workflow scripts call (``run`` for one-artifact
    stages; named functions for the table, figure and comparison runners). ``datasets``: required
    datasets of the stage's artifacts (name -> ndim; ``"a/b"`` is dataset ``b`` in group ``a``) and
    ``attrs`` their required attributes; both empty for stages that write text and figures only.
    ``optional``: datasets that may be absent, checked (ndim) where present. ``functions``: the
    runner functions the workflow scripts call (a script calls the one named like it, else ``run``).
    ``context``: the
    dispatch context a job takes from its params (context key -> param key): the entries of the
    dispatch tables its code hash counts (:func:`rdabs.provenance.keyed_by`).
    """

    name: str
    runner: str
    datasets: dict[str, int] = field(default_factory=dict)
    attrs: tuple[str, ...] = ()
    optional: dict[str, int] = field(default_factory=dict)
    functions: tuple[str, ...] = ("run",)
    context: dict[str, str] = field(default_factory=dict)

    @property
    def writes_artifacts(self) -> bool:
        return bool(self.datasets)


STAGES: dict[str, PipelineStage] = {
    s.name: s
    for s in (
        PipelineStage(
            "mdp",
            "rdabs.stages.mdp",
            {
                "row_groups": 1,
                "choice_action": 1,
                "P_indptr": 1,
                "P_indices": 1,
                "P_data": 1,
                "R": 1,
                "state_labels": 1,
                "action_names": 1,
            },
            ("gamma", "n_states", "n_actions", "n_choices", "n_transitions"),
            context={"domain_kind": "kind"},
        ),
        PipelineStage(
            "quotient",
            "rdabs.stages.quotient",
            {
                "state_class": 1,
                "choice_class": 1,
                "representative_state": 1,
                "representative_choice": 1,
                "class_sizes": 1,
                "choice_weights": 1,
                "original_row_groups": 1,
                "row_groups": 1,
                "choice_action": 1,
                "P_indptr": 1,
                "P_indices": 1,
                "P_data": 1,
                "R": 1,
            },
            (
                "gamma",
                "n_states",
                "n_choices",
                "n_original_states",
                "n_original_choices",
                "defect_reward",
                "defect_mass",
                "atol",
                "enabled",
                "trivial",
            ),
        ),
        PipelineStage(
            "metric",
            "rdabs.stages.metric",
            {"d": 2, "rho": 2, "rho_ground": 2, "state_hausdorff": 2, "changes": 1},
            ("ground_cost", "iterations", "final_change", "converged", "max_d"),
            optional={"choice_class": 1, "state_class": 1},
            context={"wasserstein": "wasserstein"},
        ),
        PipelineStage(
            "ladder",
            "rdabs.stages.ladder",
            {"fixed_betas": 1, "adaptive_betas": 1},
            ("beta_max", "beta_star", "mean_d", "distortion_fraction"),
        ),
        PipelineStage(
            "rd",
            "rdabs.stages.rd",
            {"encoder": 2, "decoder": 1, "marginal": 1, "decoder_full": 1},
            (
                "beta",
                "distortion",
                "rate_bits",
                "state_bits_joint",
                "action_bits_joint",
                "state_bits_projected",
                "action_bits_projected",
                "n_active",
                "outer_iterations",
                "inner_iterations",
                "converged",
            ),
        ),
        PipelineStage(
            "plan",
            "rdabs.stages.plan",
            {f"trace/{c}": 1 for c in TRACE_COLUMNS},
            ("optimal_return", "gamma", "kind"),
        ),
        PipelineStage(
            "baselines",
            "rdabs.stages.baselines",
            {"state_partition": 1, "pair_components": 1},
            ("state_blocks", "state_bisimulation_rate", "homomorphism_components", "homomorphism_rate"),
        ),
        PipelineStage(
            "tables",
            "rdabs.stages.tables",
            functions=("table1", "sysadmin_scaling", "table2", "certificate_summary"),
        ),
        PipelineStage("figures", "rdabs.stages.figures", functions=("figure1", "figure2")),
        PipelineStage("report", "rdabs.stages.report", functions=("domain_report", "grid_map")),
        PipelineStage("comparison", "rdabs.stages.comparison"),
        # research analyses of a finished run (workflow/rules/investigations.smk)
        *(
            PipelineStage(name, f"rdabs.analysis.investigations.{name}")
            for name in ("certificate_failures", "table1_split_ties", "table1_warm_mode", "table2_readings")
        ),
    )
}
"""Stage name -> :class:`PipelineStage`, in pipeline order."""


def stage(name: str) -> PipelineStage:
    """The registered stage ``name``; ``KeyError`` naming the known stages otherwise."""
    try:
        return STAGES[name]
    except KeyError:
        raise KeyError(f"unknown stage {name!r}; known stages: {list(STAGES)}") from None
