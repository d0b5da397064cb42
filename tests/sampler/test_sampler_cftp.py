"""Algorithm 3 (CFTP): exactness with covering start states, reuse of the past, honest caps."""

from __future__ import annotations

import numpy as np
from sampler_reference import (
    all_states,
    empirical,
    naive_step,
    random_graph,
    stationary,
    transition_matrix,
)

from sampler import cftp_sample
from sampler.synthetic import pair_probabilities, planar_graph

EDGES = np.array([[0, 1], [1, 2], [0, 2], [2, 3]])
PROB = np.array(
    [[0.5, 0.8, 0.6, 0.3], [0.8, 0.5, 0.35, 0.7], [0.6, 0.35, 0.5, 0.3], [0.3, 0.7, 0.3, 0.5]]
)


def test_cftp_from_every_state_draws_exactly_from_the_stationary_law():
    pi = stationary(transition_matrix(4, EDGES, PROB))
    init = all_states(len(EDGES))
    runs = 6000
    samples = np.array([cftp_sample(4, EDGES, PROB, init=init, seed=s).state for s in range(runs)])
    freq = empirical(samples, len(EDGES))
    # Independent exact draws: E TV <= 1/2 sum sqrt(pi (1 - pi) / R) (Jensen).
    bound = 0.5 * np.sum(np.sqrt(pi * (1 - pi) / runs))
    tv = 0.5 * np.abs(freq - pi).sum()
    assert tv <= 1.5 * bound
    # The chain's state a fixed 8 steps after the all-disconnected state is not exact:
    # the test is able to tell the two apart.
    P = transition_matrix(4, EDGES, PROB)
    forward8 = np.linalg.matrix_power(P, 8)[0]
    assert 0.5 * np.abs(forward8 - pi).sum() > 3 * bound


def test_the_horizon_doubles_and_the_recent_random_numbers_are_reused():
    rng = np.random.default_rng(5)
    edges, prob = random_graph(rng, 5, 7)
    result = cftp_sample(5, edges, prob, n_start=6, seed=99)
    assert result.coalesced and result.n_distinct == 1
    # Rebuild the random numbers in the documented order and run every start state (plus
    # arbitrary other states, which must give the same answer when coalescence is real).
    draws = np.random.default_rng(99)
    init = np.empty((6, 7), dtype=bool)
    init[0], init[1] = True, False
    init[2:] = draws.random((4, 7)) < 0.5
    w_past, q_past = [], []
    horizon = 1
    while horizon < result.horizon:
        horizon *= 2
        block = horizon - len(w_past)  # 2 at T = 2, then the older half T/2 + 1 .. T
        w_past += draws.integers(0, 7, size=block).tolist()
        q_past += draws.random(block).tolist()
    assert horizon == result.horizon > 2
    for start in init:
        state = start.tolist()
        for t in range(horizon - 1, -1, -1):  # times -T .. -1 use w_T .. w_1
            state = naive_step(5, edges.tolist(), prob.tolist(), state, w_past[t], q_past[t])
        assert state == result.state.tolist()


def test_cftp_is_reproducible_and_threads_do_not_change_the_result():
    rng = np.random.default_rng(8)
    edges = planar_graph(20, rng)
    prob = pair_probabilities(20, "confident", rng)
    a = cftp_sample(20, edges, prob, seed=3)
    b = cftp_sample(20, edges, prob, seed=3, parallel=True)
    assert np.array_equal(a.state, b.state)
    assert (a.horizon, a.coalesced, a.chain_steps) == (b.horizon, b.coalesced, b.chain_steps)
    # Merging chains that met: far fewer steps than n_start chains over every horizon.
    assert a.chain_steps < 100 * 2 * a.horizon


def test_cftp_at_the_horizon_cap_reports_no_coalescence():
    rng = np.random.default_rng(9)
    edges = planar_graph(30, rng)
    prob = pair_probabilities(30, "hard", rng)
    result = cftp_sample(30, edges, prob, max_horizon=8, seed=0)
    assert result.horizon == 8
    assert not result.coalesced
    assert result.n_distinct > 1
    assert result.state.shape == (len(edges),)
