"""MDPs from ``.npz`` or ``.h5`` files holding the arrays of :mod:`rdabs.conventions`.

A source ``spec = {"path": "mdps/mine.npz"}`` (schema: ``from_file.schema.yaml`` next to this
module; a relative path is relative to the working directory, which for a pipeline run is the
workflow's root). The file holds named arrays (``.npz``: the members of the archive, written by
``numpy.savez`` or :func:`write_mdp_file`; ``.h5`` / ``.hdf5``: the datasets at the root):

* transitions, one of three layouts:
    - dense ``P``: ``(S, A, S)`` real, ``P[s, a, s2] = P(s2 | s, a)``;
    - sparse triplets ``s``, ``a``, ``s2`` (1-D integer), ``p`` (1-D real, same length) and the
      integer scalars ``n_states``, ``n_actions``: ``P[s[k], a[k], s2[k]] = p[k]``, every other
      entry 0; a triplet ``(s, a, s2)`` may appear once;
    - choices (the layout of :mod:`rdabs.conventions`, which an ``mdp.h5`` artifact of the pipeline
      uses): ``row_groups`` ``(S+1,)``, ``choice_action`` ``(n,)`` and the CSR parts of the ``(n, S)``
      matrix, ``P_indptr`` ``(n+1,)``, ``P_indices`` and ``P_data``; the number of action labels is
      the length of ``action_names``, else the integer scalar ``n_actions``, else
      ``max(choice_action) + 1``.
* ``R``: with the dense or triplet layout ``(S, A)`` expected reward, or ``(S, A, S)`` reward of each
  transition, in which case ``R(s, a) = sum_s2 P(s2 | s, a) R(s, a, s2)`` (the sum over the dense
  row); with the choice layout ``(n,)``, one expected reward per choice.
* optional: ``gamma`` (real scalar; in ``.h5`` also a root attribute; the ``gamma`` argument of
  :func:`build` overrides it when given, and one of the two must exist), ``state_labels``
  (``S`` strings), ``action_names`` (``A`` strings), ``enabled`` (dense and triplet layouts: an
  ``(S, A)`` bool or 0/1 mask). Defaults: labels ``s0, s1, ...``, names ``a0, a1, ...``, every
  action enabled.

**Choices.** The MDP has exactly the enabled pairs as its choices (docs/method.md#conventions):
the choice layout lists them; with the other layouts the ``enabled`` mask selects them (in state
order, then action order). The row of ``P`` and the reward of a disabled pair are not part of the
model: with dense ``P`` they are not read (any values), with triplets a triplet of a disabled pair
is an error. Every state must enable at least one action.

Any other array is an error (so is an object array; ``.h5`` root attributes other than ``gamma``
are ignored, so an ``mdp.h5`` artifact of the pipeline reads as a file too). Probabilities must be
finite, non-negative, and every row of an enabled pair must sum to 1 within ``1e-12`` absolute
(:data:`rdabs.conventions.STOCHASTIC_ATOL`); nothing is renormalised. Rewards must be finite;
the ``gamma`` used must be in ``[0, 1)``. Terminal states are whatever the file says (no
conversion). Every error raises ``ValueError`` naming the domain, the file and the problem. The
sparse layouts are read without ever forming a dense ``(S, A, S)`` array.

:func:`write_mdp_file` writes an MDP in any of the three layouts (byte-identical for identical
input); :func:`random_sparse_mdp` is a seeded generator of random sparse MDPs for examples.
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
CHOICES = ("row_groups", "choice_action", "P_indptr", "P_indices", "P_data")
OPTIONAL = ("gamma", "state_labels", "action_names", "enabled")
ALLOWED = frozenset(DENSE + SPARSE + CHOICES + ("R",) + OPTIONAL)
LAYOUTS = ("dense", "triplets", "choices")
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


def _layout_of(present: set) -> str | None:
    if "P" in present:
        return "dense"
    if present & set(CHOICES):
        return "choices"
    if present & (set(SPARSE) - {"n_actions"}):
        return "triplets"
    return None


def _layout_problems(names: list[str]) -> list[str]:
    """Missing and extra arrays (a description of each problem, without the file name)."""
    out = []
    present = set(names)
    extra = sorted(present - ALLOWED)
    if extra:
        out.append(f"unexpected array(s) {extra}; allowed: {sorted(ALLOWED)}")
    given = {
        "dense P": sorted(present & set(DENSE)),
        "sparse triplets": sorted(present & (set(SPARSE) - {"n_actions"})),
        "choices": sorted(present & set(CHOICES)),
    }
    kinds = [k for k, v in given.items() if v]
    if len(kinds) > 1:
        out.append(
            "transitions in more than one layout: "
            + ", ".join(f"{k} {given[k]}" for k in kinds)
            + "; give one of dense P, sparse triplets or choices"
        )
    elif not kinds:
        out.append(
            f"missing transitions: give dense P, the sparse arrays {list(SPARSE)} or the choice arrays {list(CHOICES)}"
        )
    else:
        layout = _layout_of(present)
        need = {"triplets": SPARSE, "choices": CHOICES}.get(layout, ())
        missing = [k for k in need if k not in present]
        if missing:
            what = "sparse transitions" if layout == "triplets" else "choice transitions"
            out.append(f"{what} incomplete: missing array(s) {missing}")
        if layout == "choices" and "enabled" in present:
            out.append("'enabled' is for the dense and triplet layouts; the choice layout lists its choices")
    if "R" not in present:
        out.append("missing array 'R' (rewards, (S, A) or (S, A, S); (n,) with the choice layout)")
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


def _headers(path: Path) -> dict[str, tuple]:
    """Shape of every array in the file, read from the headers only (no data is loaded)."""
    out = {}
    if _suffix(path) == ".npz":
        with zipfile.ZipFile(path) as z:
            for name in z.namelist():
                with z.open(name) as fh:
                    major, _ = np.lib.format.read_magic(fh)
                    read = np.lib.format.read_array_header_1_0 if major == 1 else np.lib.format.read_array_header_2_0
                    out[name[: -len(".npy")] if name.endswith(".npy") else name] = tuple(read(fh)[0])
        return out
    import h5py

    with h5py.File(path, "r") as f:
        for k in f.keys():
            out[k] = tuple(f[k].shape)
    return out


def _small(path: Path, keys) -> dict[str, np.ndarray]:
    """The (small) arrays ``keys`` of the file."""
    if _suffix(path) == ".npz":
        with np.load(path, allow_pickle=False) as z:
            return {k: np.asarray(z[k]) for k in keys if k in z.files}
    import h5py

    with h5py.File(path, "r") as f:
        return {k: np.asarray(f[k][()]) for k in keys if k in f}


def shape(spec: dict):
    """The :class:`rdabs.sizing.Size` of the file's MDP, from array headers and the small arrays
    only (no transition is loaded): ``S``, ``n`` (the enabled pairs, or the listed choices) and the
    number of transitions (the triplets or stored entries; ``None`` for dense ``P``). ``None`` when
    the file cannot be read or the headers do not give the sizes (:func:`check` and :func:`build`
    name the problem)."""
    from rdabs.sizing import Size

    if spec_problems(spec, SOURCE):
        return None
    path = _resolve(spec)
    try:
        heads = _headers(path)
        layout = _layout_of(set(heads))
        if layout == "choices":
            S = int(heads["row_groups"][0]) - 1
            return Size(S, int(heads["P_indptr"][0]) - 1, int(heads["P_data"][0]))
        small = _small(path, ("n_states", "n_actions", "enabled"))
        if layout == "dense":
            dims = heads["P"]
            if len(dims) != 3:
                return None
            S, A, m = int(dims[0]), int(dims[1]), None
        else:
            S = int(small["n_states"].reshape(-1)[0])
            A = int(small["n_actions"].reshape(-1)[0])
            m = int(heads["p"][0])
        n = int(np.count_nonzero(small["enabled"])) if "enabled" in small else S * A
        return Size(S, n, m)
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


def _dense_transitions(name, path, arrays):
    """Dense ``P`` ``(S, A, S)``, checked on the rows of the enabled pairs only."""
    P = arrays["P"]
    if P.ndim != 3 or P.shape[0] != P.shape[2] or 0 in P.shape:
        raise fail(name, f"array 'P' must have shape (S, A, S) with S, A >= 1, got {P.shape}", file=path)
    return _real(name, path, "P", P, "(S, A, S)")


def _enabled(name, path, arrays, S, A) -> np.ndarray:
    if "enabled" not in arrays:
        return np.ones((S, A), dtype=bool)
    e = arrays["enabled"]
    if e.shape != (S, A) or e.dtype.kind not in "biu" or not np.isin(e, (0, 1)).all():
        raise fail(
            name,
            f"array 'enabled' must be an (S, A) = {(S, A)} bool or 0/1 mask, got dtype {e.dtype} shape {e.shape}",
            file=path,
        )
    e = e.astype(bool)
    none = np.flatnonzero(~e.any(axis=1))
    if none.size:
        raise fail(name, f"state {int(none[0])} enables no action ({none.size} such states in 'enabled')", file=path)
    return e


def _check_rows(name, path, P, pairs_of, A):
    """Finite, positive stored entries and stochastic rows of the CSR ``P`` ``(n, S)`` of the choice
    layout; errors name the choice and its ``(s, a)`` (``pairs_of[x]`` = ``s * A + a``)."""

    def sa(x):
        v = int(pairs_of[x])
        return f"choice {int(x)} (s, a) = ({v // A}, {v % A})"

    rows = np.repeat(np.arange(P.shape[0], dtype=np.int64), np.diff(P.indptr))
    for bad, what in ((~np.isfinite(P.data), "is not finite"), (P.data < 0, "is negative")):
        if bad.any():
            k = int(np.flatnonzero(bad)[0])
            raise fail(
                name,
                f"probability of {sa(rows[k])} -> s2 = {int(P.indices[k])} {what}: {float(P.data[k])!r}",
                file=path,
            )
    sums = np.bincount(rows, weights=P.data, minlength=P.shape[0])
    bad = np.abs(sums - 1.0) > STOCHASTIC_ATOL
    if bad.any():
        x = int(np.flatnonzero(bad)[0])
        raise fail(
            name,
            f"row of {sa(x)} of P sums to {float(sums[x])!r}, not 1 (tolerance {STOCHASTIC_ATOL:g} absolute; "
            f"{int(bad.sum())} such rows; rows are not renormalised)",
            file=path,
        )


def _triplet_transitions(name, path, arrays):
    """``(S, A, (s, a, s2, p))`` of the sparse triplet layout, checked and sorted by ``(s, a, s2)``."""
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
    order = np.argsort(flat, kind="stable")
    sf = flat[order]
    dup = np.flatnonzero(sf[1:] == sf[:-1])
    if dup.size:
        k = int(order[dup[0]])
        count = int(np.sum(flat == flat[k]))
        raise fail(
            name,
            f"triplet (s, a, s2) = ({int(idx['s'][k])}, {int(idx['a'][k])}, {int(idx['s2'][k])}) appears "
            f"{count} times ({int(np.unique(sf[dup]).size)} duplicated triplets); each may appear once",
            file=path,
        )
    return S, A, sf // S, sf % S, p[order]


def _choice_transitions(name, path, arrays):
    """``(row_groups, choice_action, A, P)`` of the choice layout (P checked by the caller)."""
    from rdabs.conventions import MDPValidationError, csr_from_parts, validate_layout

    parts = {}
    for key in CHOICES:
        v = arrays[key]
        kind = "iu" if key != "P_data" else "iuf"
        if v.ndim != 1 or v.dtype.kind not in kind:
            what = "1-D integer" if key != "P_data" else "1-D real"
            raise fail(name, f"array {key!r} must be a {what} array, got dtype {v.dtype} shape {v.shape}", file=path)
        parts[key] = v
    rg = parts["row_groups"].astype(np.int64)
    S = rg.size - 1
    if S < 1:
        raise fail(name, f"array 'row_groups' must have S + 1 >= 2 entries, got {rg.size}", file=path)
    if "action_names" in arrays:
        A = int(np.asarray(arrays["action_names"]).reshape(-1).size)
    elif "n_actions" in arrays:
        A = _scalar(name, path, "n_actions", arrays["n_actions"], "iu", "an integer scalar")
    else:
        A = int(parts["choice_action"].max()) + 1 if parts["choice_action"].size else 1
    try:
        rg, ca = validate_layout(rg, parts["choice_action"], A, where="choices")
    except MDPValidationError as e:
        raise fail(name, str(e).split(": ", 1)[1], file=path) from None
    n = int(rg[-1])
    ptr, ind = parts["P_indptr"].astype(np.int64), parts["P_indices"].astype(np.int64)
    data = _real(name, path, "P_data", parts["P_data"], "(1-D)")
    if ptr.size != n + 1 or ptr[0] != 0 or (np.diff(ptr) < 0).any() or ptr[-1] != ind.size or ind.size != data.size:
        raise fail(
            name,
            f"P_indptr must be non-decreasing from 0 with n + 1 = {n + 1} entries ending at len(P_indices) = "
            f"len(P_data); got {ptr.size} entries, P_indices {ind.size}, P_data {data.size}",
            file=path,
        )
    bad = (ind < 0) | (ind >= S)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        raise fail(name, f"P_indices[{k}] = {int(ind[k])} is not a state in 0..{S - 1}", file=path)
    P = csr_from_parts(ptr, ind, data, S)
    if not P.has_canonical_format:
        raise fail(
            name, "the CSR parts of P are not canonical (unsorted or duplicate column indices in a row)", file=path
        )
    return rg, ca, A, P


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
    layouts = _layout_problems(sorted(arrays))
    if layouts:
        raise fail(name, "; ".join(layouts), file=path)
    layout = _layout_of(set(arrays))
    R_in = arrays["R"]
    if layout == "choices":
        rg, ca, A, P = _choice_transitions(name, path, arrays)
        S, n = rg.size - 1, int(rg[-1])
        choice_pairs = np.repeat(np.arange(S, dtype=np.int64), np.diff(rg)) * A + ca
        _check_rows(name, path, P, choice_pairs, A)
        if R_in.shape != (n,):
            raise fail(
                name, f"array 'R' must have shape (n,) = ({n},), one reward per choice, got {R_in.shape}", file=path
            )
        R = _real(name, path, "R", R_in, "(n,)")
        reward_rule = "R(x) as given, one per choice"
        fmt = "choices"
    else:
        S, A, rg, ca, pairs, P = _pair_transitions(name, path, arrays, layout)
        n = pairs.size
        R, reward_rule = _pair_rewards(name, path, R_in, P, pairs, S, A)
        choice_pairs = pairs
        fmt = "dense P" if layout == "dense" else "sparse triplets"
    bad = ~np.isfinite(R)
    if bad.any():
        x = int(np.flatnonzero(bad)[0])
        v = int(choice_pairs[x])
        where = f"R[{x}]" if layout == "choices" else f"R{[v // A, v % A]}"
        raise fail(name, f"{where} is not finite: {float(R[x])!r}", file=path)
    used, gamma_from = _discount(name, path, arrays, gamma_attr, gamma)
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
    disabled = S * A - n
    meta = {
        "source": "file",
        "path": str(spec["path"]),
        "sha256": file_sha256(path),
        "format": f"{_suffix(path)[1:]} {fmt}",
        "reward": reward_rule,
        "gamma_from": gamma_from,
        "terminals": "as in the file (no conversion)",
        "choices": (
            "as listed (choice layout)"
            if layout == "choices"
            else "the pairs of the file's 'enabled' mask"
            if "enabled" in arrays
            else "every action enabled in every state"
        ),
        "disabled_pairs": int(disabled),
    }
    try:
        return MDP(name, P, R, used, labels, actions, meta, row_groups=rg, choice_action=ca)
    except ValueError as e:
        raise fail(name, str(e), file=path) from None


def _pair_transitions(name: str, path: Path, arrays: dict, layout: str):
    """``(S, A, row_groups, choice_action, pairs, P)`` of a dense or triplet file: the enabled pairs
    ``v = s * A + a`` as choices, ``P`` on them; every row must sum to 1 within ``STOCHASTIC_ATOL``."""
    from rdabs.conventions import layout_from_mask

    if layout == "dense":
        P3 = _dense_transitions(name, path, arrays)
        S, A = P3.shape[0], P3.shape[1]
    else:
        S, A, pair_of, s2_of, p_of = _triplet_transitions(name, path, arrays)
    enabled = _enabled(name, path, arrays, S, A)
    rg, ca, pairs = layout_from_mask(enabled)
    n = pairs.size
    if layout == "dense":
        P, sums = _dense_rows(name, path, P3, pairs, S, A)
    else:
        P = _triplet_rows(name, path, enabled, pairs, pair_of, s2_of, p_of, S, A)
        sums = None
    if sums is None:
        sums = np.bincount(np.repeat(np.arange(n, dtype=np.int64), np.diff(P.indptr)), weights=P.data, minlength=n)
    bad = np.abs(sums - 1.0) > STOCHASTIC_ATOL
    if bad.any():
        x = int(np.flatnonzero(bad)[0])
        v = int(pairs[x])
        raise fail(
            name,
            f"row (s, a) = ({v // A}, {v % A}) of P sums to {float(sums[x])!r}, not 1 "
            f"(tolerance {STOCHASTIC_ATOL:g} absolute; "
            f"{int(bad.sum())} such rows; rows are not renormalised)",
            file=path,
        )
    return S, A, rg, ca, pairs, P


def _dense_rows(name: str, path: Path, P3: np.ndarray, pairs: np.ndarray, S: int, A: int):
    """``(P, row sums)`` of the enabled pairs' rows of a dense ``(S, A, S)`` array, each entry finite
    and non-negative."""
    from rdabs.conventions import canonical_transitions

    rows = P3.reshape(S * A, S)[pairs]  # the rows of the enabled pairs only
    bad = ~np.isfinite(rows)
    if bad.any():
        x, s2 = (int(i) for i in np.argwhere(bad)[0])
        v = int(pairs[x])
        raise fail(name, f"P{[v // A, v % A, s2]} is not finite: {float(rows[x, s2])!r}", file=path)
    bad = rows < 0
    if bad.any():
        x, s2 = (int(i) for i in np.argwhere(bad)[0])
        v = int(pairs[x])
        raise fail(name, f"negative probability P{[v // A, v % A, s2]} = {float(rows[x, s2])!r}", file=path)
    sums = rows.sum(axis=1)
    P = canonical_transitions(rows, S)
    del rows
    return P, sums


def _triplet_rows(name: str, path: Path, enabled, pairs, pair_of, s2_of, p_of, S: int, A: int):
    """``P`` of the triplets ``(pair, s2, p)`` (sorted by ``(s, a, s2)``), each on an enabled pair;
    explicit zeros dropped."""
    from rdabs.conventions import canonical_transitions, csr_from_parts

    n = pairs.size
    on = enabled.reshape(-1)[pair_of]
    if not on.all():
        k = int(np.flatnonzero(~on)[0])
        v = int(pair_of[k])
        raise fail(
            name,
            f"a triplet of the disabled pair (s, a) = ({v // A}, {v % A}) (successor {int(s2_of[k])}): a disabled "
            f"pair has no transitions ({int((~on).sum())} such triplets)",
            file=path,
        )
    x_of = np.searchsorted(pairs, pair_of)  # triplets are sorted by (s, a, s2): rows in choice order
    ptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(x_of, minlength=n), out=ptr[1:])
    return canonical_transitions(csr_from_parts(ptr, s2_of, p_of, S), S)  # drops explicit zeros


def _pair_rewards(name: str, path: Path, R_in: np.ndarray, P, pairs: np.ndarray, S: int, A: int):
    """``(R, rule)``: the file's ``R(s, a)`` on the enabled pairs, or ``R(s, a) = sum_s2 P(s2 | s, a)
    R(s, a, s2)`` from ``(S, A, S)`` rewards (dense rows in blocks)."""
    n = pairs.size
    if R_in.shape not in ((S, A), (S, A, S)):
        raise fail(
            name,
            f"array 'R' must have shape (S, A) = {(S, A)} or (S, A, S) = {(S, A, S)}, got {R_in.shape}",
            file=path,
        )
    R_all = _real(name, path, "R", R_in, "(S, A) or (S, A, S)")
    reward_rule = "R(s, a) as given"
    if R_all.ndim == 3:
        R3 = R_all.reshape(S * A, S)
        R = np.empty(n)
        for lo in range(0, n, 1024):  # dense rows in blocks: the sum of a dense row, as documented
            block = P[lo : lo + 1024].toarray()
            R[lo : lo + 1024] = (block * R3[pairs[lo : lo + 1024]]).sum(axis=1)
        reward_rule = "R(s, a) = sum_s2 P(s2 | s, a) R(s, a, s2) from the file's (S, A, S) rewards"
    else:
        R = R_all.reshape(-1)[pairs]
    return R, reward_rule


def _discount(name: str, path: Path, arrays: dict, gamma_attr, gamma: float | None):
    """``(gamma, where it came from)``: the argument (config) over the file's, in ``[0, 1)``."""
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
    return used, gamma_from


