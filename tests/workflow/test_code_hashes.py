"""Code hashes on the quick config (docs/pipeline.md#code-hashes): edits of the package and the jobs
a dry run then plans, after a complete run; and every Python function the quick run's jobs call
(traced in each job's process) is in the job's closure, and a one-statement change to it changes
the hash of every job that called it."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest
import yaml
from test_quick_run import QUICK_SUB, SYS_SUB, TOY_SUB, copy_results, planned_jobs, smk

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests"))
from source_edits import edit_comments_and_docstrings, one_statement_more  # noqa: E402
from test_provenance_jobs import all_jobs  # noqa: E402

pytestmark = pytest.mark.workflow

VARIANTS = ("paper", "exact")


class edited:
    """Edit files of a repository copy for the duration of a ``with`` block (restored after)."""

    def __init__(self, repo: Path, edits: dict):
        self.files = {repo / "src" / "rdabs" / rel: fn for rel, fn in edits.items()}

    def __enter__(self):
        self.saved = {f: f.read_text() for f in self.files}
        for f, fn in self.files.items():
            f.write_text(fn(self.saved[f]))

    def __exit__(self, *exc):
        for f, text in self.saved.items():
            f.write_text(text)
        return False


def change(name: str):
    return lambda text: one_statement_more(text, name)


@pytest.fixture(scope="module")
def everything(quick) -> set:
    """(rule family, first output) of every job of the quick config."""
    return planned_jobs(quick, "--forceall")


def domain_of(out: str) -> str | None:
    """The domain of a job's output (``results/<variant>/<domain>/...``), None for an aggregate."""
    parts = out.split("/")
    if len(parts) < 4 or parts[1] == "subsets" or parts[2] in ("tables", "figures"):
        return None
    return parts[2]


def test_comments_and_docstrings_anywhere_in_src_plan_no_job(quick):
    files = {p.relative_to(quick / "src" / "rdabs").as_posix() for p in (quick / "src" / "rdabs").rglob("*.py")}
    assert len(files) > 80
    with edited(quick, dict.fromkeys(files, edit_comments_and_docstrings)):
        assert planned_jobs(quick) == set()


def test_a_change_in_the_prism_reader_or_in_taxis_builder_plans_no_quick_job(quick):
    """The quick config has neither a PRISM domain nor Taxi."""
    with edited(quick, {"domains/from_prism.py": change("build"), "domains/taxi.py": change("build")}):
        assert planned_jobs(quick) == set()


def test_a_change_in_blahut_arimoto_plans_rd_jobs_and_their_readers_only(quick, everything):
    with edited(quick, {"rd/flat.py": change("fit_flat")}):
        jobs = planned_jobs(quick)
    rules = {r for r, _ in jobs}
    assert {j for j in everything if j[0] == "rd"} <= jobs
    assert rules == {
        "rd",
        "plan_fixed",
        "plan_adaptive",
        "table1",
        "sysadmin_scaling",
        "table2",
        "certificate_summary",
        "figure1",
        "figure2",
        "comparison",
    }, rules


def test_a_change_in_a_builder_plans_its_domains_jobs_and_their_aggregates_only(quick, everything):
    with edited(quick, {"domains/doorkey.py": change("build")}):
        jobs = planned_jobs(quick)
    doorkey = {j for j in everything if domain_of(j[1]) == "doorkey"}
    aggregates = {
        *((r, f"results/{v}/tables/{TOY_SUB}table1.csv") for v in VARIANTS for r in ["table1"]),
        *(("figure1", f"results/{v}/figures/{TOY_SUB}figure1.pdf") for v in VARIANTS),
        *(("certificate_summary", f"results/{v}/tables/{QUICK_SUB}certificate_summary.csv") for v in VARIANTS),
        ("comparison", f"results/{QUICK_SUB}comparison.md"),
    }
    assert jobs == doorkey | aggregates
    # the MDP and its quotient, exact's aliases of them, and per variant the metric, baselines, three
    # fits, four plans
    assert len(doorkey) == 4 + 2 * 9


