"""PRISM's explicit model files (``.tra``, ``.lab``, ``.srew``, ``.trew``, ``.sta``), read and
written in pure Python (docs/usage.md#model-files; semantics: docs/method.md#model-files).

Two dialects of the same files exist and both are read; the dialect is recognised from the
``.tra`` file and the reward files are read in the same one:

* ``prism`` (what ``prism -exportmodel`` writes): ``.tra`` starts with the counts ``n m``
  (Markov chain: states, transitions) or ``n c m`` (MDP: states, choices, transitions), after
  optional ``#`` comment lines (``# Transitions (MDP)`` names the model type); transition lines
  ``i j x [a]`` (DTMC) or ``i k j x [a]`` (MDP; ``k`` the choice index within state ``i``, ``a``
  its optional action label). ``.lab``: a declaration line ``0="init" 1="deadlock" 2="goal"``, then
  ``s: 0 2`` lines. ``.srew``: optional ``# Reward structure "name"`` / ``# State rewards`` comments,
  the counts ``n m`` (states, non-zero rewards), then ``i r`` lines. ``.trew``: the same header,
  counts ``n m`` / ``n c m`` and lines ``i j r`` / ``i k j r``. ``.sta``: ``(x,y)`` then
  ``i:(1,2)`` lines.
* ``storm`` (Storm's explicit input, ``stormpy.build_model_from_explicit``): ``.tra`` starts with
  the model type ``dtmc`` / ``mdp`` and has no counts; ``.lab`` declares its labels between
  ``#DECLARATION`` and ``#END`` and lists ``s label label`` lines; reward files have no header.
  Choice labels of an MDP go to a separate choice-labelling file (``.chlab`` here:
  ``#DECLARATION a b #END`` and ``s k a`` lines).

Reading is streaming: one pass per file, memory growing with the number of transitions
(compact ``array`` buffers, never an ``S x S`` array). :func:`peek_explicit` returns the counts
without building the model; every reader checks each file's size against ``max_bytes`` first.
"""

from __future__ import annotations

import re
from array import array
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from rdabs.formats.common import (
    DECIMAL,
    INDEX,
    ModelFileError,
    check_file,
    format_number,
    numbered_lines,
    parse_index,
    parse_number,
)
from rdabs.formats.model import (
    DUPLICATE_LABELS,
    LabelledModel,
    ModelValidationError,
    RewardStructure,
    rename_duplicate_labels,
)
from rdabs.formats.valuations import IDENT, parse_valuation, valuation_name

DIALECTS = ("prism", "storm")
DEADLOCKS = ("error", "self_loop")
HINTS = {"dtmc": "dtmc", "mdp": "mdp"}
UNSUPPORTED_TYPES = ("ctmc", "ma", "pomdp", "ctmdp", "lts", "imdp", "idtmc", "smg", "pta")
TYPE_HEADER = re.compile(r"#\s*Transitions\s*\(\s*([A-Za-z]+)\s*\)\s*")
REWARD_NAME = re.compile(r'#\s*Reward structure:?\s*"([^"]*)"\s*')
LAB_DECL = re.compile(r'\s*(\d+)="([^"]*)"')


def _is_comment(line: str) -> bool:
    return line.lstrip().startswith("#")


# ------------------------------------------------------------------------------------------------
# peek
# ------------------------------------------------------------------------------------------------


def peek_explicit(tra, *, max_bytes: int | None = None) -> dict:
    """The size of the model in a ``.tra`` file without building it.

    Returns ``{"model_type", "dialect", "n_states", "n_choices", "n_transitions"}``. In the
    ``prism`` dialect the counts come from the header line (the first lines only are read); in the
    ``storm`` dialect, which has no counts, from one streaming pass over the lines (the largest
    state index and the number of choice changes), still without storing anything.
    """
    path = check_file(tra, max_bytes)
    lines = numbered_lines(path)
    first = _first_data_line(path, lines)
    k, line = first
    tokens = line.split()
    hint = tokens[0].lower()
    if not INDEX.fullmatch(tokens[0]):
        model_type = _hint_type(path, k, hint, tokens)
        top, choices, transitions, last = -1, 0, 0, None
        for k, line in lines:
            t = line.split()
            if not t or _is_comment(line):
                continue
            src = parse_index(t[0], path, k, "source state")
            if model_type == "mdp":
                if len(t) < 4:
                    raise ModelFileError(path, k, f"an MDP transition line is 'i k j x [a]'; got {len(t)} fields")
                key = (src, t[1])
                tgt = parse_index(t[2], path, k, "target state")
            else:
                if len(t) < 3:
                    raise ModelFileError(path, k, f"a DTMC transition line is 'i j x'; got {len(t)} fields")
                key = src
                tgt = parse_index(t[1], path, k, "target state")
            top = max(top, src, tgt)
            transitions += 1
            if key != last:
                choices += 1
                last = key
        S = top + 1
        return {
            "model_type": model_type,
            "dialect": "storm",
            "n_states": S,
            "n_choices": choices if model_type == "mdp" else S,
            "n_transitions": transitions,
        }
    model_type, counts = _prism_counts(path, k, tokens, _header_type(path))
    S = counts[0]
    return {
        "model_type": model_type,
        "dialect": "prism",
        "n_states": S,
        "n_choices": counts[1] if model_type == "mdp" else S,
        "n_transitions": counts[-1],
    }


def _first_data_line(path, lines, what="transitions"):
    for k, line in lines:
        if line.strip() and not _is_comment(line):
            return k, line
    raise ModelFileError(path, 0, f"is empty: no header line (a truncated {what} file?)")


def _header_type(path: Path) -> str | None:
    """The model type of a ``# Transitions (MDP)`` comment before the counts, if any."""
    for k, line in numbered_lines(path):
        if not line.strip():
            continue
        if not _is_comment(line):
            return None
        m = TYPE_HEADER.fullmatch(line.strip())
        if m:
            t = m.group(1).lower()
            if t not in HINTS:
                raise ModelFileError(path, k, f"model type {m.group(1)!r}: only DTMC and MDP files are read")
            return t
    return None


