"""Recovery: find the artifacts of a results tree that are not what the config says belongs there.

``python -m rdabs check [results] [--configfile ...] [--fix]`` (docs/pipeline.md#check) scans every
HDF5 artifact and alias under the results root and reports

* **corrupt**: unreadable, truncated, or its content hash does not match (:func:`rdabs.store.read_artifact`);
* **misplaced**: its recorded id is not its location (symlinks resolved), its recorded stage, variant,
  domain or params contradict the path's wildcards (``beta=3.h5`` holding a beta = 4 fit), its recipe
  is not the one the config expects at that location (:class:`rdabs.pipeline.Plan`), or it is a file
  where an alias belongs (or a wrong or foreign symlink);
* **stale**: an input recorded in its provenance exists but its sha256 differs from the recorded one
  (and that input is not itself reported: when it is, the rebuilt input decides);
* **orphaned**: no job of the config writes that id (a beta no longer on a ladder, an undefined
  variant, an unknown path), or a leftover temporary file of an interrupted write.

With ``--fix`` exactly the reported files are removed, so that the next ``snakemake`` run rebuilds
them and, through its content-following rerun triggers, everything that depends on them.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

from rdabs import paths
from rdabs.paths import format_beta
from rdabs.store import ArtifactError, file_sha256, read_artifact

KINDS = ("corrupt", "misplaced", "stale", "orphaned")


@dataclass(frozen=True)
class Finding:
    """One problem: ``kind`` (:data:`KINDS`), the file's path and why."""

    kind: str
    path: str
    reason: str

    def line(self) -> str:
        return f"{self.kind:9s} {self.path}: {self.reason}"


def location_problems(path, attrs: dict, root) -> list[str]:
    """What contradicts the location of the artifact at ``path`` (symlinks resolved): its recorded
    ``artifact_id``, and its recorded stage, variant, domain and params against the path's wildcards."""
    from rdabs.pipeline import ARTIFACT_STAGE

    real = Path(path).resolve()
    try:
        rel = real.relative_to(Path(root).resolve()).as_posix()
    except ValueError:
        return [f"{real} is not under the results root {root}"]
    out = []
    if attrs.get("artifact_id") != rel:
        out.append(f"records id {attrs.get('artifact_id')} but sits at {rel}")
    try:
        name, wc = paths.parse(rel)
    except paths.PathError as e:
        return out + [str(e)]
    params = json.loads(attrs.get("params_json", "{}"))
    stage = ARTIFACT_STAGE.get(name)
    if stage is not None and attrs.get("stage") != stage:
        out.append(f"is a {attrs.get('stage')!r} artifact at the path of a {stage!r} artifact")
    for key in ("variant", "domain"):
        if key in wc and attrs.get(key) != wc[key]:
            out.append(f"records {key} {attrs.get(key)!r}, the path says {wc[key]!r}")
    if "beta" in wc:
        try:
            recorded = format_beta(params.get("beta"))
        except (TypeError, ValueError):
            recorded = repr(params.get("beta"))
        if recorded != wc["beta"]:
            out.append(f"records beta = {params.get('beta')}, the path says beta={wc['beta']}")
    if "family" in wc and params.get("family") != wc["family"]:
        out.append(f"records family {params.get('family')!r}, the path says {wc['family']!r}")
    if name.startswith("plan_") and params.get("kind") != name[len("plan_") :]:
        out.append(f"records plan kind {params.get('kind')!r}, the path says {name[len('plan_') :]!r}")
    return out


def _entries(root: Path):
    for dirpath, dirnames, filenames in os.walk(root):
        dirnames.sort()
        for name in sorted(filenames + [d for d in dirnames if os.path.islink(os.path.join(dirpath, d))]):
            yield Path(dirpath) / name


