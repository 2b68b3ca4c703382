"""Export of what the pipeline computed, in forms other tools read (docs/usage.md#export,
docs/method.md#abstract-mdp).

Pure functions that take arrays (or an :class:`rdabs.model.MDP`) and return tables and models, and
the writers behind ``rdabs export``:

* :func:`quotient_tables` - the exact bisimulation quotient (:mod:`rdabs.quotient`) as maps: state
  -> class, choice -> quotient choice and class, with the representatives;
* :func:`abstraction_tables` - a rate-distortion abstraction (encoder ``nu`` ``(n, K)`` and decoder
  ``g`` ``(K,)`` of an ``rd`` artifact): the encoder as a sparse table, the codes with their
  representatives, the state projection ``nu_S`` ``(S, m)`` and the hard members of every abstract
  state (:func:`hard_assignment`);
* :func:`abstract_mdp` - the soft and the hard abstract MDP of an abstraction
  (docs/method.md#abstract-mdp) on the choice layout, with :func:`abstract_values` (its optimal
  values) and :func:`to_labelled_model` (for :func:`rdabs.formats.write_drn` and
  :func:`rdabs.formats.write_explicit`);
* :func:`export_path` - everything above for artifacts and results folders, as CSV or ``.npz``,
  plus DRN and PRISM explicit files of the abstract MDPs.

A *table* is a dict of equal-length 1-D columns (name -> array), written as one CSV file with a
header, or as arrays of one ``.npz`` file.
"""

from __future__ import annotations

import csv
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from rdabs import conventions as cv
from rdabs.figures.grid_map import abstract_states
from rdabs.formats import LabelledModel, RewardStructure, write_drn, write_explicit
from rdabs.model import MDP
from rdabs.plan import flat_state_projection, value_iteration
from rdabs.quotient import Quotient, quotient

__all__ = [
    "FORMATS",
    "METRIC_CSV_MAX_CHOICES",
    "AbstractMDP",
    "abstract_mdp",
    "abstract_values",
    "abstract_mdp_tables",
    "abstraction_tables",
    "encoder_table",
    "export_path",
    "hard_assignment",
    "quotient_of",
    "quotient_tables",
    "to_labelled_model",
    "write_table",
    "write_tables",
]

FORMATS = ("csv", "npz")
"""Table formats of :func:`write_tables`."""

METRIC_CSV_MAX_CHOICES = 2000
"""The metric ``d`` (n x n) is written as CSV only on request (``metric_csv``) and only up to this
many choices (4 million entries, about 100 MB of text); ``.npz`` always."""

Table = dict[str, np.ndarray]


# ------------------------------------------------------------------------------------------------
# the quotient map
# ------------------------------------------------------------------------------------------------


def quotient_of(mdp: MDP, *, log: Callable[[str], None] | None = None) -> Quotient:
    """The quotient of ``mdp`` by its coarsest state bisimulation (:func:`rdabs.quotient.quotient`,
    default tolerance, no initial partition; docs/method.md#quotient)."""
    return quotient(mdp.row_groups, mdp.choice_action, mdp.P, mdp.R, log=log)


def quotient_tables(mdp: MDP, q: Quotient) -> dict[str, Table]:
    """The maps of ``q`` (a quotient of ``mdp``), docs/method.md#quotient-model:

    * ``states`` (one row per state ``s``): ``state``, ``label``, ``class`` (``state_class[s]``),
      ``representative_state`` (the first state of the class);
    * ``choices`` (one row per choice ``x``): ``choice``, ``state``, ``action`` (its label),
      ``quotient_choice`` (``choice_class[x]``), ``class``, ``representative_choice`` (the original
      choice the quotient choice was built from).

    A scheduler of the quotient (one quotient choice per class) lifts to the model by
    ``quotient_choice``: state ``s`` takes its choice ``x`` with ``quotient_choice[x] = sigma[class[s]]``
    (:func:`rdabs.quotient.lift_scheduler`).
    """
    cs = cv.choice_state(mdp.row_groups)
    states = {
        "state": np.arange(mdp.n_states, dtype=np.int64),
        "label": np.asarray(mdp.state_labels, dtype=object),
        "class": q.state_class,
        "representative_state": q.representative_state[q.state_class],
    }
    choices = {
        "choice": np.arange(mdp.n_choices, dtype=np.int64),
        "state": cs,
        "action": np.asarray(mdp.action_names, dtype=object)[mdp.choice_action],
        "quotient_choice": q.choice_class,
        "class": q.state_class[cs],
        "representative_choice": q.representative_choice[q.choice_class],
    }
    return {"states": states, "choices": choices}