def _hint_type(path, k, hint, tokens) -> str:
    if hint in HINTS and len(tokens) == 1:
        return HINTS[hint]
    if hint in UNSUPPORTED_TYPES:
        raise ModelFileError(path, k, f"model type {tokens[0]!r}: only DTMC and MDP files are read")
    raise ModelFileError(
        path,
        k,
        f"first line {' '.join(tokens)!r} is neither PRISM's counts ('n m' or 'n c m') nor Storm's model type "
        "('dtmc' or 'mdp')",
    )


def _prism_counts(path, k, tokens, header_type) -> tuple[str, list[int]]:
    counts = [parse_index(t, path, k, "header count") for t in tokens]
    if len(counts) == 2:
        model_type = "dtmc"
    elif len(counts) == 3:
        model_type = "mdp"
    elif len(counts) == 4:
        raise ModelFileError(path, k, "the header has 4 counts (a POMDP): only DTMC and MDP files are read")
    else:
        raise ModelFileError(
            path, k, f"the header must be 'n m' (Markov chain) or 'n c m' (MDP); got {len(counts)} numbers"
        )
    if header_type is not None and header_type != model_type:
        raise ModelFileError(
            path, k, f"the header comment names a {header_type.upper()} but the counts line has {len(counts)} numbers"
        )
    if counts[0] < 1:
        raise ModelFileError(path, k, "the header declares 0 states")
    return model_type, counts


# ------------------------------------------------------------------------------------------------
# .tra
# ------------------------------------------------------------------------------------------------


class _Transitions:
    """The transitions of a ``.tra`` file, accumulated in compact buffers while streaming."""

    def __init__(self):
        self.indptr = array("q", [0])  # choice x owns entries indptr[x]:indptr[x+1]
        self.cols = array("q")
        self.vals = array("d")
        self.row_groups = array("q", [0])
        self.labels: list[str] = []
        self.lines = array("q")  # first line of each choice (0: inserted self-loop)
        self.deadlocks: list[int] = []
        self.zeros: set[tuple[int, int]] = set()  # (choice, target) listed with probability 0

    def close_states(self, path: Path, deadlocks: str, frm: int, upto: int, line: int):
        """States ``frm .. upto-1`` have no transition: deadlocks (an error, or one self-loop choice each)."""
        for d in range(frm, upto):
            if deadlocks == "error":
                raise ModelFileError(
                    path,
                    line,
                    f"state {d} has no transition (a deadlock; deadlocks='self_loop' gives it a self-loop)",
                )
            self.deadlocks.append(d)
            self.cols.append(d)
            self.vals.append(1.0)
            self.indptr.append(len(self.cols))
            self.labels.append("")
            self.lines.append(0)
            self.row_groups.append(len(self.labels))


def _tra_dialect(path: Path, lines):
    """``(line number, dialect, model_type, header counts or None, S or None)`` from the first data
    line of a ``.tra`` file: PRISM's starts with the counts, Storm's names the model type."""
    k0, first = _first_data_line(path, lines)
    tokens = first.split()
    if INDEX.fullmatch(tokens[0]):
        dialect = "prism"
        model_type, counts = _prism_counts(path, k0, tokens, _header_type(path))
        S = counts[0]
    else:
        dialect = "storm"
        model_type = _hint_type(path, k0, tokens[0].lower(), tokens)
        counts, S = None, None
    return k0, dialect, model_type, counts, S


def _tra_fields(path: Path, k: int, line: str, tok: list, mdp: bool, dialect: str, S):
    """``(source s, choice c, target j, probability text, action label)`` of one transition line
    (``i k j x [a]`` of an MDP, ``i j x [a]`` of a DTMC, whose labels are not kept)."""
    if tok[0] == "-":
        raise ModelFileError(path, k, "an initial-state line '- ...' (a POMDP file): only DTMC and MDP files are read")
    if mdp:
        if len(tok) not in (4, 5):
            raise ModelFileError(
                path,
                k,
                f"an MDP transition line is 'i k j x' or 'i k j x a'; got {len(tok)} fields {line.strip()!r}",
            )
        s = parse_index(tok[0], path, k, "source state", S)
        c = parse_index(tok[1], path, k, f"choice index of state {s}")
        j = parse_index(tok[2], path, k, "target state", S)
        xs, a = tok[3], (tok[4] if len(tok) == 5 else "")
    else:
        if len(tok) not in (3, 4):
            raise ModelFileError(
                path, k, f"a DTMC transition line is 'i j x' or 'i j x a'; got {len(tok)} fields {line.strip()!r}"
            )
        if len(tok) == 4 and DECIMAL.fullmatch(tok[3]):
            raise ModelFileError(
                path,
                k,
                f"{line.strip()!r} has a choice column ('i k j x' is an MDP line) but the file is a Markov chain "
                + ("(its header has 2 counts)" if dialect == "prism" else "(its first line says dtmc)"),
            )
        s = parse_index(tok[0], path, k, "source state", S)
        c = 0
        j = parse_index(tok[1], path, k, "target state", S)
        xs, a = tok[2], ""  # a DTMC's per-transition action labels are not kept
    return s, c, j, xs, a


def _check_tra_counts(path: Path, k0: int, counts, mdp: bool, n_lines: int, t: _Transitions):
    """The choices and transitions a PRISM ``.tra`` header declares are those the file has."""
    declared = {"transitions": counts[-1], "choices": counts[1] if mdp else None}
    found = {"transitions": n_lines, "choices": len(t.labels) - len(t.deadlocks)}
    for what in ("choices", "transitions") if mdp else ("transitions",):
        if declared[what] != found[what]:
            raise ModelFileError(
                path,
                k0,
                f"the header declares {declared[what]} {what} but the file has {found[what]} "
                + ("(a truncated file?)" if found[what] < declared[what] else ""),
            )


