"""Models with planted bisimilar states and the stage runners they go through (tests/stages).

:func:`planted_mdp` draws a random base model and copies of its states (each copy keeps the base
state's labels and rewards, and its mass on every base state is split at random among that state's
copies, so copies are bisimilar up to float rounding in their class masses); :func:`run_stages`
writes the ``mdp``, ``quotient`` and ``metric`` artifacts of a model with the stage runners, as the
workflow calls them.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import scipy.sparse as sp

from rdabs.conventions import canonical_transitions
from rdabs.model import MDP
from rdabs.stages import metric as metric_stage
from rdabs.stages import quotient as quotient_stage
from rdabs.store import mdp_attrs, mdp_datasets, write_artifact

GAMMA = 0.9


def planted_mdp(seed: int, S0: int = 4, A: int = 2, max_copies: int = 3, p_enable: float = 0.7, deterministic=False):
    """``(mdp, base)``: an :class:`rdabs.model.MDP` whose states are copies of ``S0`` random base states
    (1..``max_copies`` each, shuffled) and ``base`` ``(S,)`` the base state of every state. Rewards are
    uniform on [0, 1]; laws are Dirichlet (or one successor's copies with ``deterministic``, then the
    copy the mass goes to is drawn at random, so the model stays deterministic)."""
    rng = np.random.default_rng(seed)
    enabled = rng.random((S0, A)) < p_enable
    enabled[np.arange(S0), rng.integers(0, A, size=S0)] = True
    if deterministic:
        P0 = np.eye(S0)[rng.integers(0, S0, size=(S0, A))]
    else:
        P0 = rng.dirichlet(np.full(S0, 0.7), size=(S0, A))
    R0 = rng.random((S0, A))
    k = np.repeat(np.arange(S0), rng.integers(1, max_copies + 1, size=S0))
    k = k[rng.permutation(k.size)]
    S = k.size
    members = [np.flatnonzero(k == j) for j in range(S0)]
    rows, ca, R, rg = [], [], [], [0]
    for s in range(S):
        for a in np.flatnonzero(enabled[k[s]]):
            row = np.zeros(S)
            for j in range(S0):
                if deterministic:
                    wts = np.eye(members[j].size)[rng.integers(members[j].size)]
                else:
                    wts = rng.dirichlet(np.ones(members[j].size))
                row[members[j]] = P0[k[s], a, j] * wts
            rows.append(row)
            ca.append(int(a))
            R.append(R0[k[s], a])
        rg.append(rg[-1] + int(enabled[k[s]].sum()))
    P = canonical_transitions(sp.csr_array(np.array(rows)), S)
    mdp = MDP(
        "planted",
        P,
        np.array(R),
        GAMMA,
        tuple(f"s{i}" for i in range(S)),
        tuple(f"a{a}" for a in range(A)),
        row_groups=np.array(rg, dtype=np.int64),
        choice_action=np.array(ca, dtype=np.int64),
    )
    return mdp, k


def write_mdp(mdp: MDP, path) -> str:
    """The ``mdp`` artifact of ``mdp`` at ``path`` (under ``<root>/v/<domain>/``)."""
    path = Path(path)
    write_artifact(
        path,
        stage="mdp",
        variant="v",
        domain=path.parent.name,
        params={"kind": "file"},
        datasets=mdp_datasets(mdp),
        attrs={**mdp_attrs(mdp), "meta_json": {}},
        source_hash="test",
        results_root=path.parents[2],
    )
    return str(path)


def run_stages(mdp: MDP, folder, metric_params: dict, *, enabled: bool = True, atol: float = 1e-12) -> dict:
    """Write ``mdp.h5``, ``quotient.h5`` and ``metric.h5`` of ``mdp`` under ``folder/results/v/d/``
    with the stage runners; returns their paths (``mdp``, ``quotient``, ``metric``)."""
    root = Path(folder) / "results"
    base = root / "v" / "d"
    out = {
        "mdp": write_mdp(mdp, base / "mdp.h5"),
        "quotient": str(base / "quotient.h5"),
        "metric": str(base / "metric.h5"),
    }
    kw = dict(variant="v", domain="d", log=lambda m: None, results_root=str(root))
    quotient_stage.run({"mdp": out["mdp"]}, {"h5": out["quotient"]}, {"enabled": enabled, "atol": atol}, **kw)
    metric_stage.run({"mdp": out["mdp"], "quotient": out["quotient"]}, {"h5": out["metric"]}, metric_params, **kw)
    return out
