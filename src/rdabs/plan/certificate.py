"""Theorem 1 certificate (paper Sec. 4.2, Def. 4, Theorem 1 and its proof in App. A).

Theorem 1: if ``Gamma Vbar`` lies in the value class ``V`` of the distortion ``d``, then

    ||Gamma Vbar - V*||_inf <= ( ||Tdag Vbar - Vbar||_inf + Delta_H(kappa_S; d) ) / (1 - gamma),

with ``Tdag = L T Gamma`` (Def. 3), ``Delta_H(kappa_S; d) = sup_s E_{U ~ kappa_S(.|s)} D_H(s, U)``
(Def. 4) and the Hausdorff state distance
``D_H(s,u) = max{ max_a min_b d((s,a),(u,b)), max_b min_a d((s,a),(u,b)) }``.

Instance used here (flat joint code, docs/method.md#choice-switching-error [reconstruction], see
:func:`rdabs.plan.soft_mdp.flat_state_projection`): abstract states are the distinct
representative states ``U = {g(z) // A}``; ``nu_S(u|s) = (1/A) sum_a sum_{z: u(z)=u} nu(z|s,a)``;
``eta_S(s|u) = 1{s=u}``; hence ``(L V)(u) = V(u)``, ``(Gamma Vbar)(s) = sum_u nu_S(u|s) Vbar(u)``,
``kappa_S = nu_S`` and ``(Tdag Vbar)(u) = (T Gamma Vbar)(u)``.

**Choice of Vbar** (the bound holds for any Vbar; this is the one certified): for a grounded
pair function ``Q_gr = nu Qbar``, ``Vbar(u) = max_a Q_gr(u, a)``, the grounded greedy value at
the representative state ``u``. For the base trace (identity abstraction) ``Vbar = max_a Q_k``,
``Gamma`` is the identity and the abstraction term is 0 (there the bound is Lemma 4 and needs no
hypothesis; ``hypothesis_holds`` is still reported).

**Value class.** ``d = |r(x) - r(y)| + gamma W_{1,rho}(P_x, P_y)`` is Bellman-compatible for
``V = {V : V 1-Lipschitz w.r.t. rho}`` (App. C, eq. (33)), where ``rho`` must be the ground metric
that was used inside the Wasserstein term when ``d`` was formed. ``hypothesis_holds`` reports
whether ``Gamma Vbar`` is in that class: ``max_{s,s'} |W(s) - W(s')| - rho(s, s') <= tol *
max(1, ||W||_inf)`` (``lipschitz_excess`` is the left-hand side).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from rdabs.plan.operators import check_mdp_arrays
from rdabs.plan.soft_mdp import flat_state_projection

__all__ = [
    "CertificateInputs",
    "as_certificate_inputs",
    "hausdorff_abstraction_error",
    "lipschitz_excess",
    "certificate",
    "CERTIFICATE_COLUMNS",
]

CERTIFICATE_COLUMNS = (
    "learning_term",
    "abstraction_term",
    "bound",
    "true_error",
    "hypothesis_holds",
    "lipschitz_excess",
    "bound_holds",
)

SPARSE_DENSITY = 0.2  # matrices with a smaller fraction of non-zeros are multiplied in CSR form


def as_operator(M):
    """``M`` as a dense C-contiguous array, or CSR if its density is below :data:`SPARSE_DENSITY`.

    Returns ``(op, nnz)``; ``op @ v`` is the product. The same rule is used everywhere so that two
    computations of the same product round identically.
    """
    M = np.ascontiguousarray(M, dtype=np.float64)
    nnz = int(np.count_nonzero(M))
    if M.size and nnz < SPARSE_DENSITY * M.size:
        return sp.csr_matrix(M), nnz
    return M, nnz


@dataclass(frozen=True)
class CertificateInputs:
    """Inputs of the Theorem 1 certificate built by the caller.

    * ``D_H`` ``(S, S)``: Hausdorff state distance of the pair metric ``d`` (Def. 4), e.g. from
      ``rdabs.metric.hausdorff_state_distance``.
    * ``rho`` ``(S, S)``: the state metric of the value class (1-Lipschitz w.r.t. ``rho``), the ground
      metric inside ``d``'s Wasserstein term.
    * ``tol``: relative tolerance of the Lipschitz membership test (and of ``bound_holds``).
    """

    D_H: np.ndarray
    rho: np.ndarray
    tol: float = 1e-9


def as_certificate_inputs(obj, n_states: int) -> CertificateInputs | None:
    """Validate ``obj`` (a :class:`CertificateInputs`, a mapping with ``D_H`` and ``rho``, or None)."""
    if obj is None:
        return None
    if isinstance(obj, CertificateInputs):
        D_H, rho, tol = obj.D_H, obj.rho, obj.tol
    else:
        try:
            D_H, rho = obj["D_H"], obj["rho"]
        except (KeyError, TypeError):
            raise ValueError(
                "certificate_inputs must be a CertificateInputs or a mapping with keys 'D_H' and "
                f"'rho', got {type(obj).__name__}"
            ) from None
        tol = obj.get("tol", 1e-9) if hasattr(obj, "get") else 1e-9
    S = int(n_states)
    out = []
    for name, M in (("D_H", D_H), ("rho", rho)):
        M = np.asarray(M, dtype=np.float64)
        if M.shape != (S, S):
            raise ValueError(f"certificate_inputs.{name} must have shape (S, S) = ({S}, {S}), got {M.shape}")
        if not np.isfinite(M).all():
            raise ValueError(f"certificate_inputs.{name} contains non-finite entries")
        if (M < 0).any():
            idx = tuple(int(i) for i in np.argwhere(M < 0)[0])
            raise ValueError(f"certificate_inputs.{name}{list(idx)} is negative: {M[idx]!r}")
        out.append(M)
    if not (float(tol) >= 0):
        raise ValueError(f"certificate_inputs.tol must be >= 0, got {tol!r}")
    return CertificateInputs(D_H=out[0], rho=out[1], tol=float(tol))


def hausdorff_abstraction_error(kappa_S, rep_states, D_H) -> float:
    """Abstraction error bound (Def. 4): ``Delta_H = max_s sum_j kappa_S(rep_states[j]|s) D_H(s, rep_states[j])``.

    ``kappa_S`` ``(S, m)`` (rows sum to 1), ``rep_states`` ``(m,)``, ``D_H`` ``(S, S)``.
    """
    kappa_S = np.asarray(kappa_S, dtype=np.float64)
    D_H = np.asarray(D_H, dtype=np.float64)
    rep_states = np.asarray(rep_states, dtype=np.int64)
    if kappa_S.shape != (D_H.shape[0], rep_states.size):
        raise ValueError(f"kappa_S must have shape (S, m) = {(D_H.shape[0], rep_states.size)}, got {kappa_S.shape}")
    return float(np.max(np.sum(kappa_S * D_H[:, rep_states], axis=1)))


def lipschitz_excess(W, rho) -> float:
    """``max_{s,s'} ( |W(s) - W(s')| - rho(s, s') )``; ``W`` is 1-Lipschitz w.r.t. ``rho`` iff this is <= 0."""
    W = np.asarray(W, dtype=np.float64)
    return float(np.max(np.abs(W[:, None] - W[None, :]) - rho))


class RungCertifier:
    """Per-rung precomputation of the certificate for the flat-code instance (module docstring).

    ``rep_states`` ``(m,)`` and ``nu_S`` ``(S, m)`` describe the state abstraction; ``evaluate(V_gr)``
    takes the grounded greedy values ``V_gr(s) = max_a Q_gr(s, a)`` ``(S,)`` and returns the
    certificate numbers (see :data:`CERTIFICATE_COLUMNS`).
    """

    def __init__(self, P, R, gamma, rep_states, nu_S, inputs: CertificateInputs, V_star):
        S, A, _ = P.shape
        self.gamma = gamma
        self.S, self.A = S, A
        self.rep_states = np.asarray(rep_states, dtype=np.int64)
        m = self.rep_states.size
        self.m = m
        self.nu_S, _ = as_operator(nu_S)
        self.abstraction_term = hausdorff_abstraction_error(nu_S, self.rep_states, inputs.D_H)
        self.P_rep, _ = as_operator(P[self.rep_states].reshape(m * A, S))
        self.R_rep = np.ascontiguousarray(R[self.rep_states])
        self.rho = inputs.rho
        self.tol = inputs.tol
        self.V_star = V_star
        self.bound_tol = inputs.tol * max(1.0, float(np.max(np.abs(V_star))))

    def evaluate(self, V_gr):
        Vbar = V_gr[self.rep_states]
        W = self.nu_S @ Vbar  # Gamma Vbar, (S,)
        TW = (self.R_rep + self.gamma * (self.P_rep @ W).reshape(self.m, self.A)).max(axis=1)  # (T Gamma Vbar)(u)
        learning = float(np.max(np.abs(TW - Vbar)))
        bound = (learning + self.abstraction_term) / (1.0 - self.gamma)
        true_error = float(np.max(np.abs(W - self.V_star)))
        excess = lipschitz_excess(W, self.rho)
        hyp = excess <= self.tol * max(1.0, float(np.max(np.abs(W))))
        return {
            "learning_term": learning,
            "abstraction_term": self.abstraction_term,
            "bound": bound,
            "true_error": true_error,
            "hypothesis_holds": 1.0 if hyp else 0.0,
            "lipschitz_excess": excess,
            "bound_holds": 1.0 if true_error <= bound + self.bound_tol else 0.0,
        }


def certificate(P, R, gamma, encoder, decoder, Qbar, *, V_star, certificate_inputs):
    """Theorem 1 certificate of one abstract Q function of a flat joint code.

    ``encoder`` ``(n, K)``, ``decoder`` ``(K,)`` pair indices, ``Qbar`` ``(K,)``, ``V_star`` ``(S,)``.
    ``Vbar(u) = max_a (nu Qbar)(u, a)`` on the representative states (module docstring). Returns a
    dict with ``learning_term`` ``||Tdag Vbar - Vbar||``, ``abstraction_term`` ``Delta_H(kappa_S; d)``,
    ``bound`` ``(learning + abstraction)/(1-gamma)``, ``true_error`` ``||Gamma Vbar - V*||``,
    ``hypothesis_holds`` (1.0/0.0), ``lipschitz_excess`` and ``bound_holds`` (1.0/0.0).
    """
    P, R, gamma = check_mdp_arrays(P, R, gamma)
    S, A, _ = P.shape
    inputs = as_certificate_inputs(certificate_inputs, S)
    if inputs is None:
        raise ValueError("certificate: certificate_inputs is required")
    enc = np.asarray(encoder, dtype=np.float64)
    if enc.ndim != 2 or enc.shape[0] != S * A:
        raise ValueError(f"encoder must have shape (n, K) with n = {S * A}, got {enc.shape}")
    Qbar = np.asarray(Qbar, dtype=np.float64)
    if Qbar.shape != (enc.shape[1],):
        raise ValueError(f"Qbar must have shape ({enc.shape[1]},), got {Qbar.shape}")
    V_star = np.asarray(V_star, dtype=np.float64)
    if V_star.shape != (S,):
        raise ValueError(f"V_star must have shape ({S},), got {V_star.shape}")
    rep_states, nu_S = flat_state_projection(enc, decoder, A)
    cert = RungCertifier(P, R, gamma, rep_states, nu_S, inputs, V_star)
    V_gr = (enc @ Qbar).reshape(S, A).max(axis=1)
    return cert.evaluate(V_gr)
