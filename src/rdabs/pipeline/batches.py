"""Batches and aliases (docs/pipeline.md#batching, docs/pipeline.md#aliases): RD fits and fixed-beta
plans of an owner variant in chunks of its ladder (top-level config ``batch``), and one alias job per
(variant, owner job) it shares. :class:`BatchPlan` is the part of :class:`rdabs.pipeline.Plan` that
makes them and lists the jobs that need a rule of their own.
"""

from __future__ import annotations

import os
import re
import shlex

from rdabs import paths
from rdabs.pipeline.artifacts import AFTER_LADDER, ARTIFACT_STAGE, BATCHED, SINGLE_RULES, Artifact, artifact_key
from rdabs.pipeline.jobs import Job, resources
from rdabs.pipeline.names import PlanError


def chunks(items: list, size) -> list[list]:
    """``items`` split in order into consecutive chunks of at most ``size`` (``"ladder"``: one chunk)."""
    if not items:
        return []
    if size == "ladder":
        return [list(items)]
    size = int(size)
    if size < 1:
        raise PlanError(f"batch size must be >= 1 or 'ladder', got {size!r}")
    return [list(items[i : i + size]) for i in range(0, len(items), size)]


def rule_id(*parts) -> str:
    """A rule name from parts: characters other than letters, digits and ``_`` become ``_``."""
    return "__".join(re.sub(r"\W", "_", str(p)) for p in parts)


