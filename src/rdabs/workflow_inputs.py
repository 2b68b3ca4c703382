"""What the rule files look up in the job plan: input, params and resource functions, the jobs that
need a rule of their own, and the inputs and params of the investigations.

The rule files in ``workflow/rules/`` hold rules only (``snakemake --lint``); every function they
call lives here and takes the plan (:class:`rdabs.pipeline.Plan`) as its first argument. Nothing
here computes a number: it only says which plan entry fills which rule directive
(docs/pipeline.md#plan).
"""

from __future__ import annotations

from collections.abc import Callable

from rdabs.config import domain_block
from rdabs.domains import registry

JOB_PARAM_KEYS = ("p", "recipe", "expect", "variant", "domain", "code", "batch", "link")
"""The params a pattern rule passes to its script: runner params ``p``, output ``recipe``, input
identities ``expect``, ``variant``, ``domain``, ``code`` (package and script hashes: code changes
rerun through the params trigger); ``batch`` (a one-artifact batch: a job of rule ``rd`` or ``plan_fixed``) or
``link`` (an alias made by the job) where set."""

BATCH_PARAM_KEYS = ("batch", "variant", "domain", "code")
"""The params of a batch: a rule of a batch of several, or the pattern rules ``rd`` and ``plan_fixed``
(docs/pipeline.md#batching)."""


def job_inputs(plan, rule: str) -> Callable:
    """Input function of pattern rule ``rule``: the plan's named inputs of the job for these wildcards
    (every one at once, for ``unpack``; the rule files name each input instead, through the functions
    below, except the comparison's, which are named per compared variant)."""
    return lambda w: plan.job(rule, w).inputs


def plan_input(plan, rule: str, role: str) -> Callable:
    """Input function of pattern rule ``rule``: the file(s) of input ``role`` of the plan's job for these
    wildcards, ``[]`` when the job has no such input (an optional input)."""
    return lambda w: plan.job(rule, w).inputs.get(role, [])


# -- named inputs: what each rule reads, by name (workflow/rules/*.smk) -------------------------------


def mdp_of(plan, rule: str) -> Callable:
    """The MDP artifact (or, for an aggregate, the list of MDPs) the job reads."""
    return plan_input(plan, rule, "mdp")


def quotient_of(plan, rule: str) -> Callable:
    """The quotient artifact (the map to the exact bisimulation quotient and its model) the job reads."""
    return plan_input(plan, rule, "quotient")


def metric_of(plan, rule: str) -> Callable:
    """The bisimulation metric artifact(s) the job reads."""
    return plan_input(plan, rule, "metric")


def baselines_of(plan, rule: str) -> Callable:
    """The baselines artifact(s) (exact bisimulation, MDP homomorphism) the job reads."""
    return plan_input(plan, rule, "baselines")


def fit_of(plan, rule: str) -> Callable:
    """The RD fit a fixed-beta plan reads (its beta's fixed-ladder fit)."""
    return plan_input(plan, rule, "fit")


def fits_of(plan, rule: str) -> Callable:
    """The RD fits the job reads: an adaptive plan's ladder, a report's or a table's every fit."""
    return plan_input(plan, rule, "fits")


def previous_fit_of(plan, rule: str) -> Callable:
    """With warm starts, the previous rung's unpruned fit that a fit starts from; ``[]`` for cold fits
    and the first rung (a fit job is a batch of one, whose runner reads the inputs of its batch item)."""
    return plan_input(plan, rule, "previous")


def fixed_fits_of(plan, rule: str) -> Callable:
    """The fixed-ladder fits of every domain Figure 1 draws."""
    return plan_input(plan, rule, "fixed_fits")


def base_plan_of(plan, rule: str) -> Callable:
    """The base (full-resolution) planning trace(s) the job reads."""
    return plan_input(plan, rule, "base")


def adaptive_plan_of(plan, rule: str) -> Callable:
    """The adaptive planning trace(s) the job reads."""
    return plan_input(plan, rule, "adaptive")


def fixed_plans_of(plan, rule: str) -> Callable:
    """The fixed-beta planning traces of a domain, in ladder order."""
    return plan_input(plan, rule, "fixed_plans")


def plans_of(plan, rule: str) -> Callable:
    """Every planning trace (base, adaptive, fixed-beta) of the domains the job covers."""
    return plan_input(plan, rule, "plans")


def optional_inputs(plan, rule: str, role: str) -> Callable:
    """Input function (for ``unpack``) of pattern rule ``rule``: ``{role: file(s)}`` when the plan's job
    for these wildcards has input ``role``, else ``{}``. For the optional inputs a runner would record:
    a one-artifact runner writes every named input into the artifact's provenance, so an absent input
    must be no entry rather than an empty one."""
    return lambda w: {k: v for k, v in plan.job(rule, w).inputs.items() if k == role}


def outside_files_of(plan, rule: str) -> Callable:
    """``{"files": [...]}``: the outside files an ``mdp`` job builds from (a source's model or array
    file); ``{}`` for a built-in domain (for ``unpack``)."""
    return optional_inputs(plan, rule, "files")


