"""MDPs from PRISM models (``.nm``), built with stormpy.

A source ``spec = {"path": "model.nm", "constants": {"N": 3}, "reward": "cost", "sense": "cost",
"deadlocks": "absorb"}`` (schema:
``from_prism.schema.yaml`` next to this module). ``path`` may start with ``stormpy-examples:`` to
name a model shipped with stormpy, resolved against ``stormpy/examples/files/mdp/`` of the
installed package (:func:`stormpy_examples_dir`), e.g. ``stormpy-examples:slipgrid.nm``, or, with a
folder, against ``stormpy/examples/files/`` (``stormpy-examples:dtmc/die.pm``); any
other path is a file path (relative to the working directory).

Building. The program is parsed, its undefined constants are defined from ``constants`` (every
undefined constant must be given; a constant the file defines, or a name that is no constant, is
an error), and the explicit model of the states reachable from the initial states is built by
stormpy with state valuations, choice labels, all labels, all reward structures and exploration
checks (without them stormpy silently builds an update that leaves a variable's range), in **exact
rational arithmetic** (``stormpy.build_model[stormpy.Rational]``). Each probability and each reward
component is then rounded once to the nearest float64 (``fractions.Fraction`` -> ``float``).
(stormpy's float64 builder converts the exact values with truncation instead of rounding, e.g.
``0.4`` becomes ``0.39999999999999997``; the exact build avoids that.) MDP and DTMC models are
accepted.

States are stormpy's (its exploration order from the initial states; ``meta["initial_states"]``).
The state label is the valuation ``x=1,y=2,b=true`` with the variables in stormpy's order
(Boolean variables, then integer variables, each in declaration order, globals first; variables
stormpy removes as constant do not appear). If the program declares integer variables named ``row``
and ``col`` whose lower bounds are constants >= 0 (:func:`grid_variables`, decided from the program
alone so that :func:`has_grid` knows it before building), the label starts with the grid token of
:mod:`rdabs.domains.labels` (``(r1,c2)/row=1,col=2,d=0``) and ``meta["grid_shape"]`` is the
smallest grid holding every reachable cell.

Choices are exactly stormpy's: the choices of a state are its row group of the transition matrix,
each with its choice label, ordered by PRISM's action index of the label (the order in which the
labels first appear in the program text; an unlabelled command ``[]`` gives the action named
``[]``, a name no PRISM label can have, placed first). The model's actions are the labels that
occur on some choice. A state enables only its own labels: nothing is filled in for the others
(docs/method.md#conventions). In every state each action may label at most one choice: two choices
with the same label (two unsynchronised commands ``[a]`` enabled together), or an unlabelled choice
next to any other choice (unlabelled nondeterminism), is an error naming the state's valuation and
the labels; the model has to name its actions apart. (No fallback: silently merging or renaming
choices would change which policies exist.) A DTMC (``dtmc``) is a Markov chain: one choice per
state, the action ``[]``.

Rewards. With ``reward`` the name of a reward structure (``null``: the model's only structure),
the expected reward of a choice ``c`` of state ``s`` is

    R(c) = r_state(s) + r_action(c) + sum_s2 P(s2 | c) r_trans(c, s2)

(stormpy's convention for MDPs: a state reward is collected on leaving the state, whichever
choice is taken). With ``sense: cost`` the structure is read as a cost to minimise (PRISM models
often count steps or coin flips) and ``R`` is its negation, so that maximising the reward
minimises the cost; negation is exact. Each term is computed exactly, rounded once, and the (at most three) floats are
added left to right. A model written with ``(1/N) sum_i x_i`` as a state reward and ``-c`` as an
action reward therefore gives ``fl(fl(k/N) + fl(-c))``, the value a float64 program computes as
``k/N - c``; a single rational reward ``k/N - c`` rounded once can differ from that in the last
bit (this is how :func:`rdabs.domains.sysadmin.sysadmin_ring_prism` matches the SysAdmin builder
exactly).

Rewards from labels, absorbing targets. With ``reward`` a mapping (``{label: <name>, value: v,
outside: u}`` or ``{structure: <name>}``) or with ``absorbing`` (label names), the model is first
converted as above (the structure's reward per choice, unsigned, or none) and then put through
:func:`rdabs.domains.model_files.to_mdp`, the transformation of
:func:`rdabs.formats.to_choice_arrays` that the ``explicit`` and ``drn`` sources use: the labels are
stormpy's (the program's ``label`` definitions evaluated per state, and ``deadlock``), ``sense``
negates, the targets and the deadlock states become one unlabelled self-loop with reward 0, and
PRISM's action order is kept (docs/method.md#model-files). Without these keys nothing changes.

Size. The explicit model is built by stormpy (sparse); before it is converted, the size guard
(``guard(n_states, n_choices, n_transitions)``, :mod:`rdabs.sizing`) sees stormpy's counts, so a
model too large for the memory limit is refused before any array of this package is allocated.

Deadlocks. A state without any enabled command is a deadlock; stormpy (by default) adds a self-loop
choice without label to it and marks it with the label ``deadlock``. ``deadlocks`` says what we do:
``absorb`` (default): the state keeps stormpy's one unlabelled self-loop choice (action ``[]``)
with reward 0 (absorbing, as the terminal of :mod:`rdabs.domains.from_gymnasium`: nothing is
collected after a deadlock); ``error``: a ``ValueError`` naming the deadlock states.
``meta["deadlock_states"]`` lists them.

Every failure raises ``ValueError`` naming the domain, the file and the problem (a PRISM syntax
error carries stormpy's line and column).
"""

