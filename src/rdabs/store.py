"""The HDF5 artifact store: one function to write, one to read, used by every stage.

Every artifact is one HDF5 file whose root attributes carry its provenance:

``stage``, ``variant``, ``domain``, ``artifact_id`` (the path relative to the results root),
``schema_version``, ``params_json`` / ``params_hash`` (the parameters that made it),
``package_version``, ``source_hash`` (the code hash of the job that computed it: the package code
its result can depend on, :func:`rdabs.provenance.source_hash`), ``recipe``
(the hash that identifies what the artifact is made of, :func:`rdabs.pipeline.recipe_hash`),
``inputs_json`` (role -> artifact id, recipe and sha256 of each input file) and ``content_sha256``
(a hash of every dataset and attribute, checked on read so corruption is detected).

Nothing that varies between identical runs is stored (no timestamps, hostnames or absolute paths),
so the same inputs give byte-identical files. Writes are atomic: a temporary file in the same
folder is written, flushed and fsynced, then renamed over the final path.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import h5py
import numpy as np

import rdabs
from rdabs.stage_table import STAGES

SCHEMA_VERSION = 3
"""2: provenance gained ``recipe`` (and each input record its recipe). 3: models are on their enabled
choices: the ``mdp`` artifact stores the choice layout and ``P`` as sparse CSR parts
(:data:`MDP_DATASETS`), and every pair-indexed array of the other stages is indexed by choice.
Artifacts of an older version are rebuilt.
"""

# Per stage that writes artifacts: required datasets (name -> ndim), optional datasets (checked
# where present) and required attributes, from the stage registry.
STAGE_SCHEMAS: dict[str, dict[str, Any]] = {
    name: {"datasets": dict(st.datasets), "optional": dict(st.optional), "attrs": list(st.attrs)}
    for name, st in STAGES.items()
    if st.writes_artifacts
}

PROVENANCE_ATTRS = (
    "stage",
    "variant",
    "domain",
    "artifact_id",
    "schema_version",
    "params_json",
    "params_hash",
    "package_version",
    "source_hash",
    "recipe",
    "inputs_json",
    "content_sha256",
)

RECOVERY = "python -m rdabs check results --fix"
"""The recovery command every :class:`ArtifactError` names (docs/pipeline.md#check)."""


class ArtifactError(RuntimeError):
    """An artifact is missing, unreadable, corrupt, or not what the caller expected.

    The message ends with the recovery command (:data:`RECOVERY`): it removes corrupt, misplaced,
    stale and orphaned artifacts so that the next ``snakemake`` run rebuilds them and their dependants.
    """

    def __init__(self, message: str):
        if RECOVERY not in message:
            message = f"{message}\n  to recover: `{RECOVERY}` (with the run's --configfile), then run snakemake again"
        super().__init__(message)


def canonical_json(obj: Any) -> str:
    """Deterministic JSON (sorted keys, no whitespace) used for params and their hash."""
    return json.dumps(_jsonable(obj), sort_keys=True, separators=(",", ":"), allow_nan=True)


def _jsonable(obj):
    if isinstance(obj, Mapping):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    return obj


def params_hash(params: Mapping) -> str:
    return hashlib.sha256(canonical_json(params).encode()).hexdigest()


def file_sha256(path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 22), b""):
            h.update(chunk)
    return h.hexdigest()


def _flatten(datasets: Mapping, prefix: str = "") -> dict[str, np.ndarray]:
    out = {}
    for k, v in datasets.items():
        name = f"{prefix}{k}"
        if isinstance(v, Mapping):
            out.update(_flatten(v, name + "/"))
        else:
            out[name] = _as_storable(name, v)
    return out


def _as_storable(name, v) -> np.ndarray:
    arr = np.asarray(v)
    if arr.dtype.kind in "US" or (arr.dtype == object and arr.size and isinstance(arr.flat[0], str)):
        arr = (
            np.array([str(s).encode("utf-8") for s in arr.ravel()], dtype="S").reshape(arr.shape)
            if arr.size
            else np.zeros(arr.shape, dtype="S1")
        )
    elif arr.dtype == bool:
        arr = arr.astype(np.uint8)
    elif arr.dtype == object:
        raise ArtifactError(f"dataset {name!r}: cannot store object array")
    return np.ascontiguousarray(arr)