class BatchPlan:
    """Batch and alias jobs of a :class:`rdabs.pipeline.Plan` and the jobs that need a rule of their own."""

    def batch_size(self, domain: str, name: str):
        return self.batch.get(self.domain(domain).kind.name, {}).get(name, 1)

    def owned_batches(self, variant: str, domain: str) -> list[Job]:
        """The batch jobs (rd per family, fixed-beta plans) of owner ``variant`` in ``domain``: every
        artifact ``variant`` owns there, in ladder order, in chunks of the configured size. A domain
        with an ``auto`` ladder has none (the pattern rules ``rd`` and ``plan_fixed`` make one artifact
        per job: :meth:`one_artifact_job`)."""
        if self.has_auto_ladder(variant, domain):
            return []
        arts = self.artifacts(variant, domain)
        jobs = []
        groups = [("rd", "fixed"), ("rd", "adaptive"), ("plan_fixed", None)]
        for name, family in groups:
            owned = [
                a
                for a in arts.values()
                if a.name == name and a.is_owner and (family is None or a.where["family"] == family)
            ]
            owned.sort(key=lambda a: float(a.where["beta"]))
            for k, chunk in enumerate(chunks(owned, self.batch_size(domain, name))):
                jobs.append(self.batch_job(name, family, variant, domain, k, chunk))
        return jobs

    def batch_job(self, name, family, variant, domain, k, chunk: list[Artifact]) -> Job:
        """The job writing ``chunk`` (chunk ``k`` of ``family``'s owned artifacts ``name``): a generated rule
        of its own for several artifacts (outputs flagged update, docs/pipeline.md#batching), a job of
        pattern rule ``name`` for one (``k`` None: no chunk of the owner's batching)."""
        stage = ARTIFACT_STAGE[name]
        script = stage
        batch_id = None if k is None else rule_id(*([name, variant, domain] + ([family] if family else []) + [k]))
        outs = [a.path for a in chunk]
        items = [self.batch_item(a) for a in chunk]
        inputs = outside_inputs(items, set(outs))
        where = dict(chunk[0].wildcards)
        if len(chunk) == 1:
            log = paths.log_pattern(name).format(**where)
            bench = paths.benchmark_pattern(name).format(**where)
        else:
            where["beta"] = f"batch-{k}"
            log = paths.log_pattern(name).format(**where).replace("beta=batch-", "batch-")
            bench = paths.benchmark_pattern(name).format(**where).replace("beta=batch-", "batch-")
        mem, rt = self.sized_resources(name, variant, domain, len(chunk))
        return Job(
            rule=batch_id if len(chunk) > 1 else name,
            kind=name,
            variant=variant,
            domain=domain,
            outputs=outs if len(chunk) > 1 else {"h5": outs[0]},
            inputs=inputs,
            params={
                "batch": items,
                "variant": variant,
                "domain": domain,
                "root": self.root,
                "code": self.code_param(stage, script, params=[a.params for a in chunk]),
            },
            log=log,
            benchmark=bench,
            mem_mb=mem,
            runtime=rt,
            update=len(chunk) > 1,
            overrides=name if len(chunk) > 1 else None,
            batch_id=batch_id,
            artifacts=list(chunk),
        )

    def one_artifact_job(self, art: Artifact) -> Job:
        """The job of pattern rule ``rd`` or ``plan_fixed`` writing owned artifact ``art``: its owner's
        batch when that batch holds ``art`` alone, else a batch of one (an ``auto`` ladder's artifact;
        or one of a batch of several, whose generated rule takes precedence, so that this job never runs)."""
        if not self.has_auto_ladder(art.variant, art.domain):
            for job in self.batch_jobs(art.variant, art.domain):
                if len(job.artifacts) == 1 and job.artifacts[0].path == art.path:
                    return job
        return self.batch_job(art.name, art.where.get("family"), art.variant, art.domain, None, [art])

    def producer(self, art: Artifact) -> Job:
        """The job that writes ``art``'s file (the owner's job)."""
        owner_art = self.artifacts(art.owner, art.domain, partial=art.name not in AFTER_LADDER)[
            artifact_key(art.name, **art.where)
        ]
        if art.name in SINGLE_RULES:
            return self.job(art.name, {"variant": art.owner, "domain": art.domain})
        if self.has_auto_ladder(art.owner, art.domain):
            return self.one_artifact_job(owner_art)
        for job in self.batch_jobs(art.owner, art.domain):
            if owner_art in job.artifacts:
                return job
        raise AssertionError(f"no batch job writes {owner_art.path}")

    def batch_jobs(self, variant: str, domain: str) -> list[Job]:
        key = ("batches", variant, domain)
        if key not in self._jobs:
            self._jobs[key] = self.owned_batches(variant, domain)
        return self._jobs[key]

    def alias_jobs(self, variant: str, domain: str) -> list[Job]:
        """One job per owner job whose artifacts ``variant`` shares: relative symlinks at its own ids
        (for a domain with an ``auto`` ladder only the artifacts before the ladders; :meth:`single_job`)."""
        key = ("aliases", variant, domain)
        if key in self._jobs:
            return self._jobs[key]
        groups: dict[str, tuple[Job, list[Artifact]]] = {}
        auto = self.has_auto_ladder(variant, domain)
        for art in self.artifacts(variant, domain, partial=auto).values():
            if art.is_owner or (auto and art.name in AFTER_LADDER):  # those: link jobs of the pattern rules
                continue
            prod = self.producer(art)
            # a pattern rule's job is named by its rule and owner (the domain is the alias's own), a batch's
            # by its batch id
            gid = f"{prod.rule}__{art.owner}" if prod.rule in SINGLE_RULES else prod.batch_id
            groups.setdefault(gid, (prod, []))[1].append(art)
        jobs = []
        for gid, (prod, arts) in groups.items():
            links = [os.path.relpath(a.owner_path, os.path.dirname(a.path)) for a in arts]
            # -v: each link made is written to the job's log
            cmd = " && ".join(f"ln -sfnv {shlex.quote(t)} {shlex.quote(a.path)}" for t, a in zip(links, arts))
            rule = rule_id("alias", variant, domain, gid)
            jobs.append(
                Job(
                    rule=rule,
                    kind="alias",
                    variant=variant,
                    domain=domain,
                    outputs=[a.path for a in arts],
                    inputs={"owners": [a.owner_path for a in arts]},
                    params={"links": links},
                    log=f"{paths.LOGS}/{variant}/{domain}/aliases/{rule}.log",
                    shell=cmd,
                    mem_mb=resources("alias")[0],
                    runtime=resources("alias")[1],
                    overrides=prod.kind,  # the pattern rule that would make the same paths
                    artifacts=arts,
                )
            )
        self._jobs[key] = jobs
        return jobs

    def generated_jobs(self) -> list[Job]:
        """Every job that needs a rule of its own (explicit outputs), for the selected domains: the
        aliases of each selected variant, and the batches of several artifacts of each variant that owns
        an artifact a selected variant needs (an owner need not be selected). Only jobs that ``rule all``
        (or a requested file) needs ever run."""
        return [j for j in self.batch_and_alias_jobs() if j.rule not in BATCHED]

    def batch_and_alias_jobs(self) -> list[Job]:
        """:meth:`generated_jobs` and the one-artifact batches (jobs of the pattern rules ``rd`` and
        ``plan_fixed``) among them, in order: per domain, the owners' batches, then the aliases."""
        if self._generated is not None:
            return self._generated
        out = []
        for d in self.domains:
            owners = {
                a.owner
                for v in self.variants
                if not self.has_auto_ladder(v, d)
                for a in self.artifacts(v, d).values()
                if a.name in BATCHED
            }
            for u in self.defined:
                if u in owners:
                    out += self.batch_jobs(u, d)
            for v in self.variants:
                out += self.alias_jobs(v, d)
        self._generated = out
        return out


def outside_inputs(items: list[dict], internal: set) -> dict:
    """The inputs of a batch job with ``items`` (:meth:`~rdabs.pipeline.jobs.JobPlan.batch_item`): role
    -> the paths its items read that no item writes (``internal``), each once in order; one path
    alone, several as a list."""
    inputs: dict = {}
    for it in items:
        for role, p in it["inputs"].items():
            for q in p if isinstance(p, list) else [p]:
                if q not in internal:
                    inputs.setdefault(role, [])
                    if q not in inputs[role]:
                        inputs[role].append(q)
    return {role: (v[0] if len(v) == 1 else v) for role, v in inputs.items()}