from __future__ import annotations

import contextlib
import math
from contextlib import contextmanager
from fractions import Fraction
from pathlib import Path

import numpy as np

from rdabs.domains.labels import grid_token
from rdabs.domains.source_spec import fail, missing_package, spec_problems

SOURCE = "prism"
DEFAULTS = {
    "constants": {},
    "reward": None,
    "sense": "reward",
    "deadlocks": "absorb",
    "absorbing": None,
}
MODEL_TYPES = ("MDP", "DTMC")
"""The PRISM model types accepted: an MDP, or a DTMC (a Markov chain, one choice per state)."""
EXAMPLES_PREFIX = "stormpy-examples:"
UNLABELLED = "[]"
UNLABELLED_FILE = ""
"""The empty choice label of a :class:`rdabs.formats.LabelledModel` (the label-mode build)."""


def stormpy_examples_dir() -> Path:
    """The folder of the MDP models shipped with stormpy (``stormpy/examples/files/mdp``)."""
    import stormpy

    return Path(stormpy.__file__).resolve().parent / "examples" / "files" / "mdp"


def resolve_path(path: str) -> Path:
    """``path`` with a leading ``stormpy-examples:`` resolved against stormpy's example models: a
    bare file name in :func:`stormpy_examples_dir` (``stormpy-examples:slipgrid.nm``), a name with a
    folder relative to ``stormpy/examples/files`` (``stormpy-examples:dtmc/die.pm``)."""
    path = str(path)
    if path.startswith(EXAMPLES_PREFIX):
        rest = path[len(EXAMPLES_PREFIX) :]
        base = stormpy_examples_dir()
        return (base.parent / rest) if "/" in rest else (base / rest)
    return Path(path).expanduser()


@contextmanager
def _storm_silenced():
    """Storm's own log off while it parses or builds: every error it reports is raised as an
    exception that we turn into a named ``ValueError``, so its console copy would be noise."""
    from stormpy import developer

    previous = developer.get_log_level()
    developer.set_log_level(developer.LogLevel.OFF)
    try:
        yield
    finally:
        developer.set_log_level(previous)


def _storm_message(e: Exception) -> str:
    return str(e).strip().replace("\n\t", " | ").replace("\n", " ")


def _parse(path: Path):
    """The parsed program, or a problem message."""
    import stormpy

    if not path.exists():
        return None, f"file {str(path)!r}: does not exist"
    if not path.is_file():
        return None, f"file {str(path)!r}: is not a regular file"
    try:
        with _storm_silenced():
            prog = stormpy.parse_prism_program(str(path))
    except RuntimeError as e:
        return None, f"file {str(path)!r}: PRISM parse error: {_storm_message(e)}"
    if prog.model_type.name not in MODEL_TYPES:
        return None, (
            f"file {str(path)!r}: model type {prog.model_type.name.lower()}; expected "
            + " or ".join(t.lower() for t in MODEL_TYPES)
        )
    return prog, None


