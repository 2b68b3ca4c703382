"""Config validation names the bad key and the allowed values; variants are small overrides."""

import copy
from pathlib import Path

import pytest
import yaml

from rdabs.config import (
    DEFAULT_SCHEMA,
    ConfigError,
    check_config_files,
    deep_merge,
    domain_gamma,
    domain_ids,
    duplicate_keys,
    expand_ladder,
    format_beta,
    ladder_specs,
    load_schema,
    preflight,
    resolve_variant,
    validate_config,
)
from rdabs.rd.ladder import dense_ladder

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def cfg():
    return yaml.safe_load(open(ROOT / "config.yaml"))


@pytest.fixture(scope="module")
def schema():
    return load_schema(DEFAULT_SCHEMA)


def test_default_config_is_valid(cfg, schema):
    c = validate_config(copy.deepcopy(cfg), schema)
    assert domain_ids(c) == ["four_rooms", "taxi", "doorkey"] + [f"sysadmin_n{n}" for n in range(2, 8)]


def ladders(resolved, domain_id):
    """Both ladders of a domain, expanded as the plan expands them."""
    return {fam: expand_ladder(spec) for fam, spec in ladder_specs(resolved, domain_id).items()}


def test_paper_values(cfg, schema):
    c = validate_config(copy.deepcopy(cfg), schema)
    paper = resolve_variant(c, "paper")
    assert paper["gamma"] == 0.95
    assert ladders(paper, "doorkey") == {"fixed": [6, 7, 7.5, 8, 10], "adaptive": [6, 7, 8, 9, 10]}
    assert ladders(paper, "four_rooms")["adaptive"] == [0, 5, 10, 15, 20]
    sa = ladders(paper, "sysadmin_n4")
    assert len(sa["fixed"]) == 11 and len(sa["adaptive"]) == 101
    assert paper["domains"]["sysadmin"]["metric"]["max_iter"] == 40
    exact = resolve_variant(c, "exact")
    assert exact["domains"]["taxi"]["metric"]["ground_cost"] == "hausdorff"
    assert exact["domains"]["taxi"]["metric"]["wasserstein"] == "deterministic"  # inherited default


def test_unknown_key_is_named(cfg, schema):
    bad = copy.deepcopy(cfg)
    bad["defaults"]["domains"]["taxi"]["metric"]["ground_kost"] = "x"
    with pytest.raises(
        ConfigError,
        match=r"defaults\.domains\.taxi\.metric: unknown key 'ground_kost'; allowed keys: \[.*'ground_cost'",
    ):
        validate_config(bad, schema)


def test_bad_value_is_named_with_allowed_values(cfg, schema):
    bad = copy.deepcopy(cfg)
    bad["defaults"]["domains"]["doorkey"]["metric"]["ground_cost"] = "manhattan"
    with pytest.raises(
        ConfigError,
        match=r"defaults\.domains\.doorkey\.metric\.ground_cost: 'manhattan' is not allowed; allowed values: \['same_action', 'matching', 'hausdorff'\]",
    ):
        validate_config(bad, schema)


def test_bad_override_is_named(cfg, schema):
    bad = copy.deepcopy(cfg)
    bad["variant_overrides"]["exact"]["rd"] = {"warm_strat": True}
    with pytest.raises(ConfigError, match=r"variant_overrides\.exact\.rd: unknown key 'warm_strat'"):
        validate_config(bad, schema)
    bad = copy.deepcopy(cfg)
    bad["variant_overrides"]["exact"]["gamma"] = 1.5
    with pytest.raises(ConfigError, match=r"variant_overrides\.exact\.gamma"):
        validate_config(bad, schema)


