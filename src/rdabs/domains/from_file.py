"""MDPs from ``.npz`` or ``.h5`` files holding the arrays of :mod:`rdabs.conventions`.

A source ``spec = {"path": "mdps/mine.npz"}`` (schema: ``from_file.schema.yaml`` next to this
module; a relative path is relative to the working directory, which for a pipeline run is the
workflow's root). The file holds named arrays (``.npz``: the members of the archive, written by
``numpy.savez`` or :func:`write_mdp_file`; ``.h5`` / ``.hdf5``: the datasets at the root):

* transitions, one of
    - dense ``P``: ``(S, A, S)`` real, ``P[s, a, s2] = P(s2 | s, a)``;
    - sparse triplets ``s``, ``a``, ``s2`` (1-D integer), ``p`` (1-D real, same length) and the
      integer scalars ``n_states``, ``n_actions``: ``P[s[k], a[k], s2[k]] = p[k]``, every other
      entry 0; a triplet ``(s, a, s2)`` may appear once.
* ``R``: ``(S, A)`` expected reward, or ``(S, A, S)`` reward of each transition, in which case
  ``R(s, a) = sum_s2 P(s2 | s, a) R(s, a, s2)``.
* optional: ``gamma`` (real scalar; in ``.h5`` also a root attribute; the ``gamma`` argument of
  :func:`build` overrides it when given, and one of the two must exist), ``state_labels``
  (``S`` strings), ``action_names`` (``A`` strings), ``enabled`` (``(S, A)`` bool or 0/1 mask,
  see :class:`rdabs.domains.MDP`). Defaults: labels ``s0, s1, ...``, names ``a0, a1, ...``, every
  action enabled.

Any other array is an error (so is an object array; ``.h5`` root attributes other than ``gamma``
are ignored, so an ``mdp.h5`` artifact of the pipeline reads as a file too). Probabilities must be
finite, non-negative, and every row ``(s, a)`` must sum to 1 within ``1e-12`` absolute
(:data:`rdabs.conventions.STOCHASTIC_ATOL`); nothing is renormalised. Rewards must be finite;
the ``gamma`` used must be in ``[0, 1)``. Terminal states are whatever the file says (no
conversion). Every error raises ``ValueError`` naming the domain, the file and the problem.

:func:`write_mdp_file` writes such a file (dense or sparse, byte-identical for identical input);
:func:`random_sparse_mdp` is a seeded generator of random sparse MDPs for examples.
"""

from __future__ import annotations

import io
import os
import zipfile
from pathlib import Path

import numpy as np

from rdabs.conventions import STOCHASTIC_ATOL
from rdabs.domains.source_spec import fail, spec_problems

SOURCE = "file"
DEFAULTS: dict = {}
SUFFIXES = (".npz", ".h5", ".hdf5")
DENSE = ("P",)
SPARSE = ("s", "a", "s2", "p", "n_states", "n_actions")
OPTIONAL = ("gamma", "state_labels", "action_names", "enabled")
ALLOWED = frozenset(DENSE + SPARSE + ("R",) + OPTIONAL)
_ZIP_DATE = (1980, 1, 1, 0, 0, 0)


def _suffix(path: Path) -> str:
    return path.suffix.lower()


def _names(path: Path) -> list[str]:
    """Array names in the file, without reading any data."""
    if _suffix(path) == ".npz":
        with zipfile.ZipFile(path) as z:
            return sorted(n[: -len(".npy")] if n.endswith(".npy") else n for n in z.namelist())
    import h5py

    with h5py.File(path, "r") as f:
        return sorted(f.keys())


