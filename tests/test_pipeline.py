"""The plan of every job (rdabs.pipeline), without Snakemake: artifacts, recipes, owners, batches,
aliases, subsets and the selection, against independent enumerations from the config."""

from __future__ import annotations

import copy
from collections import Counter
from pathlib import Path

import pytest
import yaml

from rdabs import paths
from rdabs.config import ConfigError, deep_merge, domain_block, expand_ladder, resolve_variant, validate_config
from rdabs.paths import format_beta
from rdabs.pipeline import (
    PAPER_DOMAINS,
    Plan,
    PlanError,
    chunks,
    distinct_artifacts,
    domains_tag,
    parse_domains_tag,
    parse_subset_dir,
    recipe_hash,
    subset_dir,
)

ROOT = Path(__file__).resolve().parents[1]
SEVEN = [
    "paper",
    "exact",
    "ablate_ground_cost",
    "ablate_convergence",
    "ablate_four_rooms_w",
    "ablate_selection",
    "ablate_warm",
]


def load(*overlays, **top) -> dict:
    cfg = yaml.safe_load((ROOT / "config.yaml").read_text())
    for o in overlays:
        cfg = deep_merge(cfg, yaml.safe_load((ROOT / o).read_text()) if isinstance(o, str) else o)
    cfg.update(top)
    return validate_config(cfg)


@pytest.fixture(scope="module")
def default_plan():
    return Plan(load())


@pytest.fixture(scope="module")
def seven_plan():
    return Plan(load(variants=SEVEN))


# -- an independent enumeration of what a variant needs, straight from the resolved config ------


def expected_ids(cfg, variant, domain) -> set[str]:
    """Ids of every HDF5 artifact of ``variant`` in ``domain``: the rule of docs/method.md#ladders
    (an adaptive rung reuses the fixed fit when the ladders are equal, or when fits are cold and the
    fixed ladder has that beta)."""
    r = resolve_variant(cfg, variant)
    kind = "sysadmin" if domain.startswith("sysadmin") else domain
    rd = r["domains"][kind]["rd"]
    fixed, adaptive = expand_ladder(rd["fixed_betas"]), expand_ladder(rd["adaptive_betas"])
    reuse = set(fixed) == set(adaptive)
    base = f"{variant}/{domain}"
    out = {f"{base}/{n}.h5" for n in ("mdp", "quotient", "metric", "baselines", "plan/base", "plan/adaptive")}
    out |= {f"{base}/plan/fixed/beta={format_beta(b)}.h5" for b in fixed}
    out |= {f"{base}/rd/fixed/beta={format_beta(b)}.h5" for b in fixed}
    for b in adaptive:
        if not (reuse or (not r["rd"]["warm_start"] and b in fixed)):
            out.add(f"{base}/rd/adaptive/beta={format_beta(b)}.h5")
    return out


def test_every_artifact_of_every_variant_is_planned(seven_plan):
    cfg = seven_plan.config
    for v in SEVEN:
        for d in seven_plan.domains:
            assert {a.id for a in seven_plan.artifacts(v, d).values()} == expected_ids(cfg, v, d), (v, d)
    # the default run: 757 artifacts per variant (the 1528 jobs of a run without sharing or batches)
    assert sum(len(seven_plan.artifacts("paper", d)) for d in seven_plan.domains) == 757


def _reads(r, kind, art):
    """The parts of a resolved variant that artifact ``art`` and everything upstream of it read."""
    block = r["domains"][kind]
    mdp = [r["gamma"], block["mdp"]]
    quotient = mdp + [r.get("quotient")]
    metric = quotient + [block["metric"]]
    warm = r["rd"]["warm_start"]
    ladders = [block["rd"]["fixed_betas"], block["rd"]["adaptive_betas"]]
    # a warm fit reads the rungs below it, so its ladders; a cold one only its own beta (in the id)
    fit = metric + [r["rd"], block["rd"]["max_outer"], block["rd"]["max_inner"]] + (ladders if warm else [])
    plan = [r["plan"], block["plan"], r["rd"]["merge_duplicates"]]
    return {
        "mdp": mdp,
        "quotient": quotient,
        "metric": metric,
        "baselines": metric + [r["baselines"]],
        "rd": fit,
        "plan_base": metric + plan,
        "plan_fixed": fit + plan,
        "plan_adaptive": fit + plan + ladders,
    }[art.name]


