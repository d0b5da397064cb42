"""Algorithm 1: the numba step against the paper's definition, hand-computed cases, the chain."""

from __future__ import annotations

import numpy as np
import pytest
from sampler_reference import naive_step, random_graph

from sampler import gibbs_chain, sample_step


def test_kernel_matches_the_naive_algorithm_on_random_cases():
    rng = np.random.default_rng(12)
    checked = 0
    for _ in range(600):
        n = int(rng.integers(2, 9))
        e_count = int(rng.integers(1, n * (n - 1) // 2 + 1))
        edges, prob = random_graph(rng, n, e_count)
        state = rng.random(len(edges)) < 0.5
        w = int(rng.integers(0, len(edges)))
        q = float(rng.random())
        expected = naive_step(n, edges.tolist(), prob.tolist(), state.tolist(), w, q)
        got = sample_step(n, edges, prob, state, w, q)
        assert got.tolist() == expected
        checked += 1
    assert checked == 600


def test_not_indirectly_connected_uses_all_pairs_of_U_and_V():
    # Path 0-1-2 with 0-1 on: resampling (1, 2) joins U = {0, 1} and V = {2}.
    edges = np.array([[0, 1], [1, 2]])
    prob = np.array([[0.5, 0.9, 0.25], [0.9, 0.5, 0.8], [0.25, 0.8, 0.5]])
    p1 = 0.25 * 0.8
    p0 = 0.75 * 0.2
    p_on = p1 / (p1 + p0)  # = 4/7
    assert p_on == pytest.approx(4 / 7)
    state = np.array([True, False])
    assert sample_step(3, edges, prob, state, 1, p_on - 1e-9).tolist() == [True, True]
    assert sample_step(3, edges, prob, state, 1, p_on + 1e-9).tolist() == [True, False]
    # Resampling the enabled (0, 1) first disables it: U = {0}, V = {1}, P = p_01 = 0.9.
    assert sample_step(3, edges, prob, state, 0, 0.9 - 1e-9).tolist() == [True, False]
    assert sample_step(3, edges, prob, state, 0, 0.9 + 1e-9).tolist() == [False, False]


def test_indirectly_connected_uses_only_the_pair_probability():
    # Triangle, all on: without (0, 2), 0 and 2 are still joined through 1, so P = p_02.
    edges = np.array([[0, 1], [1, 2], [0, 2]])
    prob = np.array([[0.5, 0.05, 0.3], [0.05, 0.5, 0.05], [0.3, 0.05, 0.5]])
    state = np.array([True, True, True])
    assert sample_step(3, edges, prob, state, 2, 0.3 - 1e-9).tolist() == [True, True, True]
    assert sample_step(3, edges, prob, state, 2, 0.3 + 1e-9).tolist() == [True, True, False]


@pytest.mark.parametrize(("p", "expected"), [(0.55, True), (0.45, False)])
def test_long_products_do_not_underflow(p, expected):
    # Two chains of 40 segments each; joining them multiplies 1600 probabilities per product.
    n = 80
    edges = np.array([[k, k + 1] for k in range(n - 1)])
    prob = np.full((n, n), p)
    state = np.ones(n - 1, dtype=bool)
    state[39] = False
    # Both literal products underflow to 0, so line 8 as written would be 0 / 0.
    assert p**1600 == 0.0 and (1 - p) ** 1600 == 0.0
    # In log space S = 1600 log(p / (1 - p)) = +-321: P(on) is 1 or 0 to double precision.
    q = 0.999999 if expected else 1e-6
    assert bool(sample_step(n, edges, prob, state, 39, q)[39]) is expected


def test_gibbs_chain_rows_are_successive_steps_with_the_documented_draws():
    rng = np.random.default_rng(3)
    edges, prob = random_graph(rng, 6, 9)
    chain = gibbs_chain(6, edges, prob, n_steps=300, seed=7)
    draws = np.random.default_rng(7)
    w = draws.integers(0, len(edges), size=300)
    q = draws.random(300)
    state = [False] * len(edges)
    for t in range(300):
        state = naive_step(6, edges.tolist(), prob.tolist(), state, int(w[t]), float(q[t]))
        assert chain[t].tolist() == state


def test_gibbs_chain_is_reproducible_and_seed_dependent():
    rng = np.random.default_rng(4)
    edges, prob = random_graph(rng, 7, 10)
    a = gibbs_chain(7, edges, prob, n_steps=5000, seed=11)
    b = gibbs_chain(7, edges, prob, n_steps=5000, seed=np.random.default_rng(11))
    c = gibbs_chain(7, edges, prob, n_steps=5000, seed=12)
    assert a.shape == (5000, 10) and a.dtype == np.bool_
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)


def test_gibbs_chain_start_and_empty_cases():
    edges = np.array([[0, 1], [1, 2]])
    prob = np.full((3, 3), 0.5)
    start = np.array([True, True])
    chain = gibbs_chain(3, edges, prob, n_steps=1, seed=0, start=start)
    w = int(np.random.default_rng(0).integers(0, 2))
    assert chain[0, 1 - w]  # the connection not picked keeps its start value
    assert gibbs_chain(3, edges, prob, n_steps=0).shape == (0, 2)
    assert gibbs_chain(1, np.zeros((0, 2), int), np.ones((1, 1)), n_steps=4).shape == (4, 0)


def test_long_chain_on_a_larger_graph_matches_the_naive_algorithm():
    # Exercises the kernel's object labels through many merges and splits.
    from sampler.synthetic import pair_probabilities, planar_graph

    rng = np.random.default_rng(17)
    edges = planar_graph(14, rng)
    prob = pair_probabilities(14, "hard", rng)
    chain = gibbs_chain(14, edges, prob, n_steps=3000, seed=8)
    draws = np.random.default_rng(8)
    w = draws.integers(0, len(edges), size=3000)
    q = draws.random(3000)
    state = [False] * len(edges)
    changes = 0
    for t in range(3000):
        new = naive_step(14, edges.tolist(), prob.tolist(), state, int(w[t]), float(q[t]))
        changes += new != state
        state = new
        assert chain[t].tolist() == state
    assert changes > 500
