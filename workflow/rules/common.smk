# Lookups into the plan of every job (rdabs.pipeline.Plan, computed from the validated config): the
# rule files below only say which plan entry fills which rule directive, through the functions of
# rdabs.workflow_inputs (this file and the rule files hold no function definitions: snakemake --lint).
# Design: docs/pipeline.md.
import os
import sys
from pathlib import Path

# One BLAS thread for every job (jobs inherit it); the same defaults as `python -m rdabs` (rdabs.threads).
from rdabs.threads import apply_thread_defaults

apply_thread_defaults()

# No HDF5 file locking unless the environment asks for it: every artifact is written by one job to a
# temporary file that is renamed into place, and read only once complete, so the locks protect nothing
# here, while on NFS / Lustre without lock support every open fails ("unable to lock file").
# Jobs inherit it (the SLURM executor submits with --export=ALL). docs/cluster.md#shared-fs
os.environ.setdefault("HDF5_USE_FILE_LOCKING", "FALSE")

from rdabs import paths, provenance, sizing

# Where this process stores the code hashes it computes and its jobs look them up: set before the plan
# computes any, so that the hashes are stored under the package files read before they were parsed; valid
# only for the same package files and environment (docs/pipeline.md#code-hash-store).
os.environ.setdefault(provenance.CACHE_ENV, str(Path(".snakemake", "rdabs", "code-hashes").resolve()))
from rdabs.config import (
    DEFAULT_SCHEMA,
    ConfigError,
    check_config_files,
    load_schema,
    memory_limit_mb,
    preflight,
    preflight_sources,
    validate_config,
)
from rdabs.domains import registry
from rdabs.pipeline import Plan
from rdabs.workflow_inputs import (
    adaptive_plan_of,
    base_plan_of,
    baselines_of,
    batch_job_params,
    batch_outputs,
    batch_params,
    compared_tables_of,
    explicit_ladder_domains,
    fit_of,
    fits_of,
    fixed_fits_of,
    fixed_plans_of,
    frontier_of,
    generated,
    job_params,
    job_resources,
    link_owner_of,
    mdp_of,
    metric_of,
    outside_files_of,
    plans_of,
    previous_fit_of,
    quotient_of,
    read_ladder,
    report_row_of,
    scaling_table_of,
)

sys.path.insert(0, str(Path(workflow.basedir) / "workflow"))
import scheduler_patch  # noqa: E402  (Snakemake 9 scheduler spin; see workflow/scheduler_patch.py)

scheduler_patch.apply()

# The config schema is package data of rdabs (src/rdabs/schemas/config.schema.yaml; workflow/schemas/README.md),
# so that the installed package and this workflow validate against one file.
SCHEMA = DEFAULT_SCHEMA
try:
    check_config_files(dict.fromkeys(str(Path(p).resolve()) for p in workflow.configfiles))
    config = validate_config(config, load_schema(SCHEMA))
    preflight(config)
    PLAN = Plan(config, workflow_dir=workflow.basedir, schema_path=SCHEMA, ladder_reader=lambda art: read_ladder(checkpoints, art))
    _outside = PLAN.output_problems()  # every file a job writes lies under results/, logs/, benchmarks/
    if _outside:
        raise ConfigError("the plan would write outside the project's folders:\n  " + "\n  ".join(_outside[:5]))
    # the size guard's limit reaches every job (and the source builds below) through the environment, so
    # changing it reruns nothing
    os.environ[sizing.LIMIT_ENV] = str(memory_limit_mb(config))
    preflight_sources(PLAN)  # every source file read in full before any job (docs/pipeline.md#sources)
except ConfigError as _e:
    sys.stderr.write(f"\n{_e}\n\n")
    raise SystemExit(1)

# The code hashes of the jobs' params, computed here (from the plan below on), are stored once the DAG is
# built in the folder named above, where each job started from here looks up its own instead of parsing
# the package again (docs/pipeline.md#code-hash-store).
onstart:
    provenance.save_code_hashes()


RESULTS = paths.RESULTS
AUTO_DOMAINS = PLAN.auto_domains()  # domains whose ladders a `ladder` checkpoint learns (docs/pipeline.md#auto-ladders)

# Results restored without .snakemake/: Snakemake then decides reruns by modification times alone and
# compares no params (docs/pipeline.md#restoring); say so once.
_meta = Path(".snakemake") / "metadata"
if Path(RESULTS).is_dir() and (not _meta.is_dir() or next(os.scandir(_meta), None) is None):
    sys.stderr.write(
        f"note: {RESULTS}/ exists but .snakemake/metadata is empty: reruns follow modification times only and "
        f"config changes are not seen; `python -m rdabs check {RESULTS}` compares every artifact's recipe with "
        "the config (docs/pipeline.md#restoring)\n"
    )

wildcard_constraints:
    variant="|".join(sorted(PLAN.defined)),
    domain=registry.ID_REGEX,
    subset=paths.SUBSET_REGEX,
