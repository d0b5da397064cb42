"""Distributions against exact enumeration of Algorithm 1's transition matrix (E <= 10).

Bounds. For a chain with exact transition matrix P and stationary law pi, the empirical frequency
of state s over N steps has asymptotic variance sigma_s^2 / N with
sigma_s^2 = pi_s (2 Z_ss - 1 - pi_s), Z = (I - P + 1 pi)^-1. By Jensen,
E TV <= 1/2 sum_s sigma_s / sqrt(N); TV concentrates around a value below that, so asserting
TV <= 1.5 x bound fails with negligible probability for the right law, while each test also
checks that a plausible wrong law (edges independent with P(delta_ij = 1) = p_ij) lies far
outside the bound, so the test can fail.
"""

from __future__ import annotations

import numpy as np
import pytest
from sampler_reference import (
    CYCLE_EDGES,
    CYCLE_PROB,
    all_states,
    asymptotic_variances,
    empirical,
    stationary,
    transition_matrix,
    tv_bound,
)

from sampler import gibbs_chain

EDGES, PROB = CYCLE_EDGES, CYCLE_PROB


def _tv(a: np.ndarray, b: np.ndarray) -> float:
    return 0.5 * float(np.abs(a - b).sum())


def _independent_edges_law(edges, prob) -> np.ndarray:
    states = all_states(len(edges))
    p = np.array([prob[i, j] for i, j in edges])
    return np.prod(np.where(states, p, 1.0 - p), axis=1)


@pytest.fixture(scope="module")
def exact():
    P = transition_matrix(5, EDGES, PROB)
    pi = stationary(P)
    return P, pi


def test_transition_matrix_is_stochastic_and_the_chain_not_reversible(exact):
    P, pi = exact
    assert np.allclose(P.sum(axis=1), 1.0)
    assert np.allclose(pi @ P, pi, atol=1e-14)
    flow = pi[:, None] * P
    # Detailed balance fails: the target is the stationary law, not a Gibbs measure.
    assert np.abs(flow - flow.T).max() > 1e-4


def test_gibbs_chain_matches_the_stationary_distribution(exact):
    P, pi = exact
    n_steps = 400_000
    chain = gibbs_chain(5, EDGES, PROB, n_steps=n_steps, seed=2024)
    burn = 1000
    freq = empirical(chain[burn:], len(EDGES))
    bound = tv_bound(asymptotic_variances(P, pi), n_steps - burn)
    assert _tv(freq, pi) <= 1.5 * bound
    wrong = _independent_edges_law(EDGES, PROB)
    assert _tv(wrong, pi) > 5 * bound


def test_groups_are_independent_stationary_law_is_the_product():
    # Two groups {0, 1, 2} and {3, 4}: the whole chain's law is the product of the groups'.
    edges = np.array([[0, 1], [1, 2], [0, 2], [3, 4]])
    prob = PROB.copy()
    pi_whole = stationary(transition_matrix(5, edges, prob))
    pi_a = stationary(transition_matrix(3, edges[:3], prob[:3, :3]))
    pi_b = stationary(transition_matrix(2, edges[3:] - 3, prob[3:, 3:]))
    product = np.kron(pi_b, pi_a)  # state index = bits of group a, then bit of group b
    assert np.allclose(pi_whole, product, atol=1e-12)
    assert pi_b[1] == pytest.approx(prob[3, 4])