def _constant_problems(prog, given: dict) -> list[str]:
    consts = {c.name: c for c in prog.constants}
    out = []
    for k in sorted(given):
        if k not in consts:
            out.append(f"unknown constant {k!r} (the model declares {sorted(consts) or 'no constants'})")
        elif consts[k].defined:
            out.append(f"constant {k!r} is defined in the file; only undefined constants can be given")
        else:
            kind = str(consts[k].type)
            v = given[k]
            ok = isinstance(v, bool) if kind == "bool" else (isinstance(v, int) and not isinstance(v, bool))
            if kind not in ("bool", "int"):
                ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
            if not ok:
                out.append(f"constant {k!r} of type {kind} cannot take the value {v!r}")
    missing = sorted(c.name for c in prog.get_undefined_constants() if c.name not in given)
    if missing:
        out.append(f"undefined constant(s) {missing} must be given under 'constants'")
    return out


def _reward_problem(prog, reward) -> tuple[str | None, str | None]:
    """The reward structure name to use, or a problem message."""
    names = [r.name for r in prog.reward_models]
    if reward is None:
        if len(names) == 1:
            return names[0], None
        if not names:
            return None, (
                "the model has no reward structure (rewards ... endrewards): take the reward from labels, "
                "e.g. reward: {label: <name>}"
            )
        return None, f"the model has {len(names)} reward structures {names}: name one under 'reward'"
    if reward not in names:
        return None, f"unknown reward structure {reward!r}; the model has {names}"
    return reward, None


def label_mode(spec: dict) -> bool:
    """Whether ``spec`` takes its reward from labels or makes labels absorbing: then the model as
    stormpy builds it goes through :func:`rdabs.domains.model_files.to_mdp` (the transformation of
    :func:`rdabs.formats.to_choice_arrays`)."""
    return isinstance(spec.get("reward"), dict) or spec.get("absorbing") is not None


def _label_reward_problems(prog, spec) -> tuple[str | None, list[str]]:
    """The reward structure used (or ``None``) and the problems of a label-mode ``spec``, against
    the program's labels and reward structures."""
    from rdabs.domains import model_files
    from rdabs.formats import ModelNames

    names = ModelNames(labels=tuple(lab.name for lab in prog.labels), rewards=tuple(r.name for r in prog.reward_models))
    problems = model_files.reward_problems(spec, names)
    reward = spec.get("reward")
    if isinstance(reward, dict):
        return reward.get("structure"), problems
    if problems:
        return None, problems
    structure, problem = _reward_problem(prog, reward)
    return structure, [problem] if problem else []


def _prepare(spec: dict):
    """``(program, reward name, path, problems)`` after the cheap checks."""
    problems = spec_problems(spec, SOURCE)
    if problems:
        return None, None, None, problems
    spec = {**DEFAULTS, **spec}
    path = resolve_path(spec["path"])
    prog, problem = _parse(path)
    if problem:
        return None, None, path, [problem]
    problems = [f"file {str(path)!r}: {p}" for p in _constant_problems(prog, spec["constants"])]
    if label_mode(spec):
        reward, found = _label_reward_problems(prog, spec)
    else:
        reward, problem = _reward_problem(prog, spec["reward"])
        found = [problem] if problem else []
    problems += [f"file {str(path)!r}: {p}" for p in found]
    return prog, reward, path, problems


def check(spec: dict) -> list[str]:
    """Problems of ``spec`` found without building the model: bad keys, a missing file, a PRISM
    syntax error (the program is parsed, which is cheap), a model that is not an MDP, unknown,
    file-defined, ill-typed or missing constants, an unknown or ambiguous reward structure; stormpy
    not installed (the ``prism`` extra)."""
    return missing_package("stormpy", "prism", SOURCE) or _prepare(spec)[3]