def test_unknown_variant_and_top_level(cfg, schema):
    bad = copy.deepcopy(cfg)
    bad["variants"] = ["paper", "nonsense"]
    with pytest.raises(ConfigError, match="unknown variant 'nonsense'"):
        validate_config(bad, schema)
    bad = copy.deepcopy(cfg)
    bad["domain"] = ["taxi"]
    with pytest.raises(ConfigError, match=r"unknown key 'domain'"):
        validate_config(bad, schema)
    bad = copy.deepcopy(cfg)
    bad["domains"] = ["taxi", "chess"]
    with pytest.raises(
        ConfigError, match=r"domains\[1\]: unknown domain 'chess'; the config defines \['doorkey', 'four_rooms'"
    ):
        validate_config(bad, schema)


def test_command_line_strings_are_coerced(cfg, schema):
    c = copy.deepcopy(cfg)
    c.update({"variants": "[paper]", "domains": ["taxi"], "sysadmin_n": ["2", "3"]})
    c = validate_config(c, schema)
    assert c["variants"] == ["paper"] and c["sysadmin_n"] == [2, 3]
    c = copy.deepcopy(cfg)
    c["sysadmin_n"] = ["two"]
    with pytest.raises(ConfigError, match=r"sysadmin_n\[0\]"):
        validate_config(c, schema)


def test_metric_threads(cfg, schema):
    assert cfg["metric_threads"] == 2
    c = copy.deepcopy(cfg)
    c["metric_threads"] = "3"  # as `--config metric_threads=3` may pass it
    assert validate_config(c, schema)["metric_threads"] == 3
    for bad in (0, "many", 1.5):
        c = copy.deepcopy(cfg)
        c["metric_threads"] = bad
        with pytest.raises(ConfigError, match="metric_threads"):
            validate_config(c, schema)
    c = copy.deepcopy(cfg)
    del c["metric_threads"]  # optional: the metric rule falls back to 2
    validate_config(c, schema)
    # a thread count is never a parameter of an artifact: no variant carries it
    for name in cfg["variant_overrides"]:
        assert "threads" not in str(resolve_variant(validate_config(copy.deepcopy(cfg), schema), name))


def test_bad_ladder(cfg, schema):
    bad = copy.deepcopy(cfg)
    bad["defaults"]["domains"]["taxi"]["rd"]["fixed_betas"] = {"min": 0, "max": 1}
    with pytest.raises(ConfigError, match=r"taxi\.rd\.fixed_betas: .* not a valid ladder"):
        validate_config(bad, schema)


def test_dense_ladder_rule():
    assert dense_ladder(0, 20, 5) == [0, 5, 10, 15, 20]
    assert dense_ladder(6, 10, 1) == [6, 7, 8, 9, 10]
    lad = dense_ladder(0, 10, 0.1)
    assert len(lad) == 101 and lad[3] == 0.3 and lad[-1] == 10
    assert expand_ladder([0.1, 0.02, 0.1]) == [0.02, 0.1]


def test_format_beta_no_alias():
    assert [format_beta(b) for b in (7.5, 10.0, 0.02, 0, 0.30000000000000004)] == ["7.5", "10", "0.02", "0", "0.3"]
    names = [format_beta(b) for b in dense_ladder(0, 10, 0.1)]
    assert len(set(names)) == 101


def _keys(d: dict, prefix: str = ""):
    for k, v in d.items():
        path = f"{prefix}.{k}" if prefix else str(k)
        yield path
        if isinstance(v, dict):
            yield from _keys(v, path)


def test_every_config_key_has_a_description(cfg, schema):
    from rdabs.config import key_descriptions, short_name

    desc = key_descriptions(schema)
    assert not [k for k, v in desc.items() if not v]
    # every key the config files use is a described schema key (overrides use the keys of defaults)
    for name in ("config.yaml", "config.quick.yaml", "config.n8.yaml"):
        c = yaml.safe_load(open(ROOT / name))
        for path in _keys(c):
            parts = path.split(".")
            if parts[0] == "variant_overrides":
                if len(parts) < 3:
                    continue
                path = ".".join(["defaults"] + parts[2:])
            assert desc.get(path), f"{name}: key {path} has no description in the schema"
    # method choices say which option is the published one; short names are short
    for key in ("metric.ground_cost", "metric.wasserstein", "rd.warm_start", "selection.sysadmin_star"):
        path = f"defaults.domains.taxi.{key}" if key.startswith("metric.") else f"defaults.{key}"
        assert "Published:" in desc[path], path
        assert len(short_name(desc[path])) < 70, path


