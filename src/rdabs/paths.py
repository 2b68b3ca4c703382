"""Where every artifact of the pipeline lives: one table of path patterns, and the beta format.

Every file the workflow writes is named here, relative to the results root (``results/``):
the rule files take their output patterns from :func:`pattern`, input functions, stage runners,
``python -m rdabs`` and the benchmarks build concrete paths with :func:`path`, and
:func:`parse` turns a path back into its artifact name and wildcards (used to check that a file
sits where its recorded id says it belongs). A job's log and benchmark files mirror its primary
output under ``logs/`` and ``benchmarks/`` (:func:`log_pattern`, :func:`benchmark_pattern`).

Betas appear in file names in one canonical text form, :func:`format_beta`.

Every name that becomes a path component (a variant, a key of ``variant_overrides``, a domain entry
and every domain id) follows one pattern, :data:`NAME_PATTERN`, checked at config validation
(:func:`name_problem`); two names that differ only in case are refused there too (:func:`name_key`),
since some filesystems do not keep them apart. :func:`path` refuses any wildcard value that could
leave its folder, and :func:`outside_problem` names a path outside ``results/``, ``logs/`` and
``benchmarks/`` (the workflow checks every output of its plan with it before any job starts;
docs/pipeline.md#names).
"""

from __future__ import annotations

import math
import re
from pathlib import PurePosixPath

RESULTS = "results"
LOGS = "logs"
BENCHMARKS = "benchmarks"

ARTIFACTS: dict[str, str] = {
    # per variant and domain (HDF5 artifacts, rdabs.store)
    "mdp": "{variant}/{domain}/mdp.h5",
    "quotient": "{variant}/{domain}/quotient.h5",
    "metric": "{variant}/{domain}/metric.h5",
    "ladder": "{variant}/{domain}/ladder.h5",
    "rd": "{variant}/{domain}/rd/{family}/beta={beta}.h5",
    "plan_base": "{variant}/{domain}/plan/base.h5",
    "plan_fixed": "{variant}/{domain}/plan/fixed/beta={beta}.h5",
    "plan_adaptive": "{variant}/{domain}/plan/adaptive.h5",
    "baselines": "{variant}/{domain}/baselines.h5",
    # per variant and domain: the report of one domain (rdabs.stages.report)
    "domain_row": "{variant}/{domain}/report/row.csv",
    "domain_row_md": "{variant}/{domain}/report/row.md",
    "domain_row_html": "{variant}/{domain}/report/row.html",
    "domain_frontier": "{variant}/{domain}/report/frontier.csv",
    "domain_frontier_html": "{variant}/{domain}/report/frontier.html",
    "domain_traces": "{variant}/{domain}/report/traces.pdf",
    "domain_traces_png": "{variant}/{domain}/report/traces.png",
    "domain_grid_map": "{variant}/{domain}/report/grid_map.pdf",
    "domain_grid_map_png": "{variant}/{domain}/report/grid_map.png",
    # per variant (tables and figures); {subset} is "" for the paper's full domain set, else
    # "subsets/<tag>/" naming the domains covered (rdabs.pipeline.subset_dir)
    "table1": "{variant}/tables/{subset}table1.csv",
    "table1_md": "{variant}/tables/{subset}table1.md",
    "table1_html": "{variant}/tables/{subset}table1.html",
    "sysadmin_scaling": "{variant}/tables/{subset}sysadmin_scaling.csv",
    "sysadmin_scaling_md": "{variant}/tables/{subset}sysadmin_scaling.md",
    "sysadmin_scaling_html": "{variant}/tables/{subset}sysadmin_scaling.html",
    "sysadmin_frontier": "{variant}/tables/{subset}sysadmin_frontier.csv",
    "table2": "{variant}/tables/{subset}table2_factor_probes.csv",
    "table2_summary": "{variant}/tables/{subset}table2_summary.csv",
    "table2_md": "{variant}/tables/{subset}table2.md",
    "table2_html": "{variant}/tables/{subset}table2.html",
    "certificate_summary": "{variant}/tables/{subset}certificate_summary.csv",
    "certificate_summary_html": "{variant}/tables/{subset}certificate_summary.html",
    "figure1": "{variant}/figures/{subset}figure1.pdf",
    "figure1_png": "{variant}/figures/{subset}figure1.png",
    "figure2": "{variant}/figures/{subset}figure2.pdf",
    "figure2_png": "{variant}/figures/{subset}figure2.png",
    # across variants (the comparison's subset also names its variants when not paper and exact)
    "comparison": "{subset}comparison.md",
    "comparison_html": "{subset}comparison.html",
    "comparison_csv": "{subset}comparison.csv",
    "comparison_png": "{subset}comparison.png",
    "comparison_pdf": "{subset}comparison.pdf",
    "results_summary": "{subset}results.md",
    "results_summary_html": "{subset}results.html",
    # research analyses of a finished run (not in `rule all`)
    "investigation": "investigations/{investigation}.md",
}
"""Artifact name -> path pattern relative to the results root (Snakemake wildcard syntax)."""

