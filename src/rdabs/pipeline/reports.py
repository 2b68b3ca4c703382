"""Per-domain reports (registry output ``domain_report``; rdabs.stages.report): :data:`REPORT_RULES`
and :class:`ReportPlan`, the part of :class:`rdabs.pipeline.Plan` that makes their jobs and targets.
"""

from __future__ import annotations

from rdabs import paths
from rdabs.paths import format_beta
from rdabs.pipeline.artifacts import artifact_key
from rdabs.pipeline.jobs import Job
from rdabs.pipeline.names import PlanError

REPORT_RULES = {
    # rule: (outputs {name: artifact}, script)
    "domain_report": (
        {
            "row_csv": "domain_row",
            "row_md": "domain_row_md",
            "row_md_html": "domain_row_html",
            "frontier": "domain_frontier",
            "frontier_html": "domain_frontier_html",
            "traces_pdf": "domain_traces",
            "traces_png": "domain_traces_png",
        },
        "domain_report",
    ),
    "domain_grid_map": ({"pdf": "domain_grid_map", "png": "domain_grid_map_png"}, "grid_map"),
}
"""Per-domain report rules (registry output ``domain_report``; rdabs.stages.report)."""


class ReportPlan:
    """Per-domain report jobs and targets of a :class:`rdabs.pipeline.Plan`."""

    def report_job(self, rule: str, variant: str, domain: str) -> Job:
        """The per-domain report of ``domain`` (registry output ``domain_report``): its
        Table-1-style row, frontier and planning traces, or (``domain_grid_map``) the map of its
        abstract states at the selected beta (rdabs.stages.report)."""
        dom = self.require(domain)
        self.check(variant, domain)
        if not dom.takes_part_in("domain_report"):
            raise PlanError(f"{rule}: domain {domain!r} ({dom.kind.name}) has no per-domain report")
        if rule == "domain_grid_map" and not self.has_grid(variant, domain):
            raise PlanError(f"{rule}: the state labels of domain {domain!r} carry no grid tokens")
        outs, script = REPORT_RULES[rule]
        arts = self.artifacts(variant, domain)

        def get(name, **where):
            return arts[artifact_key(name, **where)]

        keys = {
            self.fit_key(variant, domain, f, b) for f in ("fixed", "adaptive") for b in self.ladder(variant, domain, f)
        }
        fits = sorted((arts[k] for k in keys), key=lambda a: a.owner_path)
        r = self.resolved[variant]
        if rule == "domain_report":
            inputs = {
                "mdp": get("mdp"),
                "metric": get("metric"),
                "baselines": get("baselines"),
                "base": get("plan_base"),
                "adaptive": get("plan_adaptive"),
                "fixed_plans": [get("plan_fixed", beta=format_beta(b)) for b in self.ladder(variant, domain, "fixed")],
                "fits": fits,
            }
            params = {"title": dom.title, "selection": dict(r["selection"]), "figures": dict(r["figures"])}
        else:
            inputs = {"mdp": get("mdp"), "adaptive": get("plan_adaptive"), "fits": fits}
            params = {"title": dom.title}
        files = self.input_paths(inputs)
        if rule == "domain_grid_map":
            files["row"] = paths.path("domain_row", root=self.root, variant=variant, domain=domain)
        wc = {"variant": variant, "domain": domain}
        out_paths = {k: paths.path(a, root=self.root, **wc) for k, a in outs.items()}
        first = next(iter(outs.values()))
        mem, rt = self.sized_resources("report", variant, domain)
        return Job(
            rule=rule,
            kind=rule,
            variant=variant,
            domain=domain,
            outputs=out_paths,
            inputs=files,
            params={
                "p": params,
                "expect": self.expectations(inputs),
                "variant": variant,
                "domain": domain,
                "root": self.root,
                "code": self.code_param("report", script, domains=[domain]),
            },
            log=paths.log_pattern(first).format(**wc),
            benchmark=paths.benchmark_pattern(first).format(**wc),
            mem_mb=mem,
            runtime=rt,
        )

    def report_targets(self, variant: str) -> list[str]:
        """The per-domain reports of ``variant``: row and traces of every selected domain that takes
        part in ``domain_report``, and its grid map where the state labels carry grid tokens."""
        out = []
        for d in self.domains:
            if not self.known[d].takes_part_in("domain_report"):
                continue
            out += [
                self.report_path("domain_report", variant, d),
                self.report_path("domain_report", variant, d, "traces_pdf"),
            ]
            if self.has_grid(variant, d):
                out.append(self.report_path("domain_grid_map", variant, d))
        return out

    def report_path(self, rule: str, variant: str, domain: str, output=None) -> str:
        outs = REPORT_RULES[rule][0]
        name = outs[output] if output else next(iter(outs.values()))
        return paths.path(name, root=self.root, variant=variant, domain=domain)
