"""Helpers shared by the investigations: reading a finished run's artifacts, the exact medoid ties,
and the Markdown report each investigation writes.

Artifacts are located under ``results_root`` with the pipeline's path convention
(``<variant>/<domain>/...``, betas formatted by :func:`rdabs.config.format_beta`); adaptive rungs are
read from the plan artifact's recorded inputs, so a rung that reuses a fixed fit is found where the
run put it. Nothing here writes under ``results_root`` except :meth:`Report.save`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from rdabs.config import format_beta
from rdabs.outputs import to_markdown, write_text
from rdabs.plan import trace_to_dataframe
from rdabs.store import read_artifact, read_metric

__all__ = ["RunArtifacts", "identical_column_classes", "relabel", "Report", "RELABEL_RULES"]


class RunArtifacts:
    """Read-only access to the artifacts of a finished run under ``results_root``."""

    def __init__(self, results_root, tables: dict | None = None):
        """``tables``: ``{variant: {file name: path}}`` of tables that do not sit at the plain
        ``<variant>/tables/<name>`` (a run over a subset of the domains writes them under
        ``<variant>/tables/subsets/<tag>/``, docs/pipeline.md#subsets)."""
        self.root = Path(results_root)
        self.tables = {v: dict(t) for v, t in (tables or {}).items()}
        if not self.root.is_dir():
            raise FileNotFoundError(f"results root {str(self.root)!r} does not exist (run the pipeline first)")

    def path(self, variant: str, domain: str, *parts: str) -> Path:
        return self.root / variant / domain / Path(*parts)

    def mdp(self, variant: str, domain: str):
        return read_artifact(self.path(variant, domain, "mdp.h5"), "mdp")

    def metric(self, variant: str, domain: str):
        return read_metric(self.path(variant, domain, "metric.h5"))

    def rd(self, variant: str, domain: str, beta, family: str = "fixed"):
        """The rd artifact of ``beta`` in ``family``; an adaptive rung that reuses the fixed fit is
        found under ``rd/fixed``."""
        p = self.path(variant, domain, "rd", family, f"beta={format_beta(beta)}.h5")
        if not p.exists() and family == "adaptive":
            p = self.path(variant, domain, "rd", "fixed", f"beta={format_beta(beta)}.h5")
        return read_artifact(p, "rd")

    def plan(self, variant: str, domain: str, kind: str, beta=None):
        name = f"fixed/beta={format_beta(beta)}.h5" if kind == "fixed" else f"{kind}.h5"
        return read_artifact(self.path(variant, domain, "plan", name), "plan")

    def trace(self, variant: str, domain: str, kind: str = "adaptive", beta=None):
        """``(trace DataFrame, plan artifact)`` of ``plan/<kind>.h5`` (or ``plan/fixed/beta=<b>.h5``)."""
        art = self.plan(variant, domain, kind, beta)
        return trace_to_dataframe(art.group("trace")), art

    def rung_fit_paths(self, variant: str, domain: str) -> list[Path]:
        """The rd artifacts of the adaptive ladder's rungs, in ladder order (plan provenance)."""
        plan = self.plan(variant, domain, "adaptive")
        return [self.root / r["artifact"] for r in plan.inputs["fits"]]

    def table(self, variant: str, name: str) -> pd.DataFrame:
        path = self.tables.get(variant, {}).get(name)
        return pd.read_csv(path if path is not None else self.root / variant / "tables" / name)


def identical_column_classes(D) -> np.ndarray:
    """(n,) class id of every pair: two pairs share a class iff their columns of D are bitwise
    equal (the exactly tied medoid candidates, docs/method.md#medoid-ties)."""
    _, inv = np.unique(np.ascontiguousarray(np.asarray(D).T), axis=0, return_inverse=True)
    return inv.reshape(-1).astype(np.int64)


#: The post-hoc relabelling rules of :func:`relabel`.
RELABEL_RULES = ("lowest", "highest", "action_major", "random_code", "random_rep")


def relabel(g, cls, members, how: str, rng=None, n_actions: int | None = None) -> np.ndarray:
    """Relabel each code's medoid ``g[z]`` by another member of its tied class ``members[cls[g[z]]]``.

    ``how``: ``lowest`` / ``highest`` index, ``action_major`` (lowest ``(a, s)`` for pair
    ``s * n_actions + a``), ``random_code`` (an independent draw per code) or ``random_rep`` (one
    draw per distinct medoid, shared by the codes that had it; both need ``rng``, a
    ``numpy.random.Generator``). Identical columns give identical kernels, so the relabelled fit has
    the same encoder, distortion and total rate.
    """
    g = np.asarray(g)
    if how not in RELABEL_RULES:
        raise ValueError(f"how must be one of {list(RELABEL_RULES)}, got {how!r}")
    if how in ("random_code", "random_rep") and rng is None:
        raise ValueError(f"how={how!r} needs rng")
    if how == "action_major" and n_actions is None:
        raise ValueError("how='action_major' needs n_actions")
    if how == "lowest":
        return np.array([members[cls[y]].min() for y in g])
    if how == "highest":
        return np.array([members[cls[y]].max() for y in g])
    if how == "action_major":
        A = int(n_actions)
        return np.array([min(members[cls[y]], key=lambda x: (x % A, x // A)) for y in g])
    if how == "random_code":
        return np.array([rng.choice(members[cls[y]]) for y in g])
    pick = {y: rng.choice(members[cls[y]]) for y in np.unique(g)}
    return np.array([pick[y] for y in g])


class Report:
    """A Markdown page built section by section; :meth:`save` writes it atomically.

    Deterministic: no timings or host details enter the text (progress goes to ``log``)."""

    def __init__(self, title: str):
        self.parts: list[str] = [f"# {title}", ""]

    def add(self, text: str = "") -> None:
        self.parts.append(text)

    def table(self, rows, digits: int = 4) -> None:
        df = rows if isinstance(rows, pd.DataFrame) else pd.DataFrame(rows)
        self.parts += [to_markdown(df, digits=digits).rstrip("\n"), ""]

    def section(self, title: str, rows, digits: int = 4, note: str | None = None) -> None:
        """A ``## title`` heading, an optional note, and the table of ``rows`` (records or a DataFrame)."""
        self.parts += [f"## {title}", ""]
        if note:
            self.parts += [note, ""]
        self.table(rows, digits=digits)

    def text(self) -> str:
        return "\n".join(self.parts).rstrip("\n") + "\n"

    def save(self, path) -> Path:
        return write_text(path, self.text())