def _layout_problems(names: list[str]) -> list[str]:
    """Missing and extra arrays (a description of each problem, without the file name)."""
    out = []
    present = set(names)
    extra = sorted(present - ALLOWED)
    if extra:
        out.append(f"unexpected array(s) {extra}; allowed: {sorted(ALLOWED)}")
    sparse_given = sorted(present & set(SPARSE))
    if "P" in present and sparse_given:
        out.append(f"both dense P and sparse triplet arrays {sparse_given}: give one of the two")
    elif "P" not in present:
        if not sparse_given:
            out.append(f"missing transitions: give dense P or the sparse arrays {list(SPARSE)}")
        else:
            missing = [k for k in SPARSE if k not in present]
            if missing:
                out.append(f"sparse transitions incomplete: missing array(s) {missing}")
    if "R" not in present:
        out.append("missing array 'R' (rewards, (S, A) or (S, A, S))")
    return out


def resolve_path(path) -> Path:
    """The file that ``path`` names (``~`` expanded; relative paths stay relative to the working
    directory)."""
    return Path(os.path.expanduser(str(path)))


def _resolve(spec: dict) -> Path:
    return resolve_path(spec["path"])


def check(spec: dict) -> list[str]:
    """Problems of ``spec`` found without building: bad keys, a missing or unsupported file, an
    unreadable file, missing or extra arrays (the archive directory / root group is listed, no
    array is read)."""
    problems = spec_problems(spec, SOURCE)
    if problems:
        return problems
    path = _resolve(spec)
    if not path.exists():
        return [f"file {str(path)!r}: does not exist"]
    if not path.is_file():
        return [f"file {str(path)!r}: is not a regular file"]
    if _suffix(path) not in SUFFIXES:
        return [f"file {str(path)!r}: unsupported file type {path.suffix!r}; expected one of {list(SUFFIXES)}"]
    try:
        names = _names(path)
    except Exception as e:  # zipfile.BadZipFile, OSError from h5py, ...
        return [f"file {str(path)!r}: unreadable (truncated or corrupt): {type(e).__name__}: {e}"]
    return [f"file {str(path)!r}: {p}" for p in _layout_problems(names)]


def shape(spec: dict) -> tuple[int, int] | None:
    """``(S, A)`` of the file's MDP read from array headers only (no transition is loaded): the
    shape of dense ``P``, or the scalars ``n_states`` and ``n_actions``. ``None`` when the file
    cannot be read or the header does not give both (:func:`check` and :func:`build` name the
    problem)."""
    if spec_problems(spec, SOURCE):
        return None
    path = _resolve(spec)
    try:
        if _suffix(path) == ".npz":
            with zipfile.ZipFile(path) as z:
                names = set(z.namelist())
                if "P.npy" in names:
                    with z.open("P.npy") as fh:
                        major, _ = np.lib.format.read_magic(fh)
                        read = (
                            np.lib.format.read_array_header_1_0 if major == 1 else np.lib.format.read_array_header_2_0
                        )
                        dims = read(fh)[0]
                    return (int(dims[0]), int(dims[1])) if len(dims) == 3 else None
                with np.load(path, allow_pickle=False) as arrays:
                    return int(arrays["n_states"].reshape(-1)[0]), int(arrays["n_actions"].reshape(-1)[0])
        import h5py

        with h5py.File(path, "r") as f:
            if "P" in f:
                dims = f["P"].shape
                return (int(dims[0]), int(dims[1])) if len(dims) == 3 else None
            return int(np.reshape(f["n_states"][()], -1)[0]), int(np.reshape(f["n_actions"][()], -1)[0])
    except Exception:  # malformed headers: left to build(), which names the problem
        return None


def has_grid(spec: dict) -> bool:
    """Whether the file's ``state_labels`` carry grid tokens (:mod:`rdabs.domains.labels`); reads
    that array only. False without labels or when the file cannot be read."""
    from rdabs.domains.labels import grid_cell

    if spec_problems(spec, SOURCE):
        return False
    path = _resolve(spec)
    try:
        if _suffix(path) == ".npz":
            with np.load(path, allow_pickle=False) as arrays:
                labels = arrays["state_labels"] if "state_labels" in arrays.files else None
        else:
            import h5py

            with h5py.File(path, "r") as f:
                labels = f["state_labels"][()] if "state_labels" in f else None
        if labels is None:
            return False
        return any(grid_cell(v.decode() if isinstance(v, bytes) else str(v)) is not None for v in labels)
    except Exception:  # check() and build() name the problem
        return False