def test_owners_are_the_first_variant_with_the_same_inputs(seven_plan):
    """Brute force: a variant shares an artifact with an earlier one exactly when every config part the
    artifact and its upstream read is equal (fits with the same ladders, plans with the same ladders
    and fits). Independent of the recipe hashes."""
    cfg = seven_plan.config
    order = list(cfg["variant_overrides"])
    resolved = {v: resolve_variant(cfg, v) for v in order}
    ids = {(u, d): expected_ids(cfg, u, d) for u in order for d in seven_plan.domains}
    for v in SEVEN:
        for d in seven_plan.domains:
            kind = "sysadmin" if d.startswith("sysadmin") else d
            for a in seven_plan.artifacts(v, d).values():
                want = next(
                    u
                    for u in order
                    if a.id.replace(f"{v}/", f"{u}/", 1) in ids[(u, d)]
                    and _reads(resolved[u], kind, a) == _reads(resolved[v], kind, a)
                )
                assert a.owner == want, (a.id, a.owner, want)


def test_sharing_in_the_shipped_variants(default_plan, seven_plan):
    # default run: paper and exact share only the MDPs and their quotients (exact changes every metric)
    shared = Counter(
        a.name for d in default_plan.domains for a in default_plan.artifacts("exact", d).values() if not a.is_owner
    )
    assert shared == {"mdp": 9, "quotient": 9}
    # ablate_selection changes only the selection of the tables: every artifact is paper's
    for d in seven_plan.domains:
        assert all(a.owner == "paper" for a in seven_plan.artifacts("ablate_selection", d).values())
    # ablate_four_rooms_w: paper's everywhere but in Four Rooms after the MDP
    for d in seven_plan.domains:
        for a in seven_plan.artifacts("ablate_four_rooms_w", d).values():
            assert (a.owner == "paper") == (d != "four_rooms" or a.name in ("mdp", "quotient")), a.id


def test_seven_variants_compute_each_distinct_artifact_once(seven_plan):
    ids = {a.path for v in SEVEN for d in seven_plan.domains for a in seven_plan.artifacts(v, d).values()}
    distinct = distinct_artifacts(seven_plan)
    assert len(ids) == 5369 and len(distinct) == 3770
    # every distinct artifact is the output of exactly one compute job; every other id of one alias job
    written = Counter()
    for v in seven_plan.defined:
        for d in seven_plan.domains:
            for name in ("mdp", "quotient", "metric", "baselines", "plan_base", "plan_adaptive"):
                art = seven_plan.artifacts(v, d)[(name, ())]
                if art.is_owner and art.owner_path in distinct:
                    written[art.owner_path] += 1
    gen = seven_plan.batch_and_alias_jobs()
    for job in gen:
        if job.kind != "alias":
            written.update(job.output_list)
    assert set(written) == distinct and set(written.values()) == {1}
    aliased = Counter(p for job in gen if job.kind == "alias" for p in job.output_list)
    assert set(aliased.values()) == {1} and set(aliased) == ids - distinct


