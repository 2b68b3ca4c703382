"""Loading, validating and resolving the pipeline configuration (``config.yaml``).

A *variant* is ``defaults`` deep-merged with ``variant_overrides[<variant>]``: mappings merge key
by key, lists and scalars replace. Validation happens before any job starts; every error names
the offending key (as a dotted path) and, where the schema lists them, the allowed values or keys.
"""

from __future__ import annotations

import copy
import math
import reprlib
from pathlib import Path

import jsonschema
import yaml

from rdabs import paths
from rdabs.domains import registry
from rdabs.paths import format_beta
from rdabs.rd.ladder import MAX_RUNGS, dense_ladder

AUTO = "auto"
"""A ladder given as ``auto``: spread from beta = 0 by the rule of docs/method.md#auto-ladder, which
needs the domain's metric (:func:`rdabs.rd.ladder.auto_ladder`)."""
DEFAULT_SCHEMA = Path(__file__).resolve().parent / "schemas" / "config.schema.yaml"
"""The config schema, package data of ``rdabs`` (so an installed package validates a config too)."""


class ConfigError(ValueError):
    """The configuration is invalid; the message names the key and the allowed values."""


RESERVED_VARIANTS = frozenset({"subsets", "investigations"})
"""Variant names that would collide with the folders of ``results/`` that hold no variant."""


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


MAX_CONFIG_VALUES = 1_000_000
"""Most values (mapping keys, mapping and list entries) a config may hold with its YAML aliases expanded.
The default config holds about 450; a few hundred bytes of nested aliases can stand for billions, and
every walk of the config (the schema, the merge of a variant, the plan) visits each of them."""
MAX_CONFIG_DEPTH = 32
"""Deepest nesting of mappings and lists in a config (the default config nests 6 deep)."""


class _Unbounded(Exception):
    pass


def config_size_problem(obj, what: str = "the config") -> str | None:
    """Why ``obj`` (a loaded config) is too large to walk, or ``None``: more than
    :data:`MAX_CONFIG_VALUES` values once YAML aliases are expanded, nesting deeper than
    :data:`MAX_CONFIG_DEPTH`, or a mapping or list that contains itself (a recursive alias). Counted
    without expanding anything: each shared mapping or list (an alias) is counted once per reference
    from the sizes of its entries, in time linear in the loaded objects."""
    memo: dict[int, tuple[int, int]] = {}  # id -> (expanded values, height)
    open_: set[int] = set()

    def walk(o) -> tuple[int, int]:
        if not isinstance(o, (dict, list, tuple)):
            return 1, 0
        key = id(o)
        if key in memo:
            return memo[key]
        if key in open_:
            raise _Unbounded(f"{what} contains itself (a recursive YAML alias)")
        open_.add(key)
        items = [x for kv in o.items() for x in kv] if isinstance(o, dict) else list(o)
        total, height = 1, 0
        for x in items:
            n, h = walk(x)
            total, height = total + n, max(height, h + 1)
            if height > MAX_CONFIG_DEPTH:
                raise _Unbounded(f"{what} nests deeper than {MAX_CONFIG_DEPTH} mappings or lists")
        open_.discard(key)
        memo[key] = (total, height)
        return total, height

    try:
        n, _ = walk(obj)
    except _Unbounded as e:
        return str(e)
    if n > MAX_CONFIG_VALUES:
        return (
            f"{what} holds {n:,} values once its YAML aliases are expanded, more than the limit of "
            f"{MAX_CONFIG_VALUES:,} (nested aliases that multiply: a YAML alias bomb?)"
        )
    return None


def load_config_file(path) -> dict:
    """A config file loaded with ``yaml.safe_load`` and bounded (:func:`config_size_problem`) before
    anything walks it; :class:`ConfigError` naming the file otherwise."""
    with open(path) as fh:
        data = yaml.safe_load(fh)
    problem = config_size_problem(data, f"config file {str(path)!r}")
    if problem:
        raise ConfigError(f"invalid configuration:\n  {problem}")
    return data or {}


def _schema_nodes(node: dict, root: dict) -> list[dict]:
    try:
        return [n for n in _applicable(node, root) if isinstance(n, dict)]
    except (KeyError, ConfigError):
        return [node]


def _types(nodes) -> set[str]:
    out: set[str] = set()
    for n in nodes:
        t = n.get("type")
        out |= {t} if isinstance(t, str) else set(t or ())
    return out


