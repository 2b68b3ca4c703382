"""MDPs from Gymnasium environments that expose the toy-text transition table.

A source ``spec = {"id": "FrozenLake-v1", "kwargs": {"map_name": "4x4", "is_slippery": True}}``
(schema: ``from_gymnasium.schema.yaml`` next to this module) names a registered Gymnasium id and
the keyword arguments of its constructor. Any environment whose ``env.unwrapped.P`` is the
toy-text table ``P[s][a] = [(p, s2, r, terminated), ...]`` with a ``Discrete`` action space works:
FrozenLake-v1 (kwargs ``map_name``, ``desc``, ``is_slippery``, ...), CliffWalking-v1, Taxi-v4
(Gymnasium 1.x deprecates Taxi-v3).

Conversion (recorded in ``MDP.meta``):

* States ``0 .. S_env - 1`` keep the environment's numbering (Taxi: ``((row * 5 + col) * 5 +
  passenger) * 4 + destination``, FrozenLake and CliffWalking: ``row * n_cols + col``).
* Every entry with ``terminated = True`` goes to ONE added absorbing state ``S_env`` (label
  ``terminal``): a self-loop for every action with reward 0, so the discounted return after
  termination is 0, as in an episode that ends. The entry's reward is still collected. The
  absorbing state is added only if some entry terminates. Episode time limits (``TimeLimit``,
  ``max_episode_steps``) are ignored: the MDP is the infinite-horizon discounted one.
* Every action is enabled in every state (the full layout, choice ``x = s * A + a``); the row of
  ``P`` of choice ``(s, a)`` sums the probabilities of all entries of ``(s, a)`` with successor ``s2``
  (the table may list one successor several times, e.g. FrozenLake's slips at a wall), built
  sparse row by row; the expected reward is ``R(s, a) = sum_entries p * r``, summed in table order.
* Each ``(s, a)`` must list a probability distribution: every ``p`` finite and ``>= 0``, every
  ``s2`` a state of the table, every ``r`` finite, and ``|sum p - 1| <= 1e-12``
  (:data:`rdabs.conventions.STOCHASTIC_ATOL`); nothing is renormalised.

State labels follow :mod:`rdabs.domains.labels`: on a grid environment every cell state carries
the token ``(r<row>,c<col>)`` and ``meta["grid_shape"]`` is ``[n_rows, n_cols]``. FrozenLake:
``(r1,c1)/tile=H`` (tile letter of the map: S start, F frozen, H hole, G goal; ``meta["map"]`` is
the map). CliffWalking: ``(r3,c0)/start``, ``(r3,c5)/cliff``, ``(r3,c11)/goal``, ``(r0,c0)``.
Taxi: ``taxi(r2,c3)/pass=R/dest=G`` exactly as :mod:`rdabs.domains.taxi` (passenger ``taxi`` when
riding), so Taxi-v4 with default kwargs equals ``rdabs.domains.build("taxi")`` array for array
(the only label that differs is the absorbing state: ``terminal`` here, ``success`` there).
Other environments: ``s<i>``. Action names: Taxi ``south, north, east, west, pickup, dropoff``;
FrozenLake ``left, down, right, up``; CliffWalking ``up, right, down, left``; otherwise
``a0, a1, ...``. Every action is enabled in every state.
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from rdabs.conventions import STOCHASTIC_ATOL
from rdabs.domains.labels import grid_token
from rdabs.domains.source_spec import fail, missing_package, spec_problems

SOURCE = "gymnasium"
DEFAULTS = {"kwargs": {}}
TERMINAL_LABEL = "terminal"

ACTION_NAMES = {
    "TaxiEnv": ("south", "north", "east", "west", "pickup", "dropoff"),
    "FrozenLakeEnv": ("left", "down", "right", "up"),
    "CliffWalkingEnv": ("up", "right", "down", "left"),
}
TAXI_DEPOTS = ("R", "G", "Y", "B")


def _make(env_id: str, kwargs: dict):
    """``gymnasium.make(env_id, **kwargs).unwrapped`` (environment checker off, warnings muted)."""
    import gymnasium

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        gymnasium.spec(env_id)  # raises gymnasium.error.Error for unknown or deprecated ids
        return gymnasium.make(env_id, disable_env_checker=True, **kwargs).unwrapped


def _table_problem(env) -> str | None:
    """Why ``env`` has no usable toy-text table, or ``None``."""
    import gymnasium

    P = getattr(env, "P", None)
    if P is None:
        return f"{type(env).__name__} has no toy-text transition table env.unwrapped.P"
    if not isinstance(env.action_space, gymnasium.spaces.Discrete):
        return f"{type(env).__name__} has a {type(env.action_space).__name__} action space, not Discrete"
    if not hasattr(P, "__getitem__") or not hasattr(P, "__len__") or len(P) == 0:
        return f"{type(env).__name__}.P is not a non-empty table P[s][a] (got {type(P).__name__})"
    return None


def check(spec: dict) -> list[str]:
    """Problems of ``spec`` found without building the MDP: bad keys, an unknown or deprecated id,
    an environment that cannot be made with ``kwargs`` or has no toy-text table; gymnasium not
    installed (the ``gym`` extra).

    Making a toy-text environment is cheap (milliseconds); the table is not converted.
    """
    problems = missing_package("gymnasium", "gym", SOURCE) or spec_problems(spec, SOURCE)
    if problems:
        return problems
    spec = {**DEFAULTS, **spec}
    try:
        env = _make(spec["id"], spec["kwargs"])
    except Exception as e:  # gymnasium.error.Error (unknown id), TypeError (bad kwargs), ...
        return [_make_error(spec, e)]
    problem = _table_problem(env)
    return [f"gymnasium id {spec['id']!r}: {problem}"] if problem else []


def shape(spec: dict):
    """The :class:`rdabs.sizing.Size` of the MDP that :func:`build` makes, from the environment's
    table without converting it: ``len(P)`` states plus one absorbing state if any entry
    terminates, ``S * A`` choices (every action enabled) and at most as many transitions as the
    table has entries (plus one per action of the absorbing state). ``None`` when the environment
    cannot be made or has no regular table (:func:`check` and :func:`build` name the problem)."""
    from rdabs.sizing import Size

    if spec_problems(spec, SOURCE):
        return None
    spec = {**DEFAULTS, **spec}
    try:
        env = _make(spec["id"], spec["kwargs"])
        if _table_problem(env):
            return None
        table = env.P
        terminates = any(bool(e[3]) for s in range(len(table)) for row in table[s].values() for e in row)
        entries = sum(len(row) for s in range(len(table)) for row in table[s].values())
    except (AttributeError, IndexError, KeyError, TypeError):  # an irregular table: build() names it
        return None
    S, A = len(table) + int(terminates), int(env.action_space.n)
    return Size(S, S * A, entries + (A if terminates else 0))


GRID_ENVS = ("FrozenLakeEnv", "CliffWalkingEnv", "TaxiEnv")
"""Environment classes whose state labels carry grid tokens (:func:`_labels`)."""


def has_grid(spec: dict) -> bool:
    """Whether the MDP's state labels carry grid tokens (:mod:`rdabs.domains.labels`), known from
    the environment's class without converting its table; False when it cannot be made."""
    if spec_problems(spec, SOURCE):
        return False
    spec = {**DEFAULTS, **spec}
    try:
        return type(_make(spec["id"], spec["kwargs"])).__name__ in GRID_ENVS
    except Exception:  # check() and build() name the problem
        return False


