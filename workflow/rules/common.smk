# Helpers shared by the rule files: validated config, variant resolution, paths, params, code hashes.
import os
import sys
from pathlib import Path

# Two BLAS threads make small matrix products ~100x slower on 2-core machines; jobs inherit this.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from rdabs.config import (ConfigError, domain_block, domain_ids, domain_kind, format_beta, ladders,
                          load_schema, resolve_variant, validate_config)
from rdabs.provenance import source_hash

try:
    config = validate_config(config, load_schema(Path(workflow.basedir) / "workflow" / "schemas" / "config.schema.yaml"))
except ConfigError as _e:
    sys.stderr.write(f"\n{_e}\n\n")
    raise SystemExit(1)

RESULTS = "results"
VARIANTS = list(config["variants"])
DOMAINS = domain_ids(config)
RESOLVED = {v: resolve_variant(config, v) for v in config["variant_overrides"]}

wildcard_constraints:
    variant="|".join(sorted(config["variant_overrides"])),
    domain=r"four_rooms|taxi|doorkey|sysadmin_n\d+",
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


def mdp_path(variant, domain):
    return f"{RESULTS}/{variant}/{domain}/mdp.h5"
