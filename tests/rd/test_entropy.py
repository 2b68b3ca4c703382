"""Entropy and mutual information in bits (rdabs.rd.entropy): analytic values, and the identities
H(F) + H(U) - H(F, U) = I(F; U) and I(F; (U, A)) = I(F; U) + I(F; A | U) on random joint tables."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rdabs.rd.entropy import conditional_mutual_information_bits, entropy_bits, mutual_information_bits, plogp_bits


def test_analytic_values():
    assert entropy_bits([0.5, 0.5, 0.0]) == pytest.approx(1.0)
    assert entropy_bits(np.full(8, 1 / 8)) == pytest.approx(3.0)
    assert entropy_bits([1.0, 0.0]) == 0.0
    assert plogp_bits([[0.25, 0.25], [0.5, 0.0]]) == pytest.approx(-1.5)
    assert mutual_information_bits(np.array([[0.5, 0], [0, 0.5]])) == pytest.approx(1.0)
    assert mutual_information_bits(np.full((2, 3), 1 / 6)) == pytest.approx(0.0, abs=1e-15)
    # I(F; A | U) = 1 when, for each u, A copies a uniform bit F
    p = np.zeros((2, 2, 2))
    p[0, :, 0] = 0.25
    p[1, :, 1] = 0.25
    assert conditional_mutual_information_bits(p) == pytest.approx(1.0)
    # binary symmetric channel with crossover q: I = 1 - h2(q)
    q = 0.1
    h2 = -(q * math.log2(q) + (1 - q) * math.log2(1 - q))
    assert mutual_information_bits(np.array([[0.5 * (1 - q), 0.5 * q], [0.5 * q, 0.5 * (1 - q)]])) == pytest.approx(
        1 - h2
    )


def test_shapes_are_checked():
    with pytest.raises(ValueError, match="2-D"):
        mutual_information_bits(np.ones(3) / 3)
    with pytest.raises(ValueError, match="3-D"):
        conditional_mutual_information_bits(np.ones((2, 2)) / 4)


@settings(max_examples=60, deadline=None)
@given(
    st.integers(1, 4),
    st.integers(1, 4),
    st.integers(1, 3),
    st.floats(0.0, 0.7),
    st.integers(0, 2**31 - 1),
)
def test_identities_on_random_joints(nf, nu, na, sparsity, seed):
    rng = np.random.default_rng(seed)
    p = rng.random((nf, nu, na)) * (rng.random((nf, nu, na)) >= sparsity)
    if p.sum() == 0:
        p[0, 0, 0] = 1.0
    p /= p.sum()
    p_fu = p.sum(axis=2)
    # I(F;U) = H(F) + H(U) - H(F,U), with the entropies from their own definition
    i_fu = entropy_bits(p_fu.sum(axis=1)) + entropy_bits(p_fu.sum(axis=0)) - entropy_bits(p_fu)
    assert mutual_information_bits(p_fu) == pytest.approx(max(i_fu, 0.0), abs=1e-10)
    # chain rule: I(F; (U, A)) = I(F; U) + I(F; A | U)
    whole = mutual_information_bits(p.reshape(nf, nu * na))
    assert whole == pytest.approx(mutual_information_bits(p_fu) + conditional_mutual_information_bits(p), abs=1e-10)
    assert entropy_bits(p) == pytest.approx(-plogp_bits(p), abs=0)
    assert 0.0 <= conditional_mutual_information_bits(p) <= entropy_bits(p.sum(axis=(1, 2))) + 1e-12