# ------------------------------------------------------------------------------------------------
# an abstraction
# ------------------------------------------------------------------------------------------------


def encoder_table(encoder, threshold: float = 0.0) -> Table:
    """The entries of ``encoder`` ``nu`` ``(n, K)`` with ``nu(z|x) > threshold`` (strict; ``0``:
    exactly the nonzeros), row-major: columns ``choice``, ``code``, ``probability``."""
    enc = np.asarray(encoder, dtype=np.float64)
    if enc.ndim != 2:
        raise ValueError(f"encoder must be (n, K), got shape {enc.shape}")
    if not (np.isfinite(threshold) and threshold >= 0):
        raise ValueError(f"threshold must be a finite number >= 0, got {threshold!r}")
    x, z = np.nonzero(enc > threshold)
    return {"choice": x.astype(np.int64), "code": z.astype(np.int64), "probability": enc[x, z]}


def hard_assignment(encoder, decoder, row_groups) -> tuple[np.ndarray, np.ndarray]:
    """``(rep_states (m,), member_of (S,))``: the abstract states of the flat code (the distinct
    representative states, sorted; :func:`rdabs.plan.flat_state_projection`) and, for every state
    ``s``, the index in ``rep_states`` of its most probable abstract state under ``nu_S(.|s)``, ties
    within a relative 1e-12 to the lowest (the package's rule, :func:`rdabs.figures.grid_map.abstract_states`,
    which the per-domain report's map of the abstract states uses)."""
    rep_states, _ = flat_state_projection(encoder, decoder, row_groups)
    sbar = abstract_states(encoder, decoder, row_groups)  # a representative state per state
    idx = np.searchsorted(rep_states, sbar)
    if not np.array_equal(rep_states[np.minimum(idx, rep_states.size - 1)], sbar):
        raise RuntimeError("internal error: a hard abstract state is not a representative state")
    return rep_states, idx.astype(np.int64)


def abstraction_tables(mdp: MDP, encoder, decoder, *, marginal=None, threshold: float = 0.0) -> dict[str, Table]:
    """The tables of one abstraction (``encoder`` ``(n, K)``, ``decoder`` ``(K,)`` choice indices) of
    ``mdp``; entries of the encoder and of ``nu_S`` above ``threshold`` (strict; 0: the nonzeros):

    * ``encoder``: ``choice``, ``code``, ``probability`` (:func:`encoder_table`);
    * ``codes`` (one row per code ``z``): ``code``, ``choice`` (``g(z)``), ``state``, ``action``,
      ``abstract_state`` (the index of the state of ``g(z)`` among the abstract states), and
      ``marginal`` ``q(z)`` when given;
    * ``state_projection``: ``state``, ``abstract_state``, ``probability`` (``nu_S(u|s)``,
      docs/method.md#choice-switching-error);
    * ``abstract_states`` (one row per abstract state ``u``): ``abstract_state``,
      ``representative_state``, ``label``, ``members`` (how many states :func:`hard_assignment`
      sends to ``u``; may be 0);
    * ``members`` (one row per state): ``state``, ``label``, ``abstract_state``,
      ``representative_state`` (the hard assignment).
    """
    rg = mdp.row_groups
    enc = np.asarray(encoder, dtype=np.float64)
    dec = np.asarray(decoder, dtype=np.int64)
    rep_states, nu_S = flat_state_projection(enc, dec, rg)
    _, member_of = hard_assignment(enc, dec, rg)
    cs = cv.choice_state(rg)
    actions = np.asarray(mdp.action_names, dtype=object)
    labels = np.asarray(mdp.state_labels, dtype=object)
    codes = {
        "code": np.arange(dec.size, dtype=np.int64),
        "choice": dec,
        "state": cs[dec],
        "action": actions[mdp.choice_action[dec]],
        "abstract_state": np.searchsorted(rep_states, cs[dec]).astype(np.int64),
    }
    if marginal is not None:
        codes["marginal"] = np.asarray(marginal, dtype=np.float64)
    s, u = np.nonzero(nu_S > threshold)
    return {
        "encoder": encoder_table(enc, threshold),
        "codes": codes,
        "state_projection": {
            "state": s.astype(np.int64),
            "abstract_state": u.astype(np.int64),
            "probability": nu_S[s, u],
        },
        "abstract_states": {
            "abstract_state": np.arange(rep_states.size, dtype=np.int64),
            "representative_state": rep_states,
            "label": labels[rep_states],
            "members": np.bincount(member_of, minlength=rep_states.size).astype(np.int64),
        },
        "members": {
            "state": np.arange(mdp.n_states, dtype=np.int64),
            "label": labels,
            "abstract_state": member_of,
            "representative_state": rep_states[member_of],
        },
    }


