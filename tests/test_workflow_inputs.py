"""What the rule files look up in the plan (rdabs.workflow_inputs): the same entries as the plan's
jobs, outputs flagged for update exactly on batches of several, and the investigations' inputs
enumerated from the config independently."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
import yaml

from rdabs import workflow_inputs as wi
from rdabs.config import validate_config
from rdabs.paths import format_beta
from rdabs.pipeline import Plan

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def plan():
    return Plan(validate_config(yaml.safe_load((ROOT / "config.yaml").read_text())))


def test_pattern_rule_lookups_are_the_jobs_entries(plan):
    w = {"variant": "exact", "domain": "taxi"}
    job = plan.job("metric", w)
    assert wi.job_inputs(plan, "metric")(w) == job.inputs
    params = {k: f(w) for k, f in wi.job_params(plan, "metric").items()}
    assert params == {k: job.params.get(k) for k in wi.JOB_PARAM_KEYS}
    assert params["expect"]["mdp"]["id"] == "paper/taxi/mdp.h5"  # the owner's file
    res = wi.job_resources(plan, "metric")
    assert (res["mem_mb"](w), res["runtime"](w)) == plan.job_resources("metric", w)


def test_batch_outputs_are_flagged_for_update_on_batches_of_several(plan):
    def flag(p):
        return ("update", p)

    rd = wi.generated(plan, "rd")
    assert rd and all(j.kind == "rd" for j in rd)
    for job in rd:
        out = wi.batch_outputs(job, flag)
        several = len(job.output_list) > 1
        assert out == ([("update", p) for p in job.output_list] if several else job.output_list), job.rule
        assert set(wi.batch_params(job)) == {"batch", "variant", "domain", "code"}
    # a batch of one artifact is a job of the pattern rule `rd`, not a rule of its own
    assert all(len(j.output_list) > 1 for j in rd)
    one = next(j for j in plan.batch_and_alias_jobs() if j.kind == "rd" and len(j.output_list) == 1)
    assert one.rule == "rd" and wi.batch_outputs(one, flag) == one.output_list
    aliases = wi.generated(plan, "alias")
    assert aliases and all(j.log.startswith(f"logs/{j.variant}/{j.domain}/aliases/") for j in aliases)


NAMED_INPUT = re.compile(r"^\s+(?:(\w+)=(\w+)\(PLAN, \"(\w+)\"\)|unpack\((\w+)\(PLAN(?:, \"(\w+)\")?\)\))", re.M)


def rule_inputs() -> dict:
    """Rule -> {input name: lookup function name} of every pattern rule in workflow/rules/*.smk, read
    from the rule files' ``input:`` sections (``None``: an unpacked lookup)."""
    out: dict = {}
    for f in sorted((ROOT / "workflow" / "rules").glob("*.smk")):
        for m in re.finditer(
            r"^\s*(?:rule|checkpoint) (\w+):\n\s+input:\n((?:\s{8,}.*\n)+?)\s+output:", f.read_text(), re.M
        ):
            rule, body = m.group(1), m.group(2)
            for n in NAMED_INPUT.finditer(body):
                name, fn, of = (n.group(1), n.group(2), n.group(3)) if n.group(1) else (None, n.group(4), n.group(5))
                assert of in (None, rule), f"{f.name}: rule {rule} looks up the inputs of {of}"
                out.setdefault(rule, {})[name or fn] = fn
    return out


def test_rule_files_name_every_input_of_the_plans_jobs(plan):
    """Each rule reads by name what the plan's jobs read: every role of every job of the rule is one of the
    rule's named inputs (or comes through its unpacked lookup), and each named lookup gives that role's files."""
    declared = rule_inputs()
    assert {"mdp", "metric", "rd", "plan_fixed", "plan_adaptive", "table1", "figure2", "domain_report"} <= set(declared)
    assert all(fn != "job_inputs" for d in declared.values() for fn in d.values())
    jobs = []
    for v in plan.variants:
        for d in plan.domains:
            for a in plan.artifacts(v, d).values():
                if a.name in declared:
                    jobs.append((a.name, a.wildcards))
    for rule in ("table1", "sysadmin_scaling", "table2", "certificate_summary", "figure1", "figure2"):
        jobs.append((rule, {"variant": "paper", "subset": plan.subset(rule)}))
    for rule, w in jobs:
        job = plan.job(rule, w)
        named = {k: getattr(wi, fn)(plan, rule)(w) for k, fn in declared[rule].items() if k != fn}
        unpacked = {}
        for k, fn in declared[rule].items():
            if k == fn:
                unpacked.update(getattr(wi, fn)(plan, rule)(w))
        assert set(job.inputs) <= set(named) | set(unpacked), (rule, w)
        for role, files in {**named, **unpacked}.items():
            assert files == job.inputs.get(role, []), (rule, w, role)


def test_investigation_inputs_from_the_config(plan):
    cfg = plan.config
    # Table 1 splits: the `paper` fits of each investigated toy domain, one file per beta of its ladder
    split = wi.split_inputs(plan)
    assert wi.investigated_splits(plan)
    for d in wi.investigated_splits(plan):
        for b in plan.ladder("paper", d, "fixed"):
            assert f"results/paper/{d}/rd/fixed/beta={format_beta(b)}.h5" in split
        assert f"results/paper/{d}/mdp.h5" in split and f"results/paper/{d}/plan/base.h5" in split
    assert all(p.startswith("results/paper/") for p in split)
    # the certificate investigation reads every plan of both variants
    cert = wi.certificate_failures_inputs(plan)
    for v in ("paper", "exact"):
        for d in plan.domains:
            n_fixed = len(plan.ladder(v, d, "fixed"))
            assert sum(p.startswith(f"results/{v}/{d}/plan/fixed/") for p in cert) == n_fixed
            assert f"results/{v}/{d}/plan/adaptive.h5" in cert
    assert wi.sysadmin_domains(plan) == [f"sysadmin_n{n}" for n in cfg["sysadmin_n"]]
    t2 = wi.table2_params(plan)
    assert [d for _, d in t2["domains"]] == wi.sysadmin_domains(plan)
