"""Compare two results trees by value: did a change move any number?

    python bench/compare_results.py OLD_RESULTS NEW_RESULTS [--rtol 0] [--rename trace/stage=trace/rung]
                                    [--csv-rename stage=rung] [--only 'paper/*'] [--json out.json]

Every ``.h5`` artifact present in both trees is compared with :func:`rdabs.store.compare_artifacts`
(bytes first; then every dataset and non-provenance attribute: integers, strings and flags exactly,
floats within ``--rtol`` relative to their array's scale; ``--rtol 0`` asks for identical values).
Every ``.csv`` table is compared column by column the same way. Provenance attributes (code and
parameter hashes, input hashes, ids) are not compared: they name how a file was made, not what it
holds. ``--rename`` / ``--csv-rename`` map dataset / column names of the old tree to the new one.

Prints one line per differing file, a summary, and exits with status 1 when any file differs or
exists in only one tree (0 otherwise).
"""

from __future__ import annotations

import argparse
import fnmatch
import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from rdabs.store import Comparison, compare_artifacts, floats_close


def _pairs(items: list[str]) -> dict[str, str]:
    out = {}
    for it in items:
        old, sep, new = it.partition("=")
        if not sep or not old or not new:
            raise SystemExit(f"bad rename {it!r}: expected OLD=NEW")
        out[old] = new
    return out


def compare_csv(path_a: Path, path_b: Path, rtol: float, renames: dict[str, str]) -> Comparison:
    """Compare two CSV tables column by column (numbers within ``rtol``, text exactly)."""
    if path_a.read_bytes() == path_b.read_bytes():
        return Comparison("bytes", rtol)
    a = pd.read_csv(path_a).rename(columns=renames)
    b = pd.read_csv(path_b)
    out = Comparison("within", rtol)
    if list(a.columns) != list(b.columns):
        out.differences.append(f"columns differ: {list(a.columns)} vs {list(b.columns)}")
    elif len(a) != len(b):
        out.differences.append(f"row counts differ: {len(a)} vs {len(b)}")
    else:
        for col in a.columns:
            x, y = a[col].to_numpy(), b[col].to_numpy()
            if pd.api.types.is_numeric_dtype(a[col]) and pd.api.types.is_numeric_dtype(b[col]):
                ok, mabs, mrel = floats_close(x.astype(float), y.astype(float), rtol)
                out.max_abs, out.max_rel = max(out.max_abs, mabs), max(out.max_rel, mrel)
                if not ok:
                    out.differences.append(f"column {col}: numbers differ (max {mabs:.3g}, relative {mrel:.3g})")
            elif not np.array_equal(x.astype(str), y.astype(str)):
                out.differences.append(f"column {col}: values differ")
    if out.differences:
        out.status, out.first = "differ", out.differences[0]
    return out


def compare_trees(old: Path, new: Path, *, rtol: float, renames: dict, csv_renames: dict, only: list[str]) -> dict:
    def files(root: Path) -> set[str]:
        rels = {p.relative_to(root).as_posix() for p in root.rglob("*") if p.suffix in (".h5", ".csv")}
        return {r for r in rels if not only or any(fnmatch.fnmatch(r, pat) for pat in only)}

    fa, fb = files(old), files(new)
    report = {
        "old": str(old),
        "new": str(new),
        "rtol": rtol,
        "only_old": sorted(fa - fb),
        "only_new": sorted(fb - fa),
        "bytes": 0,
        "within": 0,
        "differ": {},
        "max_abs": 0.0,
        "max_rel": 0.0,
    }
    for rel in sorted(fa & fb):
        if rel.endswith(".h5"):
            c = compare_artifacts(old / rel, new / rel, rtol=rtol, renames=renames)
        else:
            c = compare_csv(old / rel, new / rel, rtol, csv_renames)
        report["max_abs"] = max(report["max_abs"], c.max_abs)
        report["max_rel"] = max(report["max_rel"], c.max_rel)
        if c.status == "differ":
            report["differ"][rel] = c.differences
        else:
            report[c.status] += 1
    return report


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("old", type=Path)
    ap.add_argument("new", type=Path)
    ap.add_argument("--rtol", type=float, default=0.0, help="relative float tolerance (0: identical values)")
    ap.add_argument("--rename", action="append", default=[], help="dataset OLD=NEW (repeatable)")
    ap.add_argument("--csv-rename", action="append", default=[], help="CSV column OLD=NEW (repeatable)")
    ap.add_argument("--only", action="append", default=[], help="glob of relative paths to compare (repeatable)")
    ap.add_argument("--json", type=Path, default=None, help="write the report as JSON")
    args = ap.parse_args(argv)
    rep = compare_trees(
        args.old,
        args.new,
        rtol=args.rtol,
        renames=_pairs(args.rename),
        csv_renames=_pairs(args.csv_rename),
        only=args.only,
    )
    for rel, diffs in rep["differ"].items():
        print(f"DIFFER {rel}: {diffs[0]}" + (f" (+{len(diffs) - 1} more)" if len(diffs) > 1 else ""))
    for key in ("only_old", "only_new"):
        for rel in rep[key]:
            print(f"{key.upper()} {rel}")
    n = rep["bytes"] + rep["within"] + len(rep["differ"])
    print(
        f"{n} files compared: {rep['bytes']} byte-identical, {rep['within']} equal in value "
        f"(rtol {args.rtol:g}; max |difference| {rep['max_abs']:.3g}, relative {rep['max_rel']:.3g}), "
        f"{len(rep['differ'])} differ; {len(rep['only_old'])} only in old, {len(rep['only_new'])} only in new"
    )
    if args.json:
        args.json.write_text(json.dumps(rep, indent=1, sort_keys=True))
    return 1 if rep["differ"] or rep["only_old"] or rep["only_new"] else 0


if __name__ == "__main__":
    sys.exit(main())