def test_a_change_in_exact_transport_plans_the_sysadmin_metrics_and_what_follows_only(quick):
    """SysAdmin's metric takes the exact-transport path; DoorKey's the deterministic one."""
    with edited(quick, {"metric/transport.py": change("solve_pairs")}):
        jobs = planned_jobs(quick)
    metrics = {o for r, o in jobs if r == "metric"}
    assert metrics == {f"results/{v}/sysadmin_n{n}/metric.h5" for v in VARIANTS for n in (2, 3)}
    assert {domain_of(o) for _, o in jobs} - {None} == {"sysadmin_n2", "sysadmin_n3"}
    assert not any(TOY_SUB in o for _, o in jobs)
    assert ("sysadmin_scaling", f"results/paper/tables/{SYS_SUB}sysadmin_scaling.csv") in jobs


TAXI = {  # the quick config plus Taxi, paper only, with the least work that still runs every stage
    "variants": ["paper"],
    "domains": ["doorkey", "taxi", "sysadmin"],
    "defaults": {
        "domains": {
            "taxi": {"rd": {"fixed_betas": [0.1], "adaptive_betas": [0.1], "max_outer": 2}, "plan": {"budget": 5}}
        }
    },
}


@pytest.mark.slow
def test_a_change_in_taxis_builder_plans_taxis_jobs_and_their_aggregates_only(quick, tmp_path):
    repo = copy_results(quick, tmp_path)
    (repo / "config.taxi.yaml").write_text(yaml.safe_dump(TAXI))
    args = ("--configfile", "config.yaml", "config.quick.yaml", "config.taxi.yaml")
    smk(repo, *args)
    assert planned_jobs(repo, *args) == set()
    with edited(repo, {"domains/taxi.py": change("build")}):
        jobs = planned_jobs(repo, *args)
    taxi = {(r, o) for r, o in jobs if domain_of(o) == "taxi"}
    assert {r for r, _ in taxi} == {
        "mdp",
        "quotient",
        "metric",
        "baselines",
        "rd",
        "plan_base",
        "plan_fixed",
        "plan_adaptive",
    }
    assert jobs - taxi == {
        ("table1", "results/paper/tables/subsets/domains=taxi+doorkey/table1.csv"),
        ("figure1", "results/paper/figures/subsets/domains=taxi+doorkey/figure1.pdf"),
        (
            "certificate_summary",
            "results/paper/tables/subsets/domains=taxi+doorkey+sysadmin_n2-3/certificate_summary.csv",
        ),
    }


# ----------------------------------------------------------------------------------------------
# traced calls against the static closures
# ----------------------------------------------------------------------------------------------


def _stage_and_script(job) -> tuple[str, str]:
    from rdabs.pipeline import AGGREGATES, ARTIFACT_STAGE, REPORT_RULES

    if job.kind in ARTIFACT_STAGE:
        return ARTIFACT_STAGE[job.kind], ARTIFACT_STAGE[job.kind]
    if job.kind in AGGREGATES:
        return AGGREGATES[job.kind][0], AGGREGATES[job.kind][1]
    return "report", REPORT_RULES[job.kind][1]


def _hash_keys(plan, job, stage) -> list[tuple]:
    """The (roots, context) pairs whose code hashes make the job's ``code`` param."""
    from rdabs.pipeline import AGGREGATES, ARTIFACT_STAGE, REPORT_RULES, parse_subset_dir
    from rdabs.provenance import runner_function, stage_context, stage_roots

    if job.kind in ARTIFACT_STAGE:
        return [(stage_roots(stage), stage_context(stage, a.params)) for a in job.artifacts]
    if job.kind in REPORT_RULES:
        script, doms = REPORT_RULES[job.kind][1], [job.domain]
    else:
        script, family = AGGREGATES[job.kind][1], AGGREGATES[job.kind][3]
        doms = parse_subset_dir(plan.subset(job.kind), family, plan.known)[0]
    kinds = sorted({plan.domain(d).kind.name for d in doms})
    return [(stage_roots(stage, runner_function(stage, script)), {"domain_kind": kinds})]


