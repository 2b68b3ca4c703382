"""The ladders of a variant and domain and what is known of a domain before building:
:class:`LadderPlan`, the part of :class:`rdabs.pipeline.Plan` that resolves domains, expands or reads
the ladders (``auto`` ladders: docs/pipeline.md#auto-ladders) and keys each rung's fit.
"""

from __future__ import annotations

import os

from rdabs.config import (
    domain_block,
    expand_ladder,
    is_auto,
    ladder_specs,
)
from rdabs.domains import registry
from rdabs.paths import format_beta
from rdabs.pipeline.artifacts import Key, artifact_key
from rdabs.pipeline.names import LadderPending, PlanError


class LadderPlan:
    """Domains and ladders of a :class:`rdabs.pipeline.Plan` (its ``config``, ``resolved``, ``known`` and caches)."""

    def domain(self, domain: str):
        """The registry domain of id ``domain``: one the config defines, or a size of a sweep entry
        that the config does not list (for looking up artifacts; a job for it is refused,
        :meth:`require`)."""
        d = self.known.get(domain) or registry.sweep_domain(self.config, domain)
        if d is None:
            self.require(domain)
        return d

    def require(self, domain: str):
        """The domain ``domain`` if the config defines it; :class:`PlanError` naming the id and what
        the config lists otherwise (an explicit target outside the config, ``sysadmin_n30``)."""
        try:
            return registry.find_domain(self.config, domain)
        except registry.DomainError as e:
            raise PlanError(str(e)) from None

    def check(self, variant: str, domain: str) -> None:
        if variant not in self.resolved:
            raise PlanError(f"unknown variant {variant!r}; defined variants: {self.defined}")
        self.domain(domain)

    def has_auto_ladder(self, variant: str, domain: str) -> bool:
        """Whether ``variant`` writes a ladder of ``domain`` as ``auto`` (docs/method.md#auto-ladder)."""
        self.check(variant, domain)
        return any(is_auto(spec) for spec in ladder_specs(self.resolved[variant], domain).values())

    def auto_domains(self) -> list[str]:
        """The selected domains with an ``auto`` ladder in some defined variant."""
        return [d for d in self.domains if any(self.has_auto_ladder(v, d) for v in self.defined)]

    def ladder_params(self, variant: str, domain: str) -> dict:
        """What the ``ladder`` stage receives: both ladder specs and ``rd.auto_ladder``."""
        specs = ladder_specs(self.resolved[variant], domain)
        return {**specs, **self.resolved[variant]["rd"]["auto_ladder"]}

    def ladders(self, variant: str, domain: str) -> dict[str, list[float]]:
        """``{"fixed": [...], "adaptive": [...]}`` of ``variant`` in ``domain`` (cached): expanded from
        the config, or read from the ``ladder`` artifact for an ``auto`` ladder (:class:`LadderPending`
        while it does not exist)."""
        key = ("ladders", variant, domain)
        if key not in self._jobs:
            self.check(variant, domain)
            if not self.has_auto_ladder(variant, domain):
                specs = ladder_specs(self.resolved[variant], domain)
                self._jobs[key] = {fam: expand_ladder(spec) for fam, spec in specs.items()}
            else:
                art = self.artifacts(variant, domain, partial=True)[artifact_key("ladder")]
                self._jobs[key] = self._read_ladder(art)
        return self._jobs[key]

    def _read_ladder(self, art) -> dict[str, list[float]]:
        if self.ladder_reader is not None:
            return self.ladder_reader(art)
        if not os.path.isfile(art.owner_path):
            raise LadderPending(
                f"the ladders of {art.domain!r} (variant {art.variant!r}) are 'auto': they are read from "
                f"{art.owner_path}, which does not exist yet (its ladder job makes it)"
            )
        from rdabs.stages.ladder import read_ladders

        return read_ladders(art.owner_path)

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

    def shape(self, variant: str, domain: str):
        """The registry's cheap :class:`rdabs.sizing.Size` of ``domain`` (``None`` when known only
        after building)."""
        key = ("shape", variant, domain)
        if key not in self._jobs:
            dom = self.domain(domain)
            block = domain_block(self.resolved[variant], domain)
            try:
                self._jobs[key] = dom.kind.shape(block.get("mdp") or {}, dom.size)
            except Exception:  # a source the preflight refuses; its mdp job names the problem
                self._jobs[key] = None
        return self._jobs[key]

    def has_grid(self, variant: str, domain: str) -> bool:
        """Whether ``domain``'s state labels carry grid tokens (known before building; its report then
        has a grid map of the abstract states)."""
        block = domain_block(self.resolved[variant], domain)
        return self.domain(domain).kind.grid(block.get("mdp") or {})
