"""Storm's DRN ("direct encoding") files, read and written in pure Python
(docs/usage.md#model-files; semantics: docs/method.md#model-files).

A DRN file is a header of ``@`` sections, then ``@model`` and one block per state (Storm indents
with tabs)::

    // comment
    @type: MDP
    @value_type: double
    @parameters
    (empty line)
    @reward_models
    steps coins
    @nr_states
    3
    @nr_choices
    4
    @model
    state 0 [0, 1] init start
    //[x=0    & b]
        action a [1, 0]
                1 : 0.5
                2 : 1/2
        action __NOLABEL__ [1, 0]
                0 : 1

``state <id> [state rewards] <labels>`` (ids 0, 1, 2, ... in order; a label with whitespace is
quoted), an optional valuation comment ``//[x=0 & b]`` right after it (written by
``storm --exportbuild`` / ``stormpy.export_to_drn`` when the model has valuations; kept as the
state name ``x=0,b=true`` when every state has one; a true Boolean that Storm writes as an empty
item takes its name from the same position in another state), ``action <label> [choice rewards]`` (``__NOLABEL__``: no label), and
``target : probability`` transitions. Values are decimals or exact rationals ``p/q`` (rounded once
to the nearest float64). Only ``DTMC`` and ``MDP`` files with constant values are read.

Reading is streaming (memory grows with the number of transitions); :func:`peek_drn` returns the
counts from the header and a line count without building the model.
"""

from __future__ import annotations

import re
from array import array

import numpy as np
import scipy.sparse as sp

