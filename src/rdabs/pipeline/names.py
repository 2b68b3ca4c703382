"""Names of the plan that follow from domain ids alone: the paper's domains, the compared
variants, the errors of the plan and the ``{subset}`` directories of aggregates (docs/pipeline.md#subsets).

An aggregate (table, figure, comparison) names the domains it covers when they are not the paper's
full set (:data:`PAPER_DOMAINS`), and the comparison names its variants when they are not exactly
``paper`` and ``exact``: ``results/<variant>/tables/subsets/domains=taxi/...``.
"""

from __future__ import annotations

import re

from rdabs.domains import registry

PAPER_DOMAINS: tuple[str, ...] = tuple(d.id for d in registry.paper_domains())
"""The domains of the paper's experiments (:func:`rdabs.domains.registry.paper_domains`): Table 1 and
Figure 1 (the three toy domains), the SysAdmin scaling table, Table 2 and Figure 2 (N = 2..7).
Aggregates over exactly these keep the plain paths."""

COMPARED = ("paper", "exact")
"""The two variants every comparison puts side by side; further variants in a run are ablations."""
ABLATION_PREFIX = "ablate_"

SUBSET_ROOT = "subsets"
_RANGE_TOKEN = re.compile(r"(.+?)(\d+)-(\d+)\Z")


class PlanError(ValueError):
    """A request the plan cannot answer (unknown variant, domain, artifact or subset)."""


class LadderPending(PlanError):
    """The ladders of a domain with an ``auto`` ladder are asked for before its ``ladder`` artifact
    exists (the workflow runs the ladder checkpoint first; docs/pipeline.md#auto-ladders)."""


Known = dict  # domain id -> rdabs.domains.registry.Domain (a config's domains)


def _domain(domain: str, known: Known | None = None):
    """The registry domain of id ``domain``: from ``known`` (a plan's domains), else read as one of
    the paper's kinds (:func:`rdabs.domains.registry.paper_domain`); ``None`` when neither knows it."""
    if known and domain in known:
        return known[domain]
    return registry.paper_domain(domain)


def canonical_domains(domains, known: Known | None = None) -> list[str]:
    """Domains in the registry's order: kind order (the toy domains in paper order, then SysAdmin),
    then size, then id; ids no registry kind knows last, by id."""

    def key(d):
        dom = _domain(d, known)
        if dom is None:
            return (len(registry.KINDS), -1, d)
        return (dom.kind.order, -1 if dom.size is None else dom.size, d)

    return sorted(dict.fromkeys(domains), key=key)


FAMILIES = {"toy": "table1", "sweep": "sysadmin_scaling"}
"""Aggregate domain family -> the registry output (:data:`rdabs.domains.registry.OUTPUTS`) whose
domains it covers; the family ``all`` covers every domain."""


def family_of(domain: str, known: Known | None = None) -> str:
    """``toy`` (Table 1 / Figure 1), ``sweep`` (the SysAdmin sweep's tables and Figure 2) or ``own`` (a
    domain with its own report only), from the registry's outputs of the domain's kind."""
    dom = _domain(domain, known)
    for fam, output in FAMILIES.items():
        if dom is not None and dom.takes_part_in(output):
            return fam
    return "own"


def covered(domains, family: str, known: Known | None = None) -> list[str]:
    """The domains of ``domains`` an aggregate of ``family`` (toy, sweep, all) covers."""
    return canonical_domains((d for d in domains if family == "all" or family_of(d, known) == family), known)


def domains_tag(domains, known: Known | None = None) -> str:
    """``four_rooms+taxi``, ``sysadmin_n2-8``, ``doorkey+sysadmin_n2-3+sysadmin_n5`` (runs of a sweep's
    sizes compressed)."""
    doms = canonical_domains(domains, known)
    tokens, run, run_entry = [], [], None

    def flush():
        if run:
            d0 = _domain(run[0], known)
            tokens.append(run[0] + (f"-{d0.size + len(run) - 1}" if len(run) > 1 else ""))

    for d in doms:
        dom = _domain(d, known)
        sized = dom is not None and dom.size is not None
        if sized and run and dom.entry == run_entry and dom.size == _domain(run[-1], known).size + 1:
            run.append(d)
            continue
        flush()
        run, run_entry = ([d], dom.entry) if sized else ([], None)
        if not sized:
            tokens.append(d)
    flush()
    return "+".join(tokens)


def parse_domains_tag(tag: str, known: Known | None = None) -> list[str]:
    """Inverse of :func:`domains_tag`."""
    out = []
    for tok in tag.split("+"):
        if _domain(tok, known) is not None:
            out.append(tok)
            continue
        m = _RANGE_TOKEN.fullmatch(tok)
        first = _domain(m.group(1) + m.group(2), known) if m else None
        if first is not None and first.size is not None and first.size == int(m.group(2)):
            a, b = int(m.group(2)), int(m.group(3))
            if b < a:
                raise PlanError(f"subset token {tok!r}: empty range")
            ids = [first.kind.sweep.domain_id(first.entry, n) for n in range(a, b + 1)]
            if all(_domain(i, known) is not None for i in ids):
                out += ids
                continue
        known_ids = sorted(set(PAPER_DOMAINS) | set(known or {}))
        raise PlanError(f"subset token {tok!r} names no domain (known: {known_ids}; a sweep's range <id>-<M>)")
    return out


def subset_dir(domains, family: str, variants=None, known: Known | None = None) -> str:
    """The ``{subset}`` wildcard value of an aggregate over ``domains`` (and, for the comparison, its
    ``variants``): ``""`` for the paper's full set and ``paper, exact``, else ``subsets/<tag>/`` with
    ``<tag>`` = ``domains=<domains_tag>`` and/or ``variants=<v1>+<v2>...`` joined by a comma."""
    doms = covered(domains, family, known)
    parts = []
    if doms != covered(PAPER_DOMAINS, family):
        parts.append(f"domains={domains_tag(doms, known)}")
    if variants is not None and list(variants) != list(COMPARED):
        parts.append("variants=" + "+".join(variants))
    return f"{SUBSET_ROOT}/{','.join(parts)}/" if parts else ""


def parse_subset_dir(subset: str, family: str, known: Known | None = None) -> tuple[list[str], list[str] | None]:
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
            doms = covered(parse_domains_tag(value, known), family, known)
        elif key == "variants" and value:
            variants = value.split("+")
        else:
            raise PlanError(f"subset {subset!r}: part {part!r} is not domains=... or variants=...")
    if not doms:
        raise PlanError(f"subset {subset!r} covers no {family} domain")
    return doms, variants