# ----------------------------------------------------------------------------------------------
# user domains (entries with a source), the selection, the pre-flight checks


def _with_examples(cfg):
    return deep_merge(cfg, yaml.safe_load(open(ROOT / "config.examples.yaml")))


def _user(cfg, name, source, mdp, **extra):
    c = copy.deepcopy(cfg)
    block = copy.deepcopy(c["defaults"]["domains"]["taxi"])
    block["metric"]["wasserstein"] = "auto"
    block.update({"source": source, "mdp": mdp, **extra})
    c["defaults"]["domains"][name] = block
    c["domains"] = [name]
    return c


def test_the_examples_overlay_is_valid_and_passes_the_preflight(cfg, schema, monkeypatch):
    monkeypatch.chdir(ROOT)  # relative paths of the overlay are relative to the working directory
    c = validate_config(_with_examples(cfg), schema)
    preflight(c)
    assert domain_ids(c) == ["frozenlake8", "cliffwalking", "random_sparse", "die_selection", "maze", "sysadmin_ring"]
    exact = resolve_variant(c, "exact")
    assert domain_gamma(exact, "random_sparse") is None and domain_gamma(exact, "maze") == 0.95
    assert ladder_specs(exact, "maze") == {"fixed": "auto", "adaptive": "auto"}


def test_described_keys_of_the_paper_domains_come_from_the_registry(schema):
    frag = schema["$defs"]["mdp_four_rooms"]
    assert frag["properties"]["slip"]["description"].startswith("Four Rooms slip probability")
    assert schema["properties"]["sysadmin_n"]["description"].startswith("SysAdmin ring sizes")
    assert set(schema["$defs"]["domain"]["properties"]["source"]["enum"]) == {
        "four_rooms", "taxi", "doorkey", "sysadmin", "gymnasium", "file", "prism", "explicit", "drn"
    }  # fmt: skip


BAD_CONFIG = {
    # name: (change, expected message)
    "unknown source": (
        lambda c: _user(c, "mine", "gymnasiun", {"id": "Taxi-v4"}),
        r"defaults\.domains\.mine\.source: 'gymnasiun' is not allowed; allowed values: \['four_rooms', 'taxi'",
    ),
    "unknown source key": (
        lambda c: _user(c, "mine", "gymnasium", {"id": "Taxi-v4", "kwarg": {}}),
        r"defaults\.domains\.mine\.mdp: unknown key 'kwarg' for a gymnasium domain; allowed keys: \['id', 'kwargs'\]",
    ),
    "unknown domain in domains": (
        lambda c: {**c, "domains": ["taxi", "lake"]},
        r"domains\[1\]: unknown domain 'lake'; the config defines",
    ),
    "duplicate domain in domains": (
        lambda c: {**c, "domains": ["taxi", "doorkey", "taxi"]},
        r"domains\[2\]: duplicate domain 'taxi'",
    ),
    "domain id made twice": (
        lambda c: {**_user(c, "sysadmin_n3", "file", {"path": "x.npz"}), "domains": ["sysadmin"]},
        r"domain id 'sysadmin_n3' is also made by the entry 'sysadmin'",
    ),
    "reserved name": (
        lambda c: _user(c, "tables", "file", {"path": "x.npz"}),
        r"defaults\.domains\.tables: 'tables' is reserved",
    ),
    "bad entry name": (
        lambda c: _user(c, "my lake", "file", {"path": "x.npz"}),
        r"defaults\.domains: 'my lake' is not a valid name",
    ),
    "entry named like a kind with another source": (
        lambda c: _user(c, "taxi", "gymnasium", {"id": "Taxi-v4"}),
        r"defaults\.domains\.taxi\.source: the entry 'taxi' names a kind, so its source must be 'taxi' \(got 'gymnasium'\)",
    ),
    "restricted wasserstein": (
        lambda c: _user(
            c,
            "mine",
            "file",
            {"path": "x.npz"},
            metric={**c["defaults"]["domains"]["taxi"]["metric"], "wasserstein": "four_rooms_exact"},
        ),
        r"mine\.metric\.wasserstein: 'four_rooms_exact' only applies to four_rooms domains \(this is a file domain\)",
    ),
    "gamma null outside files": (
        lambda c: _user(c, "mine", "gymnasium", {"id": "Taxi-v4"}, gamma=None),
        r"mine\.gamma: null \(the discount from the source\) is only allowed for a source that stores one \(file\); this is a gymnasium domain",
    ),
    "empty sweep": (
        lambda c: {**c, "domains": ["sysadmin"], "sysadmin_n": []},
        r"config key sysadmin_n: empty, but domains selects the 'sysadmin' sweep",
    ),
    "bad auto ladder": (
        lambda c: deep_merge(c, {"defaults": {"domains": {"taxi": {"rd": {"fixed_betas": "automatic"}}}}}),
        r"taxi\.rd\.fixed_betas: 'automatic' is not a valid ladder",
    ),
}