def _text_value(value: str, types: set[str]):
    """A command-line text value read as YAML when the schema wants a number or a boolean there."""
    if "string" in types or not types & {"integer", "number", "boolean"}:
        return value
    try:
        v = yaml.safe_load(value)
    except yaml.YAMLError:
        return value
    if isinstance(v, bool):
        return v if "boolean" in types else value
    if isinstance(v, int) and types & {"integer", "number"}:
        return v
    if isinstance(v, float) and "number" in types:
        return v
    return value


def _coerce_nested(value, node: dict, root: dict):
    """``value`` with the text leaves Snakemake's ``--config`` parser leaves inside mappings and lists
    (``limits={max_job_memory_mb: 20000}`` arrives as ``{"max_job_memory_mb": "20000"}``) read as
    numbers or booleans where the schema wants one (:func:`_text_value`)."""
    nodes = _schema_nodes(node, root)
    if isinstance(value, dict):
        out = {}
        for k, v in value.items():
            subs = [n["properties"][k] for n in nodes if k in (n.get("properties") or {})]
            subs += [n["additionalProperties"] for n in nodes if isinstance(n.get("additionalProperties"), dict)]
            out[k] = _coerce_nested(v, subs[0], root) if subs else v
        return out
    if isinstance(value, list):
        subs = [n["items"] for n in nodes if isinstance(n.get("items"), dict)]
        return [_coerce_nested(v, subs[0], root) for v in value] if subs else value
    if isinstance(value, str):
        return _text_value(value, _types(nodes))
    return value


def coerce_command_line(config: dict, schema: dict | None = None) -> dict:
    """Accept values as given by ``snakemake --config``: the selection keys as strings or lists of
    strings, and (with ``schema``) a mapping or list whose leaves arrived as text, such as
    ``limits={max_job_memory_mb: 20000}`` (:func:`_coerce_nested`)."""
    config = dict(config)
    if schema is not None:
        for key, v in list(config.items()):
            node = (schema.get("properties") or {}).get(key)
            if isinstance(v, (dict, list)) and isinstance(node, dict):
                config[key] = _coerce_nested(v, node, schema)
    for key in ("variants", "domains"):
        if key in config:
            config[key] = _as_list(config[key])
    for key in registry.sweeps():
        if key not in config:
            continue
        vals = _as_list(config[key])
        if isinstance(vals, list):
            out = []
            for v in vals:
                try:
                    out.append(int(v))
                except (TypeError, ValueError):
                    out.append(v)  # left for the schema to reject with a named error
            config[key] = out
    if isinstance(config.get("metric_threads"), str):
        try:
            config["metric_threads"] = int(config["metric_threads"])
        except ValueError:
            pass  # left for the schema to reject with a named error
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
    if v == "pattern" and error.validator_value == paths.NAME_PATTERN:
        return f"config key {where}: {paths.name_problem(error.instance)}"
    if v == "oneOf":
        why = _oneof_reason(error)
        return (
            f"config key {where}: {reprlib.repr(error.instance)} is not a valid ladder{why}: give a list of betas, "
            f"e.g. [0, 5, 10], or {{min: 0, max: 10, step: 0.5}}"
        )
    return f"config key {where}: {error.message}"


def _oneof_reason(error: jsonschema.ValidationError) -> str:
    """`` (<key>: <problem>)`` from the ``oneOf`` member whose type matches the instance (a list
    ladder's bad item or length, a range's bad bound), or ``""``."""
    kind = "array" if isinstance(error.instance, list) else "object" if isinstance(error.instance, dict) else None
    for sub in error.context or ():
        if kind is not None and not (sub.validator == "type" and not sub.relative_path):
            member = error.validator_value[sub.relative_schema_path[0]]
            if member.get("type") == kind:
                rel = _path(list(sub.relative_path)) if sub.relative_path else ""
                msg = sub.message if len(sub.message) < 200 else f"{sub.validator} {sub.validator_value!r} violated"
                if sub.validator == "maxItems":
                    msg = f"{len(sub.instance)} betas, more than the limit of {sub.validator_value}"
                return f" ({rel + ': ' if rel else ''}{msg})"
    return ""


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
    """The config schema: :data:`DEFAULT_SCHEMA` (or ``path``) completed from the
    domain registry (:func:`extend_schema`)."""
    path = Path(path) if path is not None else DEFAULT_SCHEMA
    with open(path) as fh:
        return extend_schema(yaml.safe_load(fh))