def _make_error(spec, e) -> str:
    import gymnasium

    if isinstance(e, gymnasium.error.Error):
        return f"unknown or deprecated gymnasium id {spec['id']!r}: {e}"
    return f"gymnasium id {spec['id']!r}: cannot make the environment with kwargs {spec['kwargs']!r}: {type(e).__name__}: {e}"


def _labels(env, S_env: int) -> tuple[list[str], dict]:
    """State labels of the environment's states and the grid entries of ``meta``."""
    kind = type(env).__name__
    if kind == "FrozenLakeEnv":
        desc = np.asarray(env.desc).astype(str)
        n_rows, n_cols = desc.shape
        labels = [f"{grid_token(s // n_cols, s % n_cols)}/tile={desc[s // n_cols, s % n_cols]}" for s in range(S_env)]
        return labels, {"grid_shape": [int(n_rows), int(n_cols)], "map": ["".join(row) for row in desc]}
    if kind == "CliffWalkingEnv":
        n_rows, n_cols = env.shape
        cliff = np.asarray(env._cliff, dtype=bool)
        start = int(env.start_state_index)
        goal = (n_rows - 1, n_cols - 1)
        labels = []
        for s in range(S_env):
            r, c = divmod(s, n_cols)
            tag = "/start" if s == start else "/cliff" if cliff[r, c] else "/goal" if (r, c) == goal else ""
            labels.append(grid_token(r, c) + tag)
        return labels, {"grid_shape": [int(n_rows), int(n_cols)]}
    if kind == "TaxiEnv":
        labels = []
        for s in range(S_env):
            row, col, p, d = (int(v) for v in env.decode(s))
            passenger = "taxi" if p == 4 else TAXI_DEPOTS[p]
            labels.append(f"taxi{grid_token(row, col)}/pass={passenger}/dest={TAXI_DEPOTS[d]}")
        desc = np.asarray(env.desc).astype(str)
        return labels, {"grid_shape": [5, 5], "map": ["".join(row) for row in desc]}
    return [f"s{s}" for s in range(S_env)], {"grid_shape": None}