@pytest.mark.parametrize("case", sorted(BAD_CONFIG))
def test_bad_domain_config_is_named(cfg, schema, case):
    change, message = BAD_CONFIG[case]
    with pytest.raises(ConfigError, match=message):
        validate_config(change(copy.deepcopy(cfg)), schema)


def test_a_variant_cannot_change_a_source(cfg, schema):
    c = _user(cfg, "mine", "file", {"path": "x.npz"})
    c["variant_overrides"]["exact"] = deep_merge(
        c["variant_overrides"]["exact"], {"domains": {"mine": {"source": "prism"}}}
    )
    with pytest.raises(
        ConfigError, match=r"variant_overrides\.exact\.domains\.mine\.source: 'prism' differs from defaults"
    ):
        validate_config(c, schema)


def test_a_variant_overrides_a_user_domain_like_any_other(cfg, schema):
    c = _user(cfg, "mine", "gymnasium", {"id": "FrozenLake-v1", "kwargs": {"map_name": "4x4"}})
    c["variant_overrides"]["exact"] = deep_merge(
        c["variant_overrides"]["exact"], {"domains": {"mine": {"mdp": {"kwargs": {"is_slippery": False}}}}}
    )
    c = validate_config(c, schema)
    assert resolve_variant(c, "exact")["domains"]["mine"]["mdp"]["kwargs"] == {"map_name": "4x4", "is_slippery": False}
    assert resolve_variant(c, "paper")["domains"]["mine"]["mdp"]["kwargs"] == {"map_name": "4x4"}