def _read(path: Path, name: str) -> tuple[dict[str, np.ndarray], float | None]:
    """All arrays of the file, and gamma from an h5 root attribute (or ``None``)."""
    if _suffix(path) == ".npz":
        try:
            with np.load(path, allow_pickle=False) as z:
                return {k: np.asarray(z[k]) for k in z.files}, None
        except ValueError as e:
            if "allow_pickle" in str(e):
                raise fail(name, "holds an object (pickled) array; store strings as a str array", file=path) from None
            raise fail(name, f"unreadable (truncated or corrupt): {e}", file=path) from None
        except Exception as e:
            raise fail(name, f"unreadable (truncated or corrupt): {type(e).__name__}: {e}", file=path) from None
    import h5py

    try:
        with h5py.File(path, "r") as f:
            arrays = {}
            for k in f.keys():
                obj = f[k]
                if not isinstance(obj, h5py.Dataset):
                    raise fail(name, f"{k!r} is an HDF5 group, expected a dataset at the root", file=path)
                arrays[k] = np.asarray(obj[()])
            gamma = f.attrs["gamma"] if "gamma" in f.attrs else None
    except ValueError:
        raise
    except Exception as e:
        raise fail(name, f"unreadable (truncated or corrupt): {type(e).__name__}: {e}", file=path) from None
    return arrays, gamma


def _real(name, path, key, arr, ndim_desc) -> np.ndarray:
    if arr.dtype.kind not in "iuf":
        raise fail(name, f"array {key!r} must be real numbers {ndim_desc}, got dtype {arr.dtype}", file=path)
    return arr.astype(np.float64)


def _first(mask) -> tuple[int, ...]:
    return tuple(int(i) for i in np.argwhere(mask)[0])


def _strings(name, path, key, arr, n, what) -> tuple[str, ...]:
    if arr.ndim != 1 or arr.shape[0] != n:
        raise fail(name, f"array {key!r} must hold {n} strings ({what}), got shape {arr.shape}", file=path)
    if arr.dtype.kind == "U":
        return tuple(str(v) for v in arr)
    if arr.dtype.kind == "S" or (arr.dtype.kind == "O" and all(isinstance(v, (bytes, str)) for v in arr)):
        return tuple(v.decode("utf-8") if isinstance(v, bytes) else str(v) for v in arr)
    raise fail(name, f"array {key!r} must hold strings, got dtype {arr.dtype}", file=path)


def _scalar(name, path, key, arr, kinds, what):
    arr = np.asarray(arr)
    if arr.size != 1 or arr.ndim > 1 or arr.dtype.kind not in kinds:
        raise fail(name, f"array {key!r} must be {what}, got dtype {arr.dtype} shape {arr.shape}", file=path)
    return arr.reshape(()).item()