def extend_schema(schema: dict) -> dict:
    """Add what the domain registry declares to the config schema (a new dict):

    * the one name pattern of everything that becomes a path (:data:`rdabs.paths.NAME_PATTERN`): the
      ``variants``, the keys of ``variant_overrides`` and of every ``domains`` block;
    * a top-level key per sweep (``sysadmin_n``: the sizes, integers >= the sweep's minimum);
    * a ``batch`` key per registered kind (artifacts per job, docs/pipeline.md#batching);
    * the registered kinds as the values of an entry's ``source``;
    * for each of the paper's kinds an entry of that name whose ``mdp`` block follows the kind's
      parameter schema (so that ``defaults.domains.four_rooms.mdp.slip`` is validated and
      described). Entries of other names are checked against their kind's schema by
      :func:`validate_config`.
    """
    schema = copy.deepcopy(schema)
    props = schema.setdefault("properties", {})
    _add_count_maxima(schema)
    if isinstance(props.get("variants"), dict):
        props["variants"]["items"] = {**props["variants"].get("items", {}), "pattern": paths.NAME_PATTERN}
    if isinstance(props.get("variant_overrides"), dict):
        props["variant_overrides"]["propertyNames"] = {"pattern": paths.NAME_PATTERN}
    for key, k in registry.sweeps().items():
        props[key] = {
            "type": "array",
            "items": {"type": "integer", "minimum": k.sweep.minimum, "maximum": largest_sweep_size(k)},
            "default": [],
            "description": k.sweep.description,
        }
    batch = props.get("batch")
    if isinstance(batch, dict):
        batch.setdefault("properties", {})
        for name in registry.KINDS:
            batch["properties"][name] = {"$ref": "#/$defs/batch_domain"}
    defs = schema.setdefault("$defs", {})
    source = defs["domain"]["properties"]["source"]
    source["enum"] = list(registry.KINDS)
    doms = defs["variant"]["properties"]["domains"]
    doms["propertyNames"] = {"pattern": registry.ENTRY_PATTERN}
    doms.setdefault("properties", {})
    for name, k in registry.KINDS.items():
        if k.source:
            continue
        frag = {key: v for key, v in k.schema().items() if key != "$schema"}
        defs[f"mdp_{name}"] = frag
        doms["properties"][name] = {
            "allOf": [{"$ref": "#/$defs/domain"}, {"properties": {"mdp": {"$ref": f"#/$defs/mdp_{name}"}}}],
            "description": frag.get("description"),
        }
    return schema


def largest_sweep_size(kind) -> int:
    """The largest size of sweep kind ``kind`` whose smallest job fits the largest memory limit the
    config accepts (:data:`rdabs.sizing.MAX_LIMIT_MB`): the schema's maximum of its sizes (SysAdmin:
    14; N = 15 has 2^15 x 16 pairs with dense next-state laws, whose metric stage needs an estimated
    12 TB)."""
    from rdabs import sizing

    n = kind.sweep.minimum
    while n < 256:
        S, n_choices, m = kind.shape(kind.defaults(), n + 1)
        if min(sizing.estimate_mb(st, S, n_choices, m) for st in ("metric", "rd")) > sizing.MAX_LIMIT_MB:
            return n
        n += 1
    return n


def _add_count_maxima(schema: dict) -> None:
    """The maxima of the counts that size a job (:func:`rdabs.sizing.count_maxima`, derived from the
    size guard at the largest limit the config accepts), and of the limit itself, into ``schema``."""
    from rdabs import sizing

    maxima = sizing.count_maxima()
    defs = schema.get("$defs", {})

    def node(*keys):
        n = defs
        for k in keys:
            n = n.get(k) if isinstance(n, dict) else None
        return n if isinstance(n, dict) else {}

    for target, value in (
        (node("plan_domain", "properties", "budget"), maxima["budget"]),
        (node("metric", "properties", "max_iter"), maxima["metric_iterations"]),
        (node("rd_domain", "properties", "max_outer"), maxima["fit_iterations"]),
        (node("variant", "properties", "rd", "properties", "auto_ladder", "properties", "fixed_points"), MAX_RUNGS),
        (node("variant", "properties", "rd", "properties", "auto_ladder", "properties", "adaptive_points"), MAX_RUNGS),
    ):
        if target:
            target["maximum"] = value
    limit = ((schema.get("properties") or {}).get("limits") or {}).get("properties", {}).get("max_job_memory_mb")
    if isinstance(limit, dict):
        limit["maximum"] = sizing.MAX_LIMIT_MB


