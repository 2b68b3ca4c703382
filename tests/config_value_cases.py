"""The bad config values of ``tests/test_config_values.py`` (through ``validate_config``) and
``tests/workflow/test_config_values_snakemake.py`` (through ``snakemake``): one list, so that both
paths see every case."""

from rdabs.rd.ladder import MAX_RUNGS

NAN, INF = float("nan"), float("inf")


def _set(path: str, value):
    """A mutation setting the dotted ``path`` (``a.b.c``) of a config to ``value``."""

    def mutate(c):
        node = c
        *head, last = path.split(".")
        for k in head:
            node = node.setdefault(k, {})
        node[last] = value

    return mutate


# (case id, mutation, regex the error must contain). Every number the config holds has a NaN or inf
# case below, through `defaults`, through a variant override and through a ladder entry.
BAD_VALUES = [
    ("gamma-nan", _set("defaults.gamma", NAN), r"config key defaults\.gamma: nan is not a finite number"),
    ("gamma-inf", _set("defaults.gamma", INF), r"config key defaults\.gamma: inf is not a finite number"),
    (
        "metric-tol-nan",
        _set("defaults.domains.taxi.metric.tol", NAN),
        r"defaults\.domains\.taxi\.metric\.tol: nan is not a finite number",
    ),
    ("rd-tol-nan", _set("defaults.rd.tol", NAN), r"defaults\.rd\.tol: nan is not a finite number"),
    (
        "budget-nan",
        _set("defaults.domains.doorkey.plan.budget", NAN),
        r"defaults\.domains\.doorkey\.plan\.budget: nan is not",
    ),
    (
        "budget-inf",
        _set("defaults.domains.doorkey.plan.budget", INF),
        r"defaults\.domains\.doorkey\.plan\.budget: inf is not",
    ),
    (
        "prune-threshold-nan",
        _set("defaults.rd.prune_threshold", NAN),
        r"defaults\.rd\.prune_threshold: nan is not",
    ),
    ("slip-nan", _set("defaults.domains.four_rooms.mdp.slip", NAN), r"four_rooms\.mdp\.slip: nan is not"),
    ("sysadmin-rho-nan", _set("defaults.domains.sysadmin.mdp.rho", NAN), r"sysadmin\.mdp\.rho: nan is not"),
    ("c-reboot-ninf", _set("defaults.domains.sysadmin.mdp.c_reboot", -INF), r"sysadmin\.mdp\.c_reboot: -inf is not"),
    (
        "override-tol-nan",
        _set("variant_overrides.exact.domains.taxi.metric.tol", NAN),
        r"variant_overrides\.exact\.domains\.taxi\.metric\.tol: nan is not",
    ),
    (
        "beta-list-nan",
        _set("defaults.domains.taxi.rd.fixed_betas", [0.02, NAN]),
        r"defaults\.domains\.taxi\.rd\.fixed_betas\[1\]: nan is not",
    ),
    (
        "beta-list-inf",
        _set("defaults.domains.taxi.rd.fixed_betas", [0.02, INF]),
        r"defaults\.domains\.taxi\.rd\.fixed_betas\[1\]: inf is not",
    ),
    (
        "ladder-step-nan",
        _set("defaults.domains.doorkey.rd.adaptive_betas", {"min": 6, "max": 10, "step": NAN}),
        r"doorkey\.rd\.adaptive_betas\.step: nan is not",
    ),
    (
        "ladder-max-inf",
        _set("defaults.domains.doorkey.rd.adaptive_betas", {"min": 6, "max": INF, "step": 1}),
        r"doorkey\.rd\.adaptive_betas\.max: inf is not",
    ),
    (
        "ladder-negative-min",
        _set("defaults.domains.doorkey.rd.adaptive_betas", {"min": -5, "max": 1, "step": 1}),
        r"doorkey\.rd\.adaptive_betas: .* is not a valid ladder \(min: -5 is less than the minimum of 0\)",
    ),
    (
        "ladder-negative-beta",
        _set("defaults.domains.taxi.rd.fixed_betas", [0.02, -1]),
        r"taxi\.rd\.fixed_betas: \[0\.02, -1\] is not a valid ladder \(\[1\]: -1 is less than the minimum of 0\)",
    ),
    (
        "ladder-step-stalls",
        _set("defaults.domains.doorkey.rd.adaptive_betas", {"min": 0, "max": 1, "step": 1.0e-300}),
        r"(defaults|variant_overrides\.\w+)\.domains\.doorkey\.rd\.adaptive_betas: .*step 1e-300 does not advance",
    ),
    (
        "ladder-too-many-rungs",
        _set("defaults.domains.sysadmin.rd.adaptive_betas", {"min": 0, "max": 1.0e6, "step": 1.0e-4}),
        rf"sysadmin\.rd\.adaptive_betas: .*1e\+10 rungs, more than the limit of {MAX_RUNGS}",
    ),
    (
        "ladder-list-too-long",
        _set("defaults.domains.taxi.rd.fixed_betas", [0.001 * i for i in range(MAX_RUNGS + 1)]),
        rf"taxi\.rd\.fixed_betas: .* is not a valid ladder \({MAX_RUNGS + 1} betas, more than the limit of {MAX_RUNGS}\)",
    ),
    (
        "sysadmin-n-empty",
        lambda c: c.update(domains=["taxi", "sysadmin"], sysadmin_n=[]),
        r"config key sysadmin_n: empty, but domains selects the 'sysadmin' sweep",
    ),
]


#: Cases whose pre-fix behaviour was a hang with unbounded memory: run in a child process with a
#: timeout and an address-space limit.
HANG_CASES = {"ladder-step-stalls", "ladder-too-many-rungs"}
