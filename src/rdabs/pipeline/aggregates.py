"""Aggregates: the tables, figures and the comparison of a variant (and subset).

:data:`AGGREGATES` names each aggregate rule's stage, script, outputs and the domains it covers;
:class:`AggregatePlan` is the part of :class:`rdabs.pipeline.Plan` that makes their jobs, paths and
targets (docs/pipeline.md#subsets).
"""

from __future__ import annotations

import os

from rdabs import paths
from rdabs.paths import format_beta
from rdabs.pipeline.artifacts import artifact_key
from rdabs.pipeline.jobs import Job, resources
from rdabs.pipeline.names import ABLATION_PREFIX, COMPARED, PlanError, covered, parse_subset_dir, subset_dir

AGGREGATES = {
    # rule: (stage, runner script, outputs {name: artifact}, domain family)
    "table1": ("tables", "table1", {"csv": "table1", "md": "table1_md", "md_html": "table1_html"}, "toy"),
    "sysadmin_scaling": (
        "tables",
        "sysadmin_scaling",
        {
            "csv": "sysadmin_scaling",
            "md": "sysadmin_scaling_md",
            "md_html": "sysadmin_scaling_html",
            "frontier": "sysadmin_frontier",
        },
        "sweep",
    ),
    "table2": (
        "tables",
        "table2",
        {"csv": "table2", "summary": "table2_summary", "md": "table2_md", "md_html": "table2_html"},
        "sweep",
    ),
    "certificate_summary": (
        "tables",
        "certificate_summary",
        {"csv": "certificate_summary", "csv_html": "certificate_summary_html"},
        "all",
    ),
    "figure1": ("figures", "figure1", {"pdf": "figure1", "png": "figure1_png"}, "toy"),
    "figure2": ("figures", "figure2", {"pdf": "figure2", "png": "figure2_png"}, "sweep"),
    "comparison": (
        "comparison",
        "comparison",
        {
            "md": "comparison",
            "md_html": "comparison_html",
            "csv": "comparison_csv",
            "png": "comparison_png",
            "pdf": "comparison_pdf",
            "summary": "results_summary",
            "summary_html": "results_summary_html",
        },
        "all",
    ),
}
"""Aggregate rules: stage (code hash), script, named outputs and the domains they cover. An output
``<name>_html`` is the HTML page of output ``<name>`` (a Markdown or CSV table), written after the
runner by :func:`rdabs.stages.run_from_snakemake`: the form in which the report shows it."""