def _read_tra(path: Path, deadlocks: str):
    """``(model_type, dialect, S, _Transitions)``."""
    lines = numbered_lines(path)
    k0, dialect, model_type, counts, S = _tra_dialect(path, lines)
    mdp = model_type == "mdp"
    t = _Transitions()
    intern: dict[str, str] = {}
    last_s, last_k = -1, -1
    choice_targets: dict[int, int] = {}
    label = None
    n_lines = 0
    top = -1  # largest state index seen (storm dialect: S = top + 1)
    for k, line in lines:
        tok = line.split()
        if not tok or _is_comment(line):
            continue
        n_lines += 1
        s, c, j, xs, a = _tra_fields(path, k, line, tok, mdp, dialect, S)
        if s < last_s:
            raise ModelFileError(path, k, f"source states out of order: state {s} after state {last_s}")
        new_choice = False
        if s > last_s:
            if c != 0:
                raise ModelFileError(path, k, f"choices of state {s} out of order: its first choice is {c}, not 0")
            if last_s >= 0:
                t.indptr.append(len(t.cols))  # close the last choice and state
                t.row_groups.append(len(t.labels))
            t.close_states(path, deadlocks, last_s + 1, s, k)
            last_s, last_k, new_choice = s, 0, True
        elif c != last_k:
            if c != last_k + 1:
                raise ModelFileError(
                    path,
                    k,
                    f"choices of state {s} out of order: choice {c} after choice {last_k} (expected {last_k + 1})",
                )
            t.indptr.append(len(t.cols))  # close the last choice
            last_k, new_choice = c, True
        if new_choice:
            t.labels.append(intern.setdefault(a, a))
            t.lines.append(k)
            choice_targets = {}
            label = a
        elif mdp and a != label:
            raise ModelFileError(
                path,
                k,
                f"state {s}, choice {c}: action label {a!r} differs from {label!r} on line {t.lines[-1]} "
                "(all transitions of a choice carry the same label)",
            )
        if j in choice_targets:
            raise ModelFileError(
                path, k, f"state {s}, choice {c}: a second transition to state {j} (first on line {choice_targets[j]})"
            )
        choice_targets[j] = k
        p = parse_number(xs, path, k, f"probability of state {s}, choice {c} to state {j}")
        if p < 0:
            raise ModelFileError(path, k, f"state {s}, choice {c}: probability of state {j} is negative: {xs}")
        top = max(top, s, j)
        if p > 0:  # an explicit zero is no transition
            t.cols.append(j)
            t.vals.append(p)
        else:
            t.zeros.add((len(t.labels) - 1, j))
    if last_s < 0:
        raise ModelFileError(path, 0, "has no transition line (a truncated file?)")
    t.indptr.append(len(t.cols))
    t.row_groups.append(len(t.labels))
    end = k
    if dialect == "storm":
        S = top + 1
    t.close_states(path, deadlocks, last_s + 1, S, end)
    if dialect == "prism":
        _check_tra_counts(path, k0, counts, mdp, n_lines, t)
    return model_type, dialect, S, t


# ------------------------------------------------------------------------------------------------
# .lab, .sta
# ------------------------------------------------------------------------------------------------


def _read_labels(path: Path, S: int):
    """``(labels: name -> bool (S,), initial states or None)`` from a ``.lab`` file of either
    dialect (Storm's starts with ``#DECLARATION``; PRISM's with ``0="init" ...``)."""
    for _, line in numbered_lines(path):
        if line.strip():
            if line.split()[0] == "#DECLARATION":
                return _read_storm_lab(path, S)
            break
    return _read_prism_lab(path, S)


def _read_prism_lab(path: Path, S: int):
    lines = numbered_lines(path)
    k0, first = _first_data_line(path, lines, "labels")
    if not LAB_DECL.match(first):
        raise ModelFileError(path, k0, f"first line {first.strip()[:40]!r} is not a label declaration '0=\"init\" ...'")
    names, pos, idx = [], 0, []
    for m in LAB_DECL.finditer(first):
        if first[pos : m.start()].strip():
            break
        idx.append(int(m.group(1)))
        names.append(m.group(2))
        pos = m.end()
    if first[pos:].strip():
        raise ModelFileError(path, k0, f"cannot read the label declaration at {first[pos:].strip()[:30]!r}")
    if idx != list(range(len(idx))):
        raise ModelFileError(path, k0, f"label indices must be 0, 1, 2, ... in order; got {idx}")
    return _lab_body(path, lines, names, "prism", S)


def _read_storm_lab(path: Path, S: int):
    lines = numbered_lines(path)
    names, in_decl, started = [], False, False
    for k, line in lines:
        tok = line.split()
        if not tok:
            continue
        for i, w in enumerate(tok):
            if w == "#DECLARATION":
                if started:
                    raise ModelFileError(path, k, "#DECLARATION given twice")
                in_decl = started = True
            elif w == "#END":
                if not in_decl:
                    raise ModelFileError(path, k, "#END without #DECLARATION")
                if i != len(tok) - 1:
                    raise ModelFileError(path, k, "text after #END on the same line")
                return _lab_body(path, lines, names, "storm", S)
            elif in_decl:
                if INDEX.fullmatch(w):
                    raise ModelFileError(path, k, "a state line before #END: no #END after the label declaration")
                if w in names:
                    raise ModelFileError(path, k, f"label {w!r} declared twice")
                names.append(w)
            else:
                raise ModelFileError(path, k, f"expected #DECLARATION, got {w!r}")
    raise ModelFileError(path, 0, "no #END after the label declaration (a truncated file?)")