@dataclass(frozen=True)
class AbstractMDP:
    """The soft or hard abstract MDP of a flat-code abstraction (docs/method.md#abstract-mdp), on
    the choice layout: ``m`` abstract states (``rep_states`` ``(m,)``, the concrete state each one
    is), ``row_groups`` ``(m+1,)``, the choices of each abstract state (those of its
    representative state: ``choice_origin`` ``(n_u,)`` their concrete choice indices,
    ``choice_action`` ``(n_u,)`` their labels), ``P`` csr ``(n_u, m)``, ``R`` ``(n_u,)``,
    ``gamma``; ``state_map`` csr ``(S, m)`` is the state abstraction the transitions are pushed
    through (``nu_S`` for ``kind="soft"``, the one-hot hard assignment for ``"hard"``)."""

    kind: str
    rep_states: np.ndarray
    row_groups: np.ndarray
    choice_origin: np.ndarray
    choice_action: np.ndarray
    P: sp.csr_array
    R: np.ndarray
    gamma: float
    state_map: sp.csr_array

    @property
    def n_states(self) -> int:
        return int(self.rep_states.size)

    @property
    def n_choices(self) -> int:
        return int(self.choice_origin.size)


def abstract_mdp(mdp: MDP, encoder, decoder, *, kind: str = "soft") -> AbstractMDP:
    """The abstract MDP of the abstraction (``encoder`` ``(n, K)``, ``decoder`` ``(K,)``) of ``mdp``
    (docs/method.md#abstract-mdp): abstract states the representative states ``u`` of the codes,
    each with the choices of ``u``; choice ``x`` of ``u`` has reward ``r(x)`` and law
    ``Pbar(v | x) = sum_s' P(s' | x) nu_S(v | s')`` with the state projection ``nu_S``
    (:func:`rdabs.plan.flat_state_projection`; ``kind="soft"``) or its hard assignment
    (:func:`hard_assignment`; ``kind="hard"``). The soft model's Bellman operator is the deformed
    operator ``Tdag = L T Gamma`` of the Theorem 1 certificate (:func:`rdabs.plan.deformed_operator`)."""
    if kind not in ("soft", "hard"):
        raise ValueError(f"kind must be 'soft' or 'hard', got {kind!r}")
    rg = mdp.row_groups
    S = mdp.n_states
    if kind == "soft":
        rep_states, nu_S = flat_state_projection(encoder, decoder, rg)
        state_map = sp.csr_array(nu_S)
    else:
        rep_states, member_of = hard_assignment(encoder, decoder, rg)
        state_map = sp.csr_array((np.ones(S), (np.arange(S), member_of)), shape=(S, rep_states.size), dtype=np.float64)
    counts = np.diff(rg)[rep_states]
    rgu = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    origin = np.concatenate([np.arange(rg[u], rg[u + 1]) for u in rep_states]).astype(np.int64)
    P = sp.csr_array(mdp.P[origin] @ state_map)
    P.sum_duplicates()
    P.eliminate_zeros()
    P.sort_indices()
    return AbstractMDP(
        kind=kind,
        rep_states=rep_states.astype(np.int64),
        row_groups=rgu,
        choice_origin=origin,
        choice_action=np.asarray(mdp.choice_action)[origin].astype(np.int64),
        P=P,
        R=np.asarray(mdp.R, dtype=np.float64)[origin],
        gamma=float(mdp.gamma),
        state_map=state_map,
    )