def _attr_value(v):
    if isinstance(v, (bool, np.bool_)):
        return np.uint8(bool(v))
    if isinstance(v, (dict, list, tuple)):
        return canonical_json(v)
    if v is None:
        return "null"
    return v


def _content_hash(datasets: Mapping[str, np.ndarray], attrs: Mapping[str, Any]) -> str:
    h = hashlib.sha256()
    for name in sorted(datasets):
        arr = datasets[name]
        h.update(f"D:{name}:{arr.dtype.str}:{arr.shape};".encode())
        # the array's bytes in C order, without a copy where it is C-contiguous (a d of 8 n^2 bytes)
        h.update(arr.data if arr.flags.c_contiguous and arr.dtype.kind != "O" else arr.tobytes())
    for key in sorted(attrs):
        if key == "content_sha256":
            continue
        h.update(f"A:{key}={_attr_repr(attrs[key])};".encode())
    return h.hexdigest()


def _attr_repr(v) -> str:
    if isinstance(v, bytes):
        v = v.decode()
    if isinstance(v, np.ndarray):
        return repr(v.tolist())
    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, float):
        return float.hex(v)
    return repr(v)


def _artifact_id(path, results_root) -> str:
    """Path of ``path`` relative to the results root, with forward slashes (an id, not a location)."""
    return Path(os.path.relpath(Path(path).resolve(), Path(results_root).resolve())).as_posix()


def input_record(inputs: Mapping[str, Any], results_root) -> dict:
    """Provenance of input artifacts: role -> {artifact id, recipe, sha256 of the file}."""
    rec = {}
    for role, p in sorted(inputs.items()):
        paths = [p] if isinstance(p, (str, os.PathLike)) else list(p)
        entries = [
            {"artifact": _artifact_id(q, results_root), "recipe": _recorded_recipe(q), "sha256": file_sha256(q)}
            for q in paths
        ]
        rec[role] = entries[0] if isinstance(p, (str, os.PathLike)) else entries
    return rec


def _recorded_recipe(path) -> str:
    try:
        return str(read_identity(path).get("recipe", ""))
    except ArtifactError:
        return ""


IDENTITY_ATTRS = ("stage", "variant", "domain", "artifact_id", "recipe", "params_json", "content_sha256")


def read_identity(path) -> dict:
    """The identity attributes (:data:`IDENTITY_ATTRS`, those present) of an artifact, without reading
    its datasets or checking its content hash (cheap: one open and a few attributes)."""
    return read_attrs(path, IDENTITY_ATTRS)


def read_attrs(path, names) -> dict:
    """The attributes ``names`` (those present) of an artifact, without reading its datasets or
    checking its content hash."""
    path = Path(path)
    if not path.exists():
        raise ArtifactError(f"artifact {path}: file does not exist")
    try:
        with h5py.File(path, "r") as f:
            return {k: _decode_attr(f.attrs[k]) for k in names if k in f.attrs}
    except (OSError, RuntimeError, KeyError, ValueError) as e:
        raise ArtifactError(f"artifact {path}: not a readable HDF5 file (truncated or corrupt): {e}") from None


def check_identity(path, expected: Mapping[str, str]) -> None:
    """Raise :class:`ArtifactError` unless the artifact at ``path`` is the one ``expected`` names:
    ``{"id": artifact id, "stage": stage, "recipe": recipe}`` (as :meth:`rdabs.pipeline.Artifact.expect`
    gives them). The recipe covers the variant's choices, the domain, beta and family, the code and the
    inputs, so a fit copied from another variant, beta or domain is caught even when its id was edited."""
    found = read_identity(path)
    wrong = [
        k
        for k, attr in (("id", "artifact_id"), ("stage", "stage"), ("recipe", "recipe"))
        if k in expected and str(found.get(attr, "")) != str(expected[k])
    ]
    if wrong:
        exp = ", ".join(f"{k} {expected[k]}" for k in ("id", "stage", "recipe") if k in expected)
        got = ", ".join(
            f"{k} {found.get(attr, '<none>') or '<none>'}"
            for k, attr in (("id", "artifact_id"), ("stage", "stage"), ("recipe", "recipe"))
        )
        raise ArtifactError(
            f"artifact {path}: not the artifact this job expects ({', '.join(wrong)} differ): "
            f"expected {exp}; found {got}"
        )