def _lab_body(path, lines, names, dialect, S):
    if len(set(names)) != len(names):
        dup = next(n for n in names if names.count(n) > 1)
        raise ModelFileError(path, 0, f"label {dup!r} declared twice")
    sets = [np.zeros(S, dtype=bool) for _ in names]
    index = {n: i for i, n in enumerate(names)}
    for k, line in lines:
        if not line.strip() or (dialect == "prism" and _is_comment(line)):
            continue
        if dialect == "prism":
            head, colon, rest = line.partition(":")
            if not colon:
                raise ModelFileError(path, k, f"a label line is 's: i j ...'; got {line.strip()!r}")
            s = parse_index(head.strip(), path, k, "state", S)
            for w in rest.split():
                i = parse_index(w, path, k, f"label index of state {s}")
                if i >= len(names):
                    raise ModelFileError(
                        path,
                        k,
                        f"state {s}: label index {i} is not declared (the first line declares 0..{len(names) - 1})",
                    )
                sets[i][s] = True
        else:
            tok = line.split()
            s = parse_index(tok[0], path, k, "state", S)
            for w in tok[1:]:
                if w not in index:
                    raise ModelFileError(path, k, f"state {s}: label {w!r} is not declared (declared: {names})")
                sets[index[w]][s] = True
    labels = dict(zip(names, sets))
    init = labels.pop("init", None)
    return labels, (None if init is None else np.flatnonzero(init).astype(np.int64))


def _read_sta(path: Path, S: int) -> tuple[str, ...]:
    lines = numbered_lines(path)
    k0, first = _first_data_line(path, lines, "states")
    head = first.strip()
    if not (head.startswith("(") and head.endswith(")")):
        raise ModelFileError(path, k0, f"the first line of a states file is '(x,y,...)'; got {head[:40]!r}")
    variables = [v.strip() for v in head[1:-1].split(",")]
    if not all(IDENT.fullmatch(v) for v in variables):
        raise ModelFileError(path, k0, f"bad variable list {head!r}")
    names: list[str | None] = [None] * S
    for k, line in lines:
        if not line.strip() or _is_comment(line):
            continue
        idx, colon, rest = line.strip().partition(":")
        rest = rest.strip()
        if not colon or not (rest.startswith("(") and rest.endswith(")")):
            raise ModelFileError(path, k, f"a states line is 'i:(x,y,...)'; got {line.strip()!r}")
        s = parse_index(idx, path, k, "state", S)
        values = [v.strip() for v in rest[1:-1].split(",")]
        if len(values) != len(variables):
            raise ModelFileError(path, k, f"state {s}: {len(values)} values for {len(variables)} variables")
        if names[s] is not None:
            raise ModelFileError(path, k, f"state {s} is listed twice")
        name = valuation_name(variables, values)
        if parse_valuation(name) is None:
            raise ModelFileError(path, k, f"state {s}: values must be integers or true/false; got {rest!r}")
        names[s] = name
    missing = [s for s, x in enumerate(names) if x is None]
    if missing:
        raise ModelFileError(path, 0, f"state {missing[0]} has no line ({len(missing)} states missing)")
    return tuple(names)


# ------------------------------------------------------------------------------------------------
# rewards
# ------------------------------------------------------------------------------------------------


def _reward_header(path: Path, dialect: str, kind: str):
    """``(name or None, first data line (k, tokens), line iterator)`` of a reward file."""
    lines = numbered_lines(path)
    name = None
    for k, line in lines:
        s = line.strip()
        if not s:
            continue
        if s.startswith("#"):
            m = REWARD_NAME.fullmatch(s)
            if m:
                if name is not None:
                    raise ModelFileError(path, k, "a second reward structure name")
                name = m.group(1)
            other = "transition" if kind == "state" else "state"
            if re.fullmatch(rf"#\s*{other} rewards\s*", s, re.I):
                raise ModelFileError(path, k, f"this is a {other} rewards file, given as {kind} rewards")
            continue
        return name, (k, s.split()), lines
    return name, None, lines


def _read_srew(path: Path, dialect: str, S: int):
    """``(name or None, state rewards (S,))``."""
    name, first, lines = _reward_header(path, dialect, "state")
    r = np.zeros(S)
    seen = np.zeros(S, dtype=bool)
    if first is None:
        if dialect == "prism":
            raise ModelFileError(path, 0, "has no header line 'n m' (a truncated file?)")
        return name, r
    declared = None
    rows = [first] if dialect == "storm" else []
    if dialect == "prism":
        k, tok = first
        if len(tok) != 2:
            raise ModelFileError(path, k, f"the header of a state rewards file is 'n m'; got {' '.join(tok)!r}")
        n, declared = (parse_index(t, path, k, "header count") for t in tok)
        if n != S:
            raise ModelFileError(path, k, f"the header declares {n} states; the model has {S}")
    count = 0

    def rows_iter():
        yield from rows
        for k, line in lines:
            if line.strip() and not _is_comment(line):
                yield k, line.split()

    for k, tok in rows_iter():
        if len(tok) != 2:
            raise ModelFileError(path, k, f"a state reward line is 'i r'; got {len(tok)} fields")
        s = parse_index(tok[0], path, k, "state", S)
        if seen[s]:
            raise ModelFileError(path, k, f"state {s} has a second reward line")
        seen[s] = True
        r[s] = parse_number(tok[1], path, k, f"state reward of state {s}")
        count += 1
    if declared is not None and declared != count:
        raise ModelFileError(
            path,
            first[0],
            f"the header declares {declared} rewards but the file has {count}"
            + (" (a truncated file?)" if count < declared else ""),
        )
    return name, r


