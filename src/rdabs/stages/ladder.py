"""The ``ladder`` stage: the beta ladders of a domain whose config writes a ladder as ``auto``
(docs/method.md#auto-ladder), from its metric, written to ``results/<variant>/<domain>/ladder.h5``.

The rule needs the metric ``d``, so the workflow learns such ladders after the metric job; every
other domain's ladders come from the config directly. A ladder given explicitly next to an ``auto``
one is expanded and stored as well, so the artifact always holds both families.
"""

from __future__ import annotations

import numpy as np

from rdabs.provenance import source_hash
from rdabs.rd.ladder import auto_beta_max, auto_ladder, dense_ladder
from rdabs.sizing import QuotientSize
from rdabs.stages.common import guard_quotient_size, guard_size
from rdabs.store import read_artifact, read_metric_quotient, write_artifact

FAMILIES = ("fixed", "adaptive")


def expand(spec, beta_max: float, points: int) -> list[float]:
    """One ladder: ``auto`` (``points`` betas up to ``beta_max``), a list, or ``{min, max, step}``."""
    if isinstance(spec, str):
        if spec != "auto":
            raise ValueError(f"ladder: unknown ladder rule {spec!r} (expected 'auto', a list or {{min, max, step}})")
        return auto_ladder(beta_max, points)
    if isinstance(spec, dict):
        return dense_ladder(float(spec["min"]), float(spec["max"]), float(spec["step"]))
    return sorted({float(b) for b in spec})


def metric_and_weights(domain: str, inputs, log):
    """``(d, weights, n)``: the metric the rule reads, after the size guard. On a non-trivial
    bisimulation quotient (docs/method.md#auto-ladder-quotient) ``d`` is the quotient's ``(n_q, n_q)``
    as stored and ``weights`` ``(n_q,)`` the number of original pairs of each class (the guard checks
    the quotient's sizes); otherwise ``d`` is ``(n, n)`` and ``weights`` is ``None``."""
    mdp = read_artifact(inputs["mdp"], "mdp").attrs
    S, n, m = int(mdp["n_states"]), int(mdp["n_choices"]), int(mdp["n_transitions"])
    met = read_metric_quotient(inputs["metric"])
    if not met.attrs.get("on_quotient", False):
        guard_size(domain, S, n, m, stage="ladder", log=log)
        return met["d"], None, n
    d, cc = met["d"], met["choice_class"]
    if cc.shape != (n,):
        raise ValueError(f"{inputs['metric']}: choice_class has shape {cc.shape}, the model has n = {n} choices")
    size = QuotientSize(int(met.attrs["n_quotient_states"]), d.shape[0], m, S, n)  # the model's m bounds the quotient's
    guard_quotient_size(domain, size, stage="ladder", log=log)
    weights = np.bincount(cc, minlength=d.shape[0]).astype(np.float64)
    log(f"{domain}: the rule on the quotient's metric, n_q = {d.shape[0]} classes of n = {n} pairs")
    return d, weights, n


def run(inputs, outputs, params, *, variant, domain, log, results_root, artifact_id=None, recipe=""):
    """params: ``{"fixed": <spec>, "adaptive": <spec>, "fixed_points", "adaptive_points",
    "distortion_fraction"}`` (the domain's two ladder specs and ``rd.auto_ladder``)."""
    d, weights, n = metric_and_weights(domain, inputs, log)
    beta_max, info = auto_beta_max(d, float(params["distortion_fraction"]), weights=weights)
    log(
        f"{domain}: n = {n}, mean d {info['mean_d']:.6g}, beta* {info.get('beta_star', 0.0):.6g}, "
        f"beta_max {beta_max:g} (soft distortion there {info['soft_distortion_at_beta_max']:.4g})"
    )
    ladders = {fam: expand(params[fam], beta_max, int(params[f"{fam}_points"])) for fam in FAMILIES}
    for fam in FAMILIES:
        log(f"{fam} ladder ({len(ladders[fam])} betas): {ladders[fam]}")
    return write_artifact(
        outputs["h5"],
        stage="ladder",
        variant=variant,
        domain=domain,
        params=params,
        datasets={f"{fam}_betas": np.asarray(ladders[fam], dtype=np.float64) for fam in FAMILIES},
        attrs={
            "beta_max": float(beta_max),
            "beta_star": float(info.get("beta_star", 0.0)),
            "mean_d": float(info["mean_d"]),
            "max_d": float(info["max_d"]),
            "distortion_fraction": float(params["distortion_fraction"]),
            "soft_distortion_at_beta_max": float(info["soft_distortion_at_beta_max"]),
        },
        inputs=inputs,
        source_hash=source_hash("ladder", params),
        results_root=results_root,
        artifact_id=artifact_id,
        recipe=recipe,
    )


def read_ladders(path) -> dict[str, list[float]]:
    """``{"fixed": [...], "adaptive": [...]}`` from a ``ladder`` artifact (the workflow's checkpoint)."""
    art = read_artifact(path, "ladder")
    return {fam: [float(b) for b in art[f"{fam}_betas"]] for fam in FAMILIES}