def _npy_bytes(arr: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.lib.format.write_array(buf, np.ascontiguousarray(arr), allow_pickle=False)
    return buf.getvalue()


def write_mdp_file(path, mdp, *, layout: str = "choices", gamma: bool = True, labels: bool = True) -> Path:
    """Write the :class:`rdabs.model.MDP` ``mdp`` as a file that :func:`build` reads (``.npz`` or
    ``.h5`` by the suffix of ``path``).

    ``layout``: ``"choices"`` (the choice layout of :mod:`rdabs.conventions`: ``row_groups``,
    ``choice_action``, the CSR parts of ``P`` and ``R`` ``(n,)``), ``"triplets"`` (the nonzero entries
    of ``P`` as ``s, a, s2, p`` in ``(s, a, s2)`` order with ``n_states``, ``n_actions``, ``R``
    ``(S, A)`` with 0 for disabled pairs, and ``enabled`` when some pair is disabled) or ``"dense"``
    (``P`` ``(S, A, S)``, for small models; disabled rows are 0, with ``enabled``). ``gamma``: write
    ``mdp.gamma``; ``labels``: write ``state_labels`` and ``action_names``. The write is atomic
    (temporary file, then rename) and deterministic (fixed zip timestamps, no HDF5 times), so the
    same arguments give the same bytes.
    """
    from rdabs.model import MDP

    path = Path(path)
    if _suffix(path) not in SUFFIXES:
        raise ValueError(f"write_mdp_file: {str(path)!r} must end in one of {list(SUFFIXES)}")
    if not isinstance(mdp, MDP):
        raise ValueError(f"write_mdp_file: mdp must be an rdabs MDP, got {type(mdp).__name__}")
    if layout not in LAYOUTS:
        raise ValueError(f"write_mdp_file: layout must be one of {list(LAYOUTS)}, got {layout!r}")
    arrays = _file_arrays(mdp, layout, labels)
    if gamma:
        arrays["gamma"] = np.asarray(float(mdp.gamma))
    if labels:
        arrays["state_labels"] = np.array([str(v) for v in mdp.state_labels], dtype=str)
        arrays["action_names"] = np.array([str(v) for v in mdp.action_names], dtype=str)
    _write_arrays_atomic(path, arrays)
    return path


def _file_arrays(mdp, layout: str, labels: bool) -> dict[str, np.ndarray]:
    """The arrays of ``mdp`` in ``layout``: the choice layout's CSR parts, or ``R`` ``(S, A)`` with
    the triplets ``s, a, s2, p`` or the dense ``P`` ``(S, A, S)`` (and ``enabled`` where some pair is not)."""
    S, A, n = mdp.n_states, mdp.n_actions, mdp.n_choices
    arrays: dict[str, np.ndarray] = {}
    if layout == "choices":
        arrays.update(
            row_groups=np.asarray(mdp.row_groups, dtype=np.int64),
            choice_action=np.asarray(mdp.choice_action, dtype=np.int64),
            P_indptr=np.asarray(mdp.P.indptr, dtype=np.int64),
            P_indices=np.asarray(mdp.P.indices, dtype=np.int64),
            P_data=np.asarray(mdp.P.data, dtype=np.float64),
            R=np.asarray(mdp.R, dtype=np.float64),
        )
        if not labels:
            arrays["n_actions"] = np.asarray(A, dtype=np.int64)
        return arrays
    pairs = mdp.choice_state * A + mdp.choice_action
    R = np.zeros(S * A)
    R[pairs] = mdp.R
    arrays["R"] = R.reshape(S, A)
    if layout == "triplets":
        x = np.repeat(np.arange(n, dtype=np.int64), np.diff(mdp.P.indptr))
        arrays.update(
            s=mdp.choice_state[x].astype(np.int64),
            a=mdp.choice_action[x].astype(np.int64),
            s2=np.asarray(mdp.P.indices, dtype=np.int64),
            p=np.asarray(mdp.P.data, dtype=np.float64),
            n_states=np.asarray(S, dtype=np.int64),
            n_actions=np.asarray(A, dtype=np.int64),
        )
    else:
        P = np.zeros((S * A, S))
        P[pairs] = mdp.dense_P()
        arrays["P"] = P.reshape(S, A, S)
    if n < S * A:
        arrays["enabled"] = mdp.enabled
    return arrays


def _write_arrays_atomic(path: Path, arrays: dict[str, np.ndarray]) -> None:
    """Write ``arrays`` to ``path`` (``.npz``: stored zip with fixed timestamps; ``.h5``: no HDF5
    times) through a temporary file and a rename: the same arrays give the same bytes."""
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


def random_sparse_mdp(
    n_states: int, n_actions: int, n_successors: int, seed: int, *, gamma: float = 0.95, name: str | None = None
):
    """A random sparse MDP (every action enabled), reproducible from ``seed``.

    With ``rng = numpy.random.default_rng(seed)``: first ``R = rng.uniform(0, 1, (S, A))``; then,
    for each pair in pair order ``x = s * A + a``, ``n_successors`` distinct successors drawn
    uniformly without replacement (``rng.choice(S, n_successors, replace=False)``) and their
    probabilities from a flat Dirichlet (``rng.dirichlet(ones(n_successors))``). The stream is that
    of NumPy's ``Generator`` (version recorded in ``meta``). ``P`` is built sparse.
    """
    from rdabs.domains.transitions import TransitionRows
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
    rows = TransitionRows(S)
    for _ in range(S * A):
        succ = rng.choice(S, size=k, replace=False)
        rows.add_entries(zip(succ, rng.dirichlet(np.ones(k))))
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
        rows.csr(),
        R.reshape(-1),
        gamma,
        tuple(f"s{i}" for i in range(S)),
        tuple(f"a{i}" for i in range(A)),
        meta,
    )
