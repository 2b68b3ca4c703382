"""The ``rd`` stage: one flat Blahut-Arimoto fit (Algorithm 2 / docs/method.md#flat-ba) at one beta, with the
information diagnostics of docs/method.md#information as attributes."""

from __future__ import annotations

import dataclasses

import numpy as np

from rdabs.provenance import source_hash
from rdabs.rd import (
    check_choice_class,
    fit_flat,
    fit_flat_weighted,
    information_diagnostics,
    lift_weighted_fit,
    quotient_warm_start,
    warm_start_init,
)
from rdabs.sizing import QuotientSize
from rdabs.stages.common import guard_quotient_size, guard_size
from rdabs.store import read_artifact, read_attrs, read_metric_quotient, write_artifact

DIAGNOSTIC_ATTRS = (
    "distortion",
    "rate_bits",
    "state_bits_joint",
    "action_bits_joint",
    "state_bits_projected",
    "action_bits_projected",
    "projected_bits",
    "n_active",
    "n_distinct_representatives",
    "state_fraction",
    "action_fraction",
    "total_fraction",
    "raw_fraction",
)


def run(inputs, outputs, params, *, variant, domain, log, results_root, artifact_id=None, recipe=""):
    mdp_art = read_artifact(inputs["mdp"], "mdp")
    S, A = int(mdp_art.attrs["n_states"]), int(mdp_art.attrs["n_actions"])
    n, m = int(mdp_art.attrs["n_choices"]), int(mdp_art.attrs["n_transitions"])
    row_groups = mdp_art["row_groups"]
    counts = {"fit_iterations": int(params["max_outer"])}
    q_attrs = read_attrs(inputs["metric"], ("on_quotient", "n_quotient_states", "n_quotient_choices"))
    if q_attrs.get("on_quotient"):  # the fit's n x n arrays are n_q x n_q; the model's m bounds the quotient's
        if "n_quotient_states" not in q_attrs or "n_quotient_choices" not in q_attrs:
            raise ValueError(
                f"{inputs['metric']}: a metric on the quotient needs attrs n_quotient_states, n_quotient_choices"
            )
        size = QuotientSize(int(q_attrs["n_quotient_states"]), int(q_attrs["n_quotient_choices"]), m, S, n)
        guard_quotient_size(domain, size, stage="rd", counts=counts, log=log)
    else:
        guard_size(domain, S, n, m, stage="rd", counts=counts, log=log)
    D, choice_class = read_distortion(inputs["metric"], n)
    beta = float(params["beta"])
    title = f"{domain}: fitting beta={beta} n={n} ({params['family']})"
    if choice_class is None:
        fit, full_datasets = _fit_full(D, beta, params, inputs.get("previous"), log, title)
    else:
        title += f" on the quotient, n_q={D.shape[0]} (docs/method.md#flat-ba-quotient)"
        fit, full_datasets = _fit_quotient(D, choice_class, beta, params, inputs.get("previous"), log, title)
    diag = information_diagnostics(fit.encoder, fit.decoder, D, row_groups, choice_class=choice_class)
    log(
        f"outer {fit.outer_iterations}, inner {fit.inner_iterations}, converged {fit.converged}, "
        f"active {diag['n_active']}, eps {diag['distortion']:.6g}, I {diag['rate_bits']:.4f} bits, "
        f"projected {diag['state_bits_projected']:.4f} + {diag['action_bits_projected']:.4f} bits"
    )
    datasets = {
        "encoder": fit.encoder,
        "decoder": np.asarray(fit.decoder, np.int64),
        "marginal": fit.marginal,
        "decoder_full": np.asarray(fit.decoder_full, np.int64),
        "objective": np.asarray(fit.objective, float),
    }
    attrs = {k: diag[k] for k in DIAGNOSTIC_ATTRS}
    if params.get("store_full_encoder"):
        datasets.update(full_datasets)
        if choice_class is not None:
            attrs["encoder_full_on_quotient"] = True
    attrs.update(
        {
            "beta": beta,
            "family": params["family"],
            "outer_iterations": int(fit.outer_iterations),
            "inner_iterations": int(fit.inner_iterations),
            "converged": bool(fit.converged),
            "n_states": S,
            "n_actions": A,
            "n_choices": n,
        }
    )
    return write_artifact(
        outputs["h5"],
        stage="rd",
        variant=variant,
        domain=domain,
        params=params,
        datasets=datasets,
        attrs=attrs,
        inputs=inputs,
        source_hash=source_hash("rd", params),
        results_root=results_root,
        artifact_id=artifact_id,
        recipe=recipe,
    )