def write_artifact(
    path,
    *,
    stage: str,
    variant: str,
    domain: str,
    params: Mapping,
    datasets: Mapping,
    attrs: Mapping | None = None,
    inputs: Mapping | None = None,
    source_hash: str,
    results_root=None,
    artifact_id: str | None = None,
    recipe: str = "",
) -> Path:
    """Write one artifact atomically and return its path.

    ``datasets`` maps names to arrays (a nested mapping becomes an HDF5 group). ``attrs`` are the
    stage's scalar attributes (strings, numbers, bools; lists and dicts are stored as JSON).
    ``inputs`` maps input roles to input artifact paths (recorded by id and sha256).
    ``results_root`` defaults to the folder three levels above ``results/<variant>/...``: it is
    the folder that artifact ids are relative to. ``artifact_id`` overrides the id derived from
    the path (``python -m rdabs verify`` writes a recomputation elsewhere under the original id).
    ``recipe`` is the artifact's recipe as the workflow computed it (``""`` when written outside it).
    """
    path = Path(path)
    if stage not in STAGE_SCHEMAS:
        raise ArtifactError(
            f"write_artifact: {stage!r} is not a stage that writes artifacts; known: {sorted(STAGE_SCHEMAS)}"
        )
    results_root = Path(results_root) if results_root is not None else find_results_root(path, variant)
    flat = _flatten(datasets)
    _check_schema(path, stage, flat, dict(attrs or {}), STAGE_SCHEMAS[stage], writing=True)
    all_attrs: dict[str, Any] = {k: _attr_value(v) for k, v in (attrs or {}).items()}
    all_attrs.update(
        {
            "stage": stage,
            "variant": variant,
            "domain": domain,
            "artifact_id": artifact_id if artifact_id is not None else _artifact_id(path, results_root),
            "schema_version": np.int64(SCHEMA_VERSION),
            "params_json": canonical_json(params),
            "params_hash": params_hash(params),
            "package_version": rdabs.__version__,
            "source_hash": source_hash,
            "recipe": recipe,
            "inputs_json": canonical_json(input_record(inputs or {}, results_root)),
        }
    )
    all_attrs["content_sha256"] = _content_hash(flat, all_attrs)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    remove_stale_temporaries(path)
    try:
        with h5py.File(tmp, "w", track_order=False) as f:
            for name in sorted(flat):
                f.create_dataset(name, data=flat[name], track_times=False)
            for key in sorted(all_attrs):
                f.attrs[key] = all_attrs[key]
            f.flush()
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            tmp.unlink()
        except FileNotFoundError:
            pass
        raise
    return path


def remove_stale_temporaries(path) -> list[Path]:
    """Remove the temporary files an interrupted write of ``path`` left next to it
    (``.<name>.tmp<pid>``, :func:`write_artifact`); returns them. Called by the one job that writes
    ``path`` before it writes, so any such file is a leftover of a killed earlier write of the same
    artifact (Snakemake runs one job per output at a time)."""
    path = Path(path)
    prefix = f".{path.name}.tmp"
    out = []
    try:
        entries = list(os.scandir(path.parent))
    except FileNotFoundError:
        return out
    for e in entries:
        if e.name.startswith(prefix) and e.name[len(prefix) :].isdigit() and int(e.name[len(prefix) :]) != os.getpid():
            try:
                os.unlink(e.path)
                out.append(Path(e.path))
            except FileNotFoundError:
                pass
    return out


def find_results_root(path, variant: str) -> Path:
    """The folder above ``<variant>/`` in ``path`` (``results/`` for ``results/paper/taxi/mdp.h5``)."""
    path = Path(path).resolve()
    for parent in path.parents:
        if parent.name == variant:
            return parent.parent
    return path.parent


