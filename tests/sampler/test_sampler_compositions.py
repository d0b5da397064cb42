"""Algorithm 2 (sample_compositions): pooled particles against exact laws, stopping, contracts."""

from __future__ import annotations

import hashlib
import warnings

import numpy as np
import pytest
from sampler_reference import (
    CYCLE_EDGES,
    CYCLE_PROB,
    asymptotic_variances,
    empirical,
    objects_of,
    stationary,
    transition_matrix,
    tv_bound,
)

from sampler import CompositionDistribution, SamplerConfig, sample_compositions
from sampler.synthetic import pair_probabilities, planar_graph

EDGES, PROB = CYCLE_EDGES, CYCLE_PROB
# Never reach the ESS target: every run generates exactly t_max states, so particles are every
# 8th state of the chain (4096 / 512) and their law has an exact variance via P^8.
FIXED_LENGTH = SamplerConfig(n_ess=10**9, n_start=20, n_particles=512, t_max=4096)
# Those runs stop at t_max below their (unreachable) ESS target by design, and say so.
below_target_is_expected = pytest.mark.filterwarnings("ignore:the sampler stopped at t_max")


def _pooled(n, edges, prob, runs):
    return np.concatenate(
        [sample_compositions(n, edges, prob, FIXED_LENGTH, seed=s).delta for s in range(runs)]
    )


@below_target_is_expected
def test_pooled_particles_match_the_stationary_distribution():
    P = transition_matrix(5, EDGES, PROB)
    pi = stationary(P)
    runs = 16
    delta = _pooled(5, EDGES, PROB, runs)
    assert delta.shape == (runs * 512, 6)
    P8 = np.linalg.matrix_power(P, 8)
    bound = tv_bound(asymptotic_variances(P8, pi), delta.shape[0])
    tv = 0.5 * np.abs(empirical(delta, 6) - pi).sum()
    assert tv <= 1.5 * bound
    # The law with every connection independent is far outside the bound.
    p = np.array([PROB[i, j] for i, j in EDGES])
    from sampler_reference import all_states

    states = all_states(6)
    wrong = np.prod(np.where(states, p, 1 - p), axis=1)
    assert 0.5 * np.abs(wrong - pi).sum() > 5 * bound


@below_target_is_expected
def test_independent_groups_are_sampled_separately_and_combined():
    # Groups {0, 1, 2} (triangle) and {3, 4}; segment 5 is isolated.
    edges = np.array([[0, 1], [1, 2], [0, 2], [3, 4]])
    prob = np.full((6, 6), 0.5)
    prob[:5, :5] = PROB
    dist = sample_compositions(6, edges, prob, FIXED_LENGTH, seed=1)
    assert [g.tolist() for g in dist.groups] == [[0, 1, 2], [3, 4], [5]]
    assert len(dist.group_stats) == 2
    Pa = transition_matrix(3, edges[:3], prob[:3, :3])
    Pb = transition_matrix(2, edges[3:] - 3, prob[3:5, 3:5])
    pi = np.kron(stationary(Pb), stationary(Pa))
    delta = _pooled(6, edges, prob, 12)
    P8 = np.kron(np.linalg.matrix_power(Pb, 8), np.linalg.matrix_power(Pa, 8))
    bound = tv_bound(asymptotic_variances(P8, pi), delta.shape[0])
    assert 0.5 * np.abs(empirical(delta, 4) - pi).sum() <= 1.5 * bound
    assert np.all(dist.labels[:, 5] == 5)


def test_stops_when_the_ess_target_is_reached():
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # reaching the target is silent
        dist = sample_compositions(5, EDGES, PROB, SamplerConfig(n_ess=200), seed=4)
    assert dist.ess_min >= 200
    assert dist.converged and all(s.converged for s in dist.group_stats)
    assert 2000 <= dist.n_generated < 131072
    assert dist.n_generated & (dist.n_generated - 1) == 0  # a doubled horizon
    assert dist.cftp_coalesced
    assert dist.delta.shape == (2000, 6)
    higher = sample_compositions(5, EDGES, PROB, SamplerConfig(n_ess=3000), seed=4)
    assert higher.n_generated > dist.n_generated and higher.ess_min >= 3000


def test_t_max_is_a_hard_limit():
    rng = np.random.default_rng(2)
    edges = planar_graph(40, rng)
    prob = pair_probabilities(40, "confident", rng)
    config = SamplerConfig(t_max=8192, n_particles=1000, cftp_max_horizon=1024)
    with pytest.warns(UserWarning, match=r"stopped at t_max=8192 with minimum ESS ") as caught:
        dist = sample_compositions(40, edges, prob, config, seed=0)
    assert dist.n_generated == 8192
    assert dist.ess_min < 200
    assert dist.delta.shape == (1000, len(edges))
    # The warning names the ESS reached and the target; the result records it.
    assert len(caught) == 1
    message = str(caught[0].message)
    assert f"minimum ESS {dist.ess_min:.1f}, below the target n_ess=200" in message
    assert caught[0].filename == __file__  # points at the caller, not the sampler
    assert not dist.converged
    assert [s.converged for s in dist.group_stats] == [False]