def link_owner_of(plan, rule: str) -> Callable:
    """``{"owner": path}`` for a link job (a variant's alias of an artifact after an ``auto`` ladder): the
    owner's file it links to; ``{}`` for the owner's own job (for ``unpack``)."""
    return optional_inputs(plan, rule, "owner")


def report_row_of(plan, rule: str) -> Callable:
    """The domain's Table-1-style row (the grid map draws the abstraction it selects)."""
    return plan_input(plan, rule, "row")


def scaling_table_of(plan, rule: str) -> Callable:
    """The SysAdmin scaling table Figure 2 draws."""
    return plan_input(plan, rule, "scaling")


def frontier_of(plan, rule: str) -> Callable:
    """The SysAdmin RD frontier rows Figure 2 draws."""
    return plan_input(plan, rule, "frontier")


def compared_tables_of(plan) -> Callable:
    """The tables the comparison reads, named per compared variant ``v``: ``certificates_<v>``,
    ``table1_<v>``, ``scaling_<v>``, ``table2_<v>`` (for ``unpack``: the names follow the variants)."""
    return job_inputs(plan, "comparison")


def job_params(plan, rule: str) -> dict:
    """Params of pattern rule ``rule``: one function per key of :data:`JOB_PARAM_KEYS`."""
    return {k: (lambda w, k=k: plan.job(rule, w).params.get(k)) for k in JOB_PARAM_KEYS}


def batch_job_params(plan, rule: str) -> dict:
    """Params of pattern rule ``rd`` or ``plan_fixed`` (a batch of one): one function per key of
    :data:`BATCH_PARAM_KEYS`, the params a batch of one had as a rule of its own, so that no run reruns
    for the rule it is made by (Snakemake's params trigger compares every param's value)."""
    return {k: (lambda w, k=k: plan.job(rule, w).params[k]) for k in BATCH_PARAM_KEYS}


def explicit_ladder_domains(plan) -> str:
    """The ``domain`` wildcard constraint of ``rd`` and ``plan_fixed``: any domain id but the selected
    domains with an ``auto`` ladder (:meth:`rdabs.pipeline.Plan.auto_domains`, whose fits and plans
    ``rd_auto`` and ``plan_fixed_auto`` make: docs/pipeline.md#auto-ladders), so that no path matches
    both rules. The domain is followed by ``/`` in every path of these rules."""
    auto_domains = plan.auto_domains()
    if not auto_domains:
        return registry.ID_REGEX
    return "(?!(?:" + "|".join(auto_domains) + ")/)" + registry.ID_REGEX


def job_resources(plan, rule: str) -> dict:
    """Resources of pattern rule ``rule``: ``mem_mb`` and ``runtime`` (minutes) of the job for these wildcards."""
    return {"mem_mb": lambda w: plan.job_resources(rule, w)[0], "runtime": lambda w: plan.job_resources(rule, w)[1]}


def generated(plan, kind: str) -> list:
    """The plan's jobs of ``kind`` that need a rule of their own: batches of several fits (``rd``) or
    fixed-beta plans (``plan_fixed``), and aliases (``alias``)."""
    return [j for j in plan.generated_jobs() if j.kind == kind]


def batch_outputs(job, update: Callable) -> list:
    """The outputs of batch ``job``, each flagged with Snakemake's ``update`` when the job keeps the
    fits it finds right (a chunk of several artifacts, docs/pipeline.md#batching)."""
    return [update(p) for p in job.output_list] if job.update else job.output_list


def batch_params(job) -> dict:
    """The params of batch ``job`` (:data:`BATCH_PARAM_KEYS`)."""
    return {k: job.params[k] for k in BATCH_PARAM_KEYS}


def read_ladder(checkpoints, art) -> dict:
    """The ladders of a domain with an ``auto`` ladder, once its ``ladder`` checkpoint has run
    (``checkpoints``: Snakemake's; the plan's ``ladder_reader``, docs/pipeline.md#auto-ladders)."""
    checkpoints.ladder.get(variant=art.owner, domain=art.domain)
    from rdabs.stages.ladder import read_ladders

    return read_ladders(art.owner_path)


# -- investigations (workflow/rules/investigations.smk) ----------------------------------------------

INVESTIGATED_VARIANTS = ("paper", "exact")
"""The variants the investigations compare."""

DOMAIN_ARTIFACTS = ("mdp", "metric", "plan_base", "plan_adaptive", "rd")
"""The artifacts of a domain an investigation that refits reads."""

PLAN_ARTIFACTS = ("plan_base", "plan_adaptive", "plan_fixed")
"""The planning traces of a domain."""


def domain_artifacts(plan, variant: str, domain: str) -> list[str]:
    """The variant's own ids (aliases of shared files included) of the MDP, metric, base and adaptive
    plans and fits of ``domain``."""
    return [a.path for a in plan.artifacts(variant, domain).values() if a.name in DOMAIN_ARTIFACTS]


