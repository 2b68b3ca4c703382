"""Jobs that write one artifact, and the resources of every job (docs/cluster.md#resources).

:class:`Job` holds everything a Snakemake rule needs; :func:`resources` sizes a job from the measured
table and the size guard; :class:`JobPlan` is the part of :class:`rdabs.pipeline.Plan` that makes the
job of a single-artifact stage (mdp, metric, ladder, baselines, base and adaptive plans, and one rd
fit or fixed-beta plan) and its ``code`` param (docs/pipeline.md#code-hashes).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field

from rdabs import paths, sizing
from rdabs.config import (
    domain_block,
)
from rdabs.domains import registry
from rdabs.domains.measured import BEYOND_MEASURED, MEASURED
from rdabs.pipeline.artifacts import AFTER_LADDER, ARTIFACT_STAGE, BATCHED
from rdabs.pipeline.names import PlanError
from rdabs.provenance import runner_function, source_hash
from rdabs.store import file_sha256


@dataclass(eq=False)
class Job:
    """One job of the workflow, with everything a Snakemake rule needs.

    ``rule``: the rule name (a pattern rule for single-artifact stages, one-artifact fits and fixed-beta
    plans, and aggregates; a generated rule for batches of several artifacts and for aliases).
    ``outputs``: named outputs (pattern rules) or a list (generated rules). ``params``: the Snakemake
    params; a single-artifact job has ``p`` (what the runner receives), ``recipe`` (of its output) and
    ``expect`` (role -> identity of each HDF5 input); a batch (of one or several artifacts) has
    ``batch``, one such record per output. ``shell``: the command of an alias job. ``batch_id``: a
    batch's name among the batches of its owner (``rd__<variant>__<domain>__<family>__<k>``, the rule
    name of a batch of several), which names the alias jobs of its artifacts.
    """

    rule: str
    kind: str
    variant: str
    domain: str
    outputs: dict | list
    inputs: dict
    params: dict
    log: str | None = None
    benchmark: str | None = None
    shell: str | None = None
    mem_mb: int = 500
    runtime: int = 2
    update: bool = False
    overrides: str | None = None  # the pattern rule an alias or batch rule takes precedence over
    batch_id: str | None = None
    artifacts: list = field(default_factory=list)  # the artifacts a compute job writes

    @property
    def output_list(self) -> list[str]:
        return list(self.outputs.values()) if isinstance(self.outputs, dict) else list(self.outputs)


SIZING_STAGE = {**ARTIFACT_STAGE, "report": "report"}
"""Rule (resource class) -> the stage of the size guard's memory model (:mod:`rdabs.sizing`): the
stage that writes each artifact, and the per-domain reports."""


def resources(
    rule: str, domain: str = "", items: int = 1, *, dom=None, shape=None, rungs: int = 0, ot_laws: int = 0
) -> tuple[int, int]:
    """``(mem_mb, runtime minutes)`` of a job of ``rule`` for ``domain`` with ``items`` outputs.

    Runtime and a floor of ``mem_mb`` come from the measured table
    (:data:`rdabs.domains.measured.MEASURED`; a sweep's sizes above the largest measured one get
    :data:`~rdabs.domains.measured.BEYOND_MEASURED`); ``mem_mb`` is at least the size guard's job
    estimate (:func:`rdabs.sizing.job_mem_mb`) when the domain's ``shape`` (a
    :class:`rdabs.sizing.Size`: states, choices, transitions) is known before building (the
    registry's cheap estimate; ``rungs``: the adaptive ladder's length; ``ot_laws``: the metric's
    bound on its transport laws, :func:`rdabs.sizing.ot_laws_bound`, as the guard counts). A batch of k
    artifacts gets the one-artifact runtime x ceil(k / 10): SysAdmin jobs are mostly start-up, so ten
    artifacts per one-artifact runtime keep a margin of >= 5x (measured: 90 N = 7 fits in one job took
    31 s)."""
    base_mem, base_rt, per = MEASURED[rule]
    dom = dom if dom is not None else registry.paper_domain(domain)
    beyond = BEYOND_MEASURED.get(dom.kind.name) if dom is not None and dom.size is not None else None
    if beyond is not None and dom.size > beyond[0] and rule != "alias":
        mem, rt = beyond[1].get(rule, beyond[2])
    else:
        mem, rt = per.get(domain, (base_mem, base_rt))
    if shape is not None and rule in SIZING_STAGE:
        stage = SIZING_STAGE[rule]
        rungs = rungs if rule == "plan_adaptive" else 0
        mem = max(mem, sizing.job_mem_mb(stage, *shape, rungs=rungs, ot_laws=ot_laws if stage == "metric" else 0))
    return mem, rt * max(1, math.ceil(items / 10))


class JobPlan:
    """Single-artifact jobs, their resources and code params of a :class:`rdabs.pipeline.Plan`."""

    def code_param(self, stage: str, script: str | None, *, params=(), domains=()) -> dict:
        """A job's ``code`` param (docs/pipeline.md#code-hashes): ``package``, the code hash of each
        artifact it writes (``params``: their runner params; several distinct ones joined by ``+``)
        or, for a job that writes no artifact, of its runner function under the domain kinds of the
        ``domains`` it reads; ``script``, its workflow script's sha256 (16 hex digits)."""
        if params:
            hashes = sorted({source_hash(stage, p) for p in params})
        else:
            kinds = sorted({self.domain(d).kind.name for d in domains})
            fn = runner_function(stage, script)
            hashes = [source_hash(stage, function=fn, context={"domain_kind": kinds})]
        code = {"package": "+".join(hashes)}
        if script and self.workflow_dir is not None:
            f = self.workflow_dir / "workflow" / "scripts" / f"{script}.py"
            code["script"] = file_sha256(f)[:16]
        return code

    @staticmethod
    def input_paths(inputs: dict) -> dict:
        return {
            role: ([a.owner_path for a in v] if isinstance(v, list) else v.owner_path) for role, v in inputs.items()
        }

    def batch_item(self, art) -> dict:
        """The record of artifact ``art`` in a batch job's ``batch`` param: output path, id, recipe, runner
        params, input paths and their expected identities (rdabs.stages.run_batch)."""
        return {
            "output": art.path,
            "id": art.id,
            "recipe": art.recipe,
            "params": art.params,
            "inputs": self.input_paths(art.inputs),
            "expect": self.expectations(art.inputs),
        }

    @staticmethod
    def expectations(inputs: dict) -> dict:
        return {role: ([a.expect() for a in v] if isinstance(v, list) else v.expect()) for role, v in inputs.items()}

    def sized_resources(self, rule: str, variant: str, domain: str, items: int = 1) -> tuple[int, int]:
        """:func:`resources` with the domain's cheap size (the size guard's estimate for ``mem_mb``)."""
        dom = self.domain(domain)
        rungs = 0
        if rule == "plan_adaptive":  # an auto ladder's length is bounded by its points (never read here)
            if self.has_auto_ladder(variant, domain):
                rungs = self.resolved[variant]["rd"]["auto_ladder"]["adaptive_points"]
            else:
                rungs = len(self.ladder(variant, domain, "adaptive"))
        shape = self.shape(variant, domain)
        ot_laws = 0
        if rule == "metric" and shape is not None:  # the exact-OT term, bounded as the size guard bounds it
            wasserstein = domain_block(self.resolved[variant], domain)["metric"]["wasserstein"]
            ot_laws = sizing.ot_laws_bound(shape.n_choices, wasserstein)
        return resources(rule, domain, items, dom=dom, shape=shape, rungs=rungs, ot_laws=ot_laws)

    def single_job(self, rule: str, variant: str, domain: str, **where) -> Job:
        """The job of pattern rule ``rule`` writing one artifact: ``rule`` is a :data:`SINGLE_RULES` or a
        :data:`BATCHED` artifact (then ``where`` gives its beta, and for a fit its family; the job is a
        batch of one, :meth:`one_artifact_job`). A variant that does not own the artifact gets a link job
        (param ``link``: the relative symlink to the owner's file) where no alias rule exists (the
        artifacts after an ``auto`` ladder; for a selected variant and domain the other aliases are
        generated rules that take precedence)."""
        self.require(domain)
        name = rule
        art = self.artifact(variant, name, domain, **where)
        after_auto = name in AFTER_LADDER and self.has_auto_ladder(variant, domain)
        if not art.is_owner and not after_auto and (variant not in self.variants or domain not in self.domains):
            # for a selected variant and domain the alias rule takes precedence; otherwise there is none
            raise PlanError(
                f"{art.path} is an alias of {art.owner_path} (same recipe), and its variant or domain is not "
                f"selected: select them (--config variants=... domains=...) to make the alias, or ask for "
                f"{art.owner_path}"
            )
        stage = art.stage
        script = stage
        mem, rt = self.sized_resources(name, variant, domain)
        log = paths.log_pattern(name).format(**art.wildcards)
        bench = paths.benchmark_pattern(name).format(**art.wildcards)
        if not art.is_owner:
            link = os.path.relpath(art.owner_path, os.path.dirname(art.path))
            return Job(
                rule=rule,
                kind="alias",
                variant=variant,
                domain=domain,
                outputs={"h5": art.path},
                inputs={"owner": art.owner_path},
                params={"link": link, "variant": variant, "domain": domain, "root": self.root},
                log=log,
                benchmark=bench,
                mem_mb=resources("alias")[0],
                runtime=resources("alias")[1],
                artifacts=[art],
            )
        if name in BATCHED:
            return self.one_artifact_job(art)
        inputs = self.input_paths(art.inputs)
        if name == "mdp":
            files = list(self.mdp_files(variant, domain))
            if files:
                inputs["files"] = files
        params = {
            "p": art.params,
            "recipe": art.recipe,
            "expect": self.expectations(art.inputs),
            "variant": variant,
            "domain": domain,
            "root": self.root,
            "code": self.code_param(stage, script, params=[art.params]),
        }
        return Job(
            rule=rule,
            kind=name,
            variant=variant,
            domain=domain,
            outputs={"h5": art.path},
            inputs=inputs,
            params=params,
            log=log,
            benchmark=bench,
            mem_mb=mem,
            runtime=rt,
            artifacts=[art],
        )
