"""From a :class:`~rdabs.formats.LabelledModel` to the arrays of the choice layout, with the reward
chosen from a reward structure or from labels, and target labels made absorbing
(docs/method.md#model-files).

The two steps apply in this order:

1. **Reward** ``r(x)`` of every choice ``x`` of the model, by ``reward``:

   * a reward structure, ``"name"`` or ``{"structure": "name"}``:
     ``r(x) = r_state(s(x)) + r_choice(x)`` (a transition reward is already the expected
     ``sum_s2 P(s2|x) r(x, s2)`` in ``r_choice``);
   * labels, ``{"label": L, "value": v, "outside": u}``: ``r(x) = v`` if ``L`` holds in ``s(x)``,
     else ``u`` (defaults ``v = 1``, ``u = 0``): a reward for each step spent in ``L``
     (``{"label": goal, "value": 1}``), or a cost for each step outside it
     (``{"label": goal, "value": 0, "outside": -1}``);
   * ``None``: the model's only reward structure (an error if it has none or several).

   Either form may add ``"sense": "cost"``: the numbers are a cost, and ``R = -r``.
2. **Absorbing targets** (``absorbing``: a label name or a list of them): every state where one of
   the labels holds loses all its choices and gets one self-loop choice ``P(s | x) = 1`` with
   ``R = 0``, labelled with no action. With a cost outside the target (step 1) this is the usual
   reading of a reachability cost: the value of a state is minus the expected (discounted)
   cost collected until the target is reached.

Then the layout of the package: in an MDP the actions are the choice labels, ordered with the
empty label first and then by first appearance in the model's choice order (after step 2); the
empty label is named ``unlabelled`` (default ``"[]"``, as :mod:`rdabs.domains.from_prism` names
it); within a state the choices are sorted by action index. A DTMC has one action
(``action_names = (unlabelled,)``; its file labels are not actions). ``choice_source`` maps each
row back to the model's choice (``-1`` for an absorbing self-loop).

A reward that is the same for every choice (for example a label reward on a label that is then
made absorbing) makes the abstraction problem degenerate: :class:`ConstantRewardWarning` is
issued and ``meta["reward_constant"]`` is set.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from rdabs.formats.model import LabelledModel

SENSES = ("reward", "cost")
REWARD_KEYS = {"structure", "label", "value", "outside", "sense"}
UNLABELLED = "[]"


class ConstantRewardWarning(UserWarning):
    """Every choice has the same reward: the abstraction problem is degenerate."""


@dataclass(frozen=True)
class ModelNames:
    """The names a model declares, known without reading it in full (a file's label declaration and
    reward headers): ``labels`` and ``rewards`` (reward structure names, ``None`` when the names
    are known only after reading). Stands in for the model in :func:`reward_spec_problems`."""

    labels: tuple[str, ...]
    rewards: tuple[str, ...] | None = None


@dataclass(frozen=True)
class ChoiceArrays:
    """The choice layout of a model (docs/method.md#model-files).

    ``row_groups`` int64 ``(S+1,)``; ``choice_action`` int64 ``(n,)`` into ``action_names``
    (``A`` strings); ``P`` csr ``(n, S)`` float64, canonical, rows summing to 1; ``R`` float64
    ``(n,)``; ``state_labels`` ``S`` strings (the state names, else ``"0"``, ``"1"``, ...);
    ``labels`` ``name -> bool (S,)``; ``initial_states`` int64; ``absorbed`` bool ``(S,)``;
    ``choice_source`` int64 ``(n,)``; ``meta``: the rules applied.
    """

    model_type: str
    row_groups: np.ndarray
    choice_action: np.ndarray
    action_names: tuple[str, ...]
    P: sp.csr_array
    R: np.ndarray
    state_labels: tuple[str, ...]
    labels: dict[str, np.ndarray]
    initial_states: np.ndarray
    absorbed: np.ndarray
    choice_source: np.ndarray
    meta: dict = field(default_factory=dict)

    @property
    def n_states(self) -> int:
        return len(self.row_groups) - 1

    @property
    def n_choices(self) -> int:
        return int(self.row_groups[-1])

    @property
    def choice_state(self) -> np.ndarray:
        """int64 ``(n,)``: ``repeat(arange(S), diff(row_groups))``."""
        return np.repeat(np.arange(self.n_states, dtype=np.int64), np.diff(self.row_groups))


def _absorbing_list(absorbing) -> list[str]:
    if absorbing is None:
        return []
    if isinstance(absorbing, str):
        return [absorbing]
    return list(absorbing)


def reward_spec_problems(reward, absorbing=None, model: LabelledModel | ModelNames | None = None) -> list[str]:
    """Problems of a ``reward`` / ``absorbing`` choice (module docstring), found without
    converting: wrong types or keys, an unknown sense; with ``model`` (a :class:`LabelledModel`,
    or the :class:`ModelNames` of a file not yet read), also an unknown reward structure or label,
    or a missing or ambiguous default structure (reward structures unchecked where
    ``ModelNames.rewards`` is ``None``)."""
    out = []
    if isinstance(model, ModelNames):
        return _named_problems(reward, absorbing, model)
    if reward is None:
        if model is not None:
            names = sorted(model.rewards)
            if len(names) != 1:
                out.append(
                    "the model has no reward structure: take the reward from labels, e.g. reward: {label: <name>}"
                    if not names
                    else f"the model has {len(names)} reward structures {names}: name one under 'reward'"
                )
    elif isinstance(reward, str):
        if model is not None and reward not in model.rewards:
            out.append(f"unknown reward structure {reward!r}; the model has {sorted(model.rewards)}")
    elif isinstance(reward, dict):
        extra = sorted(set(reward) - REWARD_KEYS)
        if extra:
            out.append(f"reward: unknown key(s) {extra}; allowed: {sorted(REWARD_KEYS)}")
        if ("structure" in reward) == ("label" in reward):
            out.append("reward: give exactly one of 'structure' and 'label'")
        if "structure" in reward and ({"value", "outside"} & set(reward)):
            out.append("reward: 'value' and 'outside' go with 'label', not 'structure'")
        if reward.get("sense", "reward") not in SENSES:
            out.append(f"reward: sense {reward.get('sense')!r} is not one of {SENSES}")
        for key in ("value", "outside"):
            v = reward.get(key, 0.0)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v):
                out.append(f"reward: {key} must be a finite number, got {v!r}")
        for key in ("structure", "label"):
            if key in reward and not isinstance(reward[key], str):
                out.append(f"reward: {key} must be a name, got {reward[key]!r}")
        if model is not None and isinstance(reward.get("structure"), str) and reward["structure"] not in model.rewards:
            out.append(f"unknown reward structure {reward['structure']!r}; the model has {sorted(model.rewards)}")
        if model is not None and isinstance(reward.get("label"), str) and reward["label"] not in model.labels:
            out.append(f"unknown label {reward['label']!r}; the model has {sorted(model.labels)}")
    else:
        out.append(f"reward must be a structure name or a mapping, got {reward!r}")
    targets = absorbing if isinstance(absorbing, (list, tuple)) else ([absorbing] if absorbing is not None else [])
    for t in targets:
        if not isinstance(t, str):
            out.append(f"absorbing: labels are names, got {t!r}")
        elif model is not None and t not in model.labels:
            out.append(f"absorbing: unknown label {t!r}; the model has {sorted(model.labels)}")
    if absorbing is not None and not isinstance(absorbing, (str, list, tuple)):
        out.append(f"absorbing must be a label name or a list of them, got {absorbing!r}")
    return out


class _Names:
    def __init__(self, labels, rewards):
        self.labels = dict.fromkeys(labels)
        self.rewards = dict.fromkeys(rewards)


def _named_problems(reward, absorbing, names: ModelNames) -> list[str]:
    """:func:`reward_spec_problems` against declared names; reward structures unchecked when
    their names are unknown (``names.rewards is None``)."""
    out = reward_spec_problems(reward, absorbing, _Names(names.labels, names.rewards or ()))
    return out if names.rewards is not None else [p for p in out if "reward structure" not in p]


def choice_rewards(model: LabelledModel, reward=None) -> tuple[np.ndarray, str]:
    """Step 1 of the module docstring: ``(R (n,), the rule in words)`` on the model's own choices."""
    problems = reward_spec_problems(reward, None, model)
    if problems:
        raise ValueError("; ".join(problems))
    spec = {"structure": reward} if isinstance(reward, str) else dict(reward or {})
    if not spec.get("label") and not spec.get("structure"):
        spec["structure"] = next(iter(model.rewards))
    sign = -1.0 if spec.get("sense", "reward") == "cost" else 1.0
    cs = model.choice_state
    if "label" in spec:
        v, u = float(spec.get("value", 1.0)), float(spec.get("outside", 0.0))
        inside = model.labels[spec["label"]][cs]
        R = np.where(inside, v, u)
        rule = f"r(s, a) = {v!r} where label {spec['label']!r} holds in s, {u!r} elsewhere"
    else:
        R = model.rewards[spec["structure"]].expected(cs)
        rule = f"r(s, a) = r_state(s) + r_choice(s, a) of reward structure {spec['structure']!r}"
    if sign < 0:
        R = -R
        rule = f"R = -({rule}) (a cost)"
    return np.asarray(R, dtype=np.float64), rule


def _kept_choices(model: LabelledModel, absorbed: np.ndarray):
    """``(row_groups, owner, source, label)`` of the kept choices of each state, an absorbed state's
    replaced by one self-loop (source -1, label "")."""
    S, rg = model.n_states, model.row_groups
    cs = model.choice_state
    keep = ~absorbed[cs]
    sizes = np.where(absorbed, 1, np.diff(rg))
    new_rg = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    n = int(new_rg[-1])
    source = np.full(n, -1, dtype=np.int64)
    owner = np.repeat(np.arange(S), sizes)
    kept_rows = np.flatnonzero(~absorbed[owner])
    source[kept_rows] = np.flatnonzero(keep)
    labels_src = np.asarray(model.choice_labels, dtype=object)
    lab = np.where(source >= 0, labels_src[np.maximum(source, 0)], "")
    return new_rg, owner, source, lab


def _choice_actions(model: LabelledModel, lab, owner, n: int, unlabelled: str, action_order):
    """``(choice_action, action_names, order)``: each choice's action index (the empty label
    first, named ``unlabelled``), and the choice order by state, then action."""
    if model.model_type == "dtmc":
        action_names = (unlabelled,)
        action = np.zeros(n, dtype=np.int64)
        order = np.arange(n)
        return action, action_names, order
    used = list(dict.fromkeys(lab.tolist()))
    if action_order is not None:
        rank = {a: i for i, a in enumerate(action_order)}
        used.sort(key=lambda a: rank.get(a, len(rank)))  # stable: unlisted labels by first appearance
    if "" in used:
        used.remove("")
        used.insert(0, "")
        if unlabelled in used:
            raise ValueError(
                f"an action is named {unlabelled!r}, the name given to unlabelled choices; pass another 'unlabelled'"
            )
    index = {a: i for i, a in enumerate(used)}
    action = np.array([index[a] for a in lab.tolist()], dtype=np.int64)
    action_names = tuple(unlabelled if a == "" else a for a in used)
    order = np.lexsort((action, owner))  # by state, then action (unique within a state)
    return action, action_names, order


def _reordered_transitions(P_src: sp.csr_array, source, owner, n: int, S: int) -> sp.csr_array:
    """``P`` of the new choices (``source``: the model's row, -1 for a self-loop on ``owner``), in their order."""
    self_rows = np.flatnonzero(source < 0)
    P_kept = P_src[source[source >= 0]] if (source >= 0).any() else sp.csr_array((0, S))
    # assemble: kept rows then self-loops, then permute to the final order
    loops = sp.csr_array(
        (np.ones(self_rows.size), owner[self_rows], np.arange(self_rows.size + 1)), shape=(self_rows.size, S)
    )
    stacked = sp.vstack([P_kept, loops], format="csr")
    pos = np.empty(n, dtype=np.int64)
    pos[np.flatnonzero(source >= 0)] = np.arange(P_kept.shape[0])
    pos[self_rows] = P_kept.shape[0] + np.arange(self_rows.size)
    P = sp.csr_array(stacked[pos])
    P.sort_indices()
    return P


def to_choice_arrays(
    model: LabelledModel, *, reward=None, absorbing=None, unlabelled: str = UNLABELLED, action_order=None
) -> ChoiceArrays:
    """The choice layout of ``model`` with the reward ``reward`` and the states of the labels
    ``absorbing`` made absorbing, in that order (module docstring; docs/method.md#model-files).
    ``action_order``: optional sequence of choice labels giving the order of the actions (the
    empty label still first; labels it does not list follow by first appearance), e.g. PRISM's
    action index. Raises ``ValueError`` naming an unknown structure or label."""
    problems = reward_spec_problems(reward, absorbing, model)
    if problems:
        raise ValueError("; ".join(problems))
    R0, rule = choice_rewards(model, reward)
    S = model.n_states
    targets = _absorbing_list(absorbing)
    absorbed = np.zeros(S, dtype=bool)
    for t in targets:
        absorbed |= model.labels[t]
    new_rg, owner, source, lab = _kept_choices(model, absorbed)
    n = int(new_rg[-1])
    action, action_names, order = _choice_actions(model, lab, owner, n, unlabelled, action_order)
    source = source[order]
    action = action[order]
    P = _reordered_transitions(model.P, source, owner[order], n, S)
    R = np.where(source >= 0, R0[np.maximum(source, 0)], 0.0)
    names = model.state_names if model.state_names is not None else tuple(str(s) for s in range(S))
    constant = bool(n and R.max() == R.min())
    meta = {
        "reward_rule": rule,
        "absorbing": targets,
        "absorbed_states": int(absorbed.sum()),
        "absorbing_rule": "every choice of a target state replaced by one self-loop with reward 0",
        "order": "reward first, then absorbing targets",
        "action_order": "one action (a Markov chain)"
        if model.model_type == "dtmc"
        else (
            "the empty label first, then by first appearance in the model's choice order"
            if action_order is None
            else "the empty label first, then in the given order (unlisted labels by first appearance)"
        ),
        "reward_constant": constant,
    }
    if constant:
        warnings.warn(
            ConstantRewardWarning(
                f"every choice has the reward {float(R[0])!r} ({rule}"
                + (f"; absorbing {targets}" if targets else "")
                + "): a degenerate abstraction problem"
            ),
            stacklevel=2,
        )
    return ChoiceArrays(
        model_type=model.model_type,
        row_groups=new_rg,
        choice_action=action,
        action_names=action_names,
        P=P,
        R=R,
        state_labels=tuple(names),
        labels={k: v.copy() for k, v in model.labels.items()},
        initial_states=model.initial_states.copy(),
        absorbed=absorbed,
        choice_source=source,
        meta=meta,
    )
