"""Shared helpers of the investigation scripts (read-only access to results/).

Nothing here writes under results/, src/, workflow/, tests/ or config*: the scripts only read the
`paper` / `exact` artifacts and print Markdown tables (also saved next to the scripts, in
bench/investigations/output/).
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[2]
RESULTS = ROOT / "results"
OUTPUT = Path(__file__).resolve().parent / "output"

from rdabs.plan import trace_to_dataframe  # noqa: E402
from rdabs.store import read_artifact  # noqa: E402


def rd_path(variant: str, domain: str, family: str, beta) -> Path:
    """Path of an rd artifact; ``beta`` is formatted like the pipeline's file names (0.1, 8, 7.5)."""
    return RESULTS / variant / domain / "rd" / family / f"beta={_fmt_beta(beta)}.h5"


def _fmt_beta(beta) -> str:
    b = float(beta)
    s = f"{round(b, 12):.12f}".rstrip("0").rstrip(".")
    return s if s else "0"


def load_rd(variant: str, domain: str, beta, family: str = "fixed"):
    """The rd artifact of ``beta``; looks in ``family`` first, then the other family."""
    p = rd_path(variant, domain, family, beta)
    if not p.exists():
        other = "adaptive" if family == "fixed" else "fixed"
        p = rd_path(variant, domain, other, beta)
    return read_artifact(p, "rd")


def load_metric(variant: str, domain: str):
    return read_artifact(RESULTS / variant / domain / "metric.h5", "metric")


def load_mdp(variant: str, domain: str):
    return read_artifact(RESULTS / variant / domain / "mdp.h5", "mdp")


def load_trace(variant: str, domain: str, kind: str = "adaptive"):
    """(trace DataFrame, plan artifact) of ``plan/<kind>.h5`` (kind: adaptive | base)."""
    art = read_artifact(RESULTS / variant / domain / "plan" / f"{kind}.h5", "plan")
    return trace_to_dataframe(art.group("trace")), art


def identical_column_classes(D: np.ndarray) -> np.ndarray:
    """(n,) class id of every pair: two pairs share a class iff their columns of D are bitwise equal
    (the exactly tied medoid candidates of docs/method.md#medoid-ties)."""
    _, inv = np.unique(np.ascontiguousarray(D.T), axis=0, return_inverse=True)
    return inv.reshape(-1).astype(np.int64)


def relabel(g, cls, members, how, rng=None, A=None):
    """Relabel each code's medoid ``g[y]`` by another member of its tied class ``members[cls[y]]``.

    ``how``: ``lowest`` / ``highest`` index, ``action_major`` (lowest ``(a, s)`` for pair ``s*A + a``;
    needs ``A``), ``random_code`` (an independent draw per code) or ``random_rep`` (one draw per
    distinct medoid, shared by the codes that had it; both need ``rng``).
    """
    g = np.asarray(g)
    if how == "lowest":
        return np.array([members[cls[y]].min() for y in g])
    if how == "highest":
        return np.array([members[cls[y]].max() for y in g])
    if how == "action_major":
        return np.array([min(members[cls[y]], key=lambda x: (x % A, x // A)) for y in g])
    if how == "random_code":
        return np.array([rng.choice(members[cls[y]]) for y in g])
    if how == "random_rep":
        pick = {y: rng.choice(members[cls[y]]) for y in np.unique(g)}
        return np.array([pick[y] for y in g])
    raise ValueError(how)


def md_table(df: pd.DataFrame, digits: int = 4) -> str:
    """Plain Markdown table (no external dependency)."""
    cols = list(df.columns)

    def cell(v):
        if isinstance(v, (float, np.floating)):
            if not np.isfinite(v):
                return "nan"
            return f"{v:.{digits}f}"
        return str(v)

    lines = ["| " + " | ".join(str(c) for c in cols) + " |", "| " + " | ".join("---" for _ in cols) + " |"]
    for _, r in df.iterrows():
        lines.append("| " + " | ".join(cell(r[c]) for c in cols) + " |")
    return "\n".join(lines)


class Report:
    """Collects Markdown sections, prints them and writes output/<name>.md at the end."""

    def __init__(self, name: str):
        self.name = name
        self.parts: list[str] = []
        self.t0 = time.perf_counter()

    def add(self, text: str = "") -> None:
        print(text, flush=True)
        self.parts.append(text)

    def table(self, df: pd.DataFrame, digits: int = 4) -> None:
        self.add(md_table(df, digits))
        self.add("")

    def section(self, title: str, rows, digits: int = 4) -> None:
        """A ``## title`` heading, a blank line and the table of ``rows`` (records or a DataFrame)."""
        self.add(f"## {title}")
        self.add("")
        self.table(rows if isinstance(rows, pd.DataFrame) else pd.DataFrame(rows), digits=digits)

    def save(self) -> Path:
        self.add(f"_elapsed {time.perf_counter() - self.t0:.1f} s_")
        OUTPUT.mkdir(parents=True, exist_ok=True)
        p = OUTPUT / f"{self.name}.md"
        p.write_text("\n".join(self.parts) + "\n")
        print(f"[written {p.relative_to(ROOT)}]", file=sys.stderr)
        return p