_WILDCARD = re.compile(r"\{(\w+)\}")

NAME_MAX = 64
"""Longest name (characters) of a variant or domain."""
NAME_REGEX = rf"[A-Za-z][A-Za-z0-9_]{{0,{NAME_MAX - 1}}}"
NAME_PATTERN = rf"^{NAME_REGEX}$"
"""The one pattern of every name that becomes a path component: a variant (and every key of
``variant_overrides``), a domain entry, a domain id. An ASCII letter, then ASCII letters, digits and
``_``, at most :data:`NAME_MAX` characters: no separator, dot or other character a path or a
Snakemake rule name would read differently (``abl-x`` and ``abl_x`` would be one rule name)."""
_NAME = re.compile(NAME_PATTERN)
_VALUE = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.=+,-]*\Z")  # any other wildcard value: one path component
SUBSET_REGEX = r"(?:subsets/[A-Za-z0-9_][A-Za-z0-9_=+,-]*/)?"
"""Values of the ``{subset}`` wildcard: empty, or ``subsets/<tag>/``."""
WILDCARD_REGEX = {"subset": SUBSET_REGEX}
"""Wildcards whose values are not one path component (``[^/]+``); also Snakemake's constraints."""


class PathError(ValueError):
    """A path or an artifact name that the table above does not know."""


def name_problem(name) -> str | None:
    """Why ``name`` cannot name a variant or a domain (:data:`NAME_PATTERN`), or ``None``."""
    if isinstance(name, str) and _NAME.fullmatch(name):
        return None
    return (
        f"{name!r} is not a valid name: names become folders and rule names, so they start with an ASCII "
        f"letter and hold only ASCII letters, digits and _ (at most {NAME_MAX} characters)"
    )


def name_key(name: str) -> str:
    """The key two names collide on: case folded (``Paper`` and ``paper`` are one folder on a
    case-insensitive filesystem)."""
    return str(name).casefold()


TOPS = (RESULTS, LOGS, BENCHMARKS)
"""The folders (relative to the workflow's root) every file the workflow writes lies under."""


def outside_problem(path, tops=TOPS) -> str | None:
    """Why ``path`` does not lie under one of the folders ``tops`` (relative, no ``..``, a file below
    the folder), or ``None``."""
    text = str(path)
    parts = PurePosixPath(text).parts
    if PurePosixPath(text).is_absolute() or ".." in parts or len(parts) < 2 or parts[0] not in tops:
        return f"{text!r} does not lie under {', '.join(f'{t}/' for t in tops)}"
    return None


def _check_value(name: str, key: str, value: str) -> str:
    if key == "subset":
        ok = re.fullmatch(SUBSET_REGEX, value) is not None and ".." not in value.split("/")
    elif key in ("variant", "domain"):
        ok = name_problem(value) is None
    else:
        ok = _VALUE.match(value) is not None and value not in (".", "..")
    if not ok:
        raise PathError(f"artifact {name!r}: {key} {value!r} is not a valid {key} (it would not be one path component)")
    return value