@dataclass
class Artifact:
    """An artifact read from disk: datasets (flat names, ``group/name``), attrs, provenance."""

    path: Path
    datasets: dict[str, np.ndarray]
    attrs: dict[str, Any]

    @property
    def stage(self) -> str:
        return self.attrs["stage"]

    @property
    def params(self) -> dict:
        return json.loads(self.attrs["params_json"])

    @property
    def inputs(self) -> dict:
        return json.loads(self.attrs["inputs_json"])

    @property
    def recipe(self) -> str:
        return self.attrs["recipe"]

    def __getitem__(self, name):
        return self.datasets[name]

    def group(self, prefix: str) -> dict[str, np.ndarray]:
        p = prefix.rstrip("/") + "/"
        return {k[len(p) :]: v for k, v in self.datasets.items() if k.startswith(p)}

    def strings(self, name) -> list[str]:
        return [b.decode("utf-8") for b in self.datasets[name].tolist()]


def _decode_attr(v):
    if isinstance(v, bytes):
        return v.decode()
    if isinstance(v, np.generic):
        return v.item()
    return v


def read_artifact(path, stage: str | None = None, *, check_content: bool = True, any_schema: bool = False) -> Artifact:
    """Read an artifact, checking that it is complete, uncorrupted and (optionally) of ``stage``.

    Raises :class:`ArtifactError` naming the file and what is wrong (missing, not HDF5 / truncated,
    no provenance, wrong stage, wrong schema version, missing dataset or attribute, wrong ndim,
    content hash mismatch). ``any_schema`` also accepts artifacts of an earlier schema version
    (to compare values across versions, :func:`compare_artifacts`); the stages never do.
    """
    path = Path(path)
    if not path.exists():
        raise ArtifactError(f"artifact {path}: file does not exist")
    try:
        f = h5py.File(path, "r")
    except OSError as e:
        raise ArtifactError(f"artifact {path}: not a readable HDF5 file (truncated or corrupt): {e}") from None
    try:
        with f:
            attrs = {k: _decode_attr(f.attrs[k]) for k in f.attrs.keys()}
            older = any_schema and int(attrs.get("schema_version", SCHEMA_VERSION)) < SCHEMA_VERSION
            missing = [k for k in PROVENANCE_ATTRS if k not in attrs and not (older and k == "recipe")]
            if missing:
                raise ArtifactError(f"artifact {path}: missing provenance attributes {missing}: not an rdabs artifact")
            if stage is not None and attrs["stage"] != stage:
                raise ArtifactError(f"artifact {path}: is a {attrs['stage']!r} artifact, expected {stage!r}")
            if int(attrs["schema_version"]) != SCHEMA_VERSION and not older:
                raise ArtifactError(
                    f"artifact {path}: schema version {attrs['schema_version']} != supported {SCHEMA_VERSION}; rebuild it"
                )
            datasets: dict[str, np.ndarray] = {}

            def visit(name, obj):
                if isinstance(obj, h5py.Dataset):
                    datasets[name] = obj[()]

            f.visititems(visit)
    except ArtifactError:
        raise
    except (OSError, RuntimeError, KeyError, ValueError) as e:
        raise ArtifactError(f"artifact {path}: unreadable content (truncated or corrupt): {e}") from None
    datasets = {k: (np.asarray(v) if not isinstance(v, np.ndarray) else v) for k, v in datasets.items()}
    if check_content:
        raw_attrs = {k: (np.uint8(v) if isinstance(v, bool) else v) for k, v in attrs.items()}
        if _content_hash(datasets, raw_attrs) != attrs["content_sha256"]:
            raise ArtifactError(f"artifact {path}: content hash mismatch (the file is corrupt or was modified)")
    schema = STAGE_SCHEMAS.get(attrs["stage"])
    if schema is not None and not older:  # an older schema's datasets may have other names
        _check_schema(path, attrs["stage"], datasets, attrs, schema, writing=False)
    return Artifact(path, datasets, attrs)