def test_only_groups_below_the_target_count_as_not_converged():
    # A triangle mixes fast; a 30-segment hard graph does not within 4096 steps.
    rng = np.random.default_rng(9)
    big = planar_graph(30, rng)
    edges = np.concatenate([[[0, 1], [1, 2], [0, 2]], big + 3])
    prob = np.full((33, 33), 0.5)
    prob[:3, :3] = PROB[:3, :3]
    prob[3:, 3:] = pair_probabilities(30, "hard", rng)
    config = SamplerConfig(n_ess=100, t_max=4096, n_particles=500, n_start=10, cftp_max_horizon=256)
    with pytest.warns(UserWarning, match=r"\(1 of 2 segment group\(s\) short\)"):
        dist = sample_compositions(33, edges, prob, config, seed=0)
    small, large = dist.group_stats
    assert small.converged and small.ess_min >= 100
    assert not large.converged and large.ess_min < 100
    assert not dist.converged and dist.ess_min == large.ess_min


def test_default_settings_replay_the_particles_of_the_paper_sampler_bit_for_bit():
    # Digest of ``delta`` computed with the code before the convergence report was added
    # (commit b700bd8): the default Algorithm 2 must keep giving exactly these particles.
    rng = np.random.default_rng(77)
    edges = planar_graph(12, rng)
    prob = pair_probabilities(12, "hard", rng)
    dist = sample_compositions(12, edges, prob, SamplerConfig(n_particles=500, n_start=16), seed=3)
    assert (dist.n_generated, dist.cftp_horizon, dist.delta.shape) == (32768, 512, (500, 24))
    assert dist.converged and dist.ess_min == pytest.approx(265.4965196757387, rel=1e-12)
    digest = hashlib.sha256(dist.delta.tobytes()).hexdigest()
    assert digest == "853e3d8387726cd1d5376d2389040dba3059b34965d8c03b7050e4c48db61944"


def test_labels_weights_and_reproducibility():
    rng = np.random.default_rng(6)
    edges = planar_graph(15, rng)
    prob = pair_probabilities(15, "hard", rng)
    config = SamplerConfig(n_particles=300, n_start=10)
    a = sample_compositions(15, edges, prob, config, seed=21)
    b = sample_compositions(15, edges, prob, config, seed=np.random.default_rng(21))
    c = sample_compositions(15, edges, prob, config, seed=22)
    assert isinstance(a, CompositionDistribution)
    assert np.array_equal(a.delta, b.delta) and np.array_equal(a.labels, b.labels)
    assert not np.array_equal(a.delta, c.delta)
    assert a.weights.sum() == pytest.approx(1.0) and np.all(a.weights == a.weights[0])
    assert a.labels.dtype == np.int64
    for k in range(0, 300, 7):
        assert a.labels[k].tolist() == objects_of(15, edges.tolist(), a.delta[k].tolist())
    parallel = sample_compositions(
        15, edges, prob, SamplerConfig(n_particles=300, n_start=10, parallel=True), seed=21
    )
    assert np.array_equal(parallel.delta, a.delta)


@pytest.mark.parametrize(
    ("n", "edges", "prob"),
    [
        (0, np.zeros((0, 2), dtype=int), np.zeros((0, 0))),
        (1, np.zeros((0, 2), dtype=int), np.ones((1, 1))),
        (4, [], np.full((4, 4), 0.3)),
    ],
)
def test_graphs_without_connections_give_one_composition(n, edges, prob):
    dist = sample_compositions(n, edges, prob)
    assert dist.delta.shape == (1, 0)
    assert dist.labels.tolist() == [list(range(n))]
    assert dist.weights.tolist() == [1.0]
    assert dist.most_likely().tolist() == list(range(n))
    assert dist.objects() == {frozenset([v]): 1.0 for v in range(n)}
    assert np.array_equal(dist.co_membership(), np.eye(n))
    assert dist.cftp_coalesced and dist.n_generated == 0 and dist.ess_min == float("inf")


@below_target_is_expected
@pytest.mark.parametrize("workload", ["confident", "hard"])
def test_numba_algorithm2_equals_the_pure_python_one_bit_for_bit(workload):
    from experiments.bench.bench_sampler import python_sample_compositions

    rng = np.random.default_rng(31)
    edges = planar_graph(9, rng)
    edges = edges[np.argsort(edges[:, 0] * 9 + edges[:, 1])]
    # Drop the connections of segment 8 so that there are two groups, {0..7} and {8}.
    edges = edges[(edges != 8).all(axis=1)]
    prob = pair_probabilities(9, workload, rng)
    config = SamplerConfig(n_start=12, n_particles=400, t_max=8192)
    reference = python_sample_compositions(9, edges, prob, config, seed=5)
    assert np.array_equal(sample_compositions(9, edges, prob, config, seed=5).delta, reference)
