"""Loading, validating and resolving the pipeline configuration (``config.yaml``).

A *variant* is ``defaults`` deep-merged with ``variant_overrides[<variant>]``: mappings merge key
by key, lists and scalars replace. Validation happens before any job starts; every error names
the offending key (as a dotted path) and, where the schema lists them, the allowed values or keys.
"""

from __future__ import annotations

import copy
from pathlib import Path

import jsonschema
import yaml

from rdabs.paths import format_beta
from rdabs.rd.ladder import dense_ladder

TOY_DOMAINS = ("four_rooms", "taxi", "doorkey")
REPO_ROOT = Path(__file__).resolve().parents[2]
DEFAULT_SCHEMA = REPO_ROOT / "workflow" / "schemas" / "config.schema.yaml"


class ConfigError(ValueError):
    """The configuration is invalid; the message names the key and the allowed values."""


def deep_merge(base: dict, override: dict) -> dict:
    """``base`` updated recursively by ``override`` (new dict; mappings merge, other values replace)."""
    out = copy.deepcopy(base)
    for k, v in (override or {}).items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = deep_merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


def _as_list(v):
    if isinstance(v, str):
        v = v.strip()
        if v.startswith("[") and v.endswith("]"):
            v = v[1:-1]
        return [s.strip() for s in v.split(",") if s.strip()]
    return v


def coerce_command_line(config: dict) -> dict:
    """Accept the selection keys as given by ``snakemake --config`` (strings / lists of strings)."""
    config = dict(config)
    for key in ("variants", "domains"):
        if key in config:
            config[key] = _as_list(config[key])
    if "sysadmin_n" in config:
        vals = _as_list(config["sysadmin_n"])
        if isinstance(vals, list):
            out = []
            for v in vals:
                try:
                    out.append(int(v))
                except (TypeError, ValueError):
                    out.append(v)  # left for the schema to reject with a named error
            config["sysadmin_n"] = out
    return config


def _path(error_path) -> str:
    parts = []
    for p in error_path:
        parts.append(f"[{p}]" if isinstance(p, int) else (("." if parts else "") + str(p)))
    return "".join(parts) or "<top level>"


def _describe(error: jsonschema.ValidationError, prefix: str) -> str:
    where = _path(list(prefix.split(".")) + list(error.absolute_path) if prefix else error.absolute_path)
    v = error.validator
    if v == "additionalProperties":
        allowed = sorted((error.schema.get("properties") or {}).keys())
        extra = sorted(set(error.instance) - set(allowed)) if isinstance(error.instance, dict) else []
        keys = ", ".join(repr(k) for k in extra)
        return f"config key {where}: unknown key {keys}; allowed keys: {allowed}"
    if v == "enum":
        return f"config key {where}: {error.instance!r} is not allowed; allowed values: {error.validator_value}"
    if v == "required":
        return f"config key {where}: {error.message}"
    if v == "oneOf":
        return (
            f"config key {where}: {error.instance!r} is not a valid ladder: give a list of betas, "
            f"e.g. [0, 5, 10], or {{min: 0, max: 10, step: 0.5}}"
        )
    return f"config key {where}: {error.message}"


def _errors(instance, schema, prefix="") -> list[str]:
    validator = jsonschema.Draft202012Validator(schema)
    errs = sorted(validator.iter_errors(instance), key=lambda e: (list(map(str, e.absolute_path)), e.validator))
    out = []
    for e in errs:
        # descend into the most specific error of a oneOf/allOf where that helps
        best = jsonschema.exceptions.best_match([e]) if e.context else e
        if e.validator == "oneOf":
            best = e
        out.append(_describe(best, prefix))
    return out


def load_schema(path=None) -> dict:
    path = Path(path) if path is not None else DEFAULT_SCHEMA
    with open(path) as fh:
        return yaml.safe_load(fh)


def validate_config(config: dict, schema: dict | None = None) -> dict:
    """Validate the whole config (top level, then every requested variant after merging).

    Returns the (command-line-coerced) config. Raises :class:`ConfigError` listing every problem.
    """
    schema = schema if schema is not None else load_schema()
    config = coerce_command_line(config)
    problems = _errors(config, schema)
    if not problems:
        overrides = config["variant_overrides"]
        for name in config["variants"]:
            if name not in overrides:
                problems.append(f"config key variants: unknown variant {name!r}; defined variants: {sorted(overrides)}")
        variant_schema = dict(schema["$defs"]["variant"])
        variant_schema["$defs"] = schema["$defs"]
        for name, override in overrides.items():
            merged = deep_merge(config["defaults"], override or {})
            for msg in _errors(merged, variant_schema, prefix=f"variant_overrides.{name}"):
                problems.append(msg + " (after merging the override into `defaults`)")
            if not problems:
                problems += _semantic_checks(merged, f"variant_overrides.{name}")
        if len(set(config["sysadmin_n"])) != len(config["sysadmin_n"]):
            problems.append(f"config key sysadmin_n: duplicate values in {config['sysadmin_n']}")
    if problems:
        raise ConfigError("invalid configuration:\n  " + "\n  ".join(problems))
    return config


