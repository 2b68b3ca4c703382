"""Config validation names the bad key and the allowed values; variants are small overrides."""

import copy
from pathlib import Path

import pytest
import yaml

from rdabs.config import (
    ConfigError,
    domain_ids,
    expand_ladder,
    format_beta,
    ladders,
    load_schema,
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
    return load_schema(ROOT / "workflow" / "schemas" / "config.schema.yaml")


def test_default_config_is_valid(cfg, schema):
    c = validate_config(copy.deepcopy(cfg), schema)
    assert domain_ids(c) == ["four_rooms", "taxi", "doorkey"] + [f"sysadmin_n{n}" for n in range(2, 8)]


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
    with pytest.raises(ConfigError, match=r"domains\[1\]: 'chess' is not allowed"):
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