def test_recipes_follow_exactly_the_upstream_parameters():
    base = load(variants=["paper"])
    changed = copy.deepcopy(base)
    changed["defaults"]["domains"]["sysadmin"]["metric"]["max_iter"] = 41
    p0, p1 = Plan(base), Plan(changed)
    for d in ("taxi", "sysadmin_n3"):
        for key, a in p0.artifacts("paper", d).items():
            b = p1.artifacts("paper", d)[key]
            moved = d.startswith("sysadmin") and a.name not in ("mdp", "quotient")
            assert (a.recipe != b.recipe) == moved, a.id
            assert a.params == b.params or a.name == "metric"
    # one beta more on the adaptive ladder: a new fit; only the adaptive plan's recipe moves
    more = copy.deepcopy(base)
    more["defaults"]["domains"]["sysadmin"]["rd"]["adaptive_betas"] = [0, 1, 3.55, 10]
    p2 = Plan(more)
    a0, a2 = p0.artifacts("paper", "sysadmin_n2"), p2.artifacts("paper", "sysadmin_n2")
    assert set(a2) - set(a0) == {("rd", (("beta", "3.55"), ("family", "adaptive")))}
    assert [a.id for k, a in a2.items() if k in a0 and a.recipe != a0[k].recipe] == [
        "paper/sysadmin_n2/plan/adaptive.h5"
    ]


def test_recipe_is_the_hash_of_its_definition(default_plan):
    """Each artifact's recipe is recipe_hash over its name, location, stage, params, its code
    hash and its inputs' recipes (recomputed here from the plan's own parts)."""
    from rdabs.provenance import source_hash

    for d in ("doorkey", "sysadmin_n2"):
        for a in default_plan.artifacts("exact", d).values():
            ins = {r: ([x.recipe for x in v] if isinstance(v, list) else v.recipe) for r, v in a.inputs.items()}
            at = {"domain": d, **a.where}
            assert a.recipe == recipe_hash(a.name, at, a.stage, a.params, source_hash(a.stage, a.params), ins, {}), a.id
    recipes = [a.recipe for d in default_plan.domains for a in default_plan.artifacts("paper", d).values()]
    assert len(set(recipes)) == len(recipes) == 757


def _file_domain_config(path) -> dict:
    """The default config with one file domain reading ``path`` (the committed random sparse MDP)."""
    ex = yaml.safe_load((ROOT / "config.examples.yaml").read_text())
    entry = {**ex["defaults"]["domains"]["random_sparse"], "mdp": {"path": str(path)}}
    return load({"defaults": {"domains": {"mine": entry}}}, domains=["taxi", "mine"], variants=["paper"])


def test_recipe_covers_domain_and_outside_files(tmp_path):
    args = dict(name="mdp", stage="mdp", params={"kind": "x"}, code="c", inputs={})
    assert recipe_hash(at={"domain": "a"}, files={}, **args) != recipe_hash(at={"domain": "b"}, files={}, **args)
    f = tmp_path / "mine.npz"
    f.write_bytes((ROOT / "examples/mdps/random_sparse_s40_a3_k4_seed0.npz").read_bytes())
    cfg = _file_domain_config(f)
    h1 = Plan(cfg).artifact("paper", "mdp", "mine").recipe
    job = Plan(cfg).job("mdp", {"variant": "paper", "domain": "mine"})
    assert job.inputs == {"files": [str(f)]}  # the file is an input of the mdp job (reruns follow it)
    assert Plan(cfg).artifact("paper", "mdp", "mine").recipe == h1  # deterministic
    f.write_bytes(f.read_bytes() + b"\0")
    assert Plan(cfg).artifact("paper", "mdp", "mine").recipe != h1
    f.unlink()
    with pytest.raises(PlanError, match="mine.*does not exist"):
        Plan(cfg).artifact("paper", "mdp", "mine")