def grid_variables(prog) -> bool:
    """Whether program ``prog`` (constants defined) declares integer variables ``row`` and ``col``
    whose lower bounds are constants >= 0: then every state label carries a grid token."""
    variables = list(prog.global_integer_variables) + [v for m in prog.modules for v in m.integer_variables]
    bounds = {}
    for v in variables:
        try:
            bounds[v.name] = v.lower_bound_expression.evaluate_as_int()
        except RuntimeError:  # a bound that depends on an undefined constant
            bounds[v.name] = None
    return all(bounds.get(k) is not None and bounds[k] >= 0 for k in ("row", "col"))


def has_grid(spec: dict) -> bool:
    """Whether the state labels will carry grid tokens (:func:`grid_variables`), found by parsing
    the program (constants from ``spec``) without building. False when it cannot be parsed."""
    import stormpy

    prog, _, _, problems = _prepare(spec)
    if problems:
        return False
    spec = {**DEFAULTS, **spec}
    given = _given_constants(prog, spec["constants"])
    try:
        if given:
            prog, _ = stormpy.instantiate_constants(prog, given)
    except (RuntimeError, stormpy.exceptions.StormError):
        return False
    return grid_variables(prog)


def program_state_bound(prog) -> int | None:
    """An upper bound on the states of program ``prog`` (its constants given) without exploring it:
    the product of its variables' ranges (``ub - lb + 1`` of each integer variable, 2 for each Boolean
    one). ``None`` when a bound does not evaluate. Often far above the states the model reaches, so it
    decides only whether the exploration runs under :class:`rdabs.sizing.MemoryWatchdog`, never a
    refusal (docs/usage.md#size-guard)."""
    import stormpy

    try:
        prog = prog.substitute_constants()  # a bound naming a constant is evaluated from its value
        ints = list(prog.global_integer_variables) + [v for m in prog.modules for v in m.integer_variables]
        bools = len(prog.global_boolean_variables) + sum(len(m.boolean_variables) for m in prog.modules)
        bound = 2**bools
        for v in ints:
            lo, hi = v.lower_bound_expression.evaluate_as_int(), v.upper_bound_expression.evaluate_as_int()
            bound *= max(0, hi - lo + 1)
    except (RuntimeError, stormpy.exceptions.StormError):
        return None
    return int(bound)


def state_bound(spec: dict) -> int | None:
    """:func:`program_state_bound` of the program of ``spec`` (constants from ``spec``); ``None`` when
    the program cannot be parsed or its constants not given (the build names the problem)."""
    import stormpy

    prog, _, _, problems = _prepare(spec)
    if problems:
        return None
    given = _given_constants(prog, {**DEFAULTS, **spec}["constants"])
    try:
        if given:
            prog, _ = stormpy.instantiate_constants(prog, given)
    except (RuntimeError, stormpy.exceptions.StormError):
        return None
    return program_state_bound(prog)


def _given_constants(prog, constants: dict) -> dict:
    consts = {c.name: str(c.type) for c in prog.constants}
    return {k: (float(v) if consts[k] not in ("int", "bool") else v) for k, v in constants.items()}


def _frac(v) -> Fraction:
    return Fraction(str(v))


def _float(v) -> float:
    """An exact stormpy rational rounded to the nearest float64 (int / int true division rounds
    correctly; ``float(v)`` of stormpy truncates)."""
    num, _, den = str(v).partition("/")
    return int(num) / int(den) if den else float(int(num))


def _valuation_labels(model, grid: bool) -> tuple[list[str], dict]:
    sv = model.state_valuations
    variables = sorted(sv.get_all_variables(), key=lambda v: v.index)
    values = [[sv.get_value(s, v) for v in variables] for s in range(model.nr_states)]
    names = [v.name for v in variables]

    def text(x):
        return ("true" if x else "false") if isinstance(x, bool) else str(x)

    labels = [",".join(f"{n}={text(x)}" for n, x in zip(names, row)) for row in values]
    meta = {"variables": names, "grid_shape": None}
    if grid and "row" in names and "col" in names:
        i, j = names.index("row"), names.index("col")
        cells = [(row[i], row[j]) for row in values]
        labels = [f"{grid_token(r, c)}/{lab}" for (r, c), lab in zip(cells, labels)]
        meta["grid_shape"] = [max(r for r, _ in cells) + 1, max(c for _, c in cells) + 1]
    return labels, meta


