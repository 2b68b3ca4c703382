"""What the model-file sources (:mod:`rdabs.domains.from_explicit`, :mod:`rdabs.domains.from_drn`)
and the PRISM source's label rewards share: the ``reward`` / ``sense`` / ``absorbing`` /
``deadlocks`` keys of their ``mdp`` blocks and the step from a :class:`rdabs.formats.LabelledModel`
to an :class:`rdabs.model.MDP` (docs/method.md#model-files).

The semantics are those of :func:`rdabs.formats.to_choice_arrays` (reward first, then absorbing
targets), not defined again here; this module only maps the config keys onto them:

* ``reward``: ``null`` (the model's only reward structure), a structure name, or a mapping
  ``{structure: <name>}`` / ``{label: <name>, value: v, outside: u}`` (rdabs.formats' reward
  spec, without ``sense``);
* ``sense``: ``reward`` or ``cost`` (``R = -r``), next to ``reward`` as in the PRISM source;
* ``absorbing``: a label name or a list of them, made absorbing after the reward;
* ``deadlocks``: ``absorb`` (default; a state that the file gives no choice, or that carries the
  label ``deadlock`` of PRISM and Storm, which mark the self-loops they add, gets one unlabelled
  self-loop with reward 0: it is made absorbing like a target) or ``error``.

The empty choice label is the action :data:`UNLABELLED` (``[]``, as in the PRISM source).
"""

from __future__ import annotations

import warnings

from rdabs.domains.source_spec import fail

UNLABELLED = "[]"
"""The action name of a choice without label (a name no PRISM or Storm label can have)."""
DEADLOCK_LABEL = "deadlock"
"""The label PRISM and Storm give the states whose self-loop they added (and the readers of
:mod:`rdabs.formats` give a state without transitions, read with ``deadlocks="self_loop"``)."""
DEADLOCKS = ("absorb", "error")
READER_DEADLOCKS = {"absorb": "self_loop", "error": "error"}
"""The ``deadlocks`` of a source -> the ``deadlocks`` argument of the rdabs.formats readers."""


def targets(absorbing) -> list[str]:
    """The ``absorbing`` key as a list of label names."""
    if absorbing is None:
        return []
    return [absorbing] if isinstance(absorbing, str) else list(absorbing)


def reward_problems(spec: dict, names=None) -> list[str]:
    """Problems of the ``reward`` and ``absorbing`` keys of ``spec`` (:func:`rdabs.formats.
    reward_spec_problems`; ``names``: a :class:`rdabs.formats.ModelNames` or a
    :class:`rdabs.formats.LabelledModel` to check the names against), and a ``sense`` inside the
    reward mapping (it goes next to ``reward``)."""
    from rdabs.formats import reward_spec_problems

    reward = spec.get("reward")
    out = []
    if isinstance(reward, dict) and "sense" in reward:
        out.append("reward: 'sense' goes next to 'reward' (sense: cost), not inside it")
        reward = {k: v for k, v in reward.items() if k != "sense"}
    return out + reward_spec_problems(reward, spec.get("absorbing"), names)


def formats_reward(spec: dict, structures) -> object:
    """The reward spec of :func:`rdabs.formats.to_choice_arrays` for the ``reward`` and ``sense``
    keys of ``spec``; ``structures``: the model's reward structure names (``reward: null`` with
    ``sense: cost`` names the only one)."""
    reward, sense = spec.get("reward"), spec.get("sense", "reward")
    if sense == "reward":
        return reward
    if reward is None:
        names = list(structures)
        return {"structure": names[0], "sense": sense} if len(names) == 1 else None
    if isinstance(reward, str):
        return {"structure": reward, "sense": sense}
    return {**reward, "sense": sense}


