# Helpers shared by the rule files: validated config, variant resolution, paths, params, code hashes.
import os
import sys
from pathlib import Path

# Two BLAS threads make small matrix products ~100x slower on 2-core machines; jobs inherit this.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from rdabs import paths, sizing
from rdabs.config import (ConfigError, check_config_files, domain_block, domain_gamma, domain_ids, ladders, load_schema,
                          memory_limit_mb, preflight, resolve_variant, validate_config)
from rdabs.domains import registry
from rdabs.paths import format_beta
from rdabs.provenance import source_hash

sys.path.insert(0, str(Path(workflow.basedir) / "workflow"))
import scheduler_patch  # noqa: E402  (Snakemake 9 scheduler spin; see workflow/scheduler_patch.py)

scheduler_patch.apply()

try:
    check_config_files(dict.fromkeys(str(Path(p).resolve()) for p in workflow.configfiles))
    config = validate_config(config, load_schema(Path(workflow.basedir) / "workflow" / "schemas" / "config.schema.yaml"))
    preflight(config)
except ConfigError as _e:
    sys.stderr.write(f"\n{_e}\n\n")
    raise SystemExit(1)

# the size guard's limit reaches every job through the environment (so changing it reruns nothing)
os.environ[sizing.LIMIT_ENV] = str(memory_limit_mb(config))

RESULTS = paths.RESULTS
VARIANTS = list(config["variants"])
DOMAINS = domain_ids(config)
RESOLVED = {v: resolve_variant(config, v) for v in config["variant_overrides"]}

wildcard_constraints:
    variant="|".join(sorted(config["variant_overrides"])),
    domain=registry.ID_REGEX,
    beta=r"[0-9][0-9.e+-]*",
    family="fixed|adaptive",


def resolved(variant):
    return RESOLVED[variant]


def dblock(variant, domain):
    return domain_block(RESOLVED[variant], domain)


_TARGETS = []


def register_targets(fn):
    """Each rule file registers a function (variant -> list of paths) that `rule all` collects."""
    _TARGETS.append(fn)
    return fn


def all_targets():
    out = []
    for fn in _TARGETS:
        for v in VARIANTS:
            out += fn(v)
    return out


# Concrete artifact paths; every pattern and path comes from rdabs.paths.
def mdp_path(variant, domain):
    return paths.path("mdp", variant=variant, domain=domain)


def metric_path(variant, domain):
    return paths.path("metric", variant=variant, domain=domain)


def rd_path(variant, domain, family, beta):
    return paths.path("rd", variant=variant, domain=domain, family=family, beta=beta)


def ladder(variant, domain, family):
    return ladders(RESOLVED[variant], domain)[family]


def adaptive_reuses_fixed(variant, domain):
    """docs/method.md#ladders reuse rule: equal ladders (as sets) -> the fixed fits are the adaptive stages."""
    lad = ladders(RESOLVED[variant], domain)
    return set(lad["fixed"]) == set(lad["adaptive"])


def stage_fit_path(variant, domain, family, beta):
    """The artifact holding the fit of rung `beta` of `family`.

    Adaptive rungs reuse the fixed fit when the ladders coincide (docs/method.md#ladders), and in cold mode
    whenever the fixed ladder has the same beta (independent cold fits are deterministic, so the
    refit would be identical); otherwise the adaptive ladder has its own jobs (and warm chain).
    """
    if family == "adaptive":
        cold = not RESOLVED[variant]["rd"]["warm_start"]
        if adaptive_reuses_fixed(variant, domain) or (cold and float(beta) in ladder(variant, domain, "fixed")):
            family = "fixed"
    return rd_path(variant, domain, family, beta)


def family_fit_paths(variant, domain, family):
    return [stage_fit_path(variant, domain, family, b) for b in ladder(variant, domain, family)]


def plan_path(variant, domain, kind, beta=None):
    if kind == "fixed":
        return paths.path("plan_fixed", variant=variant, domain=domain, beta=beta)
    return paths.path(f"plan_{kind}", variant=variant, domain=domain)


SELECTED = registry.selected_domains(config)


def domains_for(output):
    """The selected domains that take part in aggregate output `output` (rdabs.domains.registry.OUTPUTS)."""
    return [d.id for d in registry.domains_taking_part(SELECTED, output)]


def toy_domains():
    return domains_for("table1")


def sysadmin_domains():
    return domains_for("sysadmin_scaling")


def domain_of(domain_id):
    """The config's domain with id `domain_id`; refuses an id the config does not define (named)."""
    return registry.find_domain(config, domain_id)


# Per-job resources for cluster schedulers, sized from measured runs (benchmarks/*.tsv, 2-core x86_64):
# the default config (2026-12-13) and, for sysadmin_n8, config.n8.yaml (bench/results/n8.json). mem_mb is
# ~2.5x the largest max_rss seen for that rule and domain, runtime (minutes) >= 5x the longest wall time.
# SysAdmin beyond N = 8 is not measured: its metric gets the N = 8 runtime scaled by the ~20x cost growth
# per added machine (4x orbit pairs x 5x per transport solve), every other rule generous sizes.
_MEASURED = {  # rule: (default mem_mb, default runtime, {domain: (mem_mb, runtime)})
    "mdp": (500, 2, {}),
    "metric": (1000, 3, {"four_rooms": (1000, 5), "taxi": (1000, 5), "sysadmin_n6": (1000, 5),
                          "sysadmin_n7": (2000, 10), "sysadmin_n8": (8000, 180)}),
    "rd": (500, 3, {"taxi": (1500, 5), "four_rooms": (1000, 5), "sysadmin_n8": (1000, 3)}),
    "plan_base": (1000, 3, {}),
    "plan_fixed": (1000, 3, {"taxi": (1000, 5)}),
    "plan_adaptive": (1000, 3, {"sysadmin_n7": (2500, 5), "taxi": (1500, 5), "sysadmin_n8": (6000, 5)}),
    "baselines": (1000, 2, {}),
    "tables": (1000, 3, {}),
    "figures": (1000, 3, {}),
    "comparison": (500, 2, {}),
}
_BEYOND_N8 = {"metric": (32000, 3600)}  # rule: (mem_mb, runtime) for SysAdmin N >= 9
_BEYOND_N8_DEFAULT = (16000, 240)


def _beyond_n8(w):
    domain = getattr(w, "domain", "")
    return domain.startswith("sysadmin_n") and int(domain[len("sysadmin_n"):]) >= 9


def mem_mb(rule_name):
    base, _, per = _MEASURED[rule_name]
    big = _BEYOND_N8.get(rule_name, _BEYOND_N8_DEFAULT)[0]
    return lambda w: big if _beyond_n8(w) else per.get(getattr(w, "domain", ""), (base, 0))[0]


def runtime(rule_name):
    _, base, per = _MEASURED[rule_name]
    big = _BEYOND_N8.get(rule_name, _BEYOND_N8_DEFAULT)[1]
    return lambda w: big if _beyond_n8(w) else per.get(getattr(w, "domain", ""), (0, base))[1]