def _check_schema(path, stage, datasets, attrs, schema, *, writing: bool):
    verb = "cannot write" if writing else "malformed"
    for name, ndim in schema["datasets"].items():
        if name not in datasets:
            raise ArtifactError(f"artifact {path}: {verb} {stage!r} artifact: missing dataset {name!r}")
        if np.asarray(datasets[name]).ndim != ndim:
            raise ArtifactError(
                f"artifact {path}: {verb} {stage!r} artifact: dataset {name!r} has ndim "
                f"{np.asarray(datasets[name]).ndim}, expected {ndim}"
            )
    for name, ndim in schema.get("optional", {}).items():
        if name in datasets and np.asarray(datasets[name]).ndim != ndim:
            raise ArtifactError(
                f"artifact {path}: {verb} {stage!r} artifact: dataset {name!r} has ndim "
                f"{np.asarray(datasets[name]).ndim}, expected {ndim}"
            )
    for key in schema["attrs"]:
        if key not in attrs:
            raise ArtifactError(f"artifact {path}: {verb} {stage!r} artifact: missing attribute {key!r}")


MDP_DATASETS = tuple(STAGES["mdp"].datasets)
"""The datasets of an ``mdp`` artifact: the choice layout (:mod:`rdabs.conventions`) with ``P`` stored
as its CSR parts, and the labels."""


def mdp_datasets(mdp) -> dict:
    """The datasets of the ``mdp`` artifact of :class:`rdabs.model.MDP` ``mdp`` (:data:`MDP_DATASETS`):
    ``P`` as its canonical CSR parts ``P_indptr`` ``(n+1,)``, ``P_indices`` and ``P_data`` ``(nnz,)``,
    so the file grows with the number of transitions."""
    out = {
        "row_groups": np.asarray(mdp.row_groups, dtype=np.int64),
        "choice_action": np.asarray(mdp.choice_action, dtype=np.int64),
        "P_indptr": np.asarray(mdp.P.indptr, dtype=np.int64),
        "P_indices": np.asarray(mdp.P.indices, dtype=np.int64),
        "P_data": np.asarray(mdp.P.data, dtype=np.float64),
        "R": np.asarray(mdp.R, dtype=np.float64),
        "state_labels": list(mdp.state_labels),
        "action_names": list(mdp.action_names),
    }
    return {k: out[k] for k in MDP_DATASETS}


def mdp_attrs(mdp) -> dict:
    """The size attributes of an ``mdp`` artifact (``gamma``, ``n_states``, ``n_actions`` the number
    of action labels, ``n_choices``, ``n_transitions``)."""
    return {
        "gamma": float(mdp.gamma),
        "n_states": int(mdp.n_states),
        "n_actions": int(mdp.n_actions),
        "n_choices": int(mdp.n_choices),
        "n_transitions": int(mdp.n_transitions),
    }


def load_mdp(path):
    """Read an ``mdp`` artifact and return a validated :class:`rdabs.model.MDP`.

    ``P`` is rebuilt from its stored CSR parts exactly as written (no re-canonicalisation: a stored
    matrix that is not canonical is an error), then the whole convention is checked
    (:func:`rdabs.conventions.validate_mdp`).
    """
    from rdabs.conventions import MDPValidationError, csr_from_parts, validate_mdp
    from rdabs.model import MDP

    art = read_artifact(path, "mdp")
    where = f"artifact {path}"
    try:
        S = art["row_groups"].size - 1
        P = csr_from_parts(art["P_indptr"], art["P_indices"], art["P_data"], S)
        actions = tuple(art.strings("action_names"))
        validate_mdp(
            P,
            art["R"],
            art.attrs["gamma"],
            art["row_groups"],
            art["choice_action"],
            n_actions=len(actions),
            where=where,
        )
    except (MDPValidationError, ValueError) as e:
        raise ArtifactError(str(e) if str(e).startswith(where) else f"{where}: {e}") from None
    meta = json.loads(art.attrs.get("meta_json", "{}"))
    try:
        return MDP(
            art.attrs["domain"],
            P,
            art["R"],
            float(art.attrs["gamma"]),
            tuple(art.strings("state_labels")),
            actions,
            meta,
            row_groups=art["row_groups"],
            choice_action=art["choice_action"],
        )
    except ValueError as e:
        raise ArtifactError(f"{where}: {e}") from None