def abstract_values(amdp: AbstractMDP, *, tol: float = 1e-12, max_iter: int = 20000) -> tuple[np.ndarray, np.ndarray]:
    """``(Vbar (m,), Qbar (n_u,))``: the optimal discounted values of ``amdp`` by the package's value
    iteration (:func:`rdabs.plan.value_iteration`, from 0 until the sup change is below ``tol``)."""
    return value_iteration(amdp.P, amdp.R, amdp.gamma, tol=tol, max_iter=max_iter, row_groups=amdp.row_groups)


def to_labelled_model(amdp: AbstractMDP, action_names) -> LabelledModel:
    """``amdp`` as a :class:`rdabs.formats.LabelledModel` (an MDP): choice labels the action names,
    one reward structure ``reward`` (choice rewards ``R``), every state initial, state ``u`` named
    by the valuation ``state=<its representative state>``. Storm's discounted total reward
    ``Rmax=? [ Cdiscount=<gamma> ]`` of the written file is :func:`abstract_values`' ``Vbar``."""
    names = np.asarray(action_names, dtype=object)
    return LabelledModel(
        model_type="mdp",
        row_groups=amdp.row_groups,
        P=amdp.P,
        choice_labels=tuple(names[amdp.choice_action]),
        rewards={"reward": RewardStructure(choice=amdp.R)},
        initial_states=np.arange(amdp.n_states, dtype=np.int64),
        state_names=tuple(f"state={int(u)}" for u in amdp.rep_states),
    )


def abstract_mdp_tables(mdp: MDP, amdp: AbstractMDP) -> dict[str, Table]:
    """``amdp`` as tables: ``states`` (``abstract_state``, ``representative_state``, ``label``) and
    ``transitions`` (one row per nonzero of ``P``: ``abstract_state``, ``choice`` (abstract choice
    index), ``concrete_choice``, ``action``, ``reward``, ``successor``, ``probability``); ``npz``
    adds the CSR parts."""
    cs = cv.choice_state(amdp.row_groups)
    rows = np.repeat(np.arange(amdp.n_choices, dtype=np.int64), np.diff(amdp.P.indptr))
    actions = np.asarray(mdp.action_names, dtype=object)
    return {
        "states": {
            "abstract_state": np.arange(amdp.n_states, dtype=np.int64),
            "representative_state": amdp.rep_states,
            "label": np.asarray(mdp.state_labels, dtype=object)[amdp.rep_states],
        },
        "transitions": {
            "abstract_state": cs[rows],
            "choice": rows,
            "concrete_choice": amdp.choice_origin[rows],
            "action": actions[amdp.choice_action[rows]],
            "reward": amdp.R[rows],
            "successor": amdp.P.indices.astype(np.int64),
            "probability": amdp.P.data.astype(np.float64),
        },
    }


# ------------------------------------------------------------------------------------------------
# writing
# ------------------------------------------------------------------------------------------------


def _cell(v) -> str:
    if isinstance(v, float | np.floating):
        return repr(float(v))  # the shortest text that reads back bit for bit
    return str(v)


def write_table(table: Table, path) -> str:
    """Write one table as CSV (a header of the column names, one line per row; floats as the
    shortest decimals that read back exactly). Returns the path."""
    cols = list(table)
    lengths = {len(table[c]) for c in cols}
    if len(lengths) > 1:
        raise ValueError(f"table columns have different lengths: { {c: len(table[c]) for c in cols} }")
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(cols)
        for row in zip(*(table[c].tolist() for c in cols), strict=True):
            w.writerow([_cell(v) for v in row])
    return str(path)