def format_beta(beta) -> str:
    """Canonical beta text for paths and ids: ``7.5``, ``10``, ``0.02`` (12 significant digits).

    Raises ``ValueError`` for a non-finite beta. Two betas that print alike name the same file, so
    ladders are checked for such aliases when the config is validated.
    """
    b = float(beta)
    if not math.isfinite(b):
        raise ValueError(f"beta must be finite, got {beta!r}")
    s = f"{b:.12g}"
    return "0" if s == "-0" else s


def _template(name: str) -> str:
    try:
        return ARTIFACTS[name]
    except KeyError:
        raise PathError(f"unknown artifact {name!r}; known: {sorted(ARTIFACTS)}") from None


def wildcards(name: str) -> tuple[str, ...]:
    """The wildcard names of artifact ``name``'s pattern, in order."""
    return tuple(_WILDCARD.findall(_template(name)))


def pattern(name: str, root: str = RESULTS) -> str:
    """The Snakemake output pattern of artifact ``name`` (``results/{variant}/{domain}/mdp.h5``)."""
    return f"{root}/{_template(name)}"


def path(name: str, root: str = RESULTS, **values) -> str:
    """The concrete path of artifact ``name``; ``beta`` is written with :func:`format_beta`.
    ``subset`` defaults to ``""`` (the paper's full domain set)."""
    need = wildcards(name)
    if "subset" in need and "subset" not in values:
        values = {**values, "subset": ""}
    missing = [w for w in need if w not in values]
    extra = sorted(set(values) - set(need))
    if missing or extra:
        raise PathError(f"artifact {name!r} needs wildcards {list(need)}; missing {missing}, unexpected {extra}")
    vals = {k: _check_value(name, k, format_beta(v) if k == "beta" else str(v)) for k, v in values.items()}
    return f"{root}/{_template(name).format(**vals)}"


def _side_pattern(name: str, top: str, suffix: str) -> str:
    stem = str(PurePosixPath(_template(name)).with_suffix(""))
    return f"{top}/{stem}{suffix}"


def log_pattern(name: str) -> str:
    """The log file pattern of the job whose primary output is artifact ``name``."""
    return _side_pattern(name, LOGS, ".log")


def benchmark_pattern(name: str) -> str:
    """The Snakemake ``benchmark:`` file pattern of the job whose primary output is ``name``."""
    return _side_pattern(name, BENCHMARKS, ".tsv")


def _regex(name: str) -> re.Pattern:
    parts = re.split(r"(\{\w+\})", _template(name))
    out = []
    for p in parts:
        m = _WILDCARD.fullmatch(p)
        out.append(f"(?P<{m.group(1)}>{WILDCARD_REGEX.get(m.group(1), '[^/]+')})" if m else re.escape(p))
    return re.compile("".join(out) + r"\Z")


def parse(artifact_id: str) -> tuple[str, dict[str, str]]:
    """``(name, wildcards)`` of a path relative to the results root, e.g.
    ``parse("paper/taxi/rd/fixed/beta=0.08.h5") == ("rd", {"variant": "paper", ...})``.

    Raises :class:`PathError` when no artifact pattern matches. Exactly one pattern matches any
    valid id (the patterns differ in their fixed parts).
    """
    rel = PurePosixPath(artifact_id).as_posix()
    hits = [(n, m.groupdict()) for n in ARTIFACTS if (m := _regex(n).match(rel))]
    if not hits:
        raise PathError(f"{artifact_id!r} is not the path of any artifact (see rdabs.paths.ARTIFACTS)")
    if len(hits) > 1:
        raise PathError(f"{artifact_id!r} matches several artifacts: {[h[0] for h in hits]}")
    return hits[0]