def expected_reward(r_state, r_action, trans) -> float:
    """``fl(r_state) + fl(r_action) + fl(sum_s2 P(s2) r_trans(s2))`` for one choice.

    ``r_state``, ``r_action``: exact values or ``None`` (absent); ``trans``: ``None`` or a list of
    exact ``(P(s2), r_trans(s2))``. Absent terms are skipped (not added as 0.0).
    """
    terms = [float(x) for x in (r_state, r_action) if x is not None]
    if trans is not None:
        terms.append(float(sum((p * r for p, r in trans), Fraction(0))))
    total = 0.0
    for k, t in enumerate(terms):
        total = t if k == 0 else total + t
    return total


def label_unlabelled_commands(text: str) -> str:
    """The PRISM program ``text`` with every unlabelled command ``[]`` given a label of its own.

    In module ``M`` the ``k``-th unlabelled command becomes ``[M_k]``; a module defined by renaming,
    ``module M2 = M [...] endmodule``, gets ``M_k=M2_k`` added to its renaming, so that no two modules
    share a new label. A label that occurs in one module only synchronises with nothing, so the
    semantics is unchanged, except that choices which were unlabelled nondeterminism (two unlabelled
    commands enabled in one state, which :func:`build` refuses) become labelled choices. Comments are
    kept; a generated label that would clash with a name already in the text gets a ``_`` suffix.
    """
    import re

    masked = re.sub(r"//[^\n]*", lambda m: " " * len(m.group(0)), text)  # comments blanked, positions kept
    suffix = ""
    while re.search(rf"\b\w+_\d+{suffix}\b", masked) and suffix == "":
        suffix = "_"  # keep generated names apart from names of the form <word>_<number>
    edits: list[tuple[int, int, str]] = []
    counts: dict[str, int] = {}
    header = re.compile(r"\bmodule\s+(\w+)\s*(=\s*(\w+)\s*\[)?")
    renamed = []
    for m in header.finditer(masked):
        end = masked.find("endmodule", m.end())
        if end < 0:
            break
        if m.group(2):  # renaming: handled once every plain module is counted
            close = masked.find("]", m.end())
            renamed.append((m.group(1), m.group(3), close))
            continue
        k = 0
        for c in re.finditer(r"\[\s*\]", masked[m.end() : end]):
            a = m.end() + c.start()
            edits.append((a, m.end() + c.end(), f"[{m.group(1)}_{k}{suffix}]"))
            k += 1
        counts[m.group(1)] = k
    for new, old, close in renamed:
        k = counts.get(old, 0)
        counts[new] = k
        if k:
            body = masked[masked.rfind("[", 0, close) + 1 : close].strip()
            extra = ", ".join(f"{old}_{i}{suffix}={new}_{i}{suffix}" for i in range(k))
            edits.append((close, close, (", " if body else "") + extra))
    out = text
    for a, b, rep in sorted(edits, reverse=True):
        out = out[:a] + rep + out[b:]
    return out


