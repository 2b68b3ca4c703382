"""MDP builders for the paper's domains (docs/method.md#mdps).

Each builder returns an :class:`MDP` following :mod:`rdabs.conventions`. Use :func:`build` with a
domain name (``four_rooms``, ``taxi``, ``doorkey``, ``sysadmin``) and its keyword parameters.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from rdabs.conventions import validate_mdp


@dataclass(frozen=True)
class MDP:
    """A finite MDP ``(S, A, P, r, gamma)`` with human-readable labels.

    ``P`` is ``(S, A, S)``, ``R`` is ``(S, A)`` (expected reward); pair index ``x = s * A + a``.
    """

    name: str
    P: np.ndarray
    R: np.ndarray
    gamma: float
    state_labels: tuple[str, ...]
    action_names: tuple[str, ...]
    meta: dict = field(default_factory=dict)

    def __post_init__(self):
        validate_mdp(self.P, self.R, self.gamma, where=f"MDP {self.name!r}")
        if len(self.state_labels) != self.n_states:
            raise ValueError(f"MDP {self.name!r}: {len(self.state_labels)} state labels for {self.n_states} states")
        if len(self.action_names) != self.n_actions:
            raise ValueError(f"MDP {self.name!r}: {len(self.action_names)} action names for {self.n_actions} actions")

    @property
    def n_states(self) -> int:
        return self.P.shape[0]

    @property
    def n_actions(self) -> int:
        return self.P.shape[1]

    @property
    def n_pairs(self) -> int:
        return self.n_states * self.n_actions


def build(name: str, **params) -> MDP:
    """Build domain ``name`` with its parameters (see each module's ``build``)."""
    from rdabs.domains import doorkey, four_rooms, sysadmin, taxi

    builders = {
        "four_rooms": four_rooms.build,
        "taxi": taxi.build,
        "doorkey": doorkey.build,
        "sysadmin": sysadmin.build,
    }
    if name not in builders:
        raise ValueError(f"unknown domain {name!r}; known domains: {sorted(builders)}")
    return builders[name](**params)


__all__ = ["MDP", "build"]
