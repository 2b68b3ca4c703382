"""The plan of the workflow: every artifact and every job, computed from the validated config.

The Snakemake rule files are thin lookups into :class:`Plan`; the same plan is computed outside
Snakemake by ``python -m rdabs check``, by the tests and by the benchmarks. Design:
``docs/pipeline.md`` (anchors ``recipes``, ``owners``, ``aliases``, ``batching``, ``subsets``).

* **Artifacts.** Per variant and domain, the HDF5 artifacts are the MDP, the metric, one RD fit per
  rung of the fixed and the adaptive ladder (an adaptive rung reuses the fixed fit where the
  ladders coincide, and with cold fits wherever the fixed ladder has the same beta;
  docs/method.md#ladders), the base / fixed-beta / adaptive plans and the baselines.
* **Recipes.** Each artifact has a *recipe*: a sha256 over its artifact name and location (domain,
  family, beta), its stage, the parameters its runner receives, the stage's code hash
  (:func:`rdabs.provenance.source_hash`), the recipes of its inputs and the sha256 of any outside
  input file. Two variants whose recipes for the same location are equal compute the same bytes.
* **Owners.** The file of an artifact lives at the path of its *owner*: the first variant in
  ``variant_overrides`` order (every defined variant, selected or not, so ids never move when the
  selection changes) with an equal recipe at that location. Every consumer reads the owner's file;
  the path of a non-owner is a relative symlink to it (an *alias*).
* **Jobs.** Single-artifact stages (mdp, metric, baselines, base and adaptive plans) are one job per
  artifact (pattern rules). RD fits and fixed-beta plans are *batches*: one job per ladder chunk of
  an owner variant (top-level config key ``batch``), each output one artifact. Aliases are one job
  per (variant, owner job). Tables, figures and the comparison are per variant (and subset).
* **Subsets.** An aggregate (table, figure, comparison) names the domains it covers when they are
  not the paper's full set (:data:`PAPER_DOMAINS`), and the comparison names its variants when they
  are not exactly ``paper`` and ``exact``: ``results/<variant>/tables/subsets/domains=taxi/...``.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import re
import shlex
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

from rdabs import paths
from rdabs.config import TOY_DOMAINS, ConfigError, domain_block, domain_ids, domain_kind, ladders, resolve_variant
from rdabs.paths import format_beta
from rdabs.provenance import source_hash
from rdabs.store import canonical_json, file_sha256

SYSADMIN_PAPER_N = (2, 3, 4, 5, 6, 7)
PAPER_DOMAINS: tuple[str, ...] = TOY_DOMAINS + tuple(f"sysadmin_n{n}" for n in SYSADMIN_PAPER_N)
"""The domains of the paper's experiments: Table 1 and Figure 1 (the three toy domains), the SysAdmin
scaling table, Table 2 and Figure 2 (N = 2..7). Aggregates over exactly these keep the plain paths."""

COMPARED = ("paper", "exact")
"""The two variants every comparison puts side by side; further variants in a run are ablations."""
ABLATION_PREFIX = "ablate_"

ARTIFACT_STAGE = {
    "mdp": "mdp",
    "metric": "metric",
    "rd": "rd",
    "plan_base": "plan",
    "plan_fixed": "plan",
    "plan_adaptive": "plan",
    "baselines": "baselines",
}
"""HDF5 artifact name (:data:`rdabs.paths.ARTIFACTS`) -> the stage whose runner writes it."""

SINGLE_RULES = ("mdp", "metric", "baselines", "plan_base", "plan_adaptive")
"""Artifacts made by one pattern rule each (one job per artifact); ``rd`` and ``plan_fixed`` are batched."""
BATCHED = ("rd", "plan_fixed")

AGGREGATES = {
    # rule: (stage, runner script, outputs {name: artifact}, domain family)
    "table1": ("tables", "table1", {"csv": "table1", "md": "table1_md"}, "toy"),
    "sysadmin_scaling": (
        "tables",
        "sysadmin_scaling",
        {"csv": "sysadmin_scaling", "md": "sysadmin_scaling_md", "frontier": "sysadmin_frontier"},
        "sysadmin",
    ),
    "table2": ("tables", "table2", {"csv": "table2", "summary": "table2_summary", "md": "table2_md"}, "sysadmin"),
    "certificate_summary": ("tables", "certificate_summary", {"csv": "certificate_summary"}, "all"),
    "figure1": ("figures", "figure1", {"pdf": "figure1", "png": "figure1_png"}, "toy"),
    "figure2": ("figures", "figure2", {"pdf": "figure2", "png": "figure2_png"}, "sysadmin"),
    "comparison": (
        "comparison",
        "comparison",
        {
            "md": "comparison",
            "csv": "comparison_csv",
            "png": "comparison_png",
            "pdf": "comparison_pdf",
            "summary": "results_summary",
        },
        "all",
    ),
}
"""Aggregate rules: stage (code hash), script, named outputs and the domains they cover."""

SUBSET_ROOT = "subsets"
_SUBSET_TOKEN = re.compile(r"sysadmin_n(\d+)(?:-(\d+))?\Z")


class PlanError(ValueError):
    """A request the plan cannot answer (unknown variant, domain, artifact or subset)."""


def _sha(obj) -> str:
    """sha256 of the canonical JSON of ``obj`` (as :func:`rdabs.store.canonical_json`: sorted keys, no
    whitespace; config values are JSON-native, so no conversion pass is needed)."""
    text = json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=True, default=_json_default)
    return hashlib.sha256(text.encode()).hexdigest()


def _json_default(obj):
    return json.loads(canonical_json(obj))


def recipe_hash(name: str, at: dict, stage: str, params: dict, code: str, inputs: dict, files: dict) -> str:
    """The recipe of one artifact (docs/pipeline.md#recipes): sha256 over the canonical JSON of its
    artifact name, location ``at`` (domain and the other wildcards except the variant), stage, runner
    params, the stage's code hash, its inputs' recipes (role -> recipe or list of recipes) and the
    sha256 of its outside input files (path -> sha256)."""
    return _sha(
        {"artifact": name, "at": at, "stage": stage, "params": params, "code": code, "inputs": inputs, "files": files}
    )


def outside_files(params: dict) -> dict[str, str]:
    """Outside input files named by an MDP's build parameters (a user's ``.npz``/``.h5``/PRISM file:
    any string value under a ``path`` key) -> their sha256, so that a changed file changes the
    recipe. A missing file is an error naming it."""
    out = {}

    def visit(obj):
        if isinstance(obj, dict):
            for k, v in obj.items():
                if k == "path" and isinstance(v, str):
                    p = Path(v)
                    if not p.is_file():
                        raise PlanError(f"outside input file {v!r} (mdp parameter 'path') does not exist")
                    out[v] = file_sha256(p)
                else:
                    visit(v)
        elif isinstance(obj, list):
            for v in obj:
                visit(v)

    visit(params)
    return out


# ----------------------------------------------------------------------------------------------
# subsets: aggregate ids that name the domains (and variants) they cover
# ----------------------------------------------------------------------------------------------


def _sysadmin_n(domain: str) -> int | None:
    m = _SUBSET_TOKEN.fullmatch(domain)
    return int(m.group(1)) if m and m.group(2) is None else None


def canonical_domains(domains) -> list[str]:
    """Domains in canonical order: the toy domains in paper order, then SysAdmin by N."""
    doms = list(dict.fromkeys(domains))
    toys = [d for d in TOY_DOMAINS if d in doms]
    sys_ = sorted((d for d in doms if _sysadmin_n(d) is not None), key=_sysadmin_n)
    rest = [d for d in doms if d not in toys and d not in sys_]
    return toys + sys_ + sorted(rest)


def family_of(domain: str) -> str:
    return "sysadmin" if _sysadmin_n(domain) is not None else "toy"


def covered(domains, family: str) -> list[str]:
    """The domains of ``domains`` an aggregate of ``family`` (toy, sysadmin, all) covers."""
    return canonical_domains(d for d in domains if family == "all" or family_of(d) == family)


def domains_tag(domains) -> str:
    """``four_rooms+taxi``, ``sysadmin_n2-8``, ``doorkey+sysadmin_n2-3+sysadmin_n5`` (runs of N compressed)."""
    doms = canonical_domains(domains)
    tokens, run = [], []
    for d in doms + [None]:
        n = _sysadmin_n(d) if d is not None else None
        if n is not None and run and n == run[-1] + 1:
            run.append(n)
            continue
        if run:
            tokens.append(f"sysadmin_n{run[0]}" + (f"-{run[-1]}" if len(run) > 1 else ""))
            run = []
        if n is not None:
            run = [n]
        elif d is not None:
            tokens.append(d)
    return "+".join(tokens)


def parse_domains_tag(tag: str) -> list[str]:
    """Inverse of :func:`domains_tag`."""
    out = []
    for tok in tag.split("+"):
        m = _SUBSET_TOKEN.fullmatch(tok)
        if m:
            a, b = int(m.group(1)), int(m.group(2) or m.group(1))
            if b < a:
                raise PlanError(f"subset token {tok!r}: empty range")
            out += [f"sysadmin_n{n}" for n in range(a, b + 1)]
        elif tok in TOY_DOMAINS:
            out.append(tok)
        else:
            raise PlanError(f"subset token {tok!r} names no domain (known: {list(TOY_DOMAINS)}, sysadmin_n<N>[-<M>])")
    return out


def subset_dir(domains, family: str, variants=None) -> str:
    """The ``{subset}`` wildcard value of an aggregate over ``domains`` (and, for the comparison, its
    ``variants``): ``""`` for the paper's full set and ``paper, exact``, else ``subsets/<tag>/`` with
    ``<tag>`` = ``domains=<domains_tag>`` and/or ``variants=<v1>+<v2>...`` joined by a comma."""
    doms = covered(domains, family)
    parts = []
    if doms != covered(PAPER_DOMAINS, family):
        parts.append(f"domains={domains_tag(doms)}")
    if variants is not None and list(variants) != list(COMPARED):
        parts.append("variants=" + "+".join(variants))
    return f"{SUBSET_ROOT}/{','.join(parts)}/" if parts else ""


def parse_subset_dir(subset: str, family: str) -> tuple[list[str], list[str] | None]:
    """Inverse of :func:`subset_dir`: ``(domains, variants or None)``."""
    if subset == "":
        return covered(PAPER_DOMAINS, family), None
    m = re.fullmatch(rf"{SUBSET_ROOT}/([^/]+)/", subset)
    if not m:
        raise PlanError(f"subset {subset!r} is not {SUBSET_ROOT}/<tag>/")
    doms, variants = covered(PAPER_DOMAINS, family), None
    for part in m.group(1).split(","):
        key, _, value = part.partition("=")
        if key == "domains" and value:
            doms = covered(parse_domains_tag(value), family)
        elif key == "variants" and value:
            variants = value.split("+")
        else:
            raise PlanError(f"subset {subset!r}: part {part!r} is not domains=... or variants=...")
    if not doms:
        raise PlanError(f"subset {subset!r} covers no {family} domain")
    return doms, variants


# ----------------------------------------------------------------------------------------------
# artifacts and jobs
# ----------------------------------------------------------------------------------------------


Key = tuple  # (artifact name, ((wildcard, value), ...)) within one variant and domain


@dataclass(eq=False)
class Node:
    """One artifact of one variant (before owners are known): its params, inputs and recipe."""

    name: str
    domain: str
    where: tuple
    stage: str
    params: dict
    inputs: dict  # role -> Key | list[Key]
    recipe: str


@dataclass(eq=False)
class Artifact:
    """One HDF5 artifact of one variant: where its id is, who owns its file, what it is made of."""

    name: str
    variant: str
    domain: str
    where: dict
    stage: str
    params: dict
    recipe: str
    owner: str
    inputs: dict  # role -> Artifact | list[Artifact]
    root: str = paths.RESULTS

    @property
    def wildcards(self) -> dict:
        return {"variant": self.variant, "domain": self.domain, **self.where}

    def _path(self, variant: str) -> str:
        return paths.path(self.name, root=self.root, variant=variant, domain=self.domain, **self.where)

    @cached_property
    def path(self) -> str:
        """This variant's path (a symlink to the owner's file when the variant does not own it)."""
        return self._path(self.variant)

    @cached_property
    def owner_path(self) -> str:
        """Where the file is: the owner variant's path."""
        return self._path(self.owner) if self.owner != self.variant else self.path

    @cached_property
    def id(self) -> str:
        return self.path[len(self.root) + 1 :]

    @cached_property
    def owner_id(self) -> str:
        return self.owner_path[len(self.root) + 1 :]

    @property
    def is_owner(self) -> bool:
        return self.owner == self.variant

    def expect(self) -> dict:
        """What a consumer checks before reading this artifact (docs/pipeline.md#identity)."""
        return {"id": self.owner_id, "stage": self.stage, "recipe": self.recipe}