def to_mdp(model, spec: dict, *, name: str, gamma: float, file, meta: dict, action_order=None):
    """The :class:`rdabs.model.MDP` of ``model`` (a :class:`rdabs.formats.LabelledModel`) with the
    reward, sense, absorbing targets and deadlock rule of ``spec`` (module docstring), via
    :func:`rdabs.formats.to_choice_arrays`. ``meta``: the source's own record, completed with the
    rules applied. Raises :class:`rdabs.domains.source_spec.SourceError` naming the domain and the
    file."""
    import numpy as np

    from rdabs.formats import ConstantRewardWarning, to_choice_arrays
    from rdabs.model import MDP

    problems = reward_problems(spec, model)
    if problems:
        raise fail(name, "; ".join(problems), file=file)
    absorbing = targets(spec.get("absorbing"))
    dead = model.labels.get(DEADLOCK_LABEL)
    dead_states = [] if dead is None else np.flatnonzero(dead).tolist()
    if dead_states and spec.get("deadlocks", "absorb") == "error":
        raise fail(
            name,
            f"{len(dead_states)} deadlock state(s) (label {DEADLOCK_LABEL!r}), first state {dead_states[0]} "
            "(deadlocks: error; use 'absorb' to make them absorbing)",
            file=file,
        )
    if dead_states and DEADLOCK_LABEL not in absorbing:
        absorbing = [*absorbing, DEADLOCK_LABEL]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConstantRewardWarning)  # the mdp stage names a degenerate problem
        try:
            arrays = to_choice_arrays(
                model,
                reward=formats_reward(spec, model.rewards),
                absorbing=absorbing or None,
                unlabelled=UNLABELLED,
                action_order=action_order,
            )
        except ValueError as e:
            raise fail(name, str(e), file=file) from None
    record = {
        **meta,
        **arrays.meta,
        "reward": spec.get("reward"),
        "sense": spec.get("sense", "reward"),
        "deadlocks": spec.get("deadlocks", "absorb"),
        "deadlock_states": [int(s) for s in dead_states],
        "deadlock_rule": "absorbing: one unlabelled self-loop choice, reward 0",
        "model_type": model.model_type,
        "initial_states": [int(s) for s in arrays.initial_states],
        "label_states": {k: int(v.sum()) for k, v in sorted(arrays.labels.items())},
        "unlabelled_action": UNLABELLED,
        "file_choices": int(model.n_choices),
        "file_transitions": int(model.n_transitions),
    }
    try:
        return MDP(
            name,
            arrays.P,
            arrays.R,
            float(gamma),
            arrays.state_labels,
            arrays.action_names,
            record,
            row_groups=arrays.row_groups,
            choice_action=arrays.choice_action,
        )
    except ValueError as e:
        raise fail(name, f"{e} ({arrays.n_choices} choices)", file=file) from None


def size_of(counts: dict, spec: dict):
    """The size guard's :class:`rdabs.sizing.Size` from a peek's counts (``n_states``,
    ``n_choices`` or ``None``, ``n_transitions``): the file's counts, which absorbing targets
    only lower. A state without transitions read with ``deadlocks: absorb`` adds one choice and
    one transition each, which the ``mdp`` job's guard counts after reading; an MDP whose DRN
    header gives no ``@nr_choices`` is bounded by its transitions."""
    from rdabs.sizing import Size

    S, m = int(counts["n_states"]), int(counts["n_transitions"])
    n = counts["n_choices"]
    n = m if n is None else int(n)
    return Size(S, max(n, S), max(m, S))


def guard_counts(name: str, size, guard, file) -> None:
    """The size guard on a file's counts before it is read: ``guard(S, n, m)`` (the ``mdp`` job's),
    else :func:`rdabs.sizing.problem` for the stages that hold the model (:data:`rdabs.sizing.MODEL_STAGES`;
    the later ones are checked where they run, on the quotient's sizes) against the configured limit."""
    from rdabs import sizing

    if guard is not None:
        guard(*size)
    elif too_large := sizing.problem(name, *size, sizing.limit_mb(), stages=sizing.MODEL_STAGES):
        raise fail(name, too_large, file=file)
