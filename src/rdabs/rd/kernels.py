"""Inner loops of the flat Blahut-Arimoto solver (docs/method.md#ba-loop), on BLAS.

The encoder of an inner BA step is never formed. With the decoder frozen, the kernel
``Kmat[x, z] = exp(-beta * (D[x, g(z)] - c[x]))`` (``c`` a per-row shift that cancels in the row
normalisation) is fixed, and every encoder of the inner loop has the factored form

    nu_t(z | x) = a_t(z) * Kmat[x, z] * b_t(x),     a_t = q_{t-1} (floored),  b_t = 1 / (Kmat a_t).

One inner step therefore needs two matrix-vector products on the kernel, ``s = Kmat q`` and
``Kmat^T (mu / s)`` (:func:`ba_matvec`). The *exact* stopping quantity

    max_{x,z} |nu_new(z|x) - nu_old(z|x)| = max_{x,z} |Kmat[x,z] q(z) b(x) - Kold[x,z] a_old(z) b_old(x)|

is evaluated by :func:`max_abs_change` in row blocks, where the old encoder is of the same factored
form on the same kernel (``Kold is Kmat``), on the previous decoder's kernel (first inner step of
an outer iteration), or an explicit matrix (``Kold = nu_init``, ``a_old = b_old = 1``: first step of
a fit). It stops at the first block that reaches ``stop_at`` (the tolerance), because only the
comparison with the tolerance matters to the algorithm.

Plain numpy/BLAS (no JIT): a compiled version was measured to save ~15% of an inner step at
n = 3006 but costs ~0.7 s of start-up in every process, which dominates the many small fits.
"""

from __future__ import annotations

import numpy as np

#: Elements per row block in :func:`max_abs_change` (keeps temporaries ~2 MB).
BLOCK_ELEMENTS = 1 << 18


def ba_matvec(K, q, mu):
    """One BA step on kernel ``K`` (n, k) with prior ``q`` (k,).

    Returns ``(b, acc)``: ``b = 1 / (K q)`` (n,) and ``acc = K^T (mu * b)`` (k,). The new unfloored
    code marginal is ``q * acc`` and the new encoder is ``q[z] K[x, z] b[x]``.
    """
    b = 1.0 / (K @ q)
    acc = (mu * b) @ K
    return b, acc


def max_abs_change(K, q, b, Kold, a_old, b_old, stop_at):
    """``max_{x,z} |K[x,z] q[z] b[x] - Kold[x,z] a_old[z] b_old[x]|``, stopping early.

    Returns the exact maximum if it is below ``stop_at``; otherwise some value ``>= stop_at``
    (the maximum over the rows scanned so far).
    """
    n, k = K.shape
    rows = max(1, BLOCK_ELEMENTS // max(k, 1))
    out = 0.0
    for i in range(0, n, rows):
        j = min(n, i + rows)
        new = K[i:j] * q[None, :]
        new *= b[i:j, None]
        old = Kold[i:j] * a_old[None, :]
        old *= b_old[i:j, None]
        new -= old
        np.abs(new, out=new)
        out = max(out, float(new.max()))
        if out >= stop_at:
            return out
    return out


def gather_columns(E, g, out):
    """``out[x, z] = E[x, g[z]]`` (the kernel of decoder ``g`` from the full exp(-beta D)).

    ``g`` holds valid column indices (checked by the caller); ``mode="clip"`` writes straight into
    ``out`` (the default mode first gathers into a temporary of ``out``'s size)."""
    np.take(E, g, axis=1, out=out, mode="clip")
    return out


def shifted_kernel(D, g, beta, out, shift):
    """``out[x, z] = exp(-beta (D[x, g[z]] - shift[x]))`` with ``shift[x] = min_z D[x, g[z]]``.

    Used when ``beta * max D`` is so large that exp(-beta D) could underflow; the per-row shift is
    the log-sum-exp stabilisation (every row has a largest entry equal to 1).
    """
    np.take(D, g, axis=1, out=out, mode="clip")  # valid indices; no temporary (gather_columns)
    shift[:] = out.min(axis=1)
    out -= shift[:, None]
    out *= -beta
    np.exp(out, out=out)
    return out


def form_encoder(K, a, b, out):
    """``out[x, z] = a[z] * K[x, z] * b[x]`` (the explicit encoder, formed once per fit)."""
    np.multiply(K, a[None, :], out=out)
    out *= b[:, None]
    return out