def _semantic_checks(resolved: dict, prefix: str) -> list[str]:
    out = []
    for dom, block in resolved["domains"].items():
        for fam in ("fixed_betas", "adaptive_betas"):
            spec = block["rd"][fam]
            if isinstance(spec, dict) and spec["max"] < spec["min"]:
                out.append(f"config key {prefix}.domains.{dom}.rd.{fam}: max {spec['max']} < min {spec['min']}")
                continue
            betas = expand_ladder(spec)
            names = [format_beta(b) for b in betas]
            if len(set(names)) != len(names):
                out.append(f"config key {prefix}.domains.{dom}.rd.{fam}: betas {betas} alias in file names {names}")
        wass = block["metric"]["wasserstein"]
        if wass.startswith("four_rooms") and dom != "four_rooms":
            out.append(f"config key {prefix}.domains.{dom}.metric.wasserstein: {wass!r} only applies to four_rooms")
    return out


def resolve_variant(config: dict, variant: str) -> dict:
    """The merged method choices of ``variant`` (``defaults`` + its override)."""
    if variant not in config["variant_overrides"]:
        raise ConfigError(f"unknown variant {variant!r}; defined variants: {sorted(config['variant_overrides'])}")
    return deep_merge(config["defaults"], config["variant_overrides"][variant] or {})


def domain_ids(config: dict) -> list[str]:
    """Artifact domain ids: four_rooms, taxi, doorkey, sysadmin_n<N>... in config order."""
    out = []
    for d in config["domains"]:
        if d == "sysadmin":
            out += [f"sysadmin_n{n}" for n in config["sysadmin_n"]]
        else:
            out.append(d)
    return out


def domain_kind(domain_id: str) -> tuple[str, dict]:
    """``('sysadmin', {'n': 5})`` for ``sysadmin_n5``; ``(name, {})`` otherwise."""
    if domain_id.startswith("sysadmin_n"):
        try:
            return "sysadmin", {"n": int(domain_id[len("sysadmin_n") :])}
        except ValueError:
            raise ConfigError(f"bad sysadmin domain id {domain_id!r} (expected sysadmin_n<N>)") from None
    if domain_id in TOY_DOMAINS:
        return domain_id, {}
    raise ConfigError(f"unknown domain id {domain_id!r}")


def domain_block(resolved: dict, domain_id: str) -> dict:
    kind, _ = domain_kind(domain_id)
    return resolved["domains"][kind]


def expand_ladder(spec) -> list[float]:
    """A beta ladder from a list or a ``{min, max, step}`` dense-ladder rule (docs/method.md#ladders)."""
    if isinstance(spec, dict):
        try:
            return dense_ladder(float(spec["min"]), float(spec["max"]), float(spec["step"]))
        except ValueError as e:
            raise ConfigError(f"bad ladder {spec}: {e}") from None
    return sorted({float(b) for b in spec})


def ladders(resolved: dict, domain_id: str) -> dict[str, list[float]]:
    rd = domain_block(resolved, domain_id)["rd"]
    return {"fixed": expand_ladder(rd["fixed_betas"]), "adaptive": expand_ladder(rd["adaptive_betas"])}


# ----------------------------------------------------------------------------------------------
# key descriptions


def _deref(root: dict, ref: str) -> dict:
    if not ref.startswith("#/"):
        raise ConfigError(f"schema: only local $ref are supported, got {ref!r}")
    node = root
    for part in ref[2:].split("/"):
        node = node[part]
    return node


def _applicable(node: dict, root: dict) -> list[dict]:
    """``node`` and every schema that applies with it ($ref targets, allOf / oneOf members)."""
    out, todo = [], [node]
    while todo:
        n = todo.pop(0)
        out.append(n)
        if "$ref" in n:
            todo.append(_deref(root, n["$ref"]))
        todo += [m for m in n.get("allOf", []) + n.get("oneOf", []) if isinstance(m, dict)]
    return out


def key_descriptions(schema: dict | None = None) -> dict[str, str | None]:
    """``{dotted key: description}`` of every key the config schema defines (None where a key has no
    description). Keys are paths in a config file: ``defaults.domains.taxi.metric.ground_cost``,
    ``defaults.selection.sysadmin_star``, ``sysadmin_n``, ... (``variant_overrides.<name>`` takes the
    keys of ``defaults``). A key's description is its own or, failing that, that of the schema its
    ``$ref`` points to."""
    root = schema if schema is not None else load_schema()
    out: dict[str, str | None] = {}

    def walk(nodes: list[dict], prefix: str) -> None:
        props: dict[str, list[dict]] = {}
        for n in (a for node in nodes for a in _applicable(node, root)):
            for k, v in (n.get("properties") or {}).items():
                props.setdefault(k, []).append(v)
        for k, subs in props.items():
            path = f"{prefix}.{k}" if prefix else k
            descs = [a.get("description") for sub in subs for a in _applicable(sub, root)]
            out[path] = next((d for d in descs if d), None)
            walk(subs, path)

    walk([root], "")
    return out


def short_name(description: str) -> str:
    """The first sentence of a key description (up to the first ``". "`` or the final period): the
    key's short name, e.g. ``"Metric ground cost"``."""
    text = " ".join(str(description).split())
    head = text.split(". ", 1)[0]
    return head[:-1] if head.endswith(".") else head


__all__ = [
    "ConfigError",
    "deep_merge",
    "validate_config",
    "resolve_variant",
    "domain_ids",
    "domain_kind",
    "domain_block",
    "expand_ladder",
    "format_beta",
    "ladders",
    "load_schema",
    "key_descriptions",
    "short_name",
    "TOY_DOMAINS",
]
