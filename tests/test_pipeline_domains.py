"""The plan's domains come from the registry: user domains (the examples overlay) get ids, order,
families and subset tags; `auto` ladders are read only after the ladder artifact and never for a
domain with explicit ladders; explicit targets outside the config are refused; mem_mb is at least
the size guard's estimate."""

import os
from pathlib import Path

import pytest
import yaml

from rdabs import sizing
from rdabs.config import deep_merge, validate_config
from rdabs.paths import format_beta
from rdabs.pipeline import (
    AFTER_LADDER,
    LadderPending,
    Plan,
    PlanError,
    family_of,
    parse_domains_tag,
    parse_subset_dir,
)

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ["frozenlake8", "cliffwalking", "random_sparse", "die_selection", "maze", "sysadmin_ring"]


def load(*overlays, **top) -> dict:
    cfg = yaml.safe_load((ROOT / "config.yaml").read_text())
    for o in overlays:
        cfg = deep_merge(cfg, yaml.safe_load((ROOT / o).read_text()) if isinstance(o, str) else o)
    cfg.update(top)
    return validate_config(cfg)


def never(art):
    raise AssertionError(f"ladder of {art.domain} read")


@pytest.fixture(scope="module")
def examples_cfg():
    cwd = os.getcwd()
    os.chdir(ROOT)  # the file domain's path is relative to the repository
    try:
        yield load("config.examples.yaml")
    finally:
        os.chdir(cwd)


def test_user_domains_in_registry_order_with_their_own_family(examples_cfg):
    plan = Plan(examples_cfg, ladder_reader=never)
    # registry order: gymnasium, file, prism kinds, then the selection's order within a kind
    assert plan.domains == ["frozenlake8", "cliffwalking", "random_sparse", "die_selection", "maze", "sysadmin_ring"]
    assert {family_of(d, plan.known) for d in plan.domains} == {"own"}
    sub = plan.subset("certificate_summary")
    # subset tags: kind order, then id (independent of the selection's order), and they round-trip
    canonical = ["cliffwalking", "frozenlake8", "random_sparse", "die_selection", "maze", "sysadmin_ring"]
    assert sub == "subsets/domains=" + "+".join(canonical) + "/"
    assert parse_subset_dir(sub, "all", plan.known) == (canonical, None)
    with pytest.raises(PlanError, match="names no domain"):
        parse_domains_tag("frozenlake8")  # without the config the id is unknown
    # the paper's aggregates of these domains: none but the certificate summary
    assert [t for t in plan.aggregate_targets("exact") if "table1" in t or "scaling" in t] == []


def test_auto_ladders_are_read_only_after_the_ladder_artifact(examples_cfg):
    plan = Plan(examples_cfg, ladder_reader=never)
    targets = plan.targets()  # never reads a ladder
    for d in EXAMPLES:
        assert f"results/exact/{d}/ladder.h5" in targets and f"results/exact/{d}/report/row.csv" in targets
        assert not [
            t for t in targets if f"/{d}/rd/" in t or f"/{d}/plan/fixed/" in t or t.endswith(f"{d}/plan/adaptive.h5")
        ]
    assert plan.generated_jobs()  # aliases of the shared artifacts before the ladders
    assert all(not any(a.name in AFTER_LADDER for a in j.artifacts) for j in plan.generated_jobs())
    with pytest.raises(LadderPending, match="does not exist yet"):
        Plan(examples_cfg, root="/nonexistent").after_ladder_targets()

    stub = {"fixed": [0.0, 2.5, 5.0], "adaptive": [0.0, 1.25, 2.5, 3.75, 5.0]}
    read = []
    plan = Plan(examples_cfg, ladder_reader=lambda art: read.append(art.owner_id) or stub)
    after = set(plan.after_ladder_targets())
    assert read and set(read) <= {f"{v}/{d}/ladder.h5" for v in ("paper", "exact") for d in EXAMPLES}
    for d in EXAMPLES:
        exp = {f"results/exact/{d}/plan/fixed/beta={format_beta(b)}.h5" for b in stub["fixed"]}
        exp |= {f"results/exact/{d}/rd/fixed/beta={format_beta(b)}.h5" for b in stub["fixed"]}
        exp |= {f"results/exact/{d}/rd/adaptive/beta={format_beta(b)}.h5" for b in (1.25, 3.75)}  # warm: own chain
        exp |= {f"results/exact/{d}/rd/adaptive/beta={format_beta(b)}.h5" for b in (0.0, 2.5, 5.0)}
        exp.add(f"results/exact/{d}/plan/adaptive.h5")
        got = {t for t in after if f"/exact/{d}/" in t}
        cold = not plan.resolved["exact"]["rd"]["warm_start"]
        if cold:  # adaptive rungs on the fixed ladder reuse the fixed fits
            exp -= {f"results/exact/{d}/rd/adaptive/beta={format_beta(b)}.h5" for b in (0.0, 2.5, 5.0)}
        assert got == exp, d
    # exact shares paper's artifacts here: its jobs after the ladder are links to the owner's files
    job = plan.job("rd_auto", {"variant": "exact", "domain": "maze", "family": "fixed", "beta": "2.5"})
    art = plan.artifact("exact", "rd", "maze", family="fixed", beta=2.5)
    assert not art.is_owner and job.kind == "alias"
    assert os.path.normpath(os.path.join(os.path.dirname(art.path), job.params["link"])) == art.owner_path
    own = plan.job("rd_auto", {"variant": "paper", "domain": "maze", "family": "fixed", "beta": "2.5"})
    assert own.kind == "rd" and [it["output"] for it in own.params["batch"]] == [art.owner_path]


