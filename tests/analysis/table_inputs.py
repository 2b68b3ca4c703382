"""Synthetic inputs of the table builders: traces and RD rows with requested projected fractions."""

import math

import pandas as pd


def trace(rows):
    return pd.DataFrame(rows, columns=["sweep", "beta", "rung", "cost", "policy_return"])


def rd_rows(betas, S, A, state_frac, action_frac, distortion, raw_extra=0.0):
    """RD rows whose projected split gives the requested fractions."""
    out = []
    for b, fs, fa, d in zip(betas, state_frac, action_frac, distortion):
        sb, ab = math.log2(fs * S), math.log2(fa * A)
        out.append(
            dict(
                beta=b,
                distortion=d,
                rate_bits=sb + ab + raw_extra,
                state_bits_projected=sb,
                action_bits_projected=ab,
                n_active=int(2 ** (sb + ab)),
            )
        )
    return pd.DataFrame(out)
