"""Source hashes of the package, so that Snakemake reruns exactly the stages whose code changed.

Snakemake does not track modules imported by a rule's script. Each rule passes
``source_hash(stage)`` as a ``params`` entry; the hash covers only the package files that stage
uses (:data:`STAGE_SOURCES`), so editing, say, :mod:`rdabs.rd` reruns the ``rd`` jobs and those
downstream of them, and nothing else.
"""

from __future__ import annotations

import hashlib
from functools import cache
from pathlib import Path

import rdabs

PACKAGE_DIR = Path(rdabs.__file__).resolve().parent

# Files and subpackages (relative to src/rdabs) whose content each stage depends on (its import closure;
# config.py imports rdabs.rd, so every stage that reads the config lists "rd").
_COMMON = ("__init__.py", "conventions.py", "store.py", "provenance.py", "stages/__init__.py", "stages/common.py")
STAGE_SOURCES: dict[str, tuple[str, ...]] = {
    "mdp": _COMMON + ("domains", "stages/mdp.py"),
    "metric": _COMMON + ("metric", "stages/metric.py"),
    "rd": _COMMON + ("rd", "stages/rd.py"),
    "plan": _COMMON + ("plan", "metric", "rd", "stages/plan.py"),
    "baselines": _COMMON + ("analysis/__init__.py", "analysis/baselines.py", "stages/baselines.py"),
    "tables": _COMMON
    + (
        "config.py",
        "outputs.py",
        "analysis/__init__.py",
        "analysis/selection.py",
        "analysis/rates.py",
        "analysis/paper_values.py",
        "analysis/table1.py",
        "analysis/scaling.py",
        "analysis/factor_probes.py",
        "rd",
        "plan",
        "stages/tables.py",
    ),
    "figures": _COMMON
    + (
        "config.py",
        "outputs.py",
        "figures",
        "domains",
        "plan",
        "rd",
        "analysis/__init__.py",
        "analysis/selection.py",
        "analysis/rates.py",
        "analysis/paper_values.py",
        "analysis/table1.py",
        "analysis/scaling.py",
        "analysis/factor_probes.py",
        "stages/figures.py",
        "stages/tables.py",
    ),
    "comparison": _COMMON
    + (
        "config.py",
        "outputs.py",
        "figures",
        "analysis/__init__.py",
        "analysis/comparison.py",
        "analysis/paper_values.py",
        "analysis/rates.py",
        "analysis/selection.py",
        "analysis/scaling.py",
        "rd",
        "stages/comparison.py",
    ),
    "investigations": _COMMON + ("config.py", "outputs.py", "analysis", "rd", "plan", "stages/common.py"),
}


def _files(rel: str) -> list[Path]:
    p = PACKAGE_DIR / rel
    if p.is_dir():
        return sorted(q for q in p.rglob("*.py") if "__pycache__" not in q.parts)
    return [p] if p.exists() else []


@cache
def source_hash(stage: str) -> str:
    """sha256 over the source files that ``stage`` depends on (names and bytes), 16 hex digits."""
    if stage not in STAGE_SOURCES:
        raise KeyError(f"no source list for stage {stage!r}; known: {sorted(STAGE_SOURCES)}")
    h = hashlib.sha256()
    for rel in STAGE_SOURCES[stage]:
        for f in _files(rel):
            h.update(f.relative_to(PACKAGE_DIR).as_posix().encode() + b"\0")
            h.update(f.read_bytes() + b"\0")
    return h.hexdigest()[:16]
