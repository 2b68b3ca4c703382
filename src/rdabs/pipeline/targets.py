"""What ``rule all`` asks for and every file the jobs of the selection write: :class:`TargetPlan`, the
part of :class:`rdabs.pipeline.Plan` that lists targets and output paths (docs/pipeline.md#names).
"""

from __future__ import annotations

from rdabs import paths
from rdabs.pipeline.aggregates import AGGREGATES
from rdabs.pipeline.artifacts import AFTER_LADDER, SINGLE_RULES
from rdabs.pipeline.jobs import Job
from rdabs.pipeline.names import covered
from rdabs.pipeline.reports import REPORT_RULES


class TargetPlan:
    """Targets and output paths of a :class:`rdabs.pipeline.Plan`."""

    def targets(self) -> list[str]:
        """Every file `rule all` asks for: each selected variant's artifact ids (the owner's files and
        the aliases), its aggregates, its per-domain reports and the comparisons
        (:meth:`comparison_targets`). For a domain with an ``auto`` ladder only the artifacts before the
        ladders; the rest are :meth:`after_ladder_targets`."""
        out = []
        for v in self.variants:
            for d in self.domains:
                auto = self.has_auto_ladder(v, d)
                out += [
                    a.path for a in self.artifacts(v, d, partial=auto).values() if not (auto and a.name in AFTER_LADDER)
                ]
            out += self.aggregate_targets(v)
            out += self.report_targets(v)
        return out + self.comparison_targets()

    def output_paths(self) -> list[str]:
        """Every file the jobs of the selection write (outputs, logs, benchmark files), in a stable order:
        the batches and aliases, the owners' other compute jobs, the aggregates and the per-domain reports (for
        a domain with an ``auto`` ladder those before the ladders; the rest follow the same patterns)."""
        jobs: list[Job] = list(self.batch_and_alias_jobs())
        side: list[tuple[dict, dict]] = []  # (named outputs, wildcards) of rules whose files need no ladder
        for v in self.variants:
            for d in self.domains:
                auto = self.has_auto_ladder(v, d)
                for art in self.artifacts(v, d, partial=auto).values():
                    if art.name in SINGLE_RULES:
                        jobs.append(self.job(art.name, {"variant": art.owner, "domain": d}))
                if self.known[d].takes_part_in("domain_report"):
                    side.append((REPORT_RULES["domain_report"][0], {"variant": v, "domain": d}))
                    if self.has_grid(v, d):
                        side.append((REPORT_RULES["domain_grid_map"][0], {"variant": v, "domain": d}))
            for rule in AGGREGATES:
                if rule != "comparison" and covered(self.domains, AGGREGATES[rule][3], self.known):
                    side.append((AGGREGATES[rule][2], {"variant": v, "subset": self.subset(rule)}))
        for target in self.comparison_targets():
            side.append((AGGREGATES["comparison"][2], paths.parse(target[len(self.root) + 1 :])[1]))
        out: dict[str, None] = dict.fromkeys(self.targets())
        for job in jobs:
            out.update(dict.fromkeys(job.output_list + [p for p in (job.log, job.benchmark) if p]))
        for outs, wc in side:  # the files of these jobs follow from their wildcards alone (no ladder is read)
            first = next(iter(outs.values()))
            out.update(dict.fromkeys(paths.path(a, root=self.root, **wc) for a in outs.values()))
            out.update(
                dict.fromkeys([paths.log_pattern(first).format(**wc), paths.benchmark_pattern(first).format(**wc)])
            )
        return list(out)

    def output_problems(self) -> list[str]:
        """One message per file the selection's jobs would write outside ``results/``, ``logs/`` and
        ``benchmarks/`` (:func:`rdabs.paths.outside_problem`); checked by the workflow before any job
        starts (docs/pipeline.md#names)."""
        return [f"job output {msg}" for p in self.output_paths() if (msg := paths.outside_problem(p))]

    def after_ladder_targets(self) -> list[str]:
        """The artifacts after the ladders of the selected domains with an ``auto`` ladder (their
        ladder artifacts must exist: :class:`LadderPending` otherwise)."""
        out = []
        for v in self.variants:
            for d in self.domains:
                if self.has_auto_ladder(v, d):
                    out += [a.path for a in self.artifacts(v, d).values() if a.name in AFTER_LADDER]
        return out