def build(spec: dict, *, name: str, gamma: float | None, guard=None):
    """The MDP of the PRISM model ``spec`` (conversion: module docstring). ``gamma`` is required.

    ``guard``: optional callable ``guard(n_states, n_choices, n_transitions)`` called with stormpy's
    counts after stormpy has built the model and before it is converted (the size guard of the
    ``mdp`` job; it raises to refuse the model)."""
    from rdabs.model import MDP

    prog, reward, path, problems = _prepare(spec)
    file = path
    if problems:
        raise fail(name, "; ".join(p.split(": ", 1)[1] if p.startswith("file ") else p for p in problems), file=file)
    spec = {**DEFAULTS, **spec}
    if gamma is None:
        raise fail(name, "gamma is required: a PRISM MDP has no discount", file=file)
    from rdabs import sizing

    limit = sizing.limit_mb()
    model_type = prog.model_type.name.lower()
    prog, model = _explore(prog, spec, name, file, limit)
    counts = int(model.nr_states), int(model.nr_choices), int(model.nr_transitions)
    if guard is not None:
        guard(*counts)
    # stormpy's counts, before conversion; the stages that hold the model (the later ones check themselves)
    elif too_large := sizing.problem(name, *counts, limit, stages=sizing.MODEL_STAGES):
        raise fail(name, too_large, file=file)

    labels, label_meta = _valuation_labels(model, grid_variables(prog))
    chain = model_type == "dtmc"
    deadlocks, choice_of = _state_choices(model, spec, labels, chain, name, file)
    action_index = _action_index(prog)
    used = {lab for rows in choice_of for lab in rows}
    actions = sorted(used, key=lambda a: (action_index.get(a, math.inf), a))
    col = {a: i for i, a in enumerate(actions)}

    labelled = label_mode(spec)  # the sense is then applied by rdabs.formats.to_choice_arrays
    sign = -1.0 if spec["sense"] == "cost" and not labelled else 1.0  # negation is exact in floating point
    trans, R, choice_action, row_groups = _converted_rows(model, reward, choice_of, col, deadlocks, sign)
    n = len(R)
    per_state = np.diff(np.asarray(row_groups))
    meta = _prism_meta(spec, path, model, model_type, reward, deadlocks, actions, per_state, label_meta)
    if labelled:
        return _label_mdp(
            spec, model, trans.csr(), R, row_groups, choice_action, actions, labels, reward, meta, name, gamma, file
        )
    del model
    try:
        return MDP(
            name,
            trans.csr(),
            np.asarray(R, dtype=np.float64),
            float(gamma),
            tuple(labels),
            tuple(actions),
            meta,
            row_groups=np.asarray(row_groups, dtype=np.int64),
            choice_action=np.asarray(choice_action, dtype=np.int64),
        )
    except ValueError as e:
        raise fail(name, f"{e} ({n} choices)", file=file) from None


def _explore(prog, spec: dict, name: str, file, limit: float):
    """``(program, model)``: ``prog`` with the given constants and stormpy's exact
    (``stormpy.Rational``) model of it, with state valuations, choice labels, all labels and reward
    models; under the memory watchdog where the program's state bound does not rule out an
    exploration above ``limit`` MB."""
    import stormpy

    from rdabs import sizing

    given = _given_constants(prog, spec["constants"])
    try:
        if given:
            prog, _ = stormpy.instantiate_constants(prog, given)
        # the states are known only once stormpy has explored them: where the program's bound does not
        # rule out an exploration above the limit, it runs under the watchdog (docs/usage.md#size-guard)
        bound = program_state_bound(prog)
        if bound is None or sizing.exploration_estimate_mb(bound) > limit:
            watch = sizing.MemoryWatchdog(limit, lambda rss: sizing.exploration_problem(name, limit, rss, bound))
        else:
            watch = contextlib.nullcontext()
        options = stormpy.BuilderOptions()
        options.set_build_state_valuations(True)
        options.set_build_choice_labels(True)
        options.set_build_all_labels(True)
        options.set_build_all_reward_models(True)
        options.set_exploration_checks(True)  # without it an out-of-bounds update is built silently
        with _storm_silenced(), watch:
            return prog, stormpy.build_model[stormpy.Rational](prog, options=options)
    except (RuntimeError, stormpy.exceptions.StormError) as e:
        raise fail(name, f"stormpy could not build the model: {_storm_message(e)}", file=file) from None


def _action_index(prog) -> dict:
    """Action label -> PRISM action index (first appearance in the program); the unlabelled action -1."""
    action_index = {UNLABELLED: -1}
    for module in prog.modules:
        for command in module.commands:
            if command.is_labeled:
                action_index.setdefault(command.action_name, command.action_index)
    return action_index


