"""Stage runners: read input artifacts, call the science functions, write the output artifact.

Each one-artifact stage module has ``run(inputs, outputs, params, *, variant, domain, log,
results_root)``; the table, figure and comparison modules have one such function per output. The
Snakemake scripts in ``workflow/scripts/`` import their runner function by name and hand it to
:func:`run_from_snakemake`; ``python -m rdabs verify`` calls a stage's ``run`` from an artifact's
recorded provenance. The stages themselves are listed once, in :mod:`rdabs.stage_table` (the table
below the store and provenance; :mod:`rdabs.stages.registry` re-exports it).
"""

from __future__ import annotations

import importlib
import inspect

from rdabs.stages.registry import STAGES, stage


def get_stage(name: str):
    """The runner module of stage ``name`` (imported on first use)."""
    return importlib.import_module(stage(name).runner)


def check_inputs(inputs: dict, expect: dict) -> int:
    """Check each HDF5 input's recorded id, stage and recipe against what the job expects
    (``expect``: role -> identity or list of identities, :meth:`rdabs.pipeline.Artifact.expect`)
    before any runner reads it; :class:`rdabs.store.ArtifactError` names the first mismatch.
    Returns the number of inputs checked."""
    from rdabs.store import ArtifactError, check_identity

    n = 0
    for role, exp in expect.items():
        if role not in inputs:
            raise ArtifactError(f"job input {role!r}: expected {exp} but the job has no such input")
        got = inputs[role]
        got_list = [got] if isinstance(got, str) else list(got)
        exp_list = [exp] if isinstance(exp, dict) else list(exp)
        if len(got_list) != len(exp_list):
            raise ArtifactError(f"job input {role!r}: {len(got_list)} files given, {len(exp_list)} expected")
        for path, e in zip(got_list, exp_list):
            check_identity(path, e)
            n += 1
    return n


def _keep_reason(item: dict, sha_cache: dict) -> str | None:
    """None when the existing file of batch ``item`` can be kept (its recipe and id are the expected
    ones, its content hash is right and the input files are those it was made from); else why not."""
    import os

    from rdabs.store import ArtifactError, file_sha256, read_artifact

    out = item["output"]
    if not os.path.lexists(out):
        return "missing"
    if os.path.islink(out):
        return "a symlink, not the owner's file"
    try:
        art = read_artifact(out)
    except ArtifactError as e:
        return f"unreadable: {str(e).splitlines()[0]}"
    if art.attrs.get("recipe") != item["recipe"]:
        return "recipe differs"
    if art.attrs.get("artifact_id") != item["id"]:
        return f"recorded id {art.attrs.get('artifact_id')} differs"

    def sha(p):
        if p not in sha_cache:
            sha_cache[p] = file_sha256(p)
        return sha_cache[p]

    recorded = art.inputs
    for role, paths in item["inputs"].items():
        rec = recorded.get(role)
        given = [paths] if isinstance(paths, str) else list(paths)
        recs = [rec] if isinstance(rec, dict) else list(rec or [])
        if len(recs) != len(given) or any(r["sha256"] != sha(p) for r, p in zip(recs, given)):
            return f"input {role!r} changed since it was made"
    return None


def run_batch(items: list, runner, *, variant, domain, log, results_root) -> tuple[int, int]:
    """Run ``runner`` for each item of a batch job (docs/pipeline.md#batching), in order.

    An item is ``{output, id, recipe, params, inputs, expect}``. An existing output whose recipe, id,
    content hash and input files are right is kept untouched (the outputs are flagged ``update()`` so
    Snakemake does not delete them first); every other item is computed after its inputs' identities
    are checked. Returns ``(computed, kept)``."""
    sha_cache: dict = {}
    made = kept = 0
    for it in items:
        why = _keep_reason(it, sha_cache)
        if why is None:
            log(f"{it['id']}: kept (recipe, content hash and inputs as recorded)")
            kept += 1
            continue
        log(f"{it['id']}: computing ({why})")
        check_inputs(it["inputs"], it["expect"])
        runner(
            it["inputs"],
            {"h5": it["output"]},
            it["params"],
            variant=variant,
            domain=domain,
            log=log,
            results_root=results_root,
            recipe=it["recipe"],
        )
        sha_cache.pop(it["output"], None)
        made += 1
    log(f"batch of {len(items)}: {made} computed, {kept} kept")
    return made, kept