def test_batches(default_plan):
    assert chunks(list(range(5)), 2) == [[0, 1], [2, 3], [4]] and chunks([1, 2], "ladder") == [[1, 2]]
    gen = [j for j in default_plan.batch_and_alias_jobs() if j.kind != "alias"]
    by = Counter((j.kind, j.domain.startswith("sysadmin")) for j in gen)
    # SysAdmin: one job per (variant, N, family) of fits, one per (variant, N) of fixed-beta plans
    assert by[("rd", True)] == 2 * 6 * 2 and by[("plan_fixed", True)] == 2 * 6
    # toy domains one artifact per job: 5 + 5 + 6 fits and 5 + 5 + 5 plans per variant
    assert by[("rd", False)] == 2 * 16 and by[("plan_fixed", False)] == 2 * 15
    job = next(j for j in gen if j.rule == "rd__paper__sysadmin_n2__adaptive__0")
    assert (
        job.update
        and len(job.output_list) == 90
        and job.inputs
        == {
            "mdp": "results/paper/sysadmin_n2/mdp.h5",
            "metric": "results/paper/sysadmin_n2/metric.h5",
        }
    )
    assert [it["params"]["beta"] for it in job.params["batch"]][:3] == [0.1, 0.2, 0.3]
    assert job.log == "logs/paper/sysadmin_n2/rd/adaptive/batch-0.log"
    # a batch of one is a job of the pattern rule, its log and benchmark those of the artifact
    one = next(j for j in gen if j.batch_id == "rd__paper__taxi__fixed__0")
    assert one.rule == "rd" and not one.update and len(one.output_list) == 1
    assert one.log == one.output_list[0].replace("results/", "logs/", 1)[: -len(".h5")] + ".log"
    assert one.benchmark == one.output_list[0].replace("results/", "benchmarks/", 1)[: -len(".h5")] + ".tsv"
    # only the batches of several need a rule of their own, which takes precedence over the pattern rule
    rules = [j for j in default_plan.generated_jobs() if j.kind != "alias"]
    assert rules and all(len(j.output_list) > 1 and j.overrides == j.kind for j in rules)
    assert len(rules) == by[("rd", True)] + by[("plan_fixed", True)]


def test_a_pattern_rule_job_is_the_batch_of_one_or_the_same_item(default_plan):
    """Whichever rule makes a fit or fixed-beta plan, the job's record of it (recipe, params, inputs) is
    the same: the pattern rule's job is the owner's batch of one, or for an artifact of a batch of several
    a batch of one with the batch's item (that job never runs: the batch's rule takes precedence)."""
    n_one = n_several = 0
    for v in default_plan.defined:
        for d in ("taxi", "sysadmin_n3"):
            for batch in default_plan.batch_jobs(v, d):
                for art, item in zip(batch.artifacts, batch.params["batch"]):
                    job = default_plan.job(art.name, art.wildcards)
                    assert job.rule == art.name and job.output_list == [art.path] and job.params["batch"] == [item]
                    assert job.log == paths.log_pattern(art.name).format(**art.wildcards)
                    if len(batch.artifacts) == 1:
                        assert job is batch
                        n_one += 1
                    else:
                        assert job.inputs == item["inputs"] and job is not batch
                        n_several += 1
    assert n_one and n_several


def test_warm_chains_read_the_previous_rung(seven_plan):
    job = next(j for j in seven_plan.generated_jobs() if j.rule == "rd__ablate_warm__sysadmin_n2__adaptive__0")
    items = job.params["batch"]
    assert len(items) == 101 and "previous" not in items[0]["inputs"]
    assert items[5]["inputs"]["previous"] == items[4]["output"]
    assert items[5]["expect"]["previous"]["recipe"] == items[4]["recipe"]


def test_inputs_are_the_owners_files_with_their_identities(default_plan):
    job = default_plan.job("metric", {"variant": "exact", "domain": "taxi"})
    assert job.inputs == {"mdp": "results/paper/taxi/mdp.h5", "quotient": "results/paper/taxi/quotient.h5"}
    mdp = default_plan.artifact("paper", "mdp", "taxi")
    quot = default_plan.artifact("paper", "quotient", "taxi")
    assert job.params["expect"] == {
        "mdp": {"id": "paper/taxi/mdp.h5", "stage": "mdp", "recipe": mdp.recipe},
        "quotient": {"id": "paper/taxi/quotient.h5", "stage": "quotient", "recipe": quot.recipe},
    }
    alias = next(j for j in default_plan.generated_jobs() if j.kind == "alias" and j.domain == "taxi")
    assert alias.output_list == ["results/exact/taxi/mdp.h5"] and alias.params["links"] == ["../../paper/taxi/mdp.h5"]
    assert alias.overrides == "mdp"