# ----------------------------------------------------------------------------------------------
# the quotient artifact and the metric on the quotient (docs/method.md#quotient-stage)
# ----------------------------------------------------------------------------------------------


def quotient_datasets(q) -> dict:
    """The datasets of the ``quotient`` artifact of :class:`rdabs.quotient.Quotient` ``q``: the maps
    ``state_class`` ``(S,)``, ``choice_class`` ``(n,)``, ``representative_state`` ``(S_q,)``,
    ``representative_choice`` ``(n_q,)``, ``class_sizes`` ``(S_q,)``, ``choice_weights`` ``(n_q,)``,
    the model's ``original_row_groups`` ``(S+1,)`` and the quotient model on the choice layout
    (``row_groups`` ``(S_q+1,)``, ``choice_action`` ``(n_q,)``, ``P`` as CSR parts as in the ``mdp``
    artifact, ``R`` ``(n_q,)``)."""
    maps = ("state_class", "choice_class", "representative_state", "representative_choice", "class_sizes")
    layout = ("choice_weights", "original_row_groups", "row_groups", "choice_action")
    out = {k: np.asarray(getattr(q, k), dtype=np.int64) for k in maps + layout}
    out["P_indptr"] = np.asarray(q.P.indptr, dtype=np.int64)
    out["P_indices"] = np.asarray(q.P.indices, dtype=np.int64)
    out["P_data"] = np.asarray(q.P.data, dtype=np.float64)
    out["R"] = np.asarray(q.R, dtype=np.float64)
    return out


def load_quotient(path):
    """Read a ``quotient`` artifact: ``(q, attrs)`` with ``q`` the :class:`rdabs.quotient.Quotient`
    it stores (its class lists rebuilt from ``state_class``) and ``attrs`` the artifact's attributes
    (``gamma``, ``trivial``, the sizes, defects and ``atol``)."""
    from rdabs.conventions import csr_from_parts
    from rdabs.quotient import Quotient

    art = read_artifact(path, "quotient")
    try:
        cls = art["state_class"]
        P = csr_from_parts(art["P_indptr"], art["P_indices"], art["P_data"], art["row_groups"].size - 1)
        sizes = art["class_sizes"]
        q = Quotient(
            row_groups=art["row_groups"],
            choice_action=art["choice_action"],
            P=P,
            R=art["R"],
            state_class=cls,
            choice_class=art["choice_class"],
            representative_state=art["representative_state"],
            representative_choice=art["representative_choice"],
            class_sizes=sizes,
            class_ptr=np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64),
            class_members=np.argsort(cls, kind="stable").astype(np.int64),
            original_row_groups=art["original_row_groups"],
            defect_reward=float(art.attrs["defect_reward"]),
            defect_mass=float(art.attrs["defect_mass"]),
        )
    except (ValueError, IndexError) as e:
        raise ArtifactError(f"artifact {path}: malformed quotient: {e}") from None
    return q, art.attrs


METRIC_PAIR_DATASETS = ("d",)
"""Datasets of a ``metric`` artifact indexed by pairs of choices ``(n, n)`` (``(n_q, n_q)`` on the quotient)."""
METRIC_STATE_DATASETS = ("rho", "rho_ground", "state_hausdorff")
"""Datasets of a ``metric`` artifact indexed by pairs of states ``(S, S)`` (``(S_q, S_q)`` on the quotient)."""


def read_metric_quotient(path, *, check_content: bool = True) -> Artifact:
    """A ``metric`` artifact as stored: on a non-trivial quotient (attribute ``on_quotient``) ``d`` is
    ``(n_q, n_q)`` and ``rho``, ``rho_ground``, ``state_hausdorff`` are ``(S_q, S_q)``, with the maps
    ``choice_class`` ``(n,)`` and ``state_class`` ``(S,)``; otherwise every array is on the model
    (docs/method.md#quotient-stage)."""
    return read_artifact(path, "metric", check_content=check_content)


