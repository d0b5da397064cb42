"""CompositionDistribution's queries on a hand-made particle set with exact answers."""

from __future__ import annotations

import numpy as np
import pytest

from sampler import CompositionDistribution


def _dist() -> CompositionDistribution:
    # Groups A = {0, 1} and B = {2, 3}, three particles:
    #   (A joined, B split) 0.36, (A joined, B joined) 0.30, (A split, B joined) 0.34.
    edges = np.array([[0, 1], [2, 3]])
    delta = np.array([[True, False], [True, True], [False, True]])
    labels = np.array([[0, 0, 2, 3], [0, 0, 2, 2], [0, 1, 2, 2]], dtype=np.int64)
    weights = np.array([0.36, 0.30, 0.34])
    return CompositionDistribution(
        4,
        edges,
        delta,
        labels,
        weights,
        300.0,
        4096,
        64,
        True,
        0.1,
        groups=[np.array([0, 1]), np.array([2, 3])],
    )


def test_objects_with_existence_probabilities_in_order():
    objects = _dist().objects()
    assert list(objects) == [
        frozenset({0, 1}),
        frozenset({2, 3}),
        frozenset({2}),
        frozenset({3}),
        frozenset({0}),
        frozenset({1}),
    ]
    assert list(objects.values()) == pytest.approx([0.66, 0.64, 0.36, 0.36, 0.34, 0.34])


def test_most_likely_is_the_product_of_the_group_modes():
    dist = _dist()
    # Counting whole particles would pick (A joined, B split) at 0.36; the groups are
    # independent, and their modes (A joined 0.66, B joined 0.64) give the true mode.
    assert dist.most_likely().tolist() == [0, 0, 2, 2]
    assert dist.compositions()[0][0].tolist() == [0, 0, 2, 3]


def test_co_membership_and_compositions():
    dist = _dist()
    expected = np.eye(4)
    expected[0, 1] = expected[1, 0] = 0.66
    expected[2, 3] = expected[3, 2] = 0.64
    assert np.allclose(dist.co_membership(), expected)
    comps = dist.compositions()
    assert [c[0].tolist() for c in comps] == [[0, 0, 2, 3], [0, 1, 2, 2], [0, 0, 2, 2]]
    assert [c[1] for c in comps] == pytest.approx([0.36, 0.34, 0.30])
    assert dist.n_particles == 3


def test_mode_ties_are_broken_by_the_smallest_label_vector():
    edges = np.array([[0, 1]])
    dist = CompositionDistribution(
        2,
        edges,
        np.array([[False], [True]]),
        np.array([[0, 1], [0, 0]], dtype=np.int64),
        np.array([0.5, 0.5]),
        10.0,
        2,
        2,
        True,
        0.0,
        groups=[np.array([0, 1])],
    )
    assert dist.most_likely().tolist() == [0, 0]
    assert [c[0].tolist() for c in dist.compositions()] == [[0, 0], [0, 1]]
    # Equal probabilities: ordered by the sorted segment tuple, (0,) < (0, 1) < (1,).
    assert list(dist.objects()) == [frozenset({0}), frozenset({0, 1}), frozenset({1})]


def test_queries_match_brute_force_on_sampled_particles():
    from sampler import SamplerConfig, sample_compositions
    from sampler.synthetic import pair_probabilities, planar_graph

    rng = np.random.default_rng(40)
    edges = planar_graph(24, rng)
    edges = edges[~((edges[:, 0] < 12) ^ (edges[:, 1] < 12))]  # two groups: 0..11, 12..23
    prob = pair_probabilities(24, "hard", rng)
    dist = sample_compositions(
        24, edges, prob, SamplerConfig(n_particles=500, n_start=8, cftp_max_horizon=256), seed=2
    )
    assert len(dist.groups) >= 2
    brute: dict[frozenset[int], float] = {}
    for row, weight in zip(dist.labels, dist.weights, strict=True):
        for label in np.unique(row):
            key = frozenset(np.flatnonzero(row == label).tolist())
            brute[key] = brute.get(key, 0.0) + weight
    objects = dist.objects()
    assert set(objects) == set(brute)
    assert all(objects[k] == pytest.approx(brute[k]) for k in brute)
    probs = list(objects.values())
    assert probs == sorted(probs, reverse=True)
    same = dist.labels[:, :, None] == dist.labels[:, None, :]
    assert np.allclose(dist.co_membership(), np.einsum("k,kuv->uv", dist.weights, same))
    comps = dist.compositions()
    assert sum(w for _, w in comps) == pytest.approx(1.0)
    assert len(comps) == len({tuple(r) for r in dist.labels.tolist()})