def _state_choices(model, spec: dict, labels, chain: bool, name: str, file):
    """``(deadlock states, per state {action label: stormpy choice})``: a deadlock state keeps
    stormpy's self-loop choice; unlabelled nondeterminism, two choices with one label or a choice
    with several labels raise (as do deadlocks under ``deadlocks: error``)."""
    S = model.nr_states
    if chain:
        starts = list(range(S + 1))
    else:
        starts = list(model.nondeterministic_choice_indices)
    choice_labeling = model.choice_labeling if (not chain and model.has_choice_labeling()) else None
    deadlocks = set(model.labeling.get_states("deadlock")) if "deadlock" in model.labeling.get_labels() else set()
    if deadlocks and spec["deadlocks"] == "error":
        first = min(deadlocks)
        raise fail(
            name,
            f"{len(deadlocks)} deadlock state(s) (no enabled command), first {labels[first]!r} "
            "(deadlocks: error; use 'absorb' to make them absorbing)",
            file=file,
        )

    def label_of(c):
        if choice_labeling is None:
            return UNLABELLED
        got = sorted(choice_labeling.get_labels_of_choice(c))
        if len(got) > 1:
            raise fail(name, f"state {labels[s]!r}: one choice carries several labels {got}", file=file)
        return got[0] if got else UNLABELLED

    choice_of: list[dict[str, int]] = []
    for s in range(S):
        rows = {}
        n_choices = starts[s + 1] - starts[s]
        if s in deadlocks:
            rows[UNLABELLED] = starts[s]  # stormpy's self-loop choice
        else:
            for c in range(starts[s], starts[s + 1]):
                lab = label_of(c)
                if lab == UNLABELLED and n_choices > 1:
                    all_labels = [
                        "".join(sorted(choice_labeling.get_labels_of_choice(cc))) or UNLABELLED
                        for cc in range(starts[s], starts[s + 1])
                    ]
                    raise fail(
                        name,
                        f"state {labels[s]!r}: unlabelled nondeterminism: an unlabelled choice [] next to "
                        f"{n_choices - 1} other choice(s) (the state's choices are labelled {all_labels}); "
                        "label the commands (rdabs.domains.from_prism.label_unlabelled_commands gives every "
                        "unlabelled command a label of its own)",
                        file=file,
                    )
                if lab in rows:
                    raise fail(
                        name,
                        f"state {labels[s]!r}: two choices carry the same label {lab!r} (two commands [{lab}] "
                        "enabled together without synchronising); give them different labels",
                        file=file,
                    )
                rows[lab] = c
        choice_of.append(rows)
    return deadlocks, choice_of


def _converted_rows(model, reward, choice_of, col: dict, deadlocks, sign: float):
    """``(P rows, R, choice_action, row_groups)``: each state's choices in action order, ``P(s2 | x)``
    rounded once, ``R(x) = sign * (r_state(s) + r_action(x) + sum_s2 P(s2 | x) r_trans(x, s2))``
    exact then rounded once (0 on a deadlock state's self-loop or without a reward)."""
    from rdabs.domains.transitions import TransitionRows

    S = model.nr_states
    rm = None if reward is None else model.get_reward_model(reward)
    r_state = [_frac(v) for v in rm.state_rewards] if rm is not None and rm.has_state_rewards else None
    r_action = [_frac(v) for v in rm.state_action_rewards] if rm is not None and rm.has_state_action_rewards else None
    r_trans = rm.transition_rewards if rm is not None and rm.has_transition_rewards else None
    matrix = model.transition_matrix
    trans = TransitionRows(S)
    R, choice_action, row_groups = [], [], [0]
    for s in range(S):
        for lab, c in sorted(choice_of[s].items(), key=lambda kv: col[kv[0]]):  # choices in action order
            entries = [(e.column, e.value) for e in matrix.get_row(c)]
            trans.add_entries((s2, _float(p)) for s2, p in entries)
            if s in deadlocks or rm is None:
                R.append(0.0)
            else:
                tr = None
                if r_trans is not None:
                    rt = {e.column: _frac(e.value) for e in r_trans.get_row(c)}
                    tr = [(_frac(p), rt.get(s2, Fraction(0))) for s2, p in entries]
                R.append(
                    sign
                    * expected_reward(
                        None if r_state is None else r_state[s], None if r_action is None else r_action[c], tr
                    )
                )
            choice_action.append(col[lab])
        row_groups.append(len(R))
    return trans, R, choice_action, row_groups


