"""The artifacts of one variant and domain: their nodes, recipes and owners (docs/pipeline.md#recipes,
docs/pipeline.md#owners).

* **Artifacts.** Per variant and domain, the HDF5 artifacts are the MDP, its quotient, the metric, one RD fit per
  rung of the fixed and the adaptive ladder (an adaptive rung reuses the fixed fit where the
  ladders coincide, and with cold fits wherever the fixed ladder has the same beta;
  docs/method.md#ladders), the base / fixed-beta / adaptive plans and the baselines.
* **Recipes.** Each artifact has a *recipe*: a sha256 over its artifact name and location (domain,
  family, beta), its stage, the parameters its runner receives, its code hash
  (:func:`rdabs.provenance.source_hash`: the code its result can depend on), the recipes of its
  inputs and the sha256 of any outside input file. Two variants whose recipes for the same location
  are equal compute the same bytes.
* **Owners.** The file of an artifact lives at the path of its *owner*: the first variant in
  ``variant_overrides`` order (every defined variant, selected or not, so ids never move when the
  selection changes) with an equal recipe at that location. Every consumer reads the owner's file;
  the path of a non-owner is a relative symlink to it (an *alias*).

:class:`ArtifactPlan` is the part of :class:`rdabs.pipeline.Plan` that computes them.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

from rdabs import paths
from rdabs.config import (
    domain_block,
    domain_gamma,
)
from rdabs.domains import registry
from rdabs.paths import format_beta
from rdabs.pipeline.names import PlanError
from rdabs.provenance import source_hash
from rdabs.store import canonical_json, file_sha256

ARTIFACT_STAGE = {
    "mdp": "mdp",
    "quotient": "quotient",
    "metric": "metric",
    "ladder": "ladder",
    "rd": "rd",
    "plan_base": "plan",
    "plan_fixed": "plan",
    "plan_adaptive": "plan",
    "baselines": "baselines",
}
"""HDF5 artifact name (:data:`rdabs.paths.ARTIFACTS`) -> the stage whose runner writes it."""

SINGLE_RULES = ("mdp", "quotient", "metric", "ladder", "baselines", "plan_base", "plan_adaptive")
"""Artifacts made by one pattern rule each (one job per artifact)."""
BATCHED = ("rd", "plan_fixed")
"""Artifacts made in batches (docs/pipeline.md#batching): a batch of one artifact is a job of the pattern
rule of the same name, a batch of several a generated rule of its own."""
AUTO_RULES = {"rd_auto": "rd", "plan_fixed_auto": "plan_fixed"}
"""The pattern rules of the fits and fixed-beta plans of the domains with an ``auto`` ladder -> artifact
name: the jobs of ``rd`` and ``plan_fixed`` there, with a link job's params too (workflow/rules/ladder.smk)."""
AFTER_LADDER = ("rd", "plan_fixed", "plan_adaptive")
"""Artifacts that depend on the ladders: for a domain with an ``auto`` ladder they are known only
after its ``ladder`` job (a Snakemake checkpoint; docs/pipeline.md#auto-ladders)."""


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
    params, its code hash (:func:`rdabs.provenance.source_hash`), its inputs' recipes (role -> recipe
    or list of recipes) and the sha256 of its outside input files (path -> sha256)."""
    return _sha(
        {"artifact": name, "at": at, "stage": stage, "params": params, "code": code, "inputs": inputs, "files": files}
    )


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


def artifact_key(name: str, **where) -> Key:
    return (name, tuple(sorted((k, str(v)) for k, v in where.items())))


def add_node(out: dict, domain: str, name: str, params: dict, inputs=None, files=None, **where) -> Key:
    """Add the node of artifact ``name`` at ``where`` to ``out`` (its inputs, keys into ``out``, already
    there) with its recipe (:func:`recipe_hash`); returns its key."""
    key = artifact_key(name, **where)
    inputs = inputs or {}
    stage = ARTIFACT_STAGE[name]
    in_recipes = {
        role: ([out[k].recipe for k in ks] if isinstance(ks, list) else out[ks].recipe) for role, ks in inputs.items()
    }
    at = {"domain": domain, **dict(key[1])}
    rec = recipe_hash(name, at, stage, params, source_hash(stage, params), in_recipes, files or {})
    out[key] = Node(name, domain, key[1], stage, params, inputs, rec)
    return key


def plan_params(r: dict, block: dict, kind: str, **extra) -> dict:
    """What the ``plan`` stage receives for a plan of ``kind`` (base, fixed, adaptive) under resolved
    variant ``r`` and its domain block ``block``; ``extra``: the fixed beta or the adaptive ladder."""
    pl = r["plan"]
    return {
        "kind": kind,
        "budget": block["plan"]["budget"],
        "residual": pl["residual"],
        "switch_error": pl["switch_error"],
        "tie_rtol": pl["tie_rtol"],
        "value_iteration_tol": pl["value_iteration_tol"],
        "value_iteration_max_iter": pl["value_iteration_max_iter"],
        "merge_duplicates": r["rd"]["merge_duplicates"],
        **extra,
    }


def quotient_params(r: dict) -> dict:
    """What the ``quotient`` stage receives under resolved variant ``r``: the variant's ``quotient``
    block (``enabled``, ``atol``) with its defaults (on, :data:`rdabs.quotient.DEFAULT_ATOL`;
    docs/method.md#quotient-stage)."""
    from rdabs.quotient import DEFAULT_ATOL

    q = r.get("quotient") or {}
    return {"enabled": bool(q.get("enabled", True)), "atol": float(q.get("atol", DEFAULT_ATOL))}


def rd_params(r: dict, block: dict, family: str, beta: str) -> dict:
    """What the ``rd`` stage receives for the fit at ``beta`` (formatted, :func:`rdabs.paths.format_beta`)
    of ``family`` under resolved variant ``r`` and its domain block ``block`` (docs/method.md#flat-ba)."""
    rd, dom_rd = r["rd"], block["rd"]
    return {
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


class ArtifactPlan:
    """Nodes, recipes, owners and artifacts of a :class:`rdabs.pipeline.Plan`."""

    def nodes(self, variant: str, domain: str, partial: bool = False) -> dict[Key, Node]:
        """The artifacts of ``variant`` in ``domain`` (key -> :class:`Node`), inputs before consumers.

        ``partial``: for a domain with an ``auto`` ladder, the artifacts before the ladders only (never
        reads the ladders); otherwise all, after reading the ladders (:class:`LadderPending`, or the
        reader's exception, while the ladder artifact does not exist)."""
        cache_key = (variant, domain)
        if cache_key in self._nodes:
            return self._nodes[cache_key]
        if partial and ("partial",) + cache_key in self._nodes:
            return self._nodes[("partial",) + cache_key]
        self.check(variant, domain)
        r = self.resolved[variant]
        block = domain_block(r, domain)
        dom = self.domain(domain)
        out: dict[Key, Node] = {}
        mdp_p = registry.mdp_params(block, dom, domain_gamma(r, domain))
        mdp = add_node(out, domain, "mdp", mdp_p, files=self.mdp_files(variant, domain))
        quot = add_node(out, domain, "quotient", quotient_params(r), {"mdp": mdp})
        metric = add_node(out, domain, "metric", dict(block["metric"]), {"mdp": mdp, "quotient": quot})
        common = {"mdp": mdp, "metric": metric}
        add_node(out, domain, "baselines", dict(r["baselines"]), dict(common))
        add_node(out, domain, "plan_base", plan_params(r, block, "base"), dict(common))
        if self.has_auto_ladder(variant, domain):
            add_node(out, domain, "ladder", self.ladder_params(variant, domain), dict(common))
            self._nodes[("partial",) + cache_key] = dict(out)
            if partial:
                return self._nodes[("partial",) + cache_key]
            lad = self.ladders(variant, domain)
        else:
            lad = self.ladders(variant, domain)
        self.add_ladder_nodes(out, variant, domain, common, lad)
        self._nodes[cache_key] = out
        return out

    def add_ladder_nodes(self, out: dict, variant: str, domain: str, common: dict, lad: dict) -> None:
        """Add to ``out`` the nodes after the ladders ``lad``: one fit per rung of each family that does not
        reuse the fixed fit (with warm starts each reads the previous rung's), one fixed-beta plan per
        fixed rung, and the adaptive plan over the adaptive rungs (docs/method.md#ladders)."""
        r = self.resolved[variant]
        block = domain_block(r, domain)
        for family in ("fixed", "adaptive"):
            prev = None
            for b in lad[family]:
                key = self.fit_key(variant, domain, family, b)
                if dict(key[1])["family"] != family:  # reused fixed fit (cold mode or equal ladders)
                    prev = key
                    continue
                beta = format_beta(b)
                inputs = dict(common)
                if r["rd"]["warm_start"] and prev is not None:
                    inputs["previous"] = prev
                prev = add_node(out, domain, "rd", rd_params(r, block, family, beta), inputs, family=family, beta=beta)

        for b in lad["fixed"]:
            beta = format_beta(b)
            fit = self.fit_key(variant, domain, "fixed", b)
            params = plan_params(r, block, "fixed", beta=float(beta))
            add_node(out, domain, "plan_fixed", params, {**common, "fit": fit}, beta=beta)
        fits = [self.fit_key(variant, domain, "adaptive", b) for b in lad["adaptive"]]
        add_node(
            out,
            domain,
            "plan_adaptive",
            plan_params(r, block, "adaptive", betas=lad["adaptive"]),
            {**common, "fits": fits},
        )

    def mdp_files(self, variant: str, domain: str) -> dict[str, str]:
        """The outside files the ``mdp`` job of ``domain`` reads (a source's model or array file,
        :meth:`rdabs.domains.registry.DomainKind.files`) -> their sha256, so that a changed file
        changes the recipe. A missing file is an error naming it and the domain."""
        block = domain_block(self.resolved[variant], domain)
        out = {}
        for f in self.domain(domain).kind.files(block.get("mdp") or {}):
            if not Path(f).is_file():
                raise PlanError(f"domain {domain!r}: outside input file {f!r} (mdp parameter 'path') does not exist")
            out[f] = file_sha256(f)
        return out

    def owner(self, variant: str, domain: str, key: Key) -> str:
        """The first defined variant whose artifact at ``key`` has the same recipe as ``variant``'s."""
        partial = key[0] not in AFTER_LADDER
        rec = self.nodes(variant, domain, partial)[key].recipe
        for u in self.defined:
            n = self.nodes(u, domain, partial).get(key)
            if n is not None and n.recipe == rec:
                return u
        raise AssertionError("unreachable: a variant owns its own recipe")

    def artifacts(self, variant: str, domain: str, partial: bool = False) -> dict[Key, Artifact]:
        """The artifacts of ``variant`` in ``domain`` with owners and input artifacts resolved
        (``partial``: as :meth:`nodes`)."""
        cache_key = (variant, domain)
        if cache_key in self._artifacts:
            return self._artifacts[cache_key]
        nodes = self.nodes(variant, domain, partial)
        complete = self._nodes.get(cache_key) is nodes
        if not complete and ("partial",) + cache_key in self._artifacts:
            return self._artifacts[("partial",) + cache_key]
        out: dict[Key, Artifact] = {}
        for key, n in nodes.items():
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
        self._artifacts[cache_key if complete else ("partial",) + cache_key] = out
        return out

    def artifact(self, variant: str, name: str, domain: str, **where) -> Artifact:
        """The artifact ``name`` of ``variant`` in ``domain`` at ``where`` (``family``, ``beta``)."""
        if "beta" in where:
            where["beta"] = format_beta(where["beta"])
        key = artifact_key(name, **where)
        arts = self.artifacts(variant, domain, partial=name not in AFTER_LADDER)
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
            self.check(variant, domain)
            art = self.artifacts(variant, domain).get(artifact_key(name, **wc))
        except PlanError:
            return None
        return art