def _read_trew(path: Path, dialect: str, model_type: str, row_groups: np.ndarray, P: sp.csr_array, zeros=frozenset()):
    """``(name or None, choice rewards (n,))``: ``sum_s2 P(s2|x) r(x, s2)``; exactly ``r`` where a
    choice lists every one of its transitions with the same value ``r`` (docs/method.md#model-files)."""
    name, first, lines = _reward_header(path, dialect, "transition")
    S, n = P.shape[1], P.shape[0]
    mdp = model_type == "mdp"
    rvals = np.zeros(P.nnz)
    listed = np.zeros(P.nnz, dtype=bool)
    if first is None:
        if dialect == "prism":
            raise ModelFileError(path, 0, "has no header line (a truncated file?)")
        return name, np.zeros(n)
    declared = None
    rows = [first] if dialect == "storm" else []
    if dialect == "prism":
        k, tok = first
        want = 3 if mdp else 2
        if len(tok) != want:
            raise ModelFileError(
                path,
                k,
                f"the header of an {'MDP' if mdp else 'DTMC'} transition rewards file is "
                f"{'n c m' if mdp else 'n m'}; got {' '.join(tok)!r}",
            )
        counts = [parse_index(t, path, k, "header count") for t in tok]
        if counts[0] != S:
            raise ModelFileError(path, k, f"the header declares {counts[0]} states; the model has {S}")
        if mdp and counts[1] != n:
            raise ModelFileError(path, k, f"the header declares {counts[1]} choices; the model has {n}")
        declared = counts[-1]
    count = 0

    def rows_iter():
        yield from rows
        for k, line in lines:
            if line.strip() and not _is_comment(line):
                yield k, line.split()

    for k, tok in rows_iter():
        if mdp:
            if len(tok) != 4:
                raise ModelFileError(path, k, f"an MDP transition reward line is 'i k j r'; got {len(tok)} fields")
            s = parse_index(tok[0], path, k, "source state", S)
            c = parse_index(tok[1], path, k, f"choice index of state {s}")
            nc = int(row_groups[s + 1] - row_groups[s])
            if c >= nc:
                raise ModelFileError(path, k, f"state {s} has {nc} choice(s); choice {c} does not exist")
            j = parse_index(tok[2], path, k, "target state", S)
            v = tok[3]
        else:
            if len(tok) != 3:
                raise ModelFileError(path, k, f"a DTMC transition reward line is 'i j r'; got {len(tok)} fields")
            s = parse_index(tok[0], path, k, "source state", S)
            c = 0
            j = parse_index(tok[1], path, k, "target state", S)
            v = tok[2]
        x = int(row_groups[s]) + c
        lo, hi = P.indptr[x], P.indptr[x + 1]
        pos = lo + int(np.searchsorted(P.indices[lo:hi], j))
        if (pos >= hi or P.indices[pos] != j) and (x, j) in zeros:
            count += 1  # a reward on a transition listed with probability 0 adds nothing
            continue
        if pos >= hi or P.indices[pos] != j:
            raise ModelFileError(
                path, k, f"state {s}, choice {c}: reward for a transition to state {j} that does not exist"
            )
        if listed[pos]:
            raise ModelFileError(path, k, f"state {s}, choice {c}: a second reward for the transition to state {j}")
        listed[pos] = True
        rvals[pos] = parse_number(v, path, k, f"transition reward of state {s}, choice {c} to state {j}")
        count += 1
    if declared is not None and declared != count:
        raise ModelFileError(
            path,
            first[0],
            f"the header declares {declared} rewards but the file has {count}"
            + (" (a truncated file?)" if count < declared else ""),
        )
    return name, expected_choice_rewards(P, rvals, listed)


def expected_choice_rewards(P: sp.csr_array, r: np.ndarray, listed: np.ndarray | None = None) -> np.ndarray:
    """Choice rewards ``(n,)`` from transition rewards ``r`` aligned with ``P.data``:
    ``sum_s2 P(s2 | x) r(x, s2)`` in float64, summed in target order; a choice all of whose
    transitions are ``listed`` with one common value ``v`` gets exactly ``v`` (PRISM writes a choice
    reward that way; the sum would differ from ``v`` in the last bits). ``listed=None``: all listed."""
    n = P.shape[0]
    if P.nnz == 0:
        return np.zeros(n)
    starts = P.indptr[:-1]
    out = np.add.reduceat(P.data * r, starts)
    out[np.diff(P.indptr) == 0] = 0.0
    listed = np.ones(P.nnz, dtype=bool) if listed is None else listed
    all_listed = np.logical_and.reduceat(listed, starts)
    r_max = np.maximum.reduceat(r, starts)
    r_min = np.minimum.reduceat(r, starts)
    same = all_listed & (r_max == r_min)
    out[same] = r_max[same]
    return out


# ------------------------------------------------------------------------------------------------
# read
# ------------------------------------------------------------------------------------------------


def reward_name_from_file(path) -> str:
    """The reward structure name a reward file's name gives when its contents name none:
    ``<name>`` of Storm's ``<model>.<name>.state.rew`` / ``<model>.<name>.trans.rew``, else the
    part of the file name before its first dot (``leader3.srew`` -> ``leader3``)."""
    parts = Path(path).name.split(".")
    if len(parts) >= 4 and parts[-1] == "rew" and parts[-2] in ("state", "trans"):
        return parts[-3]
    return parts[0]


def explicit_names(tra, lab=None, srew=(), trew=(), *, max_bytes: int | None = None):
    """The :class:`~rdabs.formats.ModelNames` of explicit files without reading the transitions:
    the labels of the ``.lab`` file (read in full: it is checked against the ``.tra``'s number of
    states, from :func:`peek_explicit`; ``init`` is not a label, as in :func:`read_explicit`) and
    the reward structure names of the reward files (their ``# Reward structure`` headers, else
    their file names, :func:`reward_name_from_file`)."""
    from rdabs.formats.convert import ModelNames

    head = peek_explicit(tra, max_bytes=max_bytes)
    labels = {}
    if lab is not None:
        labels, _ = _read_labels(check_file(lab, max_bytes), head["n_states"])
    rewards = {}
    for kind, files in (("state", _as_list(srew)), ("transition", _as_list(trew))):
        for p in files:
            name, _, _ = _reward_header(check_file(p, max_bytes), head["dialect"], kind)
            rewards.setdefault(reward_name_from_file(p) if name is None else name)
    return ModelNames(labels=tuple(sorted(labels)), rewards=tuple(rewards))


