"""The plan of the workflow: every artifact and every job, computed from the validated config.

The Snakemake rule files are thin lookups into :class:`Plan`; the same plan is computed outside
Snakemake by ``python -m rdabs check``, by the tests and by the benchmarks. Design:
``docs/pipeline.md`` (anchors ``plan``, ``recipes``, ``owners``, ``aliases``, ``batching``, ``subsets``).

The modules, by role (docs/pipeline.md#plan):

* :mod:`~rdabs.pipeline.names`: the paper's domains, the compared variants, the plan's errors and the
  ``{subset}`` directories of aggregates (domain tags).
* :mod:`~rdabs.pipeline.ladders`: domains and their ladders, ``auto`` ladders read from their artifact,
  the fit that holds each rung.
* :mod:`~rdabs.pipeline.artifacts`: nodes, recipes, owners and artifacts of a variant and domain.
* :mod:`~rdabs.pipeline.jobs`: :class:`Job`, :func:`resources`, the job writing one artifact and its
  ``code`` param.
* :mod:`~rdabs.pipeline.batches`: batches of fits and fixed-beta plans, alias jobs, the jobs that need
  a rule of their own.
* :mod:`~rdabs.pipeline.reports`: per-domain reports.
* :mod:`~rdabs.pipeline.aggregates`: tables, figures and the comparison.
* :mod:`~rdabs.pipeline.targets`: what ``rule all`` asks for and every file the jobs write.
* :mod:`~rdabs.pipeline.plan`: :class:`Plan`, composed of the role classes of the modules above.

* **Jobs.** Single-artifact stages (mdp, metric, baselines, base and adaptive plans) are one job per
  artifact (pattern rules). RD fits and fixed-beta plans are *batches*: one job per ladder chunk of
  an owner variant (top-level config key ``batch``), each output one artifact. Aliases are one job
  per (variant, owner job). Tables, figures and the comparison are per variant (and subset).
"""

from rdabs.pipeline.aggregates import AGGREGATES
from rdabs.pipeline.artifacts import (
    AFTER_LADDER,
    ARTIFACT_STAGE,
    AUTO_RULES,
    BATCHED,
    SINGLE_RULES,
    Artifact,
    Key,
    Node,
    recipe_hash,
)
from rdabs.pipeline.batches import chunks
from rdabs.pipeline.jobs import SIZING_STAGE, Job, resources
from rdabs.pipeline.names import (
    ABLATION_PREFIX,
    COMPARED,
    FAMILIES,
    PAPER_DOMAINS,
    SUBSET_ROOT,
    LadderPending,
    PlanError,
    canonical_domains,
    covered,
    domains_tag,
    family_of,
    parse_domains_tag,
    parse_subset_dir,
    subset_dir,
)
from rdabs.pipeline.plan import Plan, distinct_artifacts
from rdabs.pipeline.reports import REPORT_RULES

__all__ = [
    "ABLATION_PREFIX",
    "AFTER_LADDER",
    "AGGREGATES",
    "ARTIFACT_STAGE",
    "AUTO_RULES",
    "Artifact",
    "BATCHED",
    "COMPARED",
    "FAMILIES",
    "Job",
    "Key",
    "LadderPending",
    "Node",
    "PAPER_DOMAINS",
    "Plan",
    "PlanError",
    "REPORT_RULES",
    "SINGLE_RULES",
    "SIZING_STAGE",
    "SUBSET_ROOT",
    "canonical_domains",
    "chunks",
    "covered",
    "distinct_artifacts",
    "domains_tag",
    "family_of",
    "parse_domains_tag",
    "parse_subset_dir",
    "recipe_hash",
    "resources",
    "subset_dir",
]
