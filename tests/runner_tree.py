"""Artifacts written by the stage runners exactly as the workflow writes them, from the quick
config's plan: :func:`make` writes one, :func:`make_tree` a small results tree (SysAdmin N = 2:
MDP, quotient, metric, every fit and every plan of one variant). Used by the tests of check, the export and
the Python API."""

from __future__ import annotations

import os
from pathlib import Path

import yaml

from rdabs.config import deep_merge, validate_config
from rdabs.pipeline import Plan
from rdabs.stages import get_stage

ROOT = Path(__file__).resolve().parents[1]
DOMAIN = "sysadmin_n2"


def quick_config(variant_domains=("sysadmin",), sizes=(2,)) -> dict:
    cfg = yaml.safe_load((ROOT / "config.yaml").read_text())
    cfg = deep_merge(cfg, yaml.safe_load((ROOT / "config.quick.yaml").read_text()))
    return validate_config(dict(cfg, domains=list(variant_domains), sysadmin_n=list(sizes)))


def make(plan: Plan, art, log=lambda m: None) -> str:
    """Write ``art`` (an owner's artifact) with its stage runner, as the workflow would."""
    inputs = {r: ([a.owner_path for a in v] if isinstance(v, list) else v.owner_path) for r, v in art.inputs.items()}
    get_stage(art.stage).run(
        inputs,
        {"h5": art.owner_path},
        art.params,
        variant=art.owner,
        domain=art.domain,
        log=log,
        results_root=plan.root,
        recipe=art.recipe,
    )
    return art.owner_path


def make_tree(folder, variant: str = "paper", domain: str = DOMAIN) -> Plan:
    """Write every ``mdp``, ``metric``, ``rd`` and ``plan`` artifact of ``variant`` and ``domain``
    under ``folder/results`` (each owner's file once, the other variants' paths linked to it as the
    workflow links them); the returned plan's artifacts have absolute paths."""
    plan = Plan(quick_config(), root=str(Path(folder) / "results"))
    stages = ("mdp", "quotient", "metric", "rd", "plan")
    for a in plan.artifacts(variant, domain).values():
        if a.stage not in stages:
            continue
        if not Path(a.owner_path).exists():
            make(plan, a)
        if not a.is_owner and not Path(a.path).exists():
            link = Path(a.path)
            link.parent.mkdir(parents=True, exist_ok=True)
            link.symlink_to(os.path.relpath(a.owner_path, link.parent))
    return plan


def beta_text(b) -> str:
    """The path text of a beta (``2.0`` -> ``"2"``)."""
    from rdabs.paths import format_beta

    return format_beta(b)