def _prism_meta(spec, path, model, model_type, reward, deadlocks, actions, per_state, label_meta) -> dict:
    """The conversion's record: the source file and constants, the reward rule, the orders of
    states, choices and actions, stormpy's counts, the deadlock states and the PRISM labels."""
    import stormpy

    from rdabs.store import file_sha256

    chain = model_type == "dtmc"
    return {
        "source": "prism",
        "path": str(spec["path"]),
        "sha256": file_sha256(path),
        "model_type": model_type,
        "constants": spec["constants"],
        "reward": reward,
        "sense": spec["sense"],
        "reward_rule": ("R(x) = -(" if spec["sense"] == "cost" else "R(x) = (")
        + "r_state(s) + r_action(x) + sum_s2 P(s2 | x) r_trans(x, s2)) for choice x of state s; each term exact, "
        "rounded once, added left to right"
        + ("; the structure is a cost, so the reward is its negation" if spec["sense"] == "cost" else ""),
        "arithmetic": "exact rationals (stormpy.Rational), each value rounded once to float64",
        "state_order": "stormpy's exploration order of the states reachable from the initial states",
        "initial_states": [int(s) for s in model.initial_states],
        "choices": "stormpy's choices: each state's row group with its choice labels, ordered by action index"
        if not chain
        else "a Markov chain: one choice per state (action '[]')",
        "action_order": "PRISM action index (first appearance in the program); the unlabelled action '[]' first",
        "stormpy_choices": int(model.nr_choices),
        "stormpy_transitions": int(model.nr_transitions),
        "states_with_fewer_labels": int(np.count_nonzero(per_state < len(actions))),
        "deadlocks": spec["deadlocks"],
        "deadlock_states": sorted(int(s) for s in deadlocks),
        "deadlock_rule": "absorbing: stormpy's unlabelled self-loop choice, reward 0",
        "prism_labels": {
            lab: [int(s) for s in model.labeling.get_states(lab)]
            for lab in sorted(model.labeling.get_labels())
            if lab not in ("init", "deadlock")
        },
        "stormpy_version": stormpy.__version__,
        **label_meta,
    }


def _label_mdp(spec, model, P, R, row_groups, choice_action, actions, state_labels, reward, meta, name, gamma, file):
    """The label-mode MDP (:func:`label_mode`): the model as converted above (stormpy's choices,
    the unsigned reward of structure ``reward`` per choice, or none) as a
    :class:`rdabs.formats.LabelledModel` with stormpy's labels, then
    :func:`rdabs.domains.model_files.to_mdp` (the reward from labels or from the structure, the
    sense, the absorbing targets and the deadlock states, in PRISM's action order)."""
    from rdabs.domains import model_files
    from rdabs.formats import LabelledModel, RewardStructure

    S = len(state_labels)
    file_labels = [UNLABELLED_FILE if a == UNLABELLED else a for a in actions]
    labels = {}
    for lab in sorted(model.labeling.get_labels()):
        if lab == "init":
            continue
        v = np.zeros(S, dtype=bool)
        v[[int(s) for s in model.labeling.get_states(lab)]] = True
        labels[lab] = v
    lm = LabelledModel(
        model_type="dtmc" if meta["model_type"] == "dtmc" else "mdp",
        row_groups=np.asarray(row_groups, dtype=np.int64),
        P=P,
        choice_labels=tuple(file_labels[a] for a in choice_action),
        labels=labels,
        rewards={} if reward is None else {reward: RewardStructure(choice=np.asarray(R, dtype=np.float64))},
        initial_states=np.asarray(meta["initial_states"], dtype=np.int64),
        state_names=tuple(state_labels),
    )
    meta = {k: v for k, v in meta.items() if k not in ("reward_rule", "deadlock_rule")}
    meta["structure_rule"] = (
        "r_choice(x) = r_state(s) + r_action(x) + sum_s2 P(s2 | x) r_trans(x, s2) of the structure, each term "
        "exact, rounded once, added left to right"
    )
    del model
    return model_files.to_mdp(lm, spec, name=name, gamma=gamma, file=file, meta=meta, action_order=file_labels)