def read_distortion(path, n: int):
    """``(D, choice_class)`` of a metric artifact: the full ``d`` (n, n) and None, or, when the artifact
    has ``on_quotient = True``, the quotient's ``d`` (n_q, n_q) and ``choice_class`` (n,)
    (docs/method.md#flat-ba-quotient). ``ValueError`` naming the file if the shapes disagree."""
    art = read_metric_quotient(path)
    D = art["d"]
    if not bool(art.attrs.get("on_quotient", False)):
        if D.shape != (n, n):
            raise ValueError(f"{path}: d has shape {D.shape}, the model has n = {n} choices")
        return D, None
    if "choice_class" not in art.datasets:
        raise ValueError(f"{path}: a metric on the quotient (on_quotient) needs the dataset choice_class")
    cc = np.asarray(art["choice_class"])
    if cc.shape != (n,) or D.ndim != 2 or D.shape[0] != D.shape[1]:
        raise ValueError(f"{path}: choice_class {cc.shape} and d {D.shape} do not fit a model with n = {n} choices")
    return D, check_choice_class(cc, D.shape[0])


def _fit_options(params, log):
    return dict(
        max_outer=params["max_outer"],
        max_inner=params["max_inner"],
        tol=params["tol"],
        outer_stop=params["outer_stop"],
        objective_eps=params["objective_eps"],
        prune_threshold=params["prune_threshold"],
        q_floor=params["q_floor"],
        tie_rtol=params["tie_rtol"],
        log=log,
    )


def _previous(path):
    prev = read_artifact(path, "rd")
    if "encoder_full" not in prev.datasets:
        raise ValueError(f"{path}: warm start needs the unpruned encoder (store_full_encoder)")
    return prev


def _fit_full(D, beta, params, previous, log, title):
    """The flat fit on the full ``D`` (docs/method.md#ba-loop) and its unpruned encoder dataset."""
    init = None
    if previous is not None:
        prev = _previous(previous)
        if prev.attrs.get("encoder_full_on_quotient", False):
            raise ValueError(f"{previous}: its unpruned encoder is on a quotient, but this metric is not")
        init = warm_start_init(prev["encoder_full"], prev["decoder_full"], D)
        log(f"warm start from beta={prev.attrs['beta']}")
    log(title)
    fit = fit_flat(D, beta, init=init, **_fit_options(params, log))
    full = {"encoder_full": fit.encoder_full} if params.get("store_full_encoder") else {}
    return compact_fit(fit, keep_full=bool(full)), full


def compact_fit(fit, *, keep_full: bool):
    """``fit`` with its pruned encoder in C order (the order the diagnostics and the store use, so
    neither copies it) and, unless ``keep_full``, without the unpruned ``n x K`` encoder (an empty
    ``(n, 0)``): the values are unchanged."""
    n = fit.encoder.shape[0]
    encoder = np.ascontiguousarray(fit.encoder)
    return dataclasses.replace(fit, encoder=encoder, encoder_full=fit.encoder_full if keep_full else np.zeros((n, 0)))


def _fit_quotient(D_q, choice_class, beta, params, previous, log, title):
    """The flat fit on the quotient, lifted (docs/method.md#flat-ba-quotient); the unpruned encoder
    stays on the quotient (``encoder_full`` (n_q, K_q) of one original code per quotient code, with
    ``code_class`` (K,)), which is what a warm start on the quotient reads."""
    warm = {}
    if previous is not None:
        prev = _previous(previous)
        if not prev.attrs.get("encoder_full_on_quotient", False):
            raise ValueError(f"{previous}: its unpruned encoder is not on the quotient this metric is on")
        code_class, code_pairs, nu0 = quotient_warm_start(
            prev["encoder_full"], prev["decoder_full"], prev["code_class"], choice_class, D_q
        )
        warm = dict(code_class=code_class, code_pairs=code_pairs, init_encoder=nu0)
        log(f"warm start from beta={prev.attrs['beta']}")
    log(title)
    wfit = fit_flat_weighted(D_q, beta, choice_class=choice_class, **warm, **_fit_options(params, log))
    fit = lift_weighted_fit(wfit, D_q, full_encoder=False)
    full = {"encoder_full": wfit.encoder_q, "code_class": wfit.code_class}
    return fit, full