def _table_rows(table, S_env: int, A: int, name: str, where: str) -> tuple[dict, bool]:
    """``({(s, a): [(p, s2, r, terminated), ...]}, whether some transition terminates)`` from the
    environment's table ``P[s][a]``, every entry checked and every row a distribution within
    ``STOCHASTIC_ATOL`` (``math.fsum``)."""
    rows = {}
    any_terminal = False
    for s in range(S_env):
        try:
            per_action = table[s]
        except (KeyError, IndexError):
            raise fail(name, f"{where}: P has no entry for state {s} (table has {S_env} states)") from None
        for a in range(A):
            try:
                entries = list(per_action[a])
            except (KeyError, IndexError):
                raise fail(name, f"{where}: P[{s}] has no entry for action {a} ({A} actions)") from None
            if not entries:
                raise fail(name, f"{where}: P[{s}][{a}] is empty")
            parsed = _parsed_entries(entries, s, a, S_env, name, where)
            any_terminal |= any(terminated for *_, terminated in parsed)
            total = math.fsum(p for p, *_ in parsed)
            if abs(total - 1.0) > STOCHASTIC_ATOL:
                raise fail(
                    name,
                    f"{where}: P[{s}][{a}] is not a probability distribution: probabilities sum to {total!r} "
                    f"(|sum - 1| > {STOCHASTIC_ATOL:g}; not renormalised)",
                )
            rows[s, a] = parsed
    return rows, any_terminal


def _parsed_entries(entries: list, s: int, a: int, S_env: int, name: str, where: str) -> list:
    """The entries ``(p, s2, r, terminated)`` of ``P[s][a]`` as floats, ints and bools: ``p`` finite
    and non-negative, ``r`` finite, ``s2`` a state."""
    parsed = []
    for k, entry in enumerate(entries):
        try:
            p, s2, r, terminated = entry
            p, r, s2, terminated = float(p), float(r), int(s2), bool(terminated)
        except (TypeError, ValueError):
            raise fail(name, f"{where}: P[{s}][{a}][{k}] = {entry!r} is not (p, s2, r, terminated)") from None
        if not math.isfinite(p) or p < 0:
            raise fail(name, f"{where}: P[{s}][{a}][{k}] has probability {p!r} (must be finite and >= 0)")
        if not math.isfinite(r):
            raise fail(name, f"{where}: P[{s}][{a}][{k}] has reward {r!r} (must be finite)")
        if not 0 <= s2 < S_env:
            raise fail(name, f"{where}: P[{s}][{a}][{k}] has successor {s2} outside 0..{S_env - 1}")
        parsed.append((p, s2, r, terminated))
    return parsed