def validate_config(config: dict, schema: dict | None = None) -> dict:
    """Validate the whole config (top level, then every variant after merging, then the domain
    entries and the selection against the domain registry).

    Returns the (command-line-coerced) config. Raises :class:`ConfigError` listing every problem.
    Checks that need a source library or a file (:func:`preflight`) are separate.
    """
    schema = schema if schema is not None else load_schema()
    bounded = config_size_problem(config)
    if bounded:
        raise ConfigError(f"invalid configuration:\n  {bounded}")
    config = coerce_command_line(config, schema)
    problems = non_finite_numbers(config) + _errors(config, schema) + _kind_name_clashes(config)
    if not problems:
        problems += name_clashes(config)
    if not problems:
        overrides = config["variant_overrides"]
        for name in config["variants"]:
            if name not in overrides:
                problems.append(f"config key variants: unknown variant {name!r}; defined variants: {sorted(overrides)}")
        variant_schema = dict(schema["$defs"]["variant"])
        variant_schema["$defs"] = schema["$defs"]
        in_defaults = _semantic_checks(config["defaults"], "defaults", config["defaults"])
        problems += in_defaults
        for name, override in overrides.items():
            merged = deep_merge(config["defaults"], override or {})
            prefix = f"variant_overrides.{name}"
            found = [
                m + " (after merging the override into `defaults`)" for m in _errors(merged, variant_schema, prefix)
            ]
            if not found:
                # only what the override itself introduces (the defaults' problems are listed once)
                found = [
                    m
                    for m in _semantic_checks(merged, prefix, config["defaults"])
                    if m.replace(f"config key {prefix}.", "config key defaults.", 1) not in in_defaults
                ]
            problems += found
        for key in registry.sweeps():
            vals = config.get(key) or []
            if len(set(vals)) != len(vals):
                problems.append(f"config key {key}: duplicate values in {vals}")
        if not problems:
            problems += _selection_checks(config)
    if problems:
        raise ConfigError("invalid configuration:\n  " + "\n  ".join(problems))
    return config


def non_finite_numbers(config, prefix: str = "") -> list[str]:
    """One message per NaN or infinite number anywhere in ``config`` (nested mappings and lists),
    naming its dotted key (``defaults.domains.taxi.rd.fixed_betas[1]``). No config value may be
    NaN or infinite: the JSON schema's bounds cannot refuse NaN (every comparison with it is false)."""
    out = []
    if isinstance(config, dict):
        for k, v in config.items():
            out += non_finite_numbers(v, f"{prefix}.{k}" if prefix else str(k))
    elif isinstance(config, (list, tuple)):
        for i, v in enumerate(config):
            out += non_finite_numbers(v, f"{prefix}[{i}]")
    elif isinstance(config, float) and not math.isfinite(config):
        out.append(
            f"config key {prefix or '<top level>'}: {config!r} is not a finite number (NaN and infinities are not allowed)"
        )
    return out


def _case_clashes(names, what: str, where: str, only=None) -> list[str]:
    """One message per pair of ``names`` that differ only in case (:func:`rdabs.paths.name_key`);
    ``only``: report just the pairs whose later name is one of these."""
    seen: dict[str, str] = {}
    out = []
    for name in names:
        key = paths.name_key(name)
        if key in seen and seen[key] != name and (only is None or name in only):
            out.append(
                f"config key {where}: {what} {seen[key]!r} and {name!r} differ only in case; they would share "
                "a folder on a case-insensitive filesystem, so rename one"
            )
        seen.setdefault(key, name)
    return out


def name_clashes(config: dict) -> list[str]:
    """Names that would share a path (docs/pipeline.md#names): variants (every key of
    ``variant_overrides``) or domain entries (of ``defaults`` and of each override) that differ only
    in case, and variants named like a folder of ``results/`` that holds no variant
    (:data:`RESERVED_VARIANTS`). Domain ids are compared by :func:`_selection_checks`."""
    overrides = config.get("variant_overrides") or {}
    out = _case_clashes(overrides, "variants", "variant_overrides")
    for name in overrides:
        if paths.name_key(name) in RESERVED_VARIANTS:
            out.append(
                f"config key variant_overrides.{name}: {name!r} is reserved (a folder of results/ that holds no "
                "variant); rename the variant"
            )
    defaults = (config.get("defaults") or {}).get("domains") or {}
    out += _case_clashes(defaults, "domain entries", "defaults.domains")
    for name, override in overrides.items():
        doms = ((override or {}).get("domains") or {}) if isinstance(override, dict) else {}
        extra = [e for e in doms if e not in defaults]
        out += _case_clashes(list(defaults) + extra, "domain entries", f"variant_overrides.{name}.domains", extra)
    return out