def lift_metric(art: Artifact, *, lazy: bool = False) -> Artifact:
    """The metric artifact ``art`` (:func:`read_metric_quotient`) in original pairs: ``d[x, y] =
    d_q[choice_class[x], choice_class[y]]`` ``(n, n)`` and every state matrix ``M[s, u] =
    M_q[state_class[s], state_class[u]]`` ``(S, S)`` (docs/method.md#quotient-lifting); ``art``
    itself when it is not on a quotient. The quotient-level maps are dropped from the result.
    ``lazy``: each lifted matrix is a :class:`rdabs.lifted.LiftedMatrix` (the quotient
    matrix and its map, read as the lift without forming it; docs/method.md#class-level-readers)."""
    if not art.attrs.get("on_quotient", False):
        return art
    from rdabs.lifted import LiftedMatrix

    cc, sc = art["choice_class"], art["state_class"]
    out = {k: v for k, v in art.datasets.items() if k not in ("choice_class", "state_class")}
    for keys, c in ((METRIC_PAIR_DATASETS, cc), (METRIC_STATE_DATASETS, sc)):
        for k in keys:
            out[k] = LiftedMatrix(art[k], c) if lazy else art[k][np.ix_(c, c)]
    return Artifact(art.path, out, dict(art.attrs))


def read_metric(path, *, check_content: bool = True, lazy: bool = False) -> Artifact:
    """A ``metric`` artifact in original pairs, lifted from the quotient where it was computed there
    (:func:`lift_metric`): ``d`` ``(n, n)``, ``rho``, ``rho_ground``, ``state_hausdorff`` ``(S, S)``,
    ``changes`` and the attributes as stored. Every consumer of the metric reads it this way;
    ``lazy=True`` (planning, the baselines) gives the lifted matrices as
    :class:`rdabs.lifted.LiftedMatrix` (arrays when the metric is not on a quotient)."""
    return lift_metric(read_metric_quotient(path, check_content=check_content), lazy=lazy)


# ----------------------------------------------------------------------------------------------
# comparing artifacts by value (verify, and checks that a change moved no number)
# ----------------------------------------------------------------------------------------------

COMPARE_RTOL = 1e-10
"""Default relative tolerance of :func:`compare_artifacts` for floating-point values."""


@dataclass
class Comparison:
    """Outcome of :func:`compare_artifacts`.

    ``status`` is ``"bytes"`` (the files are identical), ``"within"`` (every dataset and
    non-provenance attribute agrees: integers, strings and booleans exactly, floats within
    ``rtol``) or ``"differ"``. ``max_abs`` / ``max_rel`` are the largest float differences seen
    (absolute, and relative to the scale of the array they occur in); ``first`` names the first
    differing dataset or attribute and how it differs; ``differences`` lists all of them.
    """

    status: str
    rtol: float
    max_abs: float = 0.0
    max_rel: float = 0.0
    first: str = ""
    differences: list = field(default_factory=list)

    @property
    def match(self) -> bool:
        return self.status != "differ"

    def summary(self) -> str:
        if self.status == "bytes":
            return "MATCH (bytes)"
        if self.status == "within":
            return f"MATCH (within {self.rtol:g}; max difference {self.max_abs:.3g}, relative {self.max_rel:.3g})"
        return f"DIFFER ({self.first})"


