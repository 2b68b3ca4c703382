"""The finite MDP value type shared by every stage (paper Sec. 2; docs/method.md#conventions).

:class:`MDP` lives here, apart from the builders in :mod:`rdabs.domains`, so that reading an
``mdp`` artifact (:func:`rdabs.store.load_mdp`) imports no builder and no outside source
(Gymnasium, stormpy).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from rdabs.conventions import validate_mdp


@dataclass(frozen=True)
class MDP:
    """A finite MDP ``(S, A, P, r, gamma)`` with human-readable labels.

    ``P`` is ``(S, A, S)``, ``R`` is ``(S, A)`` (expected reward); pair index ``x = s * A + a``.
    ``enabled`` is an optional ``(S, A)`` bool mask of the actions the source model enables in each
    state (default: all True). A source whose states enable different action sets (a PRISM model)
    still gives every pair ``(s, a)`` a row of ``P`` and ``R`` (see
    :mod:`rdabs.domains.from_prism` for how a disabled action is represented); the mask records
    which pairs were filled in. Every state enables at least one action.
    """

    name: str
    P: np.ndarray
    R: np.ndarray
    gamma: float
    state_labels: tuple[str, ...]
    action_names: tuple[str, ...]
    meta: dict = field(default_factory=dict)
    enabled: np.ndarray | None = None

    def __post_init__(self):
        validate_mdp(self.P, self.R, self.gamma, where=f"MDP {self.name!r}")
        if len(self.state_labels) != self.n_states:
            raise ValueError(f"MDP {self.name!r}: {len(self.state_labels)} state labels for {self.n_states} states")
        if len(self.action_names) != self.n_actions:
            raise ValueError(f"MDP {self.name!r}: {len(self.action_names)} action names for {self.n_actions} actions")
        if self.enabled is None:
            enabled = np.ones((self.n_states, self.n_actions), dtype=bool)
        else:
            enabled = np.asarray(self.enabled)
            if enabled.dtype != bool:
                raise ValueError(f"MDP {self.name!r}: enabled must be a bool array, got dtype {enabled.dtype}")
            if enabled.shape != (self.n_states, self.n_actions):
                raise ValueError(
                    f"MDP {self.name!r}: enabled must have shape (S, A) = {(self.n_states, self.n_actions)}, "
                    f"got {enabled.shape}"
                )
            none = np.flatnonzero(~enabled.any(axis=1))
            if none.size:
                s = int(none[0])
                raise ValueError(
                    f"MDP {self.name!r}: state {s} ({self.state_labels[s]!r}) enables no action "
                    f"({none.size} such states)"
                )
        object.__setattr__(self, "enabled", enabled)

    @property
    def n_states(self) -> int:
        return self.P.shape[0]

    @property
    def n_actions(self) -> int:
        return self.P.shape[1]

    @property
    def n_pairs(self) -> int:
        return self.n_states * self.n_actions


__all__ = ["MDP"]