def _kind_name_clashes(config) -> list[str]:
    """An entry named like a kind must be of that kind (its mdp block follows that kind's schema)."""
    entries = (config.get("defaults") or {}).get("domains") if isinstance(config.get("defaults"), dict) else None
    out = []
    for entry, block in (entries or {}).items() if isinstance(entries, dict) else ():
        name = registry.entry_kind_name(entry, block)
        if entry in registry.KINDS and name != entry:
            out.append(
                f"config key defaults.domains.{entry}.source: the entry {entry!r} names a kind, so its source must "
                f"be {entry!r} (got {name!r}); give the domain another name"
            )
    return out


def _semantic_checks(resolved: dict, prefix: str, defaults: dict) -> list[str]:
    out = []
    for entry, block in resolved["domains"].items():
        where = f"{prefix}.domains.{entry}"
        name = registry.entry_kind_name(entry, block)
        if name not in registry.KINDS:
            out.append(f"config key {where}.source: unknown source {name!r}; known sources: {list(registry.KINDS)}")
            continue
        k = registry.KINDS[name]
        if paths.name_key(entry) in registry.RESERVED_NAMES:
            out.append(f"config key {where}: {entry!r} is reserved (a folder of results/<variant>/); rename the domain")
        default_block = (defaults.get("domains") or {}).get(entry, {})
        if registry.entry_kind_name(entry, default_block) != name:
            out.append(
                f"config key {where}.source: {name!r} differs from defaults.domains.{entry}.source "
                f"{registry.entry_kind_name(entry, default_block)!r}; a variant cannot change a domain's source"
            )
        if k.source or entry not in registry.KINDS:
            out += k.problems(block.get("mdp") or {}, f"{where}.mdp")
        if block.get("gamma", 0.0) is None and not k.gamma_from_source:
            allowed = [n for n, kk in registry.KINDS.items() if kk.gamma_from_source]
            out.append(
                f"config key {where}.gamma: null (the discount from the source) is only allowed for a source "
                f"that stores one ({', '.join(allowed)}); this is a {name} domain"
            )
        for fam in ("fixed_betas", "adaptive_betas"):
            spec = block["rd"][fam]
            if is_auto(spec):
                continue
            key = f"{where}.rd.{fam}"
            if isinstance(spec, dict) and spec["max"] < spec["min"]:
                out.append(f"config key {key}: max {spec['max']} < min {spec['min']}")
                continue
            try:
                betas = expand_ladder(spec)
            except ConfigError as e:
                out.append(f"config key {key}: {e}")
                continue
            names = [format_beta(b) for b in betas]
            if len(set(names)) != len(names):
                out.append(f"config key {where}.rd.{fam}: betas {betas} alias in file names {names}")
        wass = block["metric"]["wasserstein"]
        owner = registry.restricted_wasserstein().get(wass)
        if owner is not None and owner != name:
            out.append(
                f"config key {where}.metric.wasserstein: {wass!r} only applies to {owner} domains "
                f"(this is a {name} domain); use 'auto' or 'exact_ot'"
            )
    return out