def floats_close(a: np.ndarray, b: np.ndarray, rtol: float) -> tuple[bool, float, float]:
    """Floats agree when ``|a - b| <= rtol * scale`` elementwise, ``scale = max(|a|, |b|)`` over the
    whole array (so entries far below the array's scale, e.g. 1e-300 encoder masses, are compared
    at the array's precision); NaN matches NaN and infinities must be equal."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    nan_a, nan_b = np.isnan(a), np.isnan(b)
    if not np.array_equal(nan_a, nan_b):
        return False, float("inf"), float("inf")
    inf = np.isinf(a) | np.isinf(b)
    if not np.array_equal(a[inf], b[inf]):
        return False, float("inf"), float("inf")
    ok = ~(nan_a | inf)
    if not ok.any():
        return True, 0.0, 0.0
    diff = np.abs(a[ok] - b[ok])
    scale = max(float(np.max(np.abs(a[ok]))), float(np.max(np.abs(b[ok]))))
    max_abs = float(diff.max())
    max_rel = max_abs / scale if scale > 0 else 0.0
    return bool(max_abs <= rtol * scale), max_abs, max_rel


def _compare_values(name: str, a, b, rtol: float, out: Comparison) -> None:
    """Compare two values (arrays, scalars, or JSON-decoded structures) into ``out``."""
    if isinstance(a, Mapping) and isinstance(b, Mapping):
        if set(a) != set(b):
            out.differences.append(f"{name}: keys differ ({sorted(set(a) ^ set(b))})")
            return
        for k in sorted(a):
            _compare_values(f"{name}.{k}", a[k], b[k], rtol, out)
        return
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        if len(a) != len(b):
            out.differences.append(f"{name}: lengths differ ({len(a)} vs {len(b)})")
            return
        if all(isinstance(v, (int, float, bool)) or v is None for v in list(a) + list(b)):
            a = np.array([np.nan if v is None else v for v in a])
            b = np.array([np.nan if v is None else v for v in b])
        else:
            for i, (x, y) in enumerate(zip(a, b)):
                _compare_values(f"{name}[{i}]", x, y, rtol, out)
            return
    a_arr, b_arr = np.asarray(a), np.asarray(b)
    if a_arr.shape != b_arr.shape:
        out.differences.append(f"{name}: shapes differ ({a_arr.shape} vs {b_arr.shape})")
        return
    kinds = {a_arr.dtype.kind, b_arr.dtype.kind}
    if kinds <= {"f", "i", "u", "b"} and "f" in kinds:
        ok, mabs, mrel = floats_close(a_arr, b_arr, rtol)
        out.max_abs, out.max_rel = max(out.max_abs, mabs), max(out.max_rel, mrel)
        if not ok:
            out.differences.append(f"{name}: floats differ (max |difference| {mabs:.3g}, relative {mrel:.3g})")
    elif not np.array_equal(a_arr, b_arr):
        out.differences.append(f"{name}: values differ (integers, strings or flags must be equal)")


def compare_artifacts(
    path_a,
    path_b,
    *,
    rtol: float = COMPARE_RTOL,
    renames: Mapping[str, str] | None = None,
    ignore_attrs=PROVENANCE_ATTRS,
) -> Comparison:
    """Compare two artifacts: bytes first, then every dataset and attribute by value.

    Integers, strings and flags must be equal; floats must agree to ``rtol`` relative to the scale
    of their array (:func:`floats_close`); JSON attributes are decoded and compared the same way,
    entry by entry. Attributes in ``ignore_attrs`` (by default the provenance, which names the
    place and the code that made the file) are not compared. ``renames`` maps dataset names of
    ``path_a`` to their names in ``path_b`` (to compare across a renaming). Both files are read
    with :func:`read_artifact`, so a corrupt file raises :class:`ArtifactError`.
    """
    if file_sha256(path_a) == file_sha256(path_b):
        return Comparison("bytes", rtol)
    a, b = read_artifact(path_a, any_schema=True), read_artifact(path_b, any_schema=True)
    out = Comparison("within", rtol)
    renames = dict(renames or {})
    names_a = {renames.get(k, k): k for k in a.datasets}
    if set(names_a) != set(b.datasets):
        out.differences.append(
            f"datasets differ: only in first {sorted(set(names_a) - set(b.datasets))}, "
            f"only in second {sorted(set(b.datasets) - set(names_a))}"
        )
    for name in sorted(set(names_a) & set(b.datasets)):
        _compare_values(f"dataset {name}", a.datasets[names_a[name]], b.datasets[name], rtol, out)
    keys_a = set(a.attrs) - set(ignore_attrs)
    keys_b = set(b.attrs) - set(ignore_attrs)
    if keys_a != keys_b:
        out.differences.append(f"attributes differ: {sorted(keys_a ^ keys_b)}")
    for key in sorted(keys_a & keys_b):
        va, vb = a.attrs[key], b.attrs[key]
        if key.endswith("_json"):
            va, vb = json.loads(va), json.loads(vb)
        _compare_values(f"attribute {key}", va, vb, rtol, out)
    if out.differences:
        out.status = "differ"
        out.first = out.differences[0]
    return out