def write_tables(tables: dict[str, Table], stem, fmt: str, *, extra: dict | None = None) -> list[str]:
    """Write ``tables`` under ``stem``: ``csv`` one file ``<stem>_<name>.csv`` per table; ``npz`` one
    file ``<stem>.npz`` with the arrays ``<name>/<column>`` (strings as unicode arrays) and the
    arrays of ``extra``. Returns the paths written."""
    if fmt not in FORMATS:
        raise ValueError(f"format must be one of {FORMATS}, got {fmt!r}")
    stem = Path(stem)
    stem.parent.mkdir(parents=True, exist_ok=True)
    if fmt == "csv":
        return [write_table(t, f"{stem}_{name}.csv") for name, t in tables.items()]
    arrays = {}
    for name, t in tables.items():
        for c, v in t.items():
            arrays[f"{name}/{c}"] = v.astype(str) if v.dtype == object else v
    arrays.update(extra or {})
    path = f"{stem}.npz"
    np.savez_compressed(path, **arrays)
    return [path]


def _write_metric(d, out: Path, *, metric_csv: bool) -> list[str]:
    n = d.shape[0]
    out.mkdir(parents=True, exist_ok=True)
    path = out / "metric.npz"
    np.savez_compressed(path, d=d)
    written = [str(path)]
    if metric_csv:
        if n > METRIC_CSV_MAX_CHOICES:
            raise ValueError(
                f"the metric has n = {n} choices; CSV is written only up to {METRIC_CSV_MAX_CHOICES} "
                f"(metric.npz holds it)"
            )
        table = {"choice": np.arange(n, dtype=np.int64)}
        table.update({str(y): d[:, y] for y in range(n)})
        written.append(write_table(table, out / "metric.csv"))
    return written


def _domain_artifacts(folder: Path) -> list[Path]:
    found = [folder / "mdp.h5", folder / "metric.h5"]
    found = [p for p in found if p.exists()]
    found += sorted((folder / "rd").glob("*/beta=*.h5")) if (folder / "rd").is_dir() else []
    return found


def _input_mdp(art, path: Path) -> Path:
    from rdabs.check import artifact_root
    from rdabs.store import file_sha256

    root = artifact_root(path)
    rec = art.inputs.get("mdp")
    if root is None or rec is None:
        raise ValueError(f"{path}: cannot find its mdp artifact (not under a results tree, or no mdp input)")
    p = root / rec["artifact"]
    if not p.exists():
        raise ValueError(f"{path}: its mdp artifact {p} is missing")
    if file_sha256(p) != rec["sha256"]:
        raise ValueError(f"{path}: its mdp artifact {p} changed since the fit was made (sha256 differs)")
    return p


def _wildcards(path: Path) -> dict:
    from rdabs import paths
    from rdabs.check import artifact_root

    root = artifact_root(path)
    if root is None:
        return {}
    return paths.parse(Path(os.path.abspath(path)).relative_to(root).as_posix())[1]


def export_path(
    path,
    out,
    *,
    fmt: str = "csv",
    threshold: float = 0.0,
    metric_csv: bool = False,
    log: Callable[[str], None] | None = None,
) -> list[str]:
    """Export ``path`` (an ``mdp``, ``metric`` or ``rd`` artifact, or a domain folder
    ``results/<variant>/<domain>`` for all three) into ``out/<variant>/<domain>/``
    (docs/usage.md#export):

    * ``mdp.h5``: ``quotient`` (:func:`quotient_tables`; ``.npz`` adds the quotient MDP's arrays);
    * ``metric.h5``: ``metric.npz`` with ``d`` ``(n, n)`` (and ``metric.csv`` with ``metric_csv``);
    * ``rd/<family>/beta=<b>.h5``: ``rd/<family>/beta=<b>/abstraction`` (:func:`abstraction_tables`),
      ``abstract_soft`` and ``abstract_hard`` (:func:`abstract_mdp_tables`) and each abstract MDP as
      ``abstract_<kind>.drn`` (Storm) and PRISM explicit files ``abstract_<kind>.tra/.lab/.trew/.sta``.

    ``fmt`` ``csv`` or ``npz``; ``threshold`` as in :func:`abstraction_tables`. Returns the paths written.
    """
    from rdabs.store import lift_metric, read_artifact

    if fmt not in FORMATS:
        raise ValueError(f"export: --format must be one of {FORMATS}, got {fmt!r}")
    path, out = Path(path), Path(out)
    if path.is_dir():
        files = _domain_artifacts(path)
        if not files:
            raise ValueError(f"export: {path} holds no mdp.h5, metric.h5 or rd/*/beta=*.h5")
        written = []
        for f in files:
            written += export_path(f, out, fmt=fmt, threshold=threshold, metric_csv=metric_csv, log=log)
        return written
    if not path.exists():
        raise ValueError(f"export: {path} does not exist")
    art = read_artifact(path)
    stage = art.attrs["stage"]
    wc = _wildcards(path)  # the path's own variant (a variant's link to another's file keeps its name)
    where = out / str(wc.get("variant", art.attrs["variant"])) / str(wc.get("domain", art.attrs["domain"]))
    say = log or (lambda _msg: None)
    if stage == "mdp":
        return _export_quotient(path, where, fmt, say)
    if stage == "metric":
        d = np.asarray(lift_metric(art)["d"], dtype=np.float64)  # in original pairs (docs/method.md#quotient-stage)
        say(f"{path}: metric d ({d.shape[0]} x {d.shape[1]})")
        return _write_metric(d, where, metric_csv=metric_csv)
    if stage != "rd":
        raise ValueError(f"export: {path} is a {stage!r} artifact; export reads mdp, metric and rd artifacts")
    return _export_rd(path, art, wc, where, fmt, threshold, say)