def _transitions(name, path, arrays) -> np.ndarray:
    if "P" in arrays:
        P = arrays["P"]
        if P.ndim != 3 or P.shape[0] != P.shape[2] or 0 in P.shape:
            raise fail(name, f"array 'P' must have shape (S, A, S) with S, A >= 1, got {P.shape}", file=path)
        P = _real(name, path, "P", P, "(S, A, S)")
        bad = ~np.isfinite(P)
        if bad.any():
            idx = _first(bad)
            raise fail(name, f"P{list(idx)} is not finite: {float(P[idx])!r}", file=path)
        bad = P < 0
        if bad.any():
            idx = _first(bad)
            raise fail(name, f"negative probability P{list(idx)} = {float(P[idx])!r}", file=path)
        return P
    S = _scalar(name, path, "n_states", arrays["n_states"], "iu", "an integer scalar")
    A = _scalar(name, path, "n_actions", arrays["n_actions"], "iu", "an integer scalar")
    if S < 1 or A < 1:
        raise fail(name, f"n_states and n_actions must be >= 1, got {S} and {A}", file=path)
    idx = {}
    for key in ("s", "a", "s2"):
        v = arrays[key]
        if v.ndim != 1 or v.dtype.kind not in "iu":
            raise fail(
                name, f"array {key!r} must be a 1-D integer array, got dtype {v.dtype} shape {v.shape}", file=path
            )
        idx[key] = v.astype(np.int64)
    p = arrays["p"]
    if p.ndim != 1:
        raise fail(name, f"array 'p' must be 1-D, got shape {p.shape}", file=path)
    p = _real(name, path, "p", p, "(1-D)")
    lengths = {k: len(v) for k, v in {**idx, "p": p}.items()}
    if len(set(lengths.values())) != 1:
        raise fail(name, f"triplet arrays s, a, s2, p must have the same length, got {lengths}", file=path)
    for key, bound in (("s", S), ("a", A), ("s2", S)):
        bad = (idx[key] < 0) | (idx[key] >= bound)
        if bad.any():
            k = int(np.flatnonzero(bad)[0])
            raise fail(
                name,
                f"triplet {k}: {key} = {int(idx[key][k])} out of range 0..{bound - 1} ({int(bad.sum())} such triplets)",
                file=path,
            )
    bad = ~np.isfinite(p)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        raise fail(name, f"triplet {k}: p = {float(p[k])!r} is not finite", file=path)
    bad = p < 0
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        raise fail(name, f"triplet {k}: negative probability p = {float(p[k])!r}", file=path)
    flat = (idx["s"] * A + idx["a"]) * S + idx["s2"]
    uniq, first, counts = np.unique(flat, return_index=True, return_counts=True)
    if (counts > 1).any():
        j = int(np.flatnonzero(counts > 1)[0])
        k = int(first[j])
        raise fail(
            name,
            f"triplet (s, a, s2) = ({int(idx['s'][k])}, {int(idx['a'][k])}, {int(idx['s2'][k])}) appears "
            f"{int(counts[j])} times ({int((counts > 1).sum())} duplicated triplets); each may appear once",
            file=path,
        )
    P = np.zeros((S, A, S))
    P[idx["s"], idx["a"], idx["s2"]] = p
    return P


