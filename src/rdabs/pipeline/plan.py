"""The plan of the workflow, composed of its roles: :class:`Plan` (docs/pipeline.md#plan)."""

from __future__ import annotations

from pathlib import Path

from rdabs import paths
from rdabs.config import (
    ConfigError,
    domain_ids,
    resolve_variant,
)
from rdabs.domains import registry
from rdabs.pipeline.aggregates import AGGREGATES, AggregatePlan
from rdabs.pipeline.artifacts import AUTO_RULES, BATCHED, SINGLE_RULES, ArtifactPlan
from rdabs.pipeline.batches import BatchPlan
from rdabs.pipeline.jobs import Job, JobPlan, resources
from rdabs.pipeline.ladders import LadderPlan
from rdabs.pipeline.names import PlanError
from rdabs.pipeline.reports import REPORT_RULES, ReportPlan
from rdabs.pipeline.targets import TargetPlan


class Plan(LadderPlan, ArtifactPlan, JobPlan, BatchPlan, ReportPlan, AggregatePlan, TargetPlan):
    """Every artifact and job of a validated config (``rdabs.config.validate_config``).

    ``variants`` are the selected variants (config ``variants``), ``defined`` every variant of
    ``variant_overrides`` (the owner order), ``domains`` the selected domain ids
    (:func:`rdabs.config.domain_ids`, the one place that enumerates them). Lookups work for any
    defined variant and any valid domain id, selected or not. ``workflow_dir`` (the folder holding
    ``workflow/scripts``) adds each script's hash to the jobs' ``code`` params, so that editing a
    script reruns its jobs.

    Domains come from the domain registry (:func:`rdabs.domains.registry.defined_domains`); a domain
    whose config writes a ladder as ``auto`` learns its betas from its ``ladder`` artifact, read by
    ``ladder_reader(artifact) -> {"fixed": [...], "adaptive": [...]}`` (default: the artifact's file;
    the workflow's reader goes through the ladder checkpoint). Until then only its artifacts before
    the ladders (:data:`AFTER_LADDER`) are known (:class:`LadderPending` otherwise).

    Each role is a class of its own module (docs/pipeline.md#plan): :class:`LadderPlan` (domains and
    ladders), :class:`ArtifactPlan` (nodes, recipes, owners), :class:`JobPlan` (single-artifact jobs,
    resources), :class:`BatchPlan` (batches, aliases), :class:`ReportPlan` (per-domain reports),
    :class:`AggregatePlan` (tables, figures, comparison) and :class:`TargetPlan` (targets, output
    paths); this class holds the state they share and dispatches a pattern rule to its job.
    """

    def __init__(
        self, config: dict, *, root: str = paths.RESULTS, workflow_dir=None, schema_path=None, ladder_reader=None
    ):
        self.config = config
        self.root = root
        self.defined = list(config["variant_overrides"])
        self.variants = list(config["variants"])
        self.domains = domain_ids(config)
        self.known = {d.id: d for d in registry.defined_domains(config)}
        self.ladder_reader = ladder_reader
        unknown = [v for v in self.variants if v not in self.defined]
        if unknown:
            raise ConfigError(f"config key variants: unknown variants {unknown}; defined variants: {self.defined}")
        if not self.variants:
            raise ConfigError("config key variants: the selection is empty; name at least one variant")
        if not self.domains:
            sweeps = ", ".join(f"{k}={list(config.get(k) or [])}" for k in registry.sweeps())
            raise ConfigError(
                f"config keys domains / {' / '.join(registry.sweeps())}: the selection is empty "
                f"(domains={list(config['domains'])}, {sweeps}); select at least one domain"
            )
        self.resolved = {v: resolve_variant(config, v) for v in self.defined}
        self.batch = {k: dict(v) for k, v in (config.get("batch") or {}).items()}
        self.workflow_dir = Path(workflow_dir) if workflow_dir is not None else None
        self.schema_path = schema_path  # None: rdabs.config.DEFAULT_SCHEMA
        self._nodes: dict = {}
        self._artifacts: dict = {}
        self._jobs: dict = {}
        self._generated = None

    def job_resources(self, rule: str, wildcards) -> tuple[int, int]:
        """``(mem_mb, runtime)`` of the job of pattern rule ``rule`` for ``wildcards``, without
        reading any ladder (so that a job after a ladder checkpoint is sized before it is known)."""
        items = wildcards.items() if hasattr(wildcards, "items") else wildcards
        wc = {k: str(v) for k, v in items}
        if rule in AGGREGATES:
            return resources(AGGREGATES[rule][0])
        self.require(wc["domain"])
        name = "report" if rule in REPORT_RULES else AUTO_RULES.get(rule, rule)
        return self.sized_resources(name, wc["variant"], wc["domain"])

    def job(self, rule: str, wildcards) -> Job:
        """The job of pattern rule ``rule`` for ``wildcards`` (a mapping, e.g. Snakemake's)."""
        items = wildcards.items() if hasattr(wildcards, "items") else wildcards
        wc = {k: str(v) for k, v in items}
        key = (rule, tuple(sorted(wc.items())))
        if key in self._jobs:
            return self._jobs[key]
        if rule in SINGLE_RULES:
            job = self.single_job(rule, wc["variant"], wc["domain"])
        elif rule in BATCHED or rule in AUTO_RULES:
            where = {"beta": wc["beta"]} | ({"family": wc["family"]} if "family" in wc else {})
            job = self.single_job(AUTO_RULES.get(rule, rule), wc["variant"], wc["domain"], **where)
        elif rule in REPORT_RULES:
            job = self.report_job(rule, wc["variant"], wc["domain"])
        elif rule in AGGREGATES:
            job = self.aggregate_job(rule, wc.get("variant", ""), wc.get("subset", ""))
        else:
            known = list(SINGLE_RULES) + list(BATCHED) + list(AUTO_RULES) + list(REPORT_RULES) + list(AGGREGATES)
            raise PlanError(f"no pattern rule {rule!r}; known: {known}")
        self._jobs[key] = job
        return job


def distinct_artifacts(plan: Plan) -> set[str]:
    """The owner paths of every HDF5 artifact the selection needs (each distinct artifact once)."""
    return {a.owner_path for v in plan.variants for d in plan.domains for a in plan.artifacts(v, d).values()}