def test_explicit_ladders_never_read_a_ladder():
    plan = Plan(load(), ladder_reader=never)
    assert plan.auto_domains() == []
    plan.targets(), plan.generated_jobs(), plan.after_ladder_targets()
    for d in plan.domains:
        for v in plan.variants:
            plan.job("plan_adaptive", {"variant": v, "domain": d})
            assert not plan.has_auto_ladder(v, d)


def test_a_target_outside_the_config_is_refused():
    plan = Plan(load())
    with pytest.raises(PlanError, match=r"sysadmin_n30.*sysadmin_n lists \[2, 3, 4, 5, 6, 7\]"):
        plan.job("mdp", {"variant": "paper", "domain": "sysadmin_n30"})
    with pytest.raises(PlanError, match="'nowhere' is not in the config"):
        plan.job("metric", {"variant": "paper", "domain": "nowhere"})
    assert plan.lookup_id("paper/sysadmin_n30/mdp.h5") is not None  # ids of any size are still read


def test_mem_mb_is_at_least_the_size_guard_estimate():
    block = {
        "source": "gymnasium",
        "mdp": {"id": "Taxi-v4"},
        "metric": {"ground_cost": "hausdorff", "wasserstein": "auto", "iteration": "rho", "tol": 1e-9},
        "rd": {"fixed_betas": [0, 1], "adaptive_betas": [0, 1], "max_outer": 20, "max_inner": 20},
        "plan": {"budget": 10},
    }
    block["metric"].update(max_iter=1000, certify=False)
    plan = Plan(load({"defaults": {"domains": {"cab": block}}}, domains=["taxi", "cab"], variants=["paper"]))
    S, n, m = plan.shape("paper", "cab")
    assert n >= 3000  # large enough that the estimate exceeds every measured default
    for d in plan.domains:
        size = plan.shape("paper", d)
        for rule, stage in (("metric", "metric"), ("plan_base", "plan"), ("baselines", "baselines")):
            assert plan.job(rule, {"variant": "paper", "domain": d}).mem_mb >= sizing.job_mem_mb(stage, *size)
        # the metric's request counts the exact-OT term as the size guard does (laws bounded by n before building)
        wass = plan.resolved["paper"]["domains"].get(d, block)["metric"]["wasserstein"]
        ot = sizing.ot_laws_bound(size.n_choices, wass)
        metric = plan.job("metric", {"variant": "paper", "domain": d}).mem_mb
        assert metric >= sizing.job_mem_mb("metric", *size, ot_laws=ot)
        rd_jobs = [j for j in plan.batch_and_alias_jobs() if j.kind == "rd" and j.domain == d]
        assert rd_jobs and all(j.mem_mb >= sizing.job_mem_mb("rd", *size) for j in rd_jobs)
    size = plan.shape("paper", "cab")
    # up to n = 3006 laws of one successor each (m = n bounds their supports): 434 MB of transport bookkeeping
    ot_mb = sizing.transport_bytes(
        sizing.as_transport(size.n_choices, size.n_states, size.n_transitions), size.n_states
    )
    assert ot_mb / sizing.MB > 430
    assert plan.job("metric", {"variant": "paper", "domain": "cab"}).mem_mb > sizing.job_mem_mb("metric", *size) + 600
    cab_rd = [j.mem_mb for j in plan.batch_and_alias_jobs() if j.kind == "rd" and j.domain == "cab"]
    assert min(cab_rd) > 500  # above the measured default of an rd job