def build(spec: dict, *, name: str, gamma: float | None):
    """The MDP stored in the file ``spec["path"]`` (format: module docstring).

    ``gamma`` overrides the file's ``gamma`` when not ``None``. Raises ``ValueError`` naming the
    domain, the file and the problem.
    """
    from rdabs.model import MDP
    from rdabs.store import file_sha256

    problems = check(spec)
    if problems:
        raise fail(name, "; ".join(problems))
    path = _resolve(spec)
    arrays, gamma_attr = _read(path, name)
    layout = _layout_problems(sorted(arrays))
    if layout:
        raise fail(name, "; ".join(layout), file=path)
    P = _transitions(name, path, arrays)
    S, A = P.shape[0], P.shape[1]
    sums = P.sum(axis=2)
    bad = np.abs(sums - 1.0) > STOCHASTIC_ATOL
    if bad.any():
        s, a = _first(bad)
        raise fail(
            name,
            f"row (s, a) = ({s}, {a}) of P sums to {float(sums[s, a])!r}, not 1 (tolerance {STOCHASTIC_ATOL:g} absolute; "
            f"{int(bad.sum())} such rows; rows are not renormalised)",
            file=path,
        )
    R = arrays["R"]
    if R.shape not in ((S, A), (S, A, S)):
        raise fail(
            name, f"array 'R' must have shape (S, A) = {(S, A)} or (S, A, S) = {(S, A, S)}, got {R.shape}", file=path
        )
    R = _real(name, path, "R", R, "(S, A) or (S, A, S)")
    bad = ~np.isfinite(R)
    if bad.any():
        idx = _first(bad)
        raise fail(name, f"R{list(idx)} is not finite: {float(R[idx])!r}", file=path)
    reward_rule = "R(s, a) as given"
    if R.ndim == 3:
        R = (P * R).sum(axis=2)
        reward_rule = "R(s, a) = sum_s2 P(s2 | s, a) R(s, a, s2) from the file's (S, A, S) rewards"
    file_gamma = None
    if "gamma" in arrays:
        file_gamma = _scalar(name, path, "gamma", arrays["gamma"], "iuf", "a real scalar")
    elif gamma_attr is not None:
        file_gamma = _scalar(name, path, "gamma", np.asarray(gamma_attr), "iuf", "a real scalar (root attribute)")
    if gamma is not None:
        used, gamma_from = (
            float(gamma),
            "the gamma argument (config), overriding the file"
            if file_gamma is not None
            else "the gamma argument (config)",
        )
    elif file_gamma is not None:
        used, gamma_from = float(file_gamma), "the file"
    else:
        raise fail(name, "no gamma: the file has none and none was given", file=path)
    if not (np.isfinite(used) and 0.0 <= used < 1.0):
        raise fail(name, f"gamma = {used!r} (from {gamma_from}) is outside [0, 1)", file=path)
    labels = (
        _strings(name, path, "state_labels", arrays["state_labels"], S, "one per state")
        if "state_labels" in arrays
        else tuple(f"s{i}" for i in range(S))
    )
    actions = (
        _strings(name, path, "action_names", arrays["action_names"], A, "one per action")
        if "action_names" in arrays
        else tuple(f"a{i}" for i in range(A))
    )
    enabled = None
    if "enabled" in arrays:
        e = arrays["enabled"]
        if e.shape != (S, A) or e.dtype.kind not in "biu" or not np.isin(e, (0, 1)).all():
            raise fail(
                name,
                f"array 'enabled' must be an (S, A) = {(S, A)} bool or 0/1 mask, got dtype {e.dtype} shape {e.shape}",
                file=path,
            )
        enabled = e.astype(bool)
    meta = {
        "source": "file",
        "path": str(spec["path"]),
        "sha256": file_sha256(path),
        "format": f"{_suffix(path)[1:]} {'dense P' if 'P' in arrays else 'sparse triplets'}",
        "reward": reward_rule,
        "gamma_from": gamma_from,
        "terminals": "as in the file (no conversion)",
        "disabled_actions": "from the file's 'enabled' mask"
        if enabled is not None
        else "none: every action is enabled",
    }
    try:
        return MDP(name, P, R, used, labels, actions, meta, enabled=enabled)
    except ValueError as e:
        raise fail(name, str(e), file=path) from None