from rdabs.formats.common import (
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
from rdabs.formats.valuations import name_to_storm_valuation, storm_valuation_items, storm_valuations_to_names

NOLABEL = "__NOLABEL__"
TYPES = {"DTMC": "dtmc", "MDP": "mdp"}
SECTIONS = (
    "@type:",
    "@value_type:",
    "@parameters",
    "@placeholders",
    "@reward_models",
    "@nr_states",
    "@nr_choices",
    "@model",
)
VALUE_TYPES = ("double", "rational")
LABEL = re.compile(r'"([^"]+?)"(?=\s|$)|([^\s"]+)')
DEADLOCKS = ("error", "self_loop")
#: A row sum this close to 1 (but farther than ROW_SUM_ATOL) is taken for rounded decimals in the
#: error message's hint.
ROUNDED_SUM_ATOL = 1e-6


def _header(path):
    """``(header dict, line iterator positioned after @model, line number of @model)``."""
    lines = numbered_lines(path)
    h = {"type": None, "value_type": None, "reward_models": None, "nr_states": None, "nr_choices": None}

    def next_line(k, what):
        for k2, line in lines:
            return k2, line
        raise ModelFileError(path, k, f"the file ends after {what} (a truncated file?)")

    for k, line in lines:
        s = line.strip()
        if not s or s.startswith("//"):
            continue
        if s.startswith("@type:"):
            if h["type"] is not None:
                raise ModelFileError(path, k, "@type declared twice")
            t = s[len("@type:") :].strip()
            if t not in TYPES:
                raise ModelFileError(path, k, f"model type {t!r}: only DTMC and MDP files are read")
            h["type"] = TYPES[t]
        elif s.startswith("@value_type:"):
            if h["value_type"] is not None:
                raise ModelFileError(path, k, "@value_type declared twice")
            v = s[len("@value_type:") :].strip()
            if v not in VALUE_TYPES:
                raise ModelFileError(
                    path, k, f"value type {v!r}: only {VALUE_TYPES} values are read (no parameters or intervals)"
                )
            h["value_type"] = v
        elif s == "@parameters":
            k2, params = next_line(k, "@parameters")
            if params.strip():
                raise ModelFileError(path, k2, f"parameters {params.split()}: parametric models are not read")
        elif s == "@placeholders":
            raise ModelFileError(path, k, "@placeholders (parametric values): parametric models are not read")
        elif s == "@reward_models":
            if h["reward_models"] is not None:
                raise ModelFileError(path, k, "@reward_models declared twice")
            _, names = next_line(k, "@reward_models")
            # Storm writes each name followed by a space; an unnamed structure is an empty name
            parts = re.split(r"[ \t]", names.rstrip("\r\n"))
            if names.endswith((" ", "\t")):
                parts = parts[:-1]
            h["reward_models"] = [] if not names.strip() else parts
        elif s in ("@nr_states", "@nr_choices"):
            key = s[1:]
            if h[key] is not None:
                raise ModelFileError(path, k, f"{s} declared twice")
            k2, v = next_line(k, s)
            h[key] = parse_index(v.strip(), path, k2, s)
        elif s == "@model":
            if h["type"] is None:
                raise ModelFileError(path, k, "@model before @type")
            if h["nr_states"] is None:
                raise ModelFileError(path, k, "@model before @nr_states")
            if h["nr_states"] == 0:
                raise ModelFileError(path, k, "@nr_states is 0")
            return h, lines, k
        elif s.startswith("@"):
            raise ModelFileError(path, k, f"unknown section {s.split()[0]!r} (known: {', '.join(SECTIONS)})")
        else:
            raise ModelFileError(path, k, f"unexpected line {s[:40]!r} before @model")
    raise ModelFileError(path, 0, "no @model section (a truncated file?)")


def peek_drn(path, *, max_bytes: int | None = None) -> dict:
    """``{"model_type", "n_states", "n_choices", "n_transitions"}`` of a DRN file without
    building the model: the counts from the header, the transitions from one pass that counts the
    transition lines (nothing is stored). ``n_choices`` is ``None`` when the header has no
    ``@nr_choices`` and the model is an MDP (a DTMC has ``n_states``)."""
    path = check_file(path, max_bytes)
    h, lines, _ = _header(path)
    m = 0
    for _, line in lines:
        s = line.lstrip()
        if s and not s.startswith(("//", "state ", "action ")) and s != "state" and ":" in s:
            m += 1
    n = h["nr_choices"] if h["type"] == "mdp" else h["nr_states"]
    return {"model_type": h["type"], "n_states": h["nr_states"], "n_choices": n, "n_transitions": m}


def drn_names(path, *, max_bytes: int | None = None):
    """The :class:`~rdabs.formats.ModelNames` of a DRN file without building the model: the state
    labels of its ``state`` lines (one pass, only the label names kept; ``init`` is not a label,
    as in :func:`read_drn`) and the reward structure names of ``@reward_models`` (``None`` when the
    header does not name every structure: then they are known only after reading)."""
    from rdabs.formats.convert import ModelNames

    path = check_file(path, max_bytes)
    h, lines, _ = _header(path)
    found: dict[str, None] = {}
    for k, line in lines:
        s = line.strip()
        if not (s.startswith("state ") or s == "state"):
            continue
        rest = s[len("state") :].strip().partition(" ")[2]
        _, rest = _bracket(path, k, rest, "state rewards")
        for m in LABEL.finditer(rest):
            found.setdefault(m.group(1) or m.group(2))
    found.pop("init", None)
    names = h["reward_models"]
    rewards = tuple(names) if names and all(names) else (() if names == [] else None)
    return ModelNames(labels=tuple(sorted(found)), rewards=rewards)


def _bracket(path, k, text: str, what: str) -> tuple[list[float] | None, str]:
    """``([values], rest)`` of a leading ``[v1, v2]`` in ``text`` (``None`` if there is none)."""
    text = text.lstrip()
    if not text.startswith("["):
        return None, text
    end = text.find("]")
    if end < 0:
        raise ModelFileError(path, k, f"{what}: '[' without ']'")
    inner = text[1:end]
    vals = [parse_number(v.strip(), path, k, what) for v in inner.split(",")]
    return vals, text[end + 1 :]


class _DrnParse:
    """The streaming state of :func:`read_drn`: the CSR parts of ``P``, the choice layout, the
    reward vectors, labels and valuations of the lines read so far."""

    def __init__(self, path, h, deadlocks):
        self.path, self.deadlocks = path, deadlocks
        self.S, self.mdp = h["nr_states"], h["type"] == "mdp"
        self.names = h["reward_models"] or []
        self.indptr, self.cols, self.vals = array("q", [0]), array("q"), array("d")
        self.row_groups = array("q", [0])
        self.choice_labels: list[str] = []
        self.choice_lines = array("q")
        self.state_rewards: list[list[float] | None] = []
        self.choice_rewards: list[list[float] | None] = []
        self.labels: dict[str, list[int]] = {}
        self.state_names: list = []  # per state: its valuation items, or None
        self.dead: list[int] = []
        self.intern: dict[str, str] = {}
        self.state = -1
        self.in_choice = False
        self.state_line = 0
        self.targets: dict[int, int] = {}
        self.n_rewards = len(self.names) if self.names else None
        self.after_state = False

    def close_state(self):
        """End the current state: close its last choice; a state without a choice is a deadlock."""
        if self.state < 0:
            return
        if self.in_choice:
            self.indptr.append(len(self.cols))
        if len(self.choice_labels) == self.row_groups[-1]:
            if self.deadlocks == "error":
                raise ModelFileError(
                    self.path,
                    self.state_line,
                    f"state {self.state} has no choice (a deadlock; deadlocks='self_loop' gives it a self-loop)",
                )
            self.dead.append(self.state)
            self.cols.append(self.state)
            self.vals.append(1.0)
            self.indptr.append(len(self.cols))
            self.choice_labels.append("")
            self.choice_lines.append(self.state_line)
            self.choice_rewards.append(None)
        self.row_groups.append(len(self.choice_labels))

    def check_rewards(self, r, k, what):
        """Every reward bracket has as many values as the first one (or as ``@reward_models`` names)."""
        if r is None:
            return
        if self.n_rewards is None:
            self.n_rewards = len(r)
        if len(r) != self.n_rewards:
            raise ModelFileError(
                self.path,
                k,
                f"{what}: {len(r)} reward value(s), but "
                + (f"@reward_models names {len(self.names)}" if self.names else f"earlier lines have {self.n_rewards}"),
            )

    def read(self, lines, k):
        """Read the lines after ``@model`` (``k``: its line number); the last line number read."""
        for k, raw in lines:
            line = raw.strip()
            if not line:
                continue
            if line.startswith("//"):
                if self.after_state:
                    items = storm_valuation_items(line[2:])
                    if items is not None:
                        self.state_names[-1] = items
                self.after_state = False
                continue
            self.after_state = False
            if line.startswith("state ") or line == "state":
                self.read_state(k, line)
            elif line.startswith("action ") or line == "action":
                self.read_action(k, line)
            else:
                self.read_transition(k, line)
        self.close_state()
        return k

    def read_state(self, k, line):
        """A ``state <id> [state rewards] <labels>`` line."""
        path = self.path
        self.close_state()
        self.in_choice = False
        self.state += 1
        state = self.state
        if state >= self.S:
            raise ModelFileError(path, k, f"more states than @nr_states = {self.S} declares")
        rest = line[len("state") :].strip()
        idx, _, rest = rest.partition(" ")
        got = parse_index(idx, path, k, "state id")
        if got != state:
            raise ModelFileError(path, k, f"state ids must be 0, 1, 2, ... in order: expected {state}, got {got}")
        if rest.lstrip().startswith(("!", "{")):
            raise ModelFileError(path, k, f"state {state}: an exit rate or observation (a CTMC, MA or POMDP state)")
        r, rest = _bracket(path, k, rest, f"state rewards of state {state}")
        self.check_rewards(r, k, f"state {state}")
        self.state_rewards.append(r)
        for m in LABEL.finditer(rest):
            lab = m.group(1) or m.group(2)
            self.labels.setdefault(lab, []).append(state)
        self.state_names.append(None)
        self.state_line = k
        self.after_state = True
        self.targets = {}

    def read_action(self, k, line):
        """An ``action <label> [choice rewards]`` line: a new choice of the current state."""
        path, state, choice_labels = self.path, self.state, self.choice_labels
        if state < 0:
            raise ModelFileError(path, k, "an action before the first state")
        if not self.mdp and len(choice_labels) > self.row_groups[-1]:
            raise ModelFileError(path, k, f"state {state}: a second action in a DTMC (one choice per state)")
        if self.in_choice:
            self.indptr.append(len(self.cols))
        rest = line[len("action") :].strip()
        label, _, rest = rest.partition(" ")
        if not label:
            raise ModelFileError(path, k, f"state {state}: an action without a name")
        label = "" if label == NOLABEL else label
        local = len(choice_labels) - self.row_groups[-1]
        r, rest = _bracket(path, k, rest, f"choice rewards of state {state}, choice {local}")
        if rest.strip():
            raise ModelFileError(path, k, f"state {state}, choice {local}: unexpected text {rest.strip()[:30]!r}")
        self.check_rewards(r, k, f"state {state}, choice {local}")
        choice_labels.append(self.intern.setdefault(label, label))
        self.choice_lines.append(k)
        self.choice_rewards.append(r)
        self.in_choice = True
        self.targets = {}

    def read_transition(self, k, line):
        """A ``target : probability`` line of the current choice (a DTMC state's only choice may have no action line)."""
        path, state, choice_labels = self.path, self.state, self.choice_labels
        if state < 0:
            raise ModelFileError(path, k, f"unexpected line {line[:40]!r} before the first state")
        if not self.in_choice:
            if self.mdp:
                raise ModelFileError(path, k, f"state {state}: a transition before any action line")
            if len(choice_labels) == self.row_groups[-1]:  # a DTMC state without an action line
                choice_labels.append("")
                self.choice_lines.append(k)
                self.choice_rewards.append(None)
                self.in_choice = True
        tgt, colon, val = line.partition(":")
        if not colon:
            raise ModelFileError(path, k, f"a transition is 'target : probability'; got {line[:40]!r}")
        local = len(choice_labels) - 1 - self.row_groups[-1]
        j = parse_index(tgt.strip(), path, k, f"target state of state {state}, choice {local}", self.S)
        targets = self.targets
        if j in targets:
            raise ModelFileError(
                path,
                k,
                f"state {state}, choice {local}: a second transition to state {j} (first on line {targets[j]})",
            )
        targets[j] = k
        p = parse_number(val.strip(), path, k, f"probability of state {state}, choice {local} to state {j}")
        if p < 0:
            raise ModelFileError(path, k, f"state {state}, choice {local}: probability of state {j} is negative")
        if p > 0:
            self.cols.append(j)
            self.vals.append(p)


def _drn_transition_matrix(parse: _DrnParse) -> sp.csr_array:
    """``P`` (choices x states) from the CSR parts read, indices sorted."""
    P = sp.csr_array(
        (
            np.frombuffer(parse.vals, dtype=np.float64).copy(),
            np.frombuffer(parse.cols, dtype=np.int64).copy(),
            np.frombuffer(parse.indptr, dtype=np.int64).copy(),
        ),
        shape=(len(parse.choice_labels), parse.S),
    )
    P.sort_indices()
    return P


def _drn_reward_structures(parse: _DrnParse) -> dict:
    """The reward structures (``rew<i>`` where ``@reward_models`` names none): a state part if
    some state line carries rewards, a choice part if some action line does."""
    names, state_rewards, choice_rewards = parse.names, parse.state_rewards, parse.choice_rewards
    R = parse.n_rewards or 0
    rnames = [names[i] if i < len(names) and names[i] else f"rew{i}" for i in range(R)]
    rewards = {}
    for i, name in enumerate(rnames):
        st = (
            np.array([0.0 if r is None else r[i] for r in state_rewards])
            if any(r is not None for r in state_rewards)
            else None
        )
        ch = (
            np.array([0.0 if r is None else r[i] for r in choice_rewards])
            if any(r is not None for r in choice_rewards)
            else None
        )
        rewards[name] = RewardStructure(state=st, choice=ch)
    return rewards


def _drn_label_sets(parse: _DrnParse) -> dict:
    """Label -> Boolean state vector; the deadlock states (given self-loops) labelled ``deadlock``."""
    S, dead = parse.S, parse.dead
    label_sets = {}
    for lab, states in parse.labels.items():
        v = np.zeros(S, dtype=bool)
        v[states] = True
        label_sets[lab] = v
    if dead:
        label_sets.setdefault("deadlock", np.zeros(S, dtype=bool))[dead] = True
    return label_sets


def read_drn(
    path, *, max_bytes: int | None = None, deadlocks: str = "error", duplicate_labels: str = "error"
) -> LabelledModel:
    """A :class:`~rdabs.formats.LabelledModel` from a DRN file (module docstring).

    Labels ``init`` give the initial states (without any, state 0, as for explicit files); the
    other state labels become atomic propositions. Reward structures are named by
    ``@reward_models`` (``rew0``, ``rew1``, ... where the header names fewer, as Storm does); a
    structure has a state part if some state line carries rewards, a choice part if some action
    line does. ``max_bytes`` limits the file's size (checked before reading). ``deadlocks``: a
    state without any choice is an ``"error"`` or gets one unlabelled self-loop choice
    (``"self_loop"``, labelled ``deadlock``). ``duplicate_labels``: two choices of a state with the
    same action label (``__NOLABEL__`` twice: unlabelled nondeterminism) are an ``"error"``
    (default) or renamed by their index within the state (``"index"``,
    :func:`rdabs.formats.model.rename_duplicate_labels`).

    Every problem raises :class:`~rdabs.formats.ModelFileError` naming the line and the
    state/choice: ids out of order, more or fewer states or choices than the header declares, a
    target out of range, an unparsable or negative value, a second choice in a DTMC state, a
    transition outside any choice, an unknown section, a parametric model, ...
    """
    if deadlocks not in DEADLOCKS:
        raise ValueError(f"deadlocks must be one of {DEADLOCKS}, got {deadlocks!r}")
    if duplicate_labels not in DUPLICATE_LABELS:
        raise ValueError(f"duplicate_labels must be one of {DUPLICATE_LABELS}, got {duplicate_labels!r}")
    path = check_file(path, max_bytes)
    h, lines, k_model = _header(path)
    S, n_declared, mdp = h["nr_states"], h["nr_choices"], h["type"] == "mdp"
    parse = _DrnParse(path, h, deadlocks)
    k = parse.read(lines, k_model)
    state, dead = parse.state, parse.dead
    if state + 1 != S:
        raise ModelFileError(
            path, k, f"@nr_states declares {S} states but the file has {state + 1} (a truncated file?)"
        )
    n = len(parse.choice_labels)
    if mdp and n_declared is not None and n - len(dead) != n_declared:
        raise ModelFileError(
            path,
            k,
            f"@nr_choices declares {n_declared} choices but the file has {n - len(dead)}"
            + (" (a truncated file?)" if n - len(dead) < n_declared else ""),
        )
    return _drn_model(path, h, parse, duplicate_labels)


def _drn_model(path, h, parse: _DrnParse, duplicate_labels: str) -> LabelledModel:
    """The :class:`~rdabs.formats.LabelledModel` of a parsed DRN file; a validation problem
    becomes a :class:`~rdabs.formats.ModelFileError` naming the choice's line (with a hint)."""
    P = _drn_transition_matrix(parse)
    rewards = _drn_reward_structures(parse)
    label_sets = _drn_label_sets(parse)
    init = label_sets.pop("init", None)
    valuations = storm_valuations_to_names(parse.state_names)
    row_groups, choice_labels, dead = parse.row_groups, parse.choice_labels, parse.dead
    rg_arr = np.frombuffer(row_groups, dtype=np.int64).copy()
    if duplicate_labels == "index":
        try:
            choice_labels = list(rename_duplicate_labels(rg_arr, choice_labels))
        except ModelValidationError as e:
            raise ModelFileError(path, 0, e.problem) from None
    try:
        return LabelledModel(
            model_type=h["type"],
            row_groups=np.frombuffer(row_groups, dtype=np.int64).copy(),
            P=P,
            choice_labels=tuple(choice_labels),
            labels=label_sets,
            rewards=rewards,
            initial_states=np.flatnonzero(init).astype(np.int64)
            if init is not None and init.any()
            else np.zeros(1, dtype=np.int64),
            state_names=valuations,
            meta={
                "format": "drn",
                "path": str(path),
                "value_type": h["value_type"] or "double",
                "deadlock_states": dead,
                "initial_states_rule": "label init" if init is not None and init.any() else "state 0 (no init label)",
            },
        )
    except ModelValidationError as e:
        line = int(parse.choice_lines[e.choice]) if e.choice is not None else 0
        hint = ""
        if "same action label" in e.problem:
            hint = " (duplicate_labels='index' renames such choices by their index in the state)"
        if "probabilities sum to" in e.problem and abs(float(P[[e.choice]].sum()) - 1.0) <= ROUNDED_SUM_ATOL:
            hint = (
                " (probabilities rounded when written? Storm writes a double model's numbers with 10"
                " significant digits: export an exact build, storm --exact or"
                " stormpy.build_model[stormpy.Rational], or set DirectEncodingExporterOptions.output_precision = 17)"
            )
        raise ModelFileError(path, line, e.problem + hint) from None


def write_drn(model: LabelledModel, path) -> str:
    """Write ``model`` as a DRN file that Storm reads (``stormpy.build_model_from_drn``) and
    :func:`read_drn` reads back equal; returns the path.

    Every reward structure is written (state rewards on the state lines, choice rewards on the
    action lines, ``0`` for an absent part); values are the shortest decimals that read back bit
    for bit (``@value_type: double``); the empty action label is written ``__NOLABEL__``; state
    names that are valuations are written as Storm's valuation comments. (A label that holds in no
    state cannot be declared in DRN and does not come back.) Names with whitespace
    (reward structures, actions) or quotes (labels) cannot be written and raise ``ValueError``.
    """
    for name in model.rewards:
        if not name or any(c.isspace() for c in name):
            raise ValueError(f"reward structure name {name!r} cannot be written in DRN (empty or with whitespace)")
    for lab in model.labels:
        if '"' in lab or not lab:
            raise ValueError(f"label {lab!r} cannot be written in DRN (empty or with a quote)")
    for a in set(model.choice_labels):
        if any(c.isspace() for c in a) or a.startswith("["):
            raise ValueError(f"action label {a!r} cannot be written in DRN (whitespace or a leading '[')")
    valuations = None
    if model.state_names is not None:
        valuations = [name_to_storm_valuation(x) for x in model.state_names]
    S, n = model.n_states, model.n_choices
    P, rg = model.P, model.row_groups
    structures = list(model.rewards.items())
    init = np.zeros(S, dtype=bool)
    init[model.initial_states] = True
    label_items = list(model.labels.items())

    def lab_text(name):
        return f'"{name}"' if any(c.isspace() for c in name) else name

    def rewards_of(part, i):
        if not structures:
            return ""
        vals = []
        for _, r in structures:
            arr = getattr(r, part)
            vals.append("0" if arr is None else format_number(arr[i]))
        return " [" + ", ".join(vals) + "]"

    with open(path, "w") as fh:
        fh.write("// Exported by rdabs\n")
        fh.write(f"@type: {model.model_type.upper()}\n@value_type: double\n@parameters\n\n")
        fh.write("@reward_models\n" + " ".join(name for name, _ in structures) + "\n")
        fh.write(f"@nr_states\n{S}\n@nr_choices\n{n}\n@model\n")
        for s in range(S):
            labs = (["init"] if init[s] else []) + [lab_text(k) for k, v in label_items if v[s]]
            fh.write(f"state {s}{rewards_of('state', s)}" + "".join(" " + x for x in labs) + "\n")
            if valuations is not None:
                fh.write(f"//{valuations[s]}\n")
            for x in range(rg[s], rg[s + 1]):
                fh.write(f"\taction {model.choice_labels[x] or NOLABEL}{rewards_of('choice', x)}\n")
                for k in range(P.indptr[x], P.indptr[x + 1]):
                    fh.write(f"\t\t{P.indices[k]} : {format_number(P.data[k])}\n")
    return str(path)