def test_subset_ids_name_what_an_aggregate_covers():
    assert subset_dir(PAPER_DOMAINS, "toy") == "" and subset_dir(PAPER_DOMAINS, "all", ["paper", "exact"]) == ""
    assert subset_dir(["taxi"], "toy") == "subsets/domains=taxi/"
    assert subset_dir(list(PAPER_DOMAINS) + ["sysadmin_n8"], "toy") == ""  # Table 1 is unchanged by N = 8
    assert subset_dir(list(PAPER_DOMAINS) + ["sysadmin_n8"], "sweep") == "subsets/domains=sysadmin_n2-8/"
    assert subset_dir(PAPER_DOMAINS, "all", SEVEN) == "subsets/variants=" + "+".join(SEVEN) + "/"
    for doms in (["taxi"], ["doorkey", "sysadmin_n2", "sysadmin_n3", "sysadmin_n5"], ["sysadmin_n9"]):
        assert parse_domains_tag(domains_tag(doms)) == doms
    assert domains_tag(["sysadmin_n5", "doorkey", "sysadmin_n2", "sysadmin_n3"]) == "doorkey+sysadmin_n2-3+sysadmin_n5"
    assert parse_subset_dir("subsets/domains=taxi,variants=paper+exact+ablate_warm/", "all") == (
        ["taxi"],
        ["paper", "exact", "ablate_warm"],
    )
    with pytest.raises(PlanError, match="names no domain"):
        parse_domains_tag("taxi+nowhere")


def test_aggregate_paths_of_runs(default_plan):
    assert default_plan.aggregate_targets("paper")[:2] == [
        "results/paper/tables/certificate_summary.csv",
        "results/paper/tables/table1.csv",
    ]
    assert default_plan.comparison_targets(existing=lambda p: False) == ["results/comparison.md"]
    one = Plan(load(variants=["paper"], domains=["taxi"]))
    assert one.aggregate_targets("paper") == [
        "results/paper/tables/subsets/domains=taxi/certificate_summary.csv",
        "results/paper/tables/subsets/domains=taxi/table1.csv",
        "results/paper/tables/subsets/domains=taxi/table1.md",
        "results/paper/figures/subsets/domains=taxi/figure1.pdf",
    ]
    # paper alone builds no comparison, unless the paper-vs-exact one of its domains exists: then it is rebuilt
    assert one.comparison_targets(existing=lambda p: False) == []
    assert one.comparison_targets(existing=lambda p: True) == ["results/subsets/domains=taxi/comparison.md"]
    n8 = Plan(load("config.n8.yaml"))
    assert n8.aggregate_targets("exact")[1] == "results/exact/tables/subsets/domains=sysadmin_n2-8/sysadmin_scaling.csv"
    table1 = default_plan.job("table1", {"variant": "paper", "subset": "subsets/domains=taxi/"})
    assert table1.inputs["mdp"] == ["results/paper/taxi/mdp.h5"]  # a subset id builds from the domains it names


def test_empty_selection_is_refused():
    with pytest.raises(ConfigError, match="sysadmin_n: empty"):
        Plan(load(domains=["sysadmin"], sysadmin_n=[]))


def test_lookups_by_id(default_plan):
    a = default_plan.lookup_id("exact/sysadmin_n4/rd/adaptive/beta=2.5.h5")
    assert a is not None and a.is_owner and a.params["beta"] == 2.5
    assert default_plan.lookup_id("exact/sysadmin_n4/rd/adaptive/beta=2.h5") is None  # reuses the fixed fit
    assert default_plan.lookup_id("exact/sysadmin_n4/rd/fixed/beta=2.5.h5") is None  # not on the ladder
    assert default_plan.lookup_id("nobody/taxi/mdp.h5") is None
    assert default_plan.lookup_id("paper/sysadmin_n9/mdp.h5").owner == "paper"  # any N, selected or not
    assert domain_block(default_plan.resolved["paper"], "taxi")["plan"]["budget"] == 100