def plan_artifacts(plan, variant: str, domain: str) -> list[str]:
    """The variant's base, adaptive and fixed-beta plans of ``domain``, in that order."""
    arts = plan.artifacts(variant, domain).values()
    return [a.path for kind in PLAN_ARTIFACTS for a in arts if a.name == kind]


def rd_ladders(plan, variant: str, domains) -> dict:
    """Domain -> the variant's Blahut-Arimoto iteration caps and its fixed and adaptive ladders."""
    out = {}
    for d in domains:
        rd = domain_block(plan.resolved[variant], d)["rd"]
        out[d] = {
            **{k: rd[k] for k in ("max_outer", "max_inner")},
            "fixed_betas": plan.ladder(variant, d, "fixed"),
            "adaptive_betas": plan.ladder(variant, d, "adaptive"),
        }
    return out


def investigated_splits(plan) -> list[str]:
    """The Table 1 rows whose split differs from the published one, among the planned domains."""
    from rdabs.analysis.paper_values import TABLE1_SPLIT_DIFFERS

    return [d for d in TABLE1_SPLIT_DIFFERS if d in plan.domains]


def sysadmin_domains(plan) -> list[str]:
    """The planned domains that take part in the SysAdmin scaling table."""
    return [d for d in plan.domains if plan.known[d].takes_part_in("sysadmin_scaling")]


def split_params(plan) -> dict:
    """Params of the Table 1 split investigations (``table1_split_ties``, ``table1_warm_mode``)."""
    paper = plan.resolved["paper"]
    return {
        "variant": "paper",
        "rd": dict(paper["rd"]),
        "domains": rd_ladders(plan, "paper", investigated_splits(plan)),
        "table1_tol": paper["selection"]["table1_tol"],
    }


def table2_params(plan) -> dict:
    """Params of ``table2_readings``."""
    doms = sysadmin_domains(plan)
    paper = plan.resolved["paper"]
    return {
        "variants": list(INVESTIGATED_VARIANTS),
        "domains": [[plan.known[d].size, d] for d in doms],
        "sysadmin_fraction": paper["selection"]["sysadmin_fraction"],
        "rd": dict(paper["rd"]),
        "ladders": rd_ladders(plan, "paper", doms[:1])[doms[0]] if doms else {},
        "tables": {"paper": {"table2_factor_probes.csv": plan.aggregate_path("table2", "paper")}},
    }


def certificate_failures_params(plan) -> dict:
    """Params of ``certificate_failures``."""
    return {
        "variants": list(INVESTIGATED_VARIANTS),
        "tables": {
            v: {"certificate_summary.csv": plan.aggregate_path("certificate_summary", v)} for v in INVESTIGATED_VARIANTS
        },
    }


def certificate_failures_inputs(plan) -> list[str]:
    """Inputs of ``certificate_failures``: both certificate summaries and every plan of both variants."""
    summaries = [plan.aggregate_path("certificate_summary", v) for v in INVESTIGATED_VARIANTS]
    return summaries + [p for v in INVESTIGATED_VARIANTS for d in plan.domains for p in plan_artifacts(plan, v, d)]


def split_inputs(plan) -> list[str]:
    """Inputs of the Table 1 split investigations: the `paper` artifacts of the investigated rows."""
    return [p for d in investigated_splits(plan) for p in domain_artifacts(plan, "paper", d)]


def table2_readings_inputs(plan) -> list[str]:
    """Inputs of ``table2_readings``: the `paper` Table 2 and the SysAdmin artifacts of both variants."""
    doms = sysadmin_domains(plan)
    arts = [p for v in INVESTIGATED_VARIANTS for d in doms for p in domain_artifacts(plan, v, d)]
    return [plan.aggregate_path("table2", "paper"), *arts]


__all__ = [
    "BATCH_PARAM_KEYS",
    "adaptive_plan_of",
    "batch_job_params",
    "explicit_ladder_domains",
    "base_plan_of",
    "baselines_of",
    "compared_tables_of",
    "fit_of",
    "fits_of",
    "fixed_fits_of",
    "fixed_plans_of",
    "frontier_of",
    "mdp_of",
    "metric_of",
    "link_owner_of",
    "optional_inputs",
    "outside_files_of",
    "plan_input",
    "plans_of",
    "previous_fit_of",
    "report_row_of",
    "scaling_table_of",
    "DOMAIN_ARTIFACTS",
    "INVESTIGATED_VARIANTS",
    "JOB_PARAM_KEYS",
    "PLAN_ARTIFACTS",
    "batch_outputs",
    "batch_params",
    "certificate_failures_inputs",
    "certificate_failures_params",
    "domain_artifacts",
    "generated",
    "investigated_splits",
    "job_inputs",
    "job_params",
    "job_resources",
    "plan_artifacts",
    "rd_ladders",
    "read_ladder",
    "split_inputs",
    "split_params",
    "sysadmin_domains",
    "table2_params",
    "table2_readings_inputs",
]