def scan(root, plan) -> list[Finding]:
    """Every problem of the results tree ``root`` under ``plan`` (:class:`rdabs.pipeline.Plan`)."""
    root = Path(root)
    found: list[Finding] = []
    owners: list[tuple[Path, object, dict]] = []  # (path, artifact, recorded inputs) of readable owner files
    bad: set[str] = set()
    for p in _entries(root):
        rel = p.relative_to(root).as_posix()
        shown = str(p)
        if p.name.startswith(".") and ".tmp" in p.name:
            found.append(Finding("orphaned", shown, "temporary file of an interrupted write"))
            continue
        if not p.name.endswith(".h5"):
            continue  # tables and figures: Snakemake rebuilds them from their inputs
        art = plan.lookup_id(rel)
        if art is None:
            found.append(Finding("orphaned", shown, "no job of the config writes this id"))
            continue
        if not art.is_owner:
            want = os.path.relpath(art.owner_path, os.path.dirname(art.path))
            if not p.is_symlink():
                found.append(
                    Finding("misplaced", shown, f"a file where an alias of {art.owner_id} (same recipe) belongs")
                )
            elif os.readlink(p) != want:
                found.append(Finding("misplaced", shown, f"links to {os.readlink(p)}, the alias is {want}"))
            continue
        if p.is_symlink():
            found.append(Finding("misplaced", shown, f"a symlink ({os.readlink(p)}) where the owner's file belongs"))
            continue
        try:
            a = read_artifact(p)
        except ArtifactError as e:
            found.append(Finding("corrupt", shown, str(e).splitlines()[0].removeprefix(f"artifact {p}: ")))
            bad.add(rel)
            continue
        where = location_problems(p, a.attrs, root)
        if where:
            found.append(Finding("misplaced", shown, "; ".join(where)))
            bad.add(rel)
            continue
        if a.attrs.get("recipe") != art.recipe:
            found.append(
                Finding(
                    "misplaced",
                    shown,
                    f"recipe {a.attrs.get('recipe') or '<none>'} is not the one the config expects here "
                    f"({art.recipe}): its config, code or inputs changed",
                )
            )
            bad.add(rel)
            continue
        owners.append((p, art, a.inputs))
    sha: dict[Path, str] = {}
    for p, art, recorded in owners:
        for role, recs in recorded.items():
            for r in recs if isinstance(recs, list) else [recs]:
                q = root / r["artifact"]
                if r["artifact"] in bad or not q.exists():
                    continue  # rebuilt first; Snakemake then compares its checksum with the recorded one
                if q not in sha:
                    sha[q] = file_sha256(q)
                if sha[q] != r["sha256"]:
                    found.append(Finding("stale", str(p), f"input {role} {r['artifact']} changed since this was made"))
                    break
            else:
                continue
            break
    order = {k: i for i, k in enumerate(KINDS)}
    return sorted(found, key=lambda f: (order[f.kind], f.path))


def fix(findings: list[Finding]) -> int:
    """Remove the file of every finding; returns how many were removed."""
    n = 0
    for f in findings:
        p = Path(f.path)
        if p.is_symlink() or p.exists():
            p.unlink()
            n += 1
    return n


def load_config(configfiles) -> dict:
    """The config Snakemake would use with ``--configfile`` ``configfiles`` (later files update earlier
    ones key by key; lists replace), validated."""
    import yaml

    from rdabs.config import deep_merge, validate_config

    cfg: dict = {}
    for f in configfiles:
        with open(f) as fh:
            cfg = deep_merge(cfg, yaml.safe_load(fh) or {})
    return validate_config(cfg)


def main(root, configfiles, do_fix: bool, out=print) -> int:
    """``python -m rdabs check``: exit status 0 when nothing is (left) wrong, 1 otherwise."""
    from rdabs.pipeline import Plan

    root = Path(root)
    if not root.is_dir():
        out(f"error: results folder {root} does not exist")
        return 2
    plan = Plan(load_config(configfiles), root=str(root).rstrip("/"))
    findings = scan(root, plan)
    for f in findings:
        out(f.line())
    counts = {k: sum(f.kind == k for f in findings) for k in KINDS}
    summary = ", ".join(f"{v} {k}" for k, v in counts.items())
    if not findings:
        out(f"{root}: every artifact is where it belongs, intact and current ({summary})")
        return 0
    if do_fix:
        n = fix(findings)
        out(f"{root}: {summary}; removed {n} files: run snakemake to rebuild them and their dependants")
        return 0
    out(f"{root}: {summary}; `python -m rdabs check {root} --fix` removes them")
    return 1
