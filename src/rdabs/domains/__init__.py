"""MDP builders for the paper's domains (docs/method.md#mdps) and the outside MDP sources.

Each builder returns an :class:`rdabs.model.MDP` following :mod:`rdabs.conventions`. Use
:func:`build` with the name of one of the paper's kinds and its keyword parameters. Every kind,
the paper's and the sources, is declared once in :mod:`rdabs.domains.registry`.

Outside MDPs come from three sources, each with ``check(spec)`` and ``build(spec, *, name,
gamma)``: :mod:`rdabs.domains.from_gymnasium` (toy-text environments),
:mod:`rdabs.domains.from_file` (``.npz`` / ``.h5`` arrays) and :mod:`rdabs.domains.from_prism`
(PRISM models through stormpy). State labels follow :mod:`rdabs.domains.labels`.
"""

from __future__ import annotations

from rdabs.model import MDP


def build(name: str, **params) -> MDP:
    """Build an MDP of the paper's kind ``name`` with its keyword parameters (see each module's
    ``build``; ``gamma`` and a sweep's size, e.g. ``n`` for SysAdmin, included)."""
    from rdabs.domains.registry import KINDS

    k = KINDS.get(name)
    if k is None or k.source:
        known = sorted(n for n, kk in KINDS.items() if not kk.source)
        raise ValueError(
            f"unknown domain {name!r}; known domains: {known} (outside sources: rdabs.domains.from_<source>.build)"
        )
    gamma = params.pop("gamma", None)
    size = params.pop(k.sweep.param, None) if k.sweep is not None else None
    if k.sweep is not None and size is None:
        raise ValueError(f"domain {name!r} needs its size {k.sweep.param!r}")
    return k.build(params, name=name, gamma=gamma, size=size)


__all__ = ["MDP", "build"]