PREFLIGHT = {
    "unknown gymnasium id": (
        lambda c: _user(c, "mine", "gymnasium", {"id": "NoSuchEnv-v0"}),
        r"domain 'mine' \(gymnasium source, config key defaults\.domains\.mine\.mdp\): unknown or deprecated gymnasium id 'NoSuchEnv-v0'",
    ),
    "environment without a transition table": (
        lambda c: _user(c, "mine", "gymnasium", {"id": "CartPole-v1"}),
        r"domain 'mine' .*gymnasium id 'CartPole-v1': CartPoleEnv has no toy-text transition table",
    ),
    "missing file": (
        lambda c: _user(c, "mine", "file", {"path": "no/such/file.npz"}),
        r"domain 'mine' \(file source, .*file 'no/such/file\.npz': does not exist",
    ),
    "missing prism file": (
        lambda c: _user(c, "mine", "prism", {"path": "no/such/model.nm"}),
        r"domain 'mine' \(prism source, .*file 'no/such/model\.nm': does not exist",
    ),
    "missing constant": (
        lambda c: _user(c, "mine", "prism", {"path": "stormpy-examples:coin2.nm"}),
        r"domain 'mine' \(prism source, .*undefined constant\(s\) \['K'\] must be given under 'constants'",
    ),
    "too large": (
        lambda c: _without_quotient({**c, "domains": ["sysadmin"], "sysadmin_n": [3, 12]}),
        r"domain 'sysadmin_n12' is too large \(variant paper\): \|S\| = 4096, n = 53248 choices \(state-action pairs\).*"
        r"the n x n pair metric d alone is 22\.7 GB\), above limits\.max_job_memory_mb = 16000 MB",
    ),
    "too large for a lower limit": (
        lambda c: _without_quotient({**c, "domains": ["taxi"], "limits": {"max_job_memory_mb": 500}}),
        r"domain 'taxi' is too large .*n = 3006 choices.*; its \w+ stage needs an estimated [\d.]+ [MG]B .* above limits\.max_job_memory_mb = 500 MB",
    ),
    "too large on the model itself": (  # quotient enabled: the mdp stage is still sized before any job
        lambda c: {**c, "domains": ["sysadmin"], "sysadmin_n": [3, 12]},
        r"domain 'sysadmin_n12' is too large \(variant paper\): \|S\| = 4096, n = 53248 choices .*its mdp stage "
        r"needs an estimated 43\.8 GB",
    ),
}


def _without_quotient(c):
    """``c`` with the quotient disabled: every stage runs on the model and is sized before any job."""
    c = copy.deepcopy(c)
    c["defaults"]["quotient"] = {**c["defaults"].get("quotient", {}), "enabled": False}
    return c


def test_preflight_with_the_quotient_sizes_only_the_stages_on_the_model(cfg, schema):
    """With the quotient enabled, a domain that would not fit the limit on the model's sizes only
    through its n x n metric passes the check before any job (its quotient may be small; the jobs check
    the quotient's sizes, tests/stages/test_quotient_guard.py); with it disabled it is refused. Taxi's
    plan job: 983 MB with the n x n d, 911 MB with a one-class metric (the encoders of the two rungs an
    adaptive trace holds at once, and its trace rows)."""
    c = {**copy.deepcopy(cfg), "domains": ["taxi"], "limits": {"max_job_memory_mb": 950}}
    preflight(validate_config(copy.deepcopy(c), schema))
    with pytest.raises(ConfigError, match=r"domain 'taxi' is too large .*its plan stage .*n x n pair metric"):
        preflight(validate_config(_without_quotient(c), schema))


@pytest.mark.parametrize("case", sorted(PREFLIGHT))
def test_preflight_names_the_domain_and_the_problem(cfg, schema, case):
    change, message = PREFLIGHT[case]
    c = validate_config(change(copy.deepcopy(cfg)), schema)
    with pytest.raises(ConfigError, match=message):
        preflight(c)


def test_preflight_checks_each_distinct_source_block_once(cfg, schema, monkeypatch):
    from rdabs.domains import from_gymnasium

    calls = []
    monkeypatch.setattr(from_gymnasium, "check", lambda spec: calls.append(spec) or [])
    c = validate_config(_user(cfg, "mine", "gymnasium", {"id": "FrozenLake-v1"}), schema)
    preflight(c)  # both variants resolve to the same block
    assert calls == [{"id": "FrozenLake-v1"}]
    assert len(c["variants"]) == 2


def test_duplicate_yaml_keys_are_named(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text("defaults:\n  domains:\n    lake: {source: file}\n    taxi: {}\n    lake: {source: prism}\n")
    assert duplicate_keys(path) == [
        f"config file {str(path)!r} line 5: key 'lake' given twice in one mapping (first on line 3); "
        "YAML keeps only the last, so rename one (a domain name must be unique)"
    ]
    with pytest.raises(ConfigError, match="key 'lake' given twice"):
        check_config_files([path])
    assert duplicate_keys(ROOT / "config.yaml") == [] and duplicate_keys(ROOT / "config.examples.yaml") == []