def _as_list(x) -> list:
    if x is None:
        return []
    if isinstance(x, (str, Path)):
        return [x]
    return list(x)


def read_explicit(
    tra,
    lab=None,
    srew=(),
    trew=(),
    sta=None,
    *,
    chlab=None,
    max_bytes: int | None = None,
    deadlocks: str = "error",
    duplicate_labels: str = "error",
) -> LabelledModel:
    """A :class:`~rdabs.formats.LabelledModel` from PRISM explicit files (module docstring).

    ``tra``: the transitions; ``lab``: labels (``init`` gives the initial states; without it, or
    without a ``.lab``, state 0 is the initial state, as in PRISM); ``srew`` / ``trew``: one path or
    a list of state / transition reward files; ``sta``: the state valuations (state names
    ``x=1,y=2``); ``chlab``: a Storm choice-labelling file (the choice labels of a ``storm``
    dialect MDP, whose ``.tra`` carries none). Each reward file's structure is named by its ``# Reward structure "name"``
    comment, else by its file stem; a state and a transition reward file with the same name form
    one structure. A transition reward becomes the expected choice reward
    ``sum_s2 P(s2 | x) r(x, s2)`` (:func:`expected_choice_rewards`). ``max_bytes`` limits each
    file's size (checked before reading). ``deadlocks``: a state without transitions is an
    ``"error"`` (default) or gets one unlabelled self-loop choice (``"self_loop"``, PRISM's and
    Storm's default; such states get the label ``deadlock``). ``duplicate_labels``: two choices of
    a state with the same action label (an MDP file without action labels has them wherever a
    state has several choices) are an ``"error"`` (default) or renamed by their index within the
    state (``"index"``: :func:`rdabs.formats.model.rename_duplicate_labels`).

    Every problem raises :class:`~rdabs.formats.ModelFileError` naming the file, the line and
    the state/choice.
    """
    if deadlocks not in DEADLOCKS:
        raise ValueError(f"deadlocks must be one of {DEADLOCKS}, got {deadlocks!r}")
    if duplicate_labels not in DUPLICATE_LABELS:
        raise ValueError(f"duplicate_labels must be one of {DUPLICATE_LABELS}, got {duplicate_labels!r}")
    tra_path = check_file(tra, max_bytes)
    paths = {
        "lab": None if lab is None else check_file(lab, max_bytes),
        "sta": None if sta is None else check_file(sta, max_bytes),
        "chlab": None if chlab is None else check_file(chlab, max_bytes),
        "srew": [check_file(p, max_bytes) for p in _as_list(srew)],
        "trew": [check_file(p, max_bytes) for p in _as_list(trew)],
    }
    model_type, dialect, S, t = _read_tra(tra_path, deadlocks)
    P = _tra_matrix(t, S)
    row_groups = np.frombuffer(t.row_groups, dtype=np.int64).copy()
    choice_labels = _explicit_choice_labels(t, paths["chlab"], row_groups, tra_path, duplicate_labels)
    labels, init = _explicit_labels(paths["lab"], S, t.deadlocks)
    state_names = None if paths["sta"] is None else _read_sta(paths["sta"], S)
    rewards = _explicit_rewards(paths, dialect, model_type, S, row_groups, P, t.zeros)
    meta = {
        "format": "explicit",
        "dialect": dialect,
        "files": {k: (str(v) if not isinstance(v, list) else [str(x) for x in v]) for k, v in paths.items()},
        "tra": str(tra_path),
        "deadlock_states": list(t.deadlocks),
        "initial_states_rule": "label init" if init is not None else "state 0 (no init label)",
    }
    try:
        return LabelledModel(
            model_type=model_type,
            row_groups=row_groups,
            P=P,
            choice_labels=choice_labels,
            labels=labels,
            rewards=rewards,
            initial_states=init if init is not None else np.zeros(1, dtype=np.int64),
            state_names=state_names,
            meta=meta,
        )
    except ModelValidationError as e:
        line = int(t.lines[e.choice]) if e.choice is not None and e.choice < len(t.lines) else 0
        hint = ""
        if model_type == "dtmc" and "sum to" in e.problem:
            hint = " (a CTMC's rates? only DTMCs and MDPs are read)"
        if "same action label" in e.problem:
            hint = " (duplicate_labels='index' renames such choices by their index in the state)"
        raise ModelFileError(tra_path, line, e.problem + hint) from None


def _explicit_labels(lab, S: int, deadlock_states: list) -> tuple[dict, np.ndarray | None]:
    """``(labels, initial states or None)`` of the ``.lab`` file, the deadlock states labelled ``deadlock``."""
    labels, init = {}, None
    if lab is not None:
        labels, init = _read_labels(lab, S)
    if deadlock_states:
        dl = labels.setdefault("deadlock", np.zeros(S, dtype=bool))
        dl[deadlock_states] = True
    return labels, init


def _tra_matrix(t: _Transitions, S: int) -> sp.csr_array:
    """``P`` (choices x states) from the transitions read, indices sorted."""
    indptr = np.frombuffer(t.indptr, dtype=np.int64).copy()
    P = sp.csr_array(
        (np.frombuffer(t.vals, dtype=np.float64).copy(), np.frombuffer(t.cols, dtype=np.int64).copy(), indptr),
        shape=(len(t.labels), S),
    )
    P.sort_indices()
    return P