def _selection_checks(config: dict) -> list[str]:
    """The ``domains`` selection names defined entries, once each; sweeps have sizes; no two
    entries give the same domain id."""
    out = []
    entries = config["defaults"]["domains"]
    seen = set()
    for i, name in enumerate(config["domains"]):
        if name in seen:
            out.append(f"config key domains[{i}]: duplicate domain {name!r}")
        seen.add(name)
        if name not in entries:
            out.append(
                f"config key domains[{i}]: unknown domain {name!r}; the config defines {sorted(entries)} "
                "(add an entry under defaults.domains)"
            )
            continue
        k = registry.entry_kind(name, entries[name])
        if k.sweep is not None and not config.get(k.sweep.config_key):
            out.append(
                f"config key {k.sweep.config_key}: empty, but domains selects the {name!r} sweep; list its sizes"
            )
    ids: dict[str, tuple[str, str]] = {}  # name key -> (domain id, entry)
    for entry in entries:
        if registry.entry_kind_name(entry, entries[entry]) not in registry.KINDS:
            continue
        for d in registry.entry_domains(config, entry):
            problem = paths.name_problem(d.id)
            if problem:
                out.append(f"config key defaults.domains.{entry}: domain id {problem}")
            key = paths.name_key(d.id)
            if key in ids and ids[key][0] == d.id:
                out.append(
                    f"config key defaults.domains.{entry}: domain id {d.id!r} is also made by the entry "
                    f"{ids[key][1]!r}; rename one of them"
                )
            elif key in ids:
                out.append(
                    f"config key defaults.domains.{entry}: domain id {d.id!r} and the id {ids[key][0]!r} of the "
                    f"entry {ids[key][1]!r} differ only in case; they would share a folder on a case-insensitive "
                    "filesystem, so rename one"
                )
            ids.setdefault(key, (d.id, entry))
    return out


def memory_limit_mb(config: dict) -> float:
    """``limits.max_job_memory_mb`` of the config (its schema default when absent)."""
    from rdabs.sizing import DEFAULT_LIMIT_MB

    return float((config.get("limits") or {}).get("max_job_memory_mb", DEFAULT_LIMIT_MB))


def domain_gamma(resolved: dict, domain_id: str) -> float | None:
    """The discount of a domain: its entry's ``gamma`` if given (``None``: from a file), else the
    variant's."""
    block = domain_block(resolved, domain_id)
    return block["gamma"] if "gamma" in block else resolved["gamma"]


def preflight(config: dict, variants=None) -> None:
    """Checks of the selected domains that need more than the schema, before any job starts:

    * the size of every source file (:func:`rdabs.sizing.file_problem`), before anything reads it;
    * each source's own ``check`` (unknown Gymnasium id or an environment without a transition
      table, a missing or unreadable file, a PRISM syntax error, a missing constant or reward
      structure, ...), once per distinct ``mdp`` block;
    * the size guard (:mod:`rdabs.sizing`): the registry's cheap size estimate of the domain (states,
      choices, transitions) against ``limits.max_job_memory_mb`` (the exact-OT term bounded with ``n``
      laws when the metric may solve transport problems), with the counts that size its jobs: the
      planning trace's rows for the budget, the metric's iteration cap and the fits' outer iteration cap
      (:data:`rdabs.sizing.COUNT_BYTES`). With the variant's quotient enabled (the default) the
      stages the quotient can shrink are checked at the least they can take
      (:func:`rdabs.sizing.quotient_first_problem`), since the quotient's size is known once its job
      has run and those jobs check themselves on it; with ``quotient: {enabled: false}`` every stage
      is checked on the model. Domains whose size is known only after building
      (a PRISM model) are checked by their jobs.

    ``variants``: the variants to check (default: the config's ``variants``). Raises
    :class:`ConfigError` listing every problem, each naming the domain and the config key.
    Validating a source file in full (:func:`preflight_sources`) needs the plan and is separate.
    """
    from rdabs.sizing import file_problem, ot_laws_bound, problem, quotient_first_problem, trace_rows_bound

    limit = memory_limit_mb(config)
    problems: list[str] = []
    seen: set = set()
    too_large: set = set()
    for v in variants if variants is not None else config["variants"]:
        resolved = resolve_variant(config, v)
        for d in registry.selected_domains(config):
            block = domain_block(resolved, d.id)
            params = block.get("mdp") or {}
            where = f"defaults.domains.{d.entry}.mdp" + ("" if v == config["variants"][0] else f" (variant {v})")
            key = (d.kind.name, canonical(params))
            if key not in seen:
                seen.add(key)
                found = d.kind.problems(params, "mdp")
                if not found:  # the size of each file before anything reads it
                    files = [f for f in d.kind.files(params) if Path(f).is_file()]
                    found = [m for f in files if (m := file_problem(f, d.kind.read_bytes, limit))]
                found = found or d.kind.check(params)
                for msg in found:
                    problems.append(f"domain {d.id!r} ({d.kind.name} source, config key {where}): {msg}")
            shape = None if problems else d.kind.shape(params, d.size)
            if shape is None:
                continue
            S, n, m = shape
            wass = block["metric"]["wasserstein"]
            spec = block["rd"]["adaptive_betas"]
            rungs = resolved["rd"]["auto_ladder"]["adaptive_points"] if is_auto(spec) else len(expand_ladder(spec))
            counts = {
                "trace_rows": trace_rows_bound(block["plan"]["budget"], n),
                "metric_iterations": block["metric"]["max_iter"],
                "fit_iterations": block["rd"]["max_outer"],
            }
            kw = dict(ot_laws=ot_laws_bound(n, wass), rungs=rungs, where=f" (variant {v})", counts=counts)
            if (resolved.get("quotient") or {}).get("enabled", True):
                msg = quotient_first_problem(d.id, (S, n, m), limit, **kw)
            else:
                msg = problem(d.id, S, n, m, limit, **kw)
            if msg and d.id not in too_large:
                too_large.add(d.id)
                problems.append(msg)
    if problems:
        raise ConfigError("the selected domains cannot be built:\n  " + "\n  ".join(problems))