@dataclass(eq=False)
class Job:
    """One job of the workflow, with everything a Snakemake rule needs.

    ``rule``: the rule name (a pattern rule for single-artifact stages and aggregates, a generated
    rule for batches and aliases). ``outputs``: named outputs (pattern rules) or a list (generated
    rules). ``params``: the Snakemake params; a single-artifact job has ``p`` (what the runner
    receives), ``recipe`` (of its output) and ``expect`` (role -> identity of each HDF5 input); a
    batch has ``items``, one such record per output. ``shell``: the command of an alias job.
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
    script: str | None = None
    shell: str | None = None
    mem_mb: int = 500
    runtime: int = 2
    update: bool = False
    local: bool = False
    overrides: str | None = None  # the pattern rule an alias job takes precedence over
    artifacts: list = field(default_factory=list)  # the artifacts a compute job writes

    @property
    def output_list(self) -> list[str]:
        return list(self.outputs.values()) if isinstance(self.outputs, dict) else list(self.outputs)


# Per-job resources for cluster schedulers, sized from measured runs (benchmarks/*.tsv, 2-core x86_64):
# the default config (2026-12-13) and, for sysadmin_n8, config.n8.yaml (bench/results/n8.json). mem_mb is
# ~2.5x the largest max_rss seen for that rule and domain, runtime (minutes) >= 5x the longest wall time of
# a one-artifact job. A batch of k artifacts gets the one-artifact runtime x ceil(k / 10): SysAdmin jobs
# are mostly start-up, so ten artifacts per one-artifact runtime keep a margin of >= 5x (measured: 90
# N = 7 fits in one job took 31 s). SysAdmin beyond N = 8 is not measured: its metric gets the N = 8
# runtime scaled by the ~20x cost growth per added machine (4x orbit pairs x 5x per transport solve),
# every other rule generous sizes.
_MEASURED = {  # rule: (default mem_mb, default runtime, {domain: (mem_mb, runtime)})
    "mdp": (500, 2, {}),
    "metric": (
        1000,
        3,
        {
            "four_rooms": (1000, 5),
            "taxi": (1000, 5),
            "sysadmin_n6": (1000, 5),
            "sysadmin_n7": (2000, 10),
            "sysadmin_n8": (8000, 180),
        },
    ),
    "rd": (500, 3, {"taxi": (1500, 5), "four_rooms": (1000, 5), "sysadmin_n8": (1000, 3)}),
    "plan_base": (1000, 3, {}),
    "plan_fixed": (1000, 3, {"taxi": (1000, 5)}),
    "plan_adaptive": (1000, 3, {"sysadmin_n7": (2500, 5), "taxi": (1500, 5), "sysadmin_n8": (6000, 5)}),
    "baselines": (1000, 2, {}),
    "tables": (1000, 3, {}),
    "figures": (1000, 3, {}),
    "comparison": (500, 2, {}),
    "alias": (100, 1, {}),
}
_BEYOND_N8 = {"metric": (32000, 3600)}  # rule: (mem_mb, runtime) for SysAdmin N >= 9
_BEYOND_N8_DEFAULT = (16000, 240)


def resources(rule: str, domain: str = "", items: int = 1) -> tuple[int, int]:
    """``(mem_mb, runtime minutes)`` of a job of ``rule`` for ``domain`` with ``items`` outputs."""
    base_mem, base_rt, per = _MEASURED[rule]
    n = _sysadmin_n(domain)
    if n is not None and n >= 9 and rule != "alias":
        mem, rt = _BEYOND_N8.get(rule, _BEYOND_N8_DEFAULT)
    else:
        mem, rt = per.get(domain, (base_mem, base_rt))
    return mem, rt * max(1, math.ceil(items / 10))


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


def _key(name: str, **where) -> Key:
    return (name, tuple(sorted((k, str(v)) for k, v in where.items())))


def _rule_id(*parts) -> str:
    """A rule name from parts: characters other than letters, digits and ``_`` become ``_``."""
    return "__".join(re.sub(r"\W", "_", str(p)) for p in parts)


class Plan:
    """Every artifact and job of a validated config (``rdabs.config.validate_config``).

    ``variants`` are the selected variants (config ``variants``), ``defined`` every variant of
    ``variant_overrides`` (the owner order), ``domains`` the selected domain ids
    (:func:`rdabs.config.domain_ids`, the one place that enumerates them). Lookups work for any
    defined variant and any valid domain id, selected or not. ``workflow_dir`` (the folder holding
    ``workflow/scripts``) adds each script's hash to the jobs' ``code`` params, so that editing a
    script reruns its jobs.
    """

    def __init__(self, config: dict, *, root: str = paths.RESULTS, workflow_dir=None, schema_path=None):
        self.config = config
        self.root = root
        self.defined = list(config["variant_overrides"])
        self.variants = list(config["variants"])
        self.domains = domain_ids(config)
        unknown = [v for v in self.variants if v not in self.defined]
        if unknown:
            raise ConfigError(f"config key variants: unknown variants {unknown}; defined variants: {self.defined}")
        if not self.variants:
            raise ConfigError("config key variants: the selection is empty; name at least one variant")
        if not self.domains:
            raise ConfigError(
                f"config keys domains / sysadmin_n: the selection is empty (domains={list(config['domains'])}, "
                f"sysadmin_n={list(config.get('sysadmin_n', []))}); select at least one domain"
            )
        self.resolved = {v: resolve_variant(config, v) for v in self.defined}
        self.batch = {k: dict(v) for k, v in (config.get("batch") or {}).items()}
        self.workflow_dir = Path(workflow_dir) if workflow_dir is not None else None
        self.schema_path = schema_path  # None: the repository's workflow/schemas/config.schema.yaml
        self._nodes: dict = {}
        self._artifacts: dict = {}
        self._jobs: dict = {}
        self._generated = None

    # -- per variant and domain ---------------------------------------------------------------

    def _check(self, variant: str, domain: str) -> None:
        if variant not in self.resolved:
            raise PlanError(f"unknown variant {variant!r}; defined variants: {self.defined}")
        try:
            domain_kind(domain)
        except ConfigError as e:
            raise PlanError(str(e)) from None

    def ladders(self, variant: str, domain: str) -> dict[str, list[float]]:
        """``{"fixed": [...], "adaptive": [...]}`` of ``variant`` in ``domain`` (cached)."""
        key = ("ladders", variant, domain)
        if key not in self._jobs:
            self._check(variant, domain)
            self._jobs[key] = ladders(self.resolved[variant], domain)
        return self._jobs[key]

    def ladder(self, variant: str, domain: str, family: str) -> list[float]:
        return self.ladders(variant, domain)[family]

    def fit_key(self, variant: str, domain: str, family: str, beta: float) -> Key:
        """The artifact holding rung ``beta`` of ``family``: adaptive rungs reuse the fixed fit when the
        ladders coincide (docs/method.md#ladders), and in cold mode whenever the fixed ladder has the same
        beta (independent cold fits are deterministic, so the refit would be identical)."""
        ck = ("fit", variant, domain, family, beta)
        if ck in self._jobs:
            return self._jobs[ck]
        fam = family
        if family == "adaptive":
            lad = self.ladders(variant, domain)
            cold = not self.resolved[variant]["rd"]["warm_start"]
            if set(lad["fixed"]) == set(lad["adaptive"]) or (cold and float(beta) in lad["fixed"]):
                fam = "fixed"
        self._jobs[ck] = key = ("rd", (("beta", format_beta(beta)), ("family", fam)))
        return key

    def nodes(self, variant: str, domain: str) -> dict[Key, Node]:
        """The artifacts of ``variant`` in ``domain`` (key -> :class:`Node`), inputs before consumers."""
        cache_key = (variant, domain)
        if cache_key in self._nodes:
            return self._nodes[cache_key]
        self._check(variant, domain)
        r = self.resolved[variant]
        block = domain_block(r, domain)
        kind, extra = domain_kind(domain)
        out: dict[Key, Node] = {}

        def add(name, params, inputs=None, files=None, **where):
            key = _key(name, **where)
            inputs = inputs or {}
            stage = ARTIFACT_STAGE[name]
            in_recipes = {
                role: ([out[k].recipe for k in ks] if isinstance(ks, list) else out[ks].recipe)
                for role, ks in inputs.items()
            }
            at = {"domain": domain, **dict(key[1])}
            rec = recipe_hash(name, at, stage, params, source_hash(stage), in_recipes, files or {})
            out[key] = Node(name, domain, key[1], stage, params, inputs, rec)
            return key

        mdp_p = {"kind": kind, "build": {**block["mdp"], **extra, "gamma": r["gamma"]}}
        mdp = add("mdp", mdp_p, files=outside_files(mdp_p))
        metric = add("metric", dict(block["metric"]), {"mdp": mdp})
        common = {"mdp": mdp, "metric": metric}
        add("baselines", dict(r["baselines"]), dict(common))

        rd, dom_rd = r["rd"], block["rd"]
        lad = self.ladders(variant, domain)
        for family in ("fixed", "adaptive"):
            prev = None
            for b in lad[family]:
                key = self.fit_key(variant, domain, family, b)
                if dict(key[1])["family"] != family:  # reused fixed fit (cold mode or equal ladders)
                    prev = key
                    continue
                beta = format_beta(b)
                params = {
                    "family": family,
                    "beta": float(beta),
                    "max_outer": dom_rd["max_outer"],
                    "max_inner": dom_rd["max_inner"],
                    "tol": rd["tol"],
                    "prune_threshold": rd["prune_threshold"],
                    "q_floor": rd["q_floor"],
                    "tie_rtol": rd["tie_rtol"],
                    "outer_stop": rd["outer_stop"],
                    "objective_eps": rd["objective_eps"],
                    "warm_start": rd["warm_start"],
                    "store_full_encoder": rd["warm_start"],
                }
                inputs = dict(common)
                if rd["warm_start"] and prev is not None:
                    inputs["previous"] = prev
                prev = add("rd", params, inputs, family=family, beta=beta)

        pl = r["plan"]

        def plan_params(kind_, **extra_):
            return {
                "kind": kind_,
                "budget": block["plan"]["budget"],
                "residual": pl["residual"],
                "switch_error": pl["switch_error"],
                "tie_rtol": pl["tie_rtol"],
                "value_iteration_tol": pl["value_iteration_tol"],
                "value_iteration_max_iter": pl["value_iteration_max_iter"],
                "merge_duplicates": rd["merge_duplicates"],
                **extra_,
            }

        add("plan_base", plan_params("base"), dict(common))
        for b in lad["fixed"]:
            beta = format_beta(b)
            fit = self.fit_key(variant, domain, "fixed", b)
            add("plan_fixed", plan_params("fixed", beta=float(beta)), {**common, "fit": fit}, beta=beta)
        fits = [self.fit_key(variant, domain, "adaptive", b) for b in lad["adaptive"]]
        add("plan_adaptive", plan_params("adaptive", betas=lad["adaptive"]), {**common, "fits": fits})
        self._nodes[cache_key] = out
        return out

    def owner(self, variant: str, domain: str, key: Key) -> str:
        """The first defined variant whose artifact at ``key`` has the same recipe as ``variant``'s."""
        rec = self.nodes(variant, domain)[key].recipe
        for u in self.defined:
            n = self.nodes(u, domain).get(key)
            if n is not None and n.recipe == rec:
                return u
        raise AssertionError("unreachable: a variant owns its own recipe")

    def artifacts(self, variant: str, domain: str) -> dict[Key, Artifact]:
        """The artifacts of ``variant`` in ``domain`` with owners and input artifacts resolved."""
        cache_key = (variant, domain)
        if cache_key in self._artifacts:
            return self._artifacts[cache_key]
        out: dict[Key, Artifact] = {}
        for key, n in self.nodes(variant, domain).items():
            inputs = {
                role: ([out[k] for k in ks] if isinstance(ks, list) else out[ks]) for role, ks in n.inputs.items()
            }
            out[key] = Artifact(
                n.name,
                variant,
                domain,
                dict(n.where),
                n.stage,
                n.params,
                n.recipe,
                self.owner(variant, domain, key),
                inputs,
                self.root,
            )
        self._artifacts[cache_key] = out
        return out

    def artifact(self, variant: str, name: str, domain: str, **where) -> Artifact:
        """The artifact ``name`` of ``variant`` in ``domain`` at ``where`` (``family``, ``beta``)."""
        if "beta" in where:
            where["beta"] = format_beta(where["beta"])
        key = _key(name, **where)
        arts = self.artifacts(variant, domain)
        if key not in arts:
            raise PlanError(
                f"{paths.path(name, root=self.root, variant=variant, domain=domain, **where)} is not an artifact "
                f"of variant {variant!r} (not on its ladders, or an adaptive rung that reuses the fixed fit)"
            )
        return arts[key]

    def lookup_id(self, artifact_id: str) -> Artifact | None:
        """The artifact whose id (path relative to the results root) is ``artifact_id``; None if none is."""
        try:
            name, wc = paths.parse(artifact_id)
        except paths.PathError:
            return None
        if name not in ARTIFACT_STAGE:
            return None
        variant, domain = wc.pop("variant"), wc.pop("domain")
        try:
            self._check(variant, domain)
            art = self.artifacts(variant, domain).get(_key(name, **wc))
        except PlanError:
            return None
        return art

    # -- jobs ---------------------------------------------------------------------------------

    def _code(self, stage: str, script: str | None) -> dict:
        code = {"package": source_hash(stage)}
        if script and self.workflow_dir is not None:
            f = self.workflow_dir / "workflow" / "scripts" / f"{script}.py"
            code["script"] = file_sha256(f)[:16]
        return code

    @staticmethod
    def _input_paths(inputs: dict) -> dict:
        return {
            role: ([a.owner_path for a in v] if isinstance(v, list) else v.owner_path) for role, v in inputs.items()
        }

    @staticmethod
    def _expect(inputs: dict) -> dict:
        return {role: ([a.expect() for a in v] if isinstance(v, list) else v.expect()) for role, v in inputs.items()}

    def _single_job(self, rule: str, variant: str, domain: str) -> Job:
        key = _key(rule)
        art = self.artifacts(variant, domain)[key]
        if not art.is_owner and (variant not in self.variants or domain not in self.domains):
            # for a selected variant and domain the alias rule takes precedence; otherwise there is none
            raise PlanError(
                f"{art.path} is an alias of {art.owner_path} (same recipe), and its variant or domain is not "
                f"selected: select them (--config variants=... domains=...) to make the alias, or ask for "
                f"{art.owner_path}"
            )
        stage = art.stage
        script = stage
        mem, rt = resources(rule, domain)
        return Job(
            rule=rule,
            kind=rule,
            variant=variant,
            domain=domain,
            outputs={"h5": art.path},
            inputs=self._input_paths(art.inputs),
            params={
                "p": art.params,
                "recipe": art.recipe,
                "expect": self._expect(art.inputs),
                "variant": variant,
                "domain": domain,
                "root": self.root,
                "code": self._code(stage, script),
            },
            log=paths.log_pattern(rule).format(**art.wildcards),
            benchmark=paths.benchmark_pattern(rule).format(**art.wildcards),
            script=script,
            mem_mb=mem,
            runtime=rt,
            artifacts=[art],
        )

    def batch_size(self, domain: str, name: str):
        kind = domain_kind(domain)[0]
        return self.batch.get(kind, {}).get(name, 1)

    def _batches(self, variant: str, domain: str) -> list[Job]:
        """The batch jobs (rd per family, fixed-beta plans) of owner ``variant`` in ``domain``: every
        artifact ``variant`` owns there, in ladder order, in chunks of the configured size."""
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
                jobs.append(self._batch_job(name, family, variant, domain, k, chunk))
        return jobs

    def _batch_job(self, name, family, variant, domain, k, chunk: list[Artifact]) -> Job:
        stage = ARTIFACT_STAGE[name]
        script = stage
        rule_parts = [name, variant, domain] + ([family] if family else []) + [k]
        outs = [a.path for a in chunk]
        internal = set(outs)
        items, inputs = [], {}
        for a in chunk:
            item_inputs = self._input_paths(a.inputs)
            items.append(
                {
                    "output": a.path,
                    "id": a.id,
                    "recipe": a.recipe,
                    "params": a.params,
                    "inputs": item_inputs,
                    "expect": self._expect(a.inputs),
                }
            )
            for role, p in item_inputs.items():
                for q in p if isinstance(p, list) else [p]:
                    if q not in internal:
                        inputs.setdefault(role, [])
                        if q not in inputs[role]:
                            inputs[role].append(q)
        inputs = {role: (v[0] if len(v) == 1 else v) for role, v in inputs.items()}
        where = dict(chunk[0].wildcards)
        if len(chunk) == 1:
            log = paths.log_pattern(name).format(**where)
            bench = paths.benchmark_pattern(name).format(**where)
        else:
            where["beta"] = f"batch-{k}"
            log = paths.log_pattern(name).format(**where).replace("beta=batch-", "batch-")
            bench = paths.benchmark_pattern(name).format(**where).replace("beta=batch-", "batch-")
        mem, rt = resources(name, domain, len(chunk))
        return Job(
            rule=_rule_id(*rule_parts),
            kind=name,
            variant=variant,
            domain=domain,
            outputs=outs,
            inputs=inputs,
            params={
                "batch": items,
                "variant": variant,
                "domain": domain,
                "root": self.root,
                "code": self._code(stage, script),
            },
            log=log,
            benchmark=bench,
            script=script,
            mem_mb=mem,
            runtime=rt,
            update=len(chunk) > 1,
            artifacts=list(chunk),
        )

    def producer(self, art: Artifact) -> Job:
        """The job that writes ``art``'s file (the owner's job)."""
        owner_art = self.artifacts(art.owner, art.domain)[_key(art.name, **art.where)]
        if art.name in SINGLE_RULES:
            return self.job(art.name, {"variant": art.owner, "domain": art.domain})
        for job in self.batch_jobs(art.owner, art.domain):
            if owner_art in job.artifacts:
                return job
        raise AssertionError(f"no batch job writes {owner_art.path}")

    def batch_jobs(self, variant: str, domain: str) -> list[Job]:
        key = ("batches", variant, domain)
        if key not in self._jobs:
            self._jobs[key] = self._batches(variant, domain)
        return self._jobs[key]

    def alias_jobs(self, variant: str, domain: str) -> list[Job]:
        """One job per owner job whose artifacts ``variant`` shares: relative symlinks at its own ids."""
        key = ("aliases", variant, domain)
        if key in self._jobs:
            return self._jobs[key]
        groups: dict[str, tuple[Job, list[Artifact]]] = {}
        for art in self.artifacts(variant, domain).values():
            if art.is_owner:
                continue
            prod = self.producer(art)
            # a pattern rule's job is named by its rule and owner (the domain is the alias's own)
            gid = f"{prod.rule}__{art.owner}" if prod.rule in SINGLE_RULES else prod.rule
            groups.setdefault(gid, (prod, []))[1].append(art)
        jobs = []
        for gid, (prod, arts) in groups.items():
            links = [os.path.relpath(a.owner_path, os.path.dirname(a.path)) for a in arts]
            cmd = " && ".join(f"ln -sfn {shlex.quote(t)} {shlex.quote(a.path)}" for t, a in zip(links, arts))
            jobs.append(
                Job(
                    rule=_rule_id("alias", variant, domain, gid),
                    kind="alias",
                    variant=variant,
                    domain=domain,
                    outputs=[a.path for a in arts],
                    inputs={"owners": [a.owner_path for a in arts]},
                    params={"links": links},
                    shell=cmd,
                    mem_mb=resources("alias")[0],
                    runtime=resources("alias")[1],
                    local=True,
                    overrides=prod.rule if prod.rule in SINGLE_RULES else None,
                    artifacts=arts,
                )
            )
        self._jobs[key] = jobs
        return jobs

    def generated_jobs(self) -> list[Job]:
        """Every job that needs a rule of its own (explicit outputs), for the selected domains: the
        aliases of each selected variant, and the batches of each variant that owns an artifact a
        selected variant needs (an owner need not be selected). Only jobs that ``rule all`` (or a
        requested file) needs ever run."""
        if self._generated is not None:
            return self._generated
        out = []
        for d in self.domains:
            owners = {a.owner for v in self.variants for a in self.artifacts(v, d).values() if a.name in BATCHED}
            for u in self.defined:
                if u in owners:
                    out += self.batch_jobs(u, d)
            for v in self.variants:
                out += self.alias_jobs(v, d)
        self._generated = out
        return out

    def job(self, rule: str, wildcards) -> Job:
        """The job of pattern rule ``rule`` for ``wildcards`` (a mapping, e.g. Snakemake's)."""
        items = wildcards.items() if hasattr(wildcards, "items") else wildcards
        wc = {k: str(v) for k, v in items}
        key = (rule, tuple(sorted(wc.items())))
        if key in self._jobs:
            return self._jobs[key]
        if rule in SINGLE_RULES:
            job = self._single_job(rule, wc["variant"], wc["domain"])
        elif rule in AGGREGATES:
            job = self._aggregate_job(rule, wc.get("variant", ""), wc.get("subset", ""))
        else:
            raise PlanError(f"no pattern rule {rule!r}; known: {list(SINGLE_RULES) + list(AGGREGATES)}")
        self._jobs[key] = job
        return job

    # -- aggregates ---------------------------------------------------------------------------

    def choice_names(self) -> dict:
        """The choices' short names for the comparison: the first sentence of each option's description
        in the config schema (``rdabs.analysis.comparison.choice_names``)."""
        if "choice_names" not in self._jobs:
            from rdabs.analysis.comparison import choice_names
            from rdabs.config import load_schema

            self._jobs["choice_names"] = choice_names(load_schema(self.schema_path))
        return self._jobs["choice_names"]

    def compared_variants(self) -> list[str]:
        """paper, exact, then every other selected variant: the ablations whose single switches
        attribute each paper-vs-exact difference (rdabs.comparison)."""
        return list(COMPARED) + [v for v in self.variants if v not in COMPARED]

    def subset(self, rule: str, domains=None, variants=None) -> str:
        family = AGGREGATES[rule][3]
        doms = self.domains if domains is None else domains
        if rule == "comparison":
            return subset_dir(doms, family, self.compared_variants() if variants is None else variants)
        return subset_dir(doms, family)

    def aggregate_path(self, rule: str, variant: str | None = None, subset: str | None = None, output=None) -> str:
        """The path of aggregate ``rule``'s output ``output`` (first output by default)."""
        outs = AGGREGATES[rule][2]
        name = outs[output] if output else next(iter(outs.values()))
        subset = self.subset(rule) if subset is None else subset
        wc = {"subset": subset} if rule == "comparison" else {"variant": variant, "subset": subset}
        return paths.path(name, root=self.root, **wc)

    def _aggregate_job(self, rule: str, variant: str, subset: str) -> Job:
        stage, script, outs, family = AGGREGATES[rule]
        doms, variants = parse_subset_dir(subset, family)
        if rule != "comparison":
            if variants is not None:
                raise PlanError(f"{rule}: subset {subset!r} names variants; only the comparison does")
            self._check(variant, doms[0])
        r = self.resolved.get(variant)
        arts = {d: self.artifacts(variant, d) for d in doms} if rule != "comparison" else {}

        def get(d, name, **where):
            return arts[d][_key(name, **where)]

        def fits(d):
            keys = {self.fit_key(variant, d, f, b) for f in ("fixed", "adaptive") for b in self.ladder(variant, d, f)}
            return sorted((arts[d][k] for k in keys), key=lambda a: a.owner_path)

        def fixed_plans(d):
            return [get(d, "plan_fixed", beta=format_beta(b)) for b in self.ladder(variant, d, "fixed")]

        inputs: dict = {}
        params: dict = {}
        if rule == "table1":
            inputs = {
                "mdp": [get(d, "mdp") for d in doms],
                "baselines": [get(d, "baselines") for d in doms],
                "adaptive": [get(d, "plan_adaptive") for d in doms],
                "fits": sorted({a.owner_path: a for d in doms for a in fits(d)}.values(), key=lambda a: a.owner_path),
            }
            params = dict(r["selection"])
        elif rule in ("sysadmin_scaling", "table2"):
            inputs = {
                "mdp": [get(d, "mdp") for d in doms],
                "metric": [get(d, "metric") for d in doms],
                "base": [get(d, "plan_base") for d in doms],
                "adaptive": [get(d, "plan_adaptive") for d in doms],
                "fits": sorted({a.owner_path: a for d in doms for a in fits(d)}.values(), key=lambda a: a.owner_path),
            }
            params = dict(r["selection"])
        elif rule == "certificate_summary":
            inputs = {
                "plans": [p for d in doms for p in [get(d, "plan_base"), get(d, "plan_adaptive"), *fixed_plans(d)]]
            }
            params = {}
        elif rule == "figure1":
            inputs = {
                "mdp": [get(d, "mdp") for d in doms],
                "fixed_fits": [
                    arts[d][self.fit_key(variant, d, "fixed", b)]
                    for d in doms
                    for b in self.ladder(variant, d, "fixed")
                ],
                "plans": [p for d in doms for p in [get(d, "plan_base"), get(d, "plan_adaptive"), *fixed_plans(d)]],
            }
            params = dict(r["figures"])
        elif rule == "figure2":
            params = {**r["figures"], "sysadmin_star": r["selection"]["sysadmin_star"]}
        elif rule == "comparison":
            variants = list(COMPARED) if variants is None else variants
            for v in variants:
                self._check(v, doms[0])
            params = {
                "variants": variants,
                "resolved": {v: self.resolved[v] for v in variants},
                "names": self.choice_names(),
                # only for the "not attributed: run with ..." hint when no ablation is in the run
                "defined_ablations": []
                if len(variants) > 2
                else sorted(v for v in self.defined if v.startswith(ABLATION_PREFIX)),
            }
        files = {role: self._input_paths({role: v})[role] for role, v in inputs.items()}
        expect = self._expect(inputs)
        if rule == "figure2":
            files = {
                "scaling": paths.path("sysadmin_scaling", root=self.root, variant=variant, subset=subset),
                "frontier": paths.path("sysadmin_frontier", root=self.root, variant=variant, subset=subset),
            }
        if rule == "comparison":
            sub_of = {fam: subset_dir(doms, fam) for fam in ("toy", "sysadmin", "all")}
            toy, sys_ = covered(doms, "toy"), covered(doms, "sysadmin")
            for v in variants:
                files[f"certificates_{v}"] = paths.path(
                    "certificate_summary", root=self.root, variant=v, subset=sub_of["all"]
                )
                if toy:
                    files[f"table1_{v}"] = paths.path("table1", root=self.root, variant=v, subset=sub_of["toy"])
                if sys_:
                    files[f"scaling_{v}"] = paths.path(
                        "sysadmin_scaling", root=self.root, variant=v, subset=sub_of["sysadmin"]
                    )
                    files[f"table2_{v}"] = paths.path(
                        "table2_summary", root=self.root, variant=v, subset=sub_of["sysadmin"]
                    )
        wc = {"subset": subset} if rule == "comparison" else {"variant": variant, "subset": subset}
        out_paths = {k: paths.path(a, root=self.root, **wc) for k, a in outs.items()}
        first = next(iter(outs.values()))
        mem, rt = resources(stage)
        return Job(
            rule=rule,
            kind=rule,
            variant=variant,
            domain="",
            outputs=out_paths,
            inputs=files,
            params={
                "p": params,
                "expect": expect,
                "variant": variant,
                "domain": "",
                "root": self.root,
                "code": self._code(stage, script),
            },
            log=paths.log_pattern(first).format(**wc),
            benchmark=paths.benchmark_pattern(first).format(**wc),
            script=script,
            mem_mb=mem,
            runtime=rt,
            local=True,
        )

    def aggregate_targets(self, variant: str) -> list[str]:
        toy = covered(self.domains, "toy")
        sys_ = covered(self.domains, "sysadmin")
        out = [self.aggregate_path("certificate_summary", variant)]
        if toy:
            out += [
                self.aggregate_path("table1", variant),
                self.aggregate_path("table1", variant, output="md"),
                self.aggregate_path("figure1", variant),
            ]
        if sys_:
            out += [
                self.aggregate_path("sysadmin_scaling", variant),
                self.aggregate_path("table2", variant),
                self.aggregate_path("figure2", variant),
            ]
        return out

    def comparison_targets(self, existing=os.path.exists) -> list[str]:
        """The comparison of this run's domains and variants when ``paper`` and ``exact`` are both
        selected; and the plain ``paper``-vs-``exact`` comparison of this run's domains whenever it
        exists and the run selects one of them, so that it is rebuilt with the tables it reads."""
        out = []
        if all(c in self.variants for c in COMPARED):
            out.append(self.aggregate_path("comparison"))
        plain = self.aggregate_path("comparison", subset=self.subset("comparison", variants=list(COMPARED)))
        if plain not in out and any(c in self.variants for c in COMPARED) and existing(plain):
            out.append(plain)
        return out

    def targets(self) -> list[str]:
        """Every file `rule all` asks for: each selected variant's artifact ids (the owner's files and
        the aliases), its aggregates, and the comparisons (:meth:`comparison_targets`)."""
        out = []
        for v in self.variants:
            for d in self.domains:
                out += [a.path for a in self.artifacts(v, d).values()]
            out += self.aggregate_targets(v)
        return out + self.comparison_targets()


def distinct_artifacts(plan: Plan) -> set[str]:
    """The owner paths of every HDF5 artifact the selection needs (each distinct artifact once)."""
    return {a.owner_path for v in plan.variants for d in plan.domains for a in plan.artifacts(v, d).values()}


__all__ = [
    "ARTIFACT_STAGE",
    "Artifact",
    "COMPARED",
    "Job",
    "PAPER_DOMAINS",
    "Plan",
    "PlanError",
    "canonical_domains",
    "chunks",
    "distinct_artifacts",
    "domains_tag",
    "outside_files",
    "parse_domains_tag",
    "parse_subset_dir",
    "recipe_hash",
    "resources",
    "subset_dir",
]