def _export_quotient(path: Path, where: Path, fmt: str, say) -> list[str]:
    """The quotient tables of an ``mdp`` artifact (``.npz`` adds the quotient MDP's arrays)."""
    from rdabs.store import load_mdp

    mdp = load_mdp(path)
    q = quotient_of(mdp)
    extra = {
        "quotient_mdp/row_groups": q.row_groups,
        "quotient_mdp/choice_action": q.choice_action,
        "quotient_mdp/P_indptr": q.P.indptr,
        "quotient_mdp/P_indices": q.P.indices,
        "quotient_mdp/P_data": q.P.data,
        "quotient_mdp/R": q.R,
    }
    say(f"{path}: quotient {mdp.n_states} -> {q.n_states} states, {mdp.n_choices} -> {q.n_choices} choices")
    return write_tables(quotient_tables(mdp, q), where / "quotient", fmt, extra=extra)


def _export_rd(path: Path, art, wc: dict, where: Path, fmt: str, threshold: float, say) -> list[str]:
    """The abstraction of an ``rd`` artifact and its soft and hard abstract MDPs (tables, DRN and
    PRISM explicit files) under ``rd/<family>/beta=<b>``."""
    from rdabs.store import load_mdp

    mdp = load_mdp(_input_mdp(art, path))
    family = wc.get("family", str(art.attrs.get("family", "fit")))
    beta = wc.get("beta", repr(float(art.attrs["beta"])))
    sub = where / "rd" / family / f"beta={beta}"
    enc, dec = art["encoder"], art["decoder"]
    written = write_tables(
        abstraction_tables(mdp, enc, dec, marginal=art["marginal"], threshold=threshold),
        sub / "abstraction",
        fmt,
        extra={"beta": np.float64(art.attrs["beta"])},
    )
    for kind in ("soft", "hard"):
        a = abstract_mdp(mdp, enc, dec, kind=kind)
        extra = {
            "row_groups": a.row_groups,
            "choice_action": a.choice_action,
            "P_indptr": a.P.indptr,
            "P_indices": a.P.indices,
            "P_data": a.P.data,
            "R": a.R,
            "gamma": np.float64(a.gamma),
        }
        written += write_tables(abstract_mdp_tables(mdp, a), sub / f"abstract_{kind}", fmt, extra=extra)
        model = to_labelled_model(a, mdp.action_names)
        written.append(write_drn(model, sub / f"abstract_{kind}.drn"))
        files = write_explicit(model, sub / f"abstract_{kind}")  # PRISM's dialect
        written += [str(p) for k in ("tra", "lab", "sta") if (p := files.get(k))]
        written += [str(p) for k in ("srew", "trew") for p in files.get(k) or []]
        say(f"{path}: {kind} abstract MDP, {a.n_states} states, {a.n_choices} choices, {a.P.nnz} transitions")
    return written