def preflight_sources(plan) -> None:
    """Validate in full, before any job starts, every outside source file the selection's ``mdp`` jobs
    would read (docs/pipeline.md#sources): the MDP is built from it exactly as its job would build it
    (every row, every reward, every check of the source), and discarded. So a bad replacement of a
    domain's file (a row summing to 0.9) stops the run here, and Snakemake never removes the good
    ``mdp.h5`` made from the old file. A source whose owner ``mdp.h5`` already records the recipe the
    plan expects (the recipe holds the file's sha256: the same bytes were built before) is not built
    again. ``plan`` is a :class:`rdabs.pipeline.Plan`. Raises :class:`ConfigError` naming the domain,
    its config key and the problem."""
    import os

    from rdabs.domains.registry import build_from_params
    from rdabs.sizing import SizeError
    from rdabs.store import ArtifactError, read_identity

    problems: list[str] = []
    seen: set[str] = set()
    for v in plan.variants:
        for d in plan.domains:
            if not plan.mdp_files(v, d):
                continue
            art = plan.artifact(v, "mdp", d)
            if art.owner_path in seen:
                continue
            seen.add(art.owner_path)
            if os.path.isfile(art.owner_path) and not os.path.islink(art.owner_path):
                try:
                    if read_identity(art.owner_path).get("recipe") == art.recipe:
                        continue  # built from these very bytes before
                except ArtifactError:
                    pass  # unreadable: validate the source, the job rebuilds the artifact
            try:
                build_from_params(art.params, name=d)
            except (ValueError, SizeError) as e:
                entry = plan.known[d].entry
                problems.append(f"domain {d!r} (config key defaults.domains.{entry}.mdp): {e}")
    if problems:
        raise ConfigError(
            "a source file is not a valid MDP (nothing was run; the artifacts already computed are kept):\n  "
            + "\n  ".join(problems)
        )


def canonical(obj) -> str:
    """Deterministic JSON of a config block (sorted keys), to compare blocks."""
    import json

    return json.dumps(obj, sort_keys=True, default=str)


class _DuplicateKeyLoader(yaml.SafeLoader):
    """A YAML loader that records every mapping key given twice (PyYAML keeps the last silently)."""

    def __init__(self, stream):
        super().__init__(stream)
        self.duplicates: list[tuple[str, int, str]] = []

    def construct_mapping(self, node, deep=False):
        seen = {}
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            if isinstance(key, str) and key in seen:
                self.duplicates.append((key, key_node.start_mark.line + 1, seen[key]))
            elif isinstance(key, str):
                seen[key] = str(key_node.start_mark.line + 1)
        return super().construct_mapping(node, deep=deep)


def duplicate_keys(path) -> list[str]:
    """Messages for every key that a YAML config file gives twice in one mapping (a domain entry
    declared twice under ``defaults.domains``, a key repeated in a block), with file and lines; or the
    message refusing the file's size (:func:`config_size_problem`)."""
    loader = _DuplicateKeyLoader(Path(path).read_text())
    try:
        data = loader.get_single_data()
    finally:
        loader.dispose()
    bounded = config_size_problem(data, f"config file {str(path)!r}")
    if bounded:
        return [bounded]
    return [
        f"config file {str(path)!r} line {line}: key {key!r} given twice in one mapping (first on line {first}); "
        "YAML keeps only the last, so rename one (a domain name must be unique)"
        for key, line, first in loader.duplicates
    ]


