"""Code hashes of the jobs (rdabs.provenance, docs/pipeline.md#code-hashes): which jobs of the
default config an edit of the package plans, computed as Snakemake decides it (a job whose params
changed, and every job reading an output of a planned job), and the calls the quick config's jobs
make, traced, against their static closures."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml
from source_edits import edit_comments_and_docstrings, one_statement_more

from rdabs import provenance
from rdabs.config import deep_merge, validate_config
from rdabs.pipeline import AGGREGATES, COMPARED, Plan, covered
from rdabs.provenance import CodeIndex, module_file, using

ROOT = Path(__file__).resolve().parents[1]


def load(*overlays) -> dict:
    cfg = yaml.safe_load((ROOT / "config.yaml").read_text())
    for o in overlays:
        cfg = deep_merge(cfg, yaml.safe_load((ROOT / o).read_text()))
    return validate_config(cfg)


def all_jobs(plan: Plan) -> dict:
    """Every job of the plan's selection, by its first output."""
    jobs = {}

    def add(job):
        jobs[job.output_list[0]] = job

    for v in plan.variants:
        for d in plan.domains:
            for a in plan.artifacts(v, d).values():
                if a.is_owner:
                    add(plan.producer(a))
    for j in plan.generated_jobs():
        add(j)
    for v in plan.variants:
        for rule, (_, _, _, family) in AGGREGATES.items():
            if rule != "comparison" and covered(plan.domains, family, plan.known):
                add(plan.job(rule, {"variant": v, "subset": plan.subset(rule)}))
        for d in plan.domains:
            if plan.known[d].takes_part_in("domain_report"):
                add(plan.job("domain_report", {"variant": v, "domain": d}))
                if plan.has_grid(v, d):
                    add(plan.job("domain_grid_map", {"variant": v, "domain": d}))
    if all(c in plan.variants for c in COMPARED):
        add(plan.job("comparison", {"subset": plan.subset("comparison")}))
    return jobs


def _params(job) -> str:
    return json.dumps(job.params, sort_keys=True, default=str)


def planned(cfg, read=None, edit=None) -> set[str]:
    """First outputs of the jobs that the edit (``read``: the sources as edited; ``edit``: (module,
    text)) plans after a complete run: params changed (recipes, expected inputs, code hashes), then
    every reader of an output of a planned job."""
    before = all_jobs(Plan(cfg))
    index = CodeIndex(read=read)
    if edit is not None:
        index = provenance.index().with_source(*edit)
    with using(index):
        after = all_jobs(Plan(cfg))
    assert set(before) == set(after)
    out = {k for k in after if _params(after[k]) != _params(before[k])}
    made = {o for k in out for o in after[k].output_list}
    while True:
        more = {
            k
            for k, j in after.items()
            if k not in out
            for p in j.inputs.values()
            for q in ([p] if isinstance(p, str) else p)
            if q in made
        }
        if not more:
            return out
        out |= more
        made |= {o for k in more for o in after[k].output_list}


def changed(module: str, name: str) -> tuple[str, str]:
    """(module, its source with a one-statement change to ``name``)."""
    return module, one_statement_more(module_file(module).read_text(), name)


@pytest.fixture(scope="module")
def default_cfg():
    return load()


@pytest.fixture(scope="module")
def default_jobs(default_cfg):
    return all_jobs(Plan(default_cfg))


def domain_of(out: str) -> str | None:
    parts = out.split("/")
    return parts[2] if len(parts) > 3 and parts[2] not in ("tables", "figures", "subsets") else None


def test_comments_and_docstrings_anywhere_plan_no_job(default_cfg):
    assert planned(default_cfg, read=lambda p: edit_comments_and_docstrings(p.read_text())) == set()


def test_a_change_in_taxis_builder_plans_taxis_jobs_and_their_aggregates_only(default_cfg, default_jobs):
    jobs = planned(default_cfg, edit=changed("rdabs.domains.taxi", "build"))
    taxi = {k for k in default_jobs if domain_of(k) == "taxi"}
    aggregates = {  # the aggregates that read Taxi's artifacts (Table 1, Figure 1, the certificates) and the comparison
        f"results/{v}/{kind}/{name}"
        for v in COMPARED
        for kind, name in (("tables", "table1.csv"), ("figures", "figure1.pdf"), ("tables", "certificate_summary.csv"))
    } | {"results/comparison.md"}
    assert jobs == taxi | aggregates
    # per variant: metric, baselines, base and adaptive plans, five fits and five fixed-beta plans;
    # the MDP and its quotient (shared) and exact's aliases of them
    assert len(taxi) == 2 * 14 + 4


def test_a_change_in_the_prism_reader_plans_no_job(default_cfg):
    for name in ("build", "check", "has_grid"):
        assert planned(default_cfg, edit=changed("rdabs.domains.from_prism", name)) == set(), name


def test_a_change_in_blahut_arimoto_plans_rd_jobs_and_their_readers_only(default_cfg, default_jobs):
    jobs = planned(default_cfg, edit=changed("rdabs.rd.flat", "fit_flat"))
    kinds = {default_jobs[k].kind for k in jobs}
    assert {k for k in default_jobs if default_jobs[k].kind == "rd"} <= jobs
    assert kinds == {"rd", "plan_fixed", "plan_adaptive", *(r for r in AGGREGATES)}
    assert not kinds & {"mdp", "metric", "baselines", "plan_base", "alias"}


def test_a_change_in_exact_transport_plans_the_sysadmin_metrics_only(default_cfg, default_jobs):
    """Only SysAdmin's metric takes the exact-transport path (wasserstein: exact_ot)."""
    jobs = planned(default_cfg, edit=changed("rdabs.metric.transport", "solve_pairs"))
    metrics = {k for k in jobs if default_jobs[k].kind == "metric"}
    assert metrics == {f"results/{v}/sysadmin_n{n}/metric.h5" for v in COMPARED for n in range(2, 8)}
    assert {domain_of(k) for k in jobs} - {None} == {f"sysadmin_n{n}" for n in range(2, 8)}
    assert not {default_jobs[k].kind for k in jobs} & {"mdp", "table1", "figure1"}


def test_a_change_in_the_store_plans_every_job_that_writes_an_artifact(default_cfg, default_jobs):
    """The contrast: code every stage runs reruns every artifact."""
    jobs = planned(default_cfg, edit=changed("rdabs.store", "write_artifact"))
    writers = {
        k
        for k, j in default_jobs.items()
        if j.kind in ("mdp", "metric", "rd", "plan_base", "plan_fixed", "plan_adaptive", "baselines")
    }
    assert writers <= jobs