def _explicit_choice_labels(t: _Transitions, chlab, row_groups, tra_path, duplicate_labels: str) -> tuple:
    """The choice labels: the ``.tra`` file's, or a Storm choice-labelling file's; duplicates in a
    state renamed by their index where ``duplicate_labels="index"``."""
    choice_labels = tuple(t.labels)
    if chlab is not None:
        if any(choice_labels):
            raise ModelFileError(chlab, 0, "the transitions file already labels its choices")
        choice_labels = read_storm_choice_labels(chlab, row_groups)
    if duplicate_labels == "index":
        try:
            choice_labels = rename_duplicate_labels(row_groups, choice_labels)
        except ModelValidationError as e:
            raise ModelFileError(tra_path, 0, e.problem) from None
    return choice_labels


def _explicit_rewards(paths: dict, dialect: str, model_type: str, S: int, row_groups, P, zeros) -> dict:
    """The reward structures of the state and transition reward files, by name (one state and one
    transition file at most per structure)."""
    parts: dict[str, dict] = {}
    for kind, files in (("state", paths["srew"]), ("choice", paths["trew"])):
        for p in files:
            if kind == "state":
                name, arr = _read_srew(p, dialect, S)
            else:
                name, arr = _read_trew(p, dialect, model_type, row_groups, P, zeros)
            name = reward_name_from_file(p) if name is None else name
            slot = parts.setdefault(name, {})
            if kind in slot:
                raise ModelFileError(
                    p, 0, f"a second {kind} reward file for reward structure {name!r} ({slot[kind][0]})"
                )
            slot[kind] = (p, arr)
    return {
        name: RewardStructure(
            state=slot["state"][1] if "state" in slot else None,
            choice=slot["choice"][1] if "choice" in slot else None,
        )
        for name, slot in parts.items()
    }


# ------------------------------------------------------------------------------------------------
# write
# ------------------------------------------------------------------------------------------------


def _check_names(model: LabelledModel, dialect: str):
    for name in list(model.labels) + list(model.rewards):
        if not IDENT.fullmatch(name):
            raise ValueError(
                f"label / reward structure name {name!r} cannot be written in an explicit file (not an identifier)"
            )
    for a in set(model.choice_labels):
        if a and not IDENT.fullmatch(a):
            raise ValueError(f"action label {a!r} cannot be written in an explicit file (not an identifier)")
    if model.state_names is not None:
        vals = [parse_valuation(x) for x in model.state_names]
        bad = [i for i, v in enumerate(vals) if v is None]
        if bad:
            raise ValueError(
                f"state name {model.state_names[bad[0]]!r} is not a valuation 'x=1,b=true' (no .sta possible)"
            )
        variables = [v for v, _ in vals[0]]
        for i, v in enumerate(vals):
            if [a for a, _ in v] != variables:
                raise ValueError(f"state {i}'s valuation has variables {[a for a, _ in v]}, state 0's {variables}")


def write_explicit(model: LabelledModel, stem, *, dialect: str = "prism") -> dict:
    """Write ``model`` as explicit files ``<stem>.tra``, ``.lab`` and, where the model has them,
    reward files and ``.sta``; returns ``{"tra": path, "lab": path, "srew": [...], "trew": [...],
    "sta": path or None, "chlab": path or None}``.

    ``dialect="prism"`` writes what PRISM reads and writes (counts headers, ``0="init"`` label
    declarations, reward files with their ``# Reward structure "name"`` header; one structure goes
    to ``<stem>.srew`` / ``<stem>.trew``, several to ``<stem>1.srew``, ``<stem>2.srew``, ... as
    ``prism -exportmodel`` names them); ``dialect="storm"`` writes Storm's explicit input (model
    type line, ``#DECLARATION`` labels, header-less reward files named
    ``<stem>.<name>.state.rew`` / ``<stem>.<name>.trans.rew`` as Storm's examples are (Storm reads
    one structure: only the first is written; it cannot read an empty file: a part that is zero
    everywhere is not written), choice labels in ``<stem>.chlab``). Choice rewards go to ``.trew``
    with the same value on every transition of the choice, so that they read back exactly.
    Probabilities and rewards are written as the shortest decimals that read back bit for bit.
    """
    if dialect not in DIALECTS:
        raise ValueError(f"dialect must be one of {DIALECTS}, got {dialect!r}")
    _check_names(model, dialect)
    stem = Path(stem)
    stem.parent.mkdir(parents=True, exist_ok=True)
    out = {"tra": Path(f"{stem}.tra"), "lab": Path(f"{stem}.lab"), "srew": [], "trew": [], "sta": None, "chlab": None}
    mdp = model.model_type == "mdp"
    rg = model.row_groups
    n = model.n_choices
    local = np.arange(n) - np.repeat(rg[:-1], np.diff(rg))
    _write_tra(model, out["tra"], dialect, local)
    _write_lab(model, out["lab"], dialect)
    structures = list(model.rewards.items())
    if dialect == "storm":
        structures = structures[:1]
    for i, (name, r) in enumerate(structures, 1):
        suffix = "" if len(structures) == 1 else str(i)
        srew, trew = (f"{stem}{suffix}.srew", f"{stem}{suffix}.trew")
        if dialect == "storm":
            srew, trew = (f"{stem}.{name}.state.rew", f"{stem}.{name}.trans.rew")
        storm_skip = dialect == "storm"  # Storm cannot read an empty file: an all-zero part is not written
        if r.state is not None and not (storm_skip and not r.state.any()):
            out["srew"].append(_write_srew(model, Path(srew), dialect, name, r.state))
        if r.choice is not None and not (storm_skip and not r.choice.any()):
            out["trew"].append(_write_trew(model, Path(trew), dialect, name, r.choice, local))
    if model.state_names is not None:
        out["sta"] = Path(f"{stem}.sta")
        vals = [parse_valuation(x) for x in model.state_names]
        with open(out["sta"], "w") as fh:
            fh.write("(" + ",".join(v for v, _ in vals[0]) + ")\n")
            for s, v in enumerate(vals):
                fh.write(f"{s}:(" + ",".join(x for _, x in v) + ")\n")
    if dialect == "storm" and mdp and any(model.choice_labels):
        out["chlab"] = Path(f"{stem}.chlab")
        _write_chlab(model, out["chlab"], local)
    return out