CO_NEWLOCALS = 0x2  # set for functions, lambdas and comprehensions; not for module and class bodies
COMPREHENSIONS = ("<listcomp>", "<setcomp>", "<dictcomp>", "<genexpr>")


def _unit_of(index, module: str, qualname: str, line: int, flags: int) -> tuple | None:
    """The unit a traced code object belongs to: its top-level definition, or for a lambda at
    module level the statement around it. None for what runs once when a module is imported: the
    module's body, a class body (defining the class), a comprehension in a module-level
    assignment (computing a constant); what those call is traced on its own."""
    from rdabs.provenance import EFFECTS

    if not flags & CO_NEWLOCALS:
        return None
    top = qualname.split(".")[0]
    if not top.startswith("<"):
        return (module, top)
    info = index.module(module)
    for stmt in info.effects:
        if stmt.lineno <= line <= stmt.end_lineno:
            return (module, EFFECTS)
    for name, stmts in info.units.items():
        if any(s.lineno <= line <= s.end_lineno for s in stmts):
            return None if qualname in COMPREHENSIONS else (module, name)
    raise AssertionError(f"{module}:{line} ({qualname}) is in no unit")


def test_every_traced_call_is_in_the_jobs_closure_and_a_change_to_it_changes_the_jobs_hash(quick, quick_calls):
    """The independent check of the static rule: every function of the package that a job of the
    quick run called (traced in the job's own process, from interpreter start; tests/workflow/trace)
    is in that job's closure, and ``; pass`` appended to it changes the hash of every job that
    called it."""
    from rdabs.check import load_config
    from rdabs.pipeline import Plan
    from rdabs.provenance import EFFECTS, Package, code_hash, index, module_file

    plan = Plan(load_config([str(quick / "config.yaml"), str(quick / "config.quick.yaml")]))
    jobs = {k: j for k, j in all_jobs(plan).items() if j.kind != "alias"}  # aliases are `ln -s`
    traced = {}
    for f in quick_calls.glob("*.json"):
        rec = json.loads(f.read_text())
        traced[rec["outputs"][0]] = rec["calls"]
    assert set(traced) == set(jobs)
    pkg = Package("rdabs", quick / "src" / "rdabs")
    ix = index()

    keys, called_by, missing = {}, {}, []
    for out, job in sorted(jobs.items()):
        ks = _hash_keys(plan, job, _stage_and_script(job)[0])
        # the keys are those the plan hashed for this job's code param
        assert "+".join(sorted({code_hash(r, c) for r, c in ks})) == job.params["code"]["package"], out
        keys[out] = ks
        units = set().union(*(ix.closure(r, c).units for r, c in ks))
        assert traced[out], out
        for file, qualname, line, flags in traced[out]:
            u = _unit_of(ix, pkg.module_name(file), qualname, line, flags)
            if u is None:
                continue
            called_by.setdefault(u, set()).add(out)
            if u not in units:
                missing.append(f"{out}: {u[0]}.{u[1]} ({qualname})")
    assert not missing, "traced calls outside the job's closure:\n" + "\n".join(sorted(missing))
    assert len(called_by) > 300

    unchanged, mutated_units = [], 0
    for (mod, name), outs in sorted(called_by.items()):
        if name == EFFECTS or name not in ix.module(mod).functions | _classes(ix, mod):
            continue  # a lambda in a table: its statement is in the closure (checked above)
        mutated = ix.with_source(mod, one_statement_more(module_file(mod).read_text(), name))
        mutated_units += 1
        for key in {json.dumps([sorted(r), c], sort_keys=True) for o in outs for r, c in keys[o]}:
            r, c = json.loads(key)
            if mutated.closure(r, c).digest == ix.closure(r, c).digest:
                unchanged.append(f"{mod}.{name}: {r} {c}")
    assert mutated_units > 300
    assert not unchanged, "a change to a called function left a caller's hash unchanged:\n" + "\n".join(unchanged)


def _classes(index, mod: str) -> set:
    import ast

    return {n for n, stmts in index.module(mod).units.items() if any(isinstance(s, ast.ClassDef) for s in stmts)}