class AggregatePlan:
    """Aggregate jobs, paths and targets of a :class:`rdabs.pipeline.Plan`."""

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
            return subset_dir(doms, family, self.compared_variants() if variants is None else variants, self.known)
        return subset_dir(doms, family, known=self.known)

    def aggregate_path(self, rule: str, variant: str | None = None, subset: str | None = None, output=None) -> str:
        """The path of aggregate ``rule``'s output ``output`` (first output by default)."""
        outs = AGGREGATES[rule][2]
        name = outs[output] if output else next(iter(outs.values()))
        subset = self.subset(rule) if subset is None else subset
        wc = {"subset": subset} if rule == "comparison" else {"variant": variant, "subset": subset}
        return paths.path(name, root=self.root, **wc)

    def aggregate_job(self, rule: str, variant: str, subset: str) -> Job:
        """The job of aggregate ``rule`` of ``variant`` over the domains (and, for the comparison, the
        variants) that ``subset`` names (docs/pipeline.md#subsets)."""
        stage, script, outs, family = AGGREGATES[rule]
        doms, variants = parse_subset_dir(subset, family, self.known)
        if rule != "comparison":
            if variants is not None:
                raise PlanError(f"{rule}: subset {subset!r} names variants; only the comparison does")
            self.check(variant, doms[0])
            inputs, params = self.aggregate_inputs(rule, variant, doms)
        else:
            variants = list(COMPARED) if variants is None else variants
            for v in variants:
                self.check(v, doms[0])
            inputs, params = {}, self.comparison_params(variants)
        files = {role: self.input_paths({role: v})[role] for role, v in inputs.items()}
        expect = self.expectations(inputs)
        if rule == "figure2":
            files = {
                "scaling": paths.path("sysadmin_scaling", root=self.root, variant=variant, subset=subset),
                "frontier": paths.path("sysadmin_frontier", root=self.root, variant=variant, subset=subset),
            }
        if rule == "comparison":
            files.update(self.comparison_files(doms, variants))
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
                "code": self.code_param(stage, script, domains=doms),
            },
            log=paths.log_pattern(first).format(**wc),
            benchmark=paths.benchmark_pattern(first).format(**wc),
            mem_mb=mem,
            runtime=rt,
        )

    def aggregate_inputs(self, rule: str, variant: str, doms: list[str]) -> tuple[dict, dict]:
        """``(inputs, params)`` of table or figure ``rule`` of ``variant`` over ``doms``: role -> the
        artifacts it reads (or a list of them), and what its runner receives."""
        r = self.resolved.get(variant)
        arts = {d: self.artifacts(variant, d) for d in doms}

        def get(d, name, **where):
            return arts[d][artifact_key(name, **where)]

        def fits(d):
            keys = {self.fit_key(variant, d, f, b) for f in ("fixed", "adaptive") for b in self.ladder(variant, d, f)}
            return sorted((arts[d][k] for k in keys), key=lambda a: a.owner_path)

        def fixed_plans(d):
            return [get(d, "plan_fixed", beta=format_beta(b)) for b in self.ladder(variant, d, "fixed")]

        def all_fits():
            return sorted({a.owner_path: a for d in doms for a in fits(d)}.values(), key=lambda a: a.owner_path)

        def plans():
            return [p for d in doms for p in [get(d, "plan_base"), get(d, "plan_adaptive"), *fixed_plans(d)]]

        if rule == "table1":
            inputs = {
                "mdp": [get(d, "mdp") for d in doms],
                "baselines": [get(d, "baselines") for d in doms],
                "adaptive": [get(d, "plan_adaptive") for d in doms],
                "fits": all_fits(),
            }
            return inputs, dict(r["selection"])
        if rule in ("sysadmin_scaling", "table2"):
            inputs = {
                "mdp": [get(d, "mdp") for d in doms],
                "metric": [get(d, "metric") for d in doms],
                "base": [get(d, "plan_base") for d in doms],
                "adaptive": [get(d, "plan_adaptive") for d in doms],
                "fits": all_fits(),
            }
            return inputs, dict(r["selection"])
        if rule == "certificate_summary":
            return {"plans": plans()}, {}
        if rule == "figure1":
            inputs = {
                "mdp": [get(d, "mdp") for d in doms],
                "fixed_fits": [
                    arts[d][self.fit_key(variant, d, "fixed", b)]
                    for d in doms
                    for b in self.ladder(variant, d, "fixed")
                ],
                "plans": plans(),
            }
            return inputs, dict(r["figures"])
        return {}, {}  # figure2: drawn from the scaling table, which applies the variant's choices

    def comparison_params(self, variants: list[str]) -> dict:
        """What the comparison of ``variants`` receives: their resolved configs and the choices' names."""
        return {
            "variants": variants,
            "resolved": {v: self.resolved[v] for v in variants},
            "names": self.choice_names(),
            # only for the "not attributed: run with ..." hint when no ablation is in the run
            "defined_ablations": []
            if len(variants) > 2
            else sorted(v for v in self.defined if v.startswith(ABLATION_PREFIX)),
        }

    def comparison_files(self, doms: list[str], variants: list[str]) -> dict[str, str]:
        """The tables the comparison of ``variants`` over ``doms`` reads: each variant's certificate
        summary, and its Table 1, scaling table and Table 2 summary where ``doms`` has such domains."""
        files = {}
        sub_of = {fam: subset_dir(doms, fam, known=self.known) for fam in ("toy", "sweep", "all")}
        toy, sys_ = covered(doms, "toy", self.known), covered(doms, "sweep", self.known)
        for v in variants:
            files[f"certificates_{v}"] = paths.path(
                "certificate_summary", root=self.root, variant=v, subset=sub_of["all"]
            )
            if toy:
                files[f"table1_{v}"] = paths.path("table1", root=self.root, variant=v, subset=sub_of["toy"])
            if sys_:
                files[f"scaling_{v}"] = paths.path(
                    "sysadmin_scaling", root=self.root, variant=v, subset=sub_of["sweep"]
                )
                files[f"table2_{v}"] = paths.path("table2_summary", root=self.root, variant=v, subset=sub_of["sweep"])
        return files

    def aggregate_targets(self, variant: str) -> list[str]:
        toy = covered(self.domains, "toy", self.known)
        sys_ = covered(self.domains, "sweep", self.known)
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