def check_config_files(paths) -> None:
    """Raise :class:`ConfigError` if a config file repeats a key or is too large to walk
    (:func:`duplicate_keys`)."""
    problems = [m for p in paths for m in duplicate_keys(p)]
    if problems:
        raise ConfigError("invalid configuration:\n  " + "\n  ".join(problems))


def resolve_variant(config: dict, variant: str) -> dict:
    """The merged method choices of ``variant`` (``defaults`` + its override)."""
    if variant not in config["variant_overrides"]:
        raise ConfigError(f"unknown variant {variant!r}; defined variants: {sorted(config['variant_overrides'])}")
    return deep_merge(config["defaults"], config["variant_overrides"][variant] or {})


def domains(config: dict) -> list[registry.Domain]:
    """The selected domains (:func:`rdabs.domains.registry.selected_domains`)."""
    return registry.selected_domains(config)


def domain_ids(config: dict) -> list[str]:
    """Artifact domain ids of the selection, in the registry's order (four_rooms, taxi, doorkey,
    sysadmin_n<N>..., then the outside sources)."""
    return [d.id for d in registry.selected_domains(config)]


def domain_entry(resolved: dict, domain_id: str) -> str:
    """The config entry (key of ``domains``) that gives the domain ``domain_id``: the id itself,
    or the sweep entry whose ids it matches (``sysadmin`` for ``sysadmin_n5``)."""
    entries = resolved["domains"]
    if domain_id in entries:
        return domain_id
    for entry, block in entries.items():
        k = registry.KINDS.get(registry.entry_kind_name(entry, block))
        if k is not None and k.sweep is not None and k.sweep.parse(entry, domain_id) is not None:
            return entry
    raise ConfigError(f"unknown domain id {domain_id!r}; the config's entries are {sorted(entries)}")


def domain_block(resolved: dict, domain_id: str) -> dict:
    """The config block (``mdp``, ``metric``, ``rd``, ``plan``, ...) of domain ``domain_id``."""
    return resolved["domains"][domain_entry(resolved, domain_id)]


def is_auto(spec) -> bool:
    """Whether a ladder spec is ``auto`` (docs/method.md#auto-ladder)."""
    return isinstance(spec, str) and spec == AUTO


def expand_ladder(spec) -> list[float]:
    """A beta ladder from a list or a ``{min, max, step}`` dense-ladder rule (docs/method.md#ladders).

    An ``auto`` ladder depends on the metric and cannot be expanded here (:class:`ConfigError`);
    see :func:`rdabs.rd.ladder.auto_ladder`. At most :data:`rdabs.rd.ladder.MAX_RUNGS` rungs, every
    beta finite and >= 0 (``ConfigError`` otherwise; a dense ladder is refused before it is generated)."""
    if is_auto(spec):
        raise ConfigError("an 'auto' ladder is derived from the domain's metric (docs/method.md#auto-ladder)")
    if isinstance(spec, dict):
        try:
            return dense_ladder(float(spec["min"]), float(spec["max"]), float(spec["step"]))
        except ValueError as e:
            raise ConfigError(f"bad ladder {spec}: {e}") from None
    betas = sorted({float(b) for b in spec})
    bad = [b for b in betas if not (math.isfinite(b) and b >= 0)]
    if bad:
        raise ConfigError(f"bad ladder {list(spec)}: betas must be finite and >= 0, got {bad}")
    if len(betas) > MAX_RUNGS:
        raise ConfigError(f"bad ladder: {len(betas)} betas, more than the limit of {MAX_RUNGS}")
    return betas


def ladder_specs(resolved: dict, domain_id: str) -> dict:
    """The two ladder specs of a domain as written in the config (lists, ranges or ``auto``)."""
    rd = domain_block(resolved, domain_id)["rd"]
    return {"fixed": rd["fixed_betas"], "adaptive": rd["adaptive_betas"]}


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
    "AUTO",
    "ConfigError",
    "check_config_files",
    "coerce_command_line",
    "config_size_problem",
    "deep_merge",
    "load_config_file",
    "duplicate_keys",
    "domain_gamma",
    "memory_limit_mb",
    "name_clashes",
    "non_finite_numbers",
    "preflight",
    "preflight_sources",
    "domain_block",
    "domain_entry",
    "domain_ids",
    "domains",
    "expand_ladder",
    "extend_schema",
    "format_beta",
    "is_auto",
    "ladder_specs",
    "load_schema",
    "key_descriptions",
    "resolve_variant",
    "short_name",
    "validate_config",
]