def _npy_bytes(arr: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.lib.format.write_array(buf, np.ascontiguousarray(arr), allow_pickle=False)
    return buf.getvalue()


def write_mdp_file(
    path,
    P,
    R,
    gamma: float | None,
    *,
    state_labels=None,
    action_names=None,
    enabled=None,
    sparse: bool = False,
) -> Path:
    """Write an MDP file that :func:`build` reads (``.npz`` or ``.h5`` by the suffix of ``path``).

    ``P`` is the dense ``(S, A, S)`` array and ``R`` the ``(S, A)`` expected reward (validated with
    :func:`rdabs.conventions.validate_mdp` first; ``gamma=None`` writes no gamma). ``sparse=True``
    stores the nonzero entries of ``P`` as triplets in ``(s, a, s2)`` order. The write is atomic
    (temporary file, then rename) and deterministic (fixed zip timestamps, no HDF5 times), so the
    same arguments give the same bytes.
    """
    from rdabs.conventions import validate_mdp

    path = Path(path)
    if _suffix(path) not in SUFFIXES:
        raise ValueError(f"write_mdp_file: {str(path)!r} must end in one of {list(SUFFIXES)}")
    P = np.asarray(P, dtype=np.float64)
    R = np.asarray(R, dtype=np.float64)
    validate_mdp(P, R, 0.0 if gamma is None else gamma, where=f"write_mdp_file({str(path)!r})")
    S, A = P.shape[0], P.shape[1]
    arrays: dict[str, np.ndarray] = {"R": R}
    if sparse:
        s, a, s2 = np.nonzero(P)
        arrays.update(
            s=s.astype(np.int64),
            a=a.astype(np.int64),
            s2=s2.astype(np.int64),
            p=P[s, a, s2],
            n_states=np.asarray(S, dtype=np.int64),
            n_actions=np.asarray(A, dtype=np.int64),
        )
    else:
        arrays["P"] = P
    if gamma is not None:
        arrays["gamma"] = np.asarray(float(gamma))
    for key, vals, n in (("state_labels", state_labels, S), ("action_names", action_names, A)):
        if vals is not None:
            vals = [str(v) for v in vals]
            if len(vals) != n:
                raise ValueError(f"write_mdp_file: {key} has {len(vals)} entries, expected {n}")
            arrays[key] = np.array(vals, dtype=str)
    if enabled is not None:
        e = np.asarray(enabled, dtype=bool)
        if e.shape != (S, A):
            raise ValueError(f"write_mdp_file: enabled must have shape {(S, A)}, got {e.shape}")
        arrays["enabled"] = e
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    try:
        if _suffix(path) == ".npz":
            with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_STORED) as z:
                for key in sorted(arrays):
                    info = zipfile.ZipInfo(f"{key}.npy", date_time=_ZIP_DATE)
                    info.external_attr = 0o644 << 16
                    z.writestr(info, _npy_bytes(arrays[key]))
        else:
            import h5py

            with h5py.File(tmp, "w", track_order=False) as f:
                for key in sorted(arrays):
                    v = arrays[key]
                    if v.dtype.kind == "U":
                        v = np.array([x.encode("utf-8") for x in v], dtype="S")
                    f.create_dataset(key, data=v, track_times=False)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def random_sparse_mdp(
    n_states: int, n_actions: int, n_successors: int, seed: int, *, gamma: float = 0.95, name: str | None = None
):
    """A random sparse MDP, reproducible from ``seed``.

    With ``rng = numpy.random.default_rng(seed)``: first ``R = rng.uniform(0, 1, (S, A))``; then,
    for each pair in pair order ``x = s * A + a``, ``n_successors`` distinct successors drawn
    uniformly without replacement (``rng.choice(S, n_successors, replace=False)``) and their
    probabilities from a flat Dirichlet (``rng.dirichlet(ones(n_successors))``). The stream is that
    of NumPy's ``Generator`` (version recorded in ``meta``).
    """
    from rdabs.model import MDP

    for key, v in (("n_states", n_states), ("n_actions", n_actions), ("n_successors", n_successors)):
        if int(v) != v or v < 1:
            raise ValueError(f"random_sparse_mdp: {key} must be an integer >= 1, got {v!r}")
    S, A, k = int(n_states), int(n_actions), int(n_successors)
    if k > S:
        raise ValueError(f"random_sparse_mdp: n_successors = {k} exceeds n_states = {S}")
    if int(seed) != seed:
        raise ValueError(f"random_sparse_mdp: seed must be an integer, got {seed!r}")
    rng = np.random.default_rng(int(seed))
    R = rng.uniform(0.0, 1.0, size=(S, A))
    P = np.zeros((S, A, S))
    for s in range(S):
        for a in range(A):
            succ = rng.choice(S, size=k, replace=False)
            P[s, a, succ] = rng.dirichlet(np.ones(k))
    meta = {
        "source": "random_sparse_mdp",
        "n_states": S,
        "n_actions": A,
        "n_successors": k,
        "seed": int(seed),
        "numpy_version": np.__version__,
        "generator": "numpy default_rng(seed): R ~ U[0, 1) (S, A); per pair: successors uniform without replacement, "
        "probabilities Dirichlet(1, ..., 1)",
    }
    return MDP(
        name or f"random_s{S}_a{A}_k{k}_seed{int(seed)}",
        P,
        R,
        gamma,
        tuple(f"s{i}" for i in range(S)),
        tuple(f"a{i}" for i in range(A)),
        meta,
    )