def make_link(output: str, target: str, *, log) -> None:
    """An alias made by a job (docs/pipeline.md#aliases): ``output`` becomes the relative symlink
    ``target`` to the owner's file (the artifacts after an ``auto`` ladder, whose aliases are not
    generated rules)."""
    import os

    if os.path.lexists(output):
        os.remove(output)
    os.makedirs(os.path.dirname(output) or ".", exist_ok=True)
    os.symlink(target, output)
    log(f"{output} -> {target} (same recipe as the owner's artifact)")


def make_link_from_snakemake(smk) -> bool:
    """For a link job (param ``link``): make the alias (:func:`make_link`, logged to the job's log)
    and return True; False for any other job. Loads no stage runner."""
    target = smk.params.get("link")
    if not target:
        return False
    from rdabs.stages.common import StageLog

    with StageLog(smk.log[0] if len(smk.log) else None, stage="alias") as log:
        make_link(smk.output[0], target, log=log)
    return True


def run_from_snakemake(smk, runner) -> None:
    """Entry point of every workflow script: ``run_from_snakemake(snakemake, run)``.

    Calls ``runner(inputs, outputs, params, variant=, domain=, log=, results_root=)`` inside a
    :class:`~rdabs.stages.common.StageLog` on the job's log, after checking every HDF5 input's
    identity (:func:`check_inputs` with the job's ``expect`` param); a job with an output recipe
    passes it on (``recipe=``). A batch job (param ``batch``) runs :func:`run_batch` (a link job is
    :func:`make_link_from_snakemake`'s). The stage named
    in the log is the runner's module (``rdabs.stages.<stage>``) and function. A runner that takes
    ``threads`` gets the job's thread count (``snakemake.threads``); it is not a parameter of the
    artifact, whose bytes must not depend on it. After the runner, every output named
    ``<name>_html`` gets the HTML page of output ``<name>`` (a Markdown or CSV table;
    :func:`rdabs.outputs.write_html_page`), which is how ``snakemake --report`` shows a table."""
    from rdabs.stages.common import StageLog, snakemake_io

    inputs, outputs, params = snakemake_io(smk)
    sp = smk.params
    variant = sp.get("variant") or smk.wildcards.get("variant", params.get("variant"))
    domain = sp.get("domain") or smk.wildcards.get("domain", params.get("domain", ""))
    root = sp.get("root", "results")
    label = runner.__module__.rpartition(".")[2] + ("" if runner.__name__ == "run" else f".{runner.__name__}")
    extra = {}
    if "threads" in inspect.signature(runner).parameters:
        extra["threads"] = max(1, int(getattr(smk, "threads", 1) or 1))
    with StageLog(smk.log[0] if len(smk.log) else None, stage=label) as log:
        items = sp.get("batch")
        if items is not None:
            run_batch(list(items), runner, variant=variant, domain=domain, log=log, results_root=root)
            return
        n = check_inputs(inputs, dict(sp.get("expect") or {}))
        if n:
            log(f"{n} input artifacts have the expected id, stage and recipe")
        if sp.get("recipe"):
            extra["recipe"] = sp.get("recipe")
        runner(inputs, outputs, params, variant=variant, domain=domain, log=log, results_root=root, **extra)
        write_html_pages(outputs, log)


HTML_SUFFIX = "_html"
"""Output name suffix of the HTML page of another output (``md_html``: the page of ``md``)."""


def write_html_pages(outputs: dict, log=None) -> list[str]:
    """Write the HTML page of every output ``<name>`` that has an output ``<name>_html`` (a job's
    Markdown and CSV tables, as the report shows them); the paths written. The page writer (and
    pandas) is imported only by a job that has such an output."""
    written = []
    for key, path in outputs.items():
        source = key[: -len(HTML_SUFFIX)] if key.endswith(HTML_SUFFIX) else None
        if source in outputs:
            from rdabs.outputs import write_html_page

            write_html_page(outputs[source], path)
            written.append(str(path))
    if written and log is not None:
        log(f"wrote {len(written)} HTML page(s) of the tables for the report")
    return written


__all__ = [
    "HTML_SUFFIX",
    "STAGES",
    "check_inputs",
    "get_stage",
    "make_link",
    "make_link_from_snakemake",
    "run_batch",
    "run_from_snakemake",
    "write_html_pages",
    "stage",
]