def _write_tra(model: LabelledModel, path: Path, dialect: str, local):
    """The ``.tra`` file: a counts header (PRISM) or the model type (Storm), then one line per
    transition ``s [k] j p [a]`` (``local``: each choice's index within its state)."""
    mdp = model.model_type == "mdp"
    P, S, n, cs = model.P, model.n_states, model.n_choices, model.choice_state
    with open(path, "w") as fh:
        if dialect == "prism":
            fh.write(f"{S} {n} {P.nnz}\n" if mdp else f"{S} {P.nnz}\n")
        else:
            fh.write("mdp\n" if mdp else "dtmc\n")
        for x in range(n):
            head = f"{cs[x]} {local[x]} " if mdp else f"{cs[x]} "
            tail = f" {model.choice_labels[x]}" if mdp and model.choice_labels[x] and dialect == "prism" else ""
            for k in range(P.indptr[x], P.indptr[x + 1]):
                fh.write(f"{head}{P.indices[k]} {format_number(P.data[k])}{tail}\n")


def _write_lab(model: LabelledModel, path: Path, dialect: str):
    """The ``.lab`` file: ``init`` and the labels, declared PRISM's way or Storm's (``#DECLARATION``)."""
    S = model.n_states
    with open(path, "w") as fh:
        names = ["init"] + list(model.labels)
        sets = [np.isin(np.arange(S), model.initial_states)] + [model.labels[k] for k in model.labels]
        if dialect == "prism":
            fh.write(" ".join(f'{i}="{nm}"' for i, nm in enumerate(names)) + "\n")
            for s in range(S):
                idx = [str(i) for i in range(len(names)) if sets[i][s]]
                if idx:
                    fh.write(f"{s}: {' '.join(idx)}\n")
        else:
            fh.write("#DECLARATION\n" + " ".join(names) + "\n#END\n")
            for s in range(S):
                labs = [nm for i, nm in enumerate(names) if sets[i][s]]
                if labs:
                    fh.write(f"{s} {' '.join(labs)}\n")


def _write_srew(model: LabelledModel, p: Path, dialect: str, name: str, state) -> Path:
    """A state reward file of structure ``name`` (its nonzero entries); returns its path."""
    S = model.n_states
    nz = np.flatnonzero(state)
    with open(p, "w") as fh:
        if dialect == "prism":
            fh.write(f'# Reward structure "{name}"\n# State rewards\n{S} {nz.size}\n')
        for s in nz:
            fh.write(f"{s} {format_number(state[s])}\n")
    return p


def _write_trew(model: LabelledModel, p: Path, dialect: str, name: str, choice, local) -> Path:
    """A transition reward file of structure ``name``: each nonzero choice reward on every
    transition of its choice (so that it reads back exactly); returns its path."""
    mdp = model.model_type == "mdp"
    P, S, n, cs = model.P, model.n_states, model.n_choices, model.choice_state
    nz = np.flatnonzero(choice)
    m = int(np.diff(P.indptr)[nz].sum())
    with open(p, "w") as fh:
        if dialect == "prism":
            fh.write(f'# Reward structure "{name}"\n# Transition rewards\n')
            fh.write(f"{S} {n} {m}\n" if mdp else f"{S} {m}\n")
        for x in nz:
            head = f"{cs[x]} {local[x]} " if mdp else f"{cs[x]} "
            v = format_number(choice[x])
            for k in range(P.indptr[x], P.indptr[x + 1]):
                fh.write(f"{head}{P.indices[k]} {v}\n")
    return p


def _write_chlab(model: LabelledModel, path: Path, local):
    """Storm's choice-labelling file: the labels used, then ``s k label`` per labelled choice."""
    cs = model.choice_state
    used = list(dict.fromkeys(a for a in model.choice_labels if a))
    with open(path, "w") as fh:
        fh.write("#DECLARATION\n" + " ".join(used) + "\n#END\n")
        for x in range(model.n_choices):
            if model.choice_labels[x]:
                fh.write(f"{cs[x]} {local[x]} {model.choice_labels[x]}\n")


def read_storm_choice_labels(path, row_groups: np.ndarray) -> tuple[str, ...]:
    """The choice labels of a Storm choice-labelling file (``#DECLARATION ... #END``, then
    ``s k label`` lines) for the choices of ``row_groups`` (int64 ``(S+1,)``; "" where a choice has
    none; several labels of one choice are joined with ``_``, as Storm's DRN export does)."""
    path = check_file(path)
    lines = numbered_lines(path)
    names, in_decl = [], False
    for k, line in lines:
        tok = line.split()
        done = False
        for w in tok:
            if w == "#DECLARATION":
                in_decl = True
            elif w == "#END":
                done = True
                break
            elif in_decl:
                names.append(w)
            else:
                raise ModelFileError(path, k, f"expected #DECLARATION, got {w!r}")
        if done:
            break
    else:
        raise ModelFileError(path, 0, "no #END after the label declaration")
    S, n = len(row_groups) - 1, int(row_groups[-1])
    got: list[list[str]] = [[] for _ in range(n)]
    for k, line in lines:
        tok = line.split()
        if not tok:
            continue
        s = parse_index(tok[0], path, k, "state", S)
        c = parse_index(tok[1] if len(tok) > 1 else "", path, k, f"choice of state {s}")
        nc = int(row_groups[s + 1] - row_groups[s])
        if c >= nc:
            raise ModelFileError(path, k, f"state {s} has {nc} choice(s); choice {c} does not exist")
        for w in tok[2:]:
            if w not in names:
                raise ModelFileError(path, k, f"label {w!r} is not declared")
            got[int(row_groups[s]) + c].append(w)
    return tuple("_".join(sorted(g)) for g in got)