def _absorbed_rows(rows: dict, any_terminal: bool, S_env: int, A: int):
    """``(P rows, R (S, A), absorbing state or None)``: a terminating transition goes to the added
    absorbing state (a self-loop for every action, reward 0); ``R(s, a) = sum p * r`` in entry order."""
    from rdabs.domains.transitions import TransitionRows

    absorbing = S_env if any_terminal else None
    S = S_env + (1 if any_terminal else 0)
    trans = TransitionRows(S)
    R = np.zeros((S, A))
    for (s, a), parsed in rows.items():  # state-major, action-minor: choice x = s * A + a
        trans.add_entries((absorbing if terminated else s2, p) for p, s2, r, terminated in parsed)
        for p, s2, r, terminated in parsed:
            R[s, a] += p * r
    if absorbing is not None:
        for _ in range(A):
            trans.add_point(absorbing)
    return trans, R, absorbing


def build(spec: dict, *, name: str, gamma: float | None):
    """The MDP of the Gymnasium environment ``spec`` (see the module docstring for the conversion).

    ``gamma`` is required (a Gymnasium environment has no discount). Raises ``ValueError`` naming
    the domain and the problem.
    """
    import gymnasium

    from rdabs.model import MDP

    problems = spec_problems(spec, SOURCE)
    if problems:
        raise fail(name, "; ".join(problems))
    spec = {**DEFAULTS, **spec}
    if gamma is None:
        raise fail(name, f"gamma is required: gymnasium id {spec['id']!r} has no discount")
    try:
        env = _make(spec["id"], spec["kwargs"])
    except Exception as e:
        raise fail(name, _make_error(spec, e)) from None
    problem = _table_problem(env)
    if problem:
        raise fail(name, f"gymnasium id {spec['id']!r}: {problem}")
    table = env.P
    S_env, A = len(table), int(env.action_space.n)
    where = f"gymnasium id {spec['id']!r}"
    rows, any_terminal = _table_rows(table, S_env, A, name, where)
    trans, R, absorbing = _absorbed_rows(rows, any_terminal, S_env, A)
    labels, grid_meta = _labels(env, S_env)
    if absorbing is not None:
        labels.append(TERMINAL_LABEL)
    kind = type(env).__name__
    actions = ACTION_NAMES.get(kind, tuple(f"a{i}" for i in range(A)))
    if len(actions) != A:
        actions = tuple(f"a{i}" for i in range(A))
    meta = {
        "source": "gymnasium",
        "id": spec["id"],
        "kwargs": spec["kwargs"],
        "gymnasium_version": gymnasium.__version__,
        "env_class": kind,
        "absorbing_state": absorbing,
        "terminals": (
            "every transition with terminated=True goes to the added absorbing state "
            f"{absorbing} ({TERMINAL_LABEL!r}): self-loop for every action, reward 0; its reward is collected"
            if absorbing is not None
            else "no transition terminates; no absorbing state added"
        ),
        "duplicates": "entries of one (s, a) with the same successor are summed; R(s, a) = sum p * r",
        "disabled_actions": "none: every action is enabled in every state",
        "time_limit": "ignored (infinite-horizon discounted MDP)",
        **grid_meta,
    }
    try:
        return MDP(name, trans.csr(), R.reshape(-1), float(gamma), tuple(labels), tuple(actions), meta)
    except ValueError as e:
        raise fail(name, f"{where}: {e}") from None
