"""Memory of the flat solver (docs/method.md#ba-loop): the n x n arrays a fit holds, and that the
buffer reuse changes no number."""

from __future__ import annotations

import tracemalloc

import numpy as np
import pytest
from rd_helpers import random_metric

import rdabs.rd.flat as flat
from rdabs.rd import fit_flat, information_diagnostics, warm_start_init
from rdabs.stages.rd import compact_fit

FIELDS = ("encoder", "decoder", "marginal", "encoder_full", "decoder_full", "objective", "kept", "inner_per_outer")


def traced_peak(fn):
    """(result, peak bytes traced while ``fn`` runs, beyond what was allocated before)."""
    tracemalloc.start()
    try:
        before, _ = tracemalloc.get_traced_memory()
        tracemalloc.reset_peak()
        out = fn()
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    return out, peak - before


@pytest.mark.parametrize("beta", [0.0, 3.0, 40.0, 5000.0])  # 5000: the shifted kernel (beta max D > 600)
@pytest.mark.parametrize("warm", [False, True])
def test_lending_the_kernel_buffer_changes_no_number(monkeypatch, beta, warm):
    D = random_metric(150, seed=4)
    init = None
    if warm:
        prev = fit_flat(D, beta / 2 + 1.0, max_outer=10, max_inner=30)
        init = warm_start_init(prev.encoder_full, prev.decoder_full, D)
    ref = fit_flat(D, beta, max_outer=10, max_inner=30, init=init)
    monkeypatch.setattr(flat, "KERNEL_LEND_BYTES", 0)
    lent = fit_flat(D, beta, max_outer=10, max_inner=30, init=init)
    for k in FIELDS:
        np.testing.assert_array_equal(getattr(lent, k), getattr(ref, k), err_msg=k)
    assert lent.objective_initial == ref.objective_initial


@pytest.mark.parametrize("lend", [False, True])
def test_a_cold_fit_holds_at_most_four_or_three_n_by_n_arrays_beyond_D(monkeypatch, lend):
    """Beyond D: exp(-beta D), the kernel, the previous kernel (which holds the medoid posteriors)
    and the medoid cost, or, with the kernel lent to the cost, three; then the diagnostics of the
    compacted fit stay below that."""
    n = 500
    D = random_metric(n, seed=1)
    monkeypatch.setattr(flat, "KERNEL_LEND_BYTES", 0 if lend else 1 << 62)
    fit, peak = traced_peak(lambda: fit_flat(D, 20.0, max_outer=3, max_inner=20))
    arrays = peak / (8.0 * n * n)
    assert (2.9 if lend else 3.9) < arrays < (3.25 if lend else 4.25), arrays
    fit = compact_fit(fit, keep_full=False)
    rg = np.arange(0, n + 1, 4)
    _, peak_info = traced_peak(lambda: information_diagnostics(fit.encoder, fit.decoder, D, rg))
    assert peak_info / (8.0 * n * n) < 2.5, peak_info / (8.0 * n * n)
