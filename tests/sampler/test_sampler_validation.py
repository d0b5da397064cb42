"""Bad input raises ValueError naming the problem; P = 0 or 1 is clamped with a warning."""

from __future__ import annotations

import numpy as np
import pytest

from sampler import SamplerConfig, gibbs_chain, sample_compositions, sample_step

EDGES = np.array([[0, 1], [1, 2]])
PROB = np.full((3, 3), 0.5)


@pytest.mark.parametrize(
    ("n", "edges", "prob", "message"),
    [
        (3, EDGES, np.full((3, 2), 0.5), r"prob has shape \(3, 2\)"),
        (
            3,
            EDGES,
            np.array([[0.5, 0.2, 0.5], [0.3, 0.5, 0.5], [0.5, 0.5, 0.5]]),
            r"not symmetric: prob\[0,1\]=0.2 but prob\[1,0\]=0.3",
        ),
        (3, EDGES, np.where(np.eye(3) == 1, 0.5, np.nan), r"prob\[0,1\]=nan is not a finite"),
        (
            3,
            EDGES,
            np.array([[0.5, 1.4, 0.5], [1.4, 0.5, 0.5], [0.5, 0.5, 0.5]]),
            r"prob\[0,1\]=1.4 is outside \[0, 1\]",
        ),
        (
            3,
            EDGES,
            np.array([[0.5, -0.1, 0.5], [-0.1, 0.5, 0.5], [0.5, 0.5, 0.5]]),
            r"prob\[0,1\]=-0.1 is outside \[0, 1\]",
        ),
        (3, np.array([[0, 1], [1, 3]]), PROB, r"edges\[1\]=\[1, 3\] has a segment index outside"),
        (3, np.array([[0, 1], [-1, 2]]), PROB, r"edges\[1\]=\[-1, 2\] has a segment index"),
        (3, np.array([[0, 1], [2, 2]]), PROB, r"edges\[1\]=\[2, 2\] connects a segment to itself"),
        (3, np.array([[0, 1], [1, 0]]), PROB, r"edges\[0\] and edges\[1\] are the same"),
        (3, np.array([[0, 1, 2]]), PROB, r"edges has shape \(1, 3\)"),
        (3, np.array([[0.5, 1.0]]), PROB, r"edges must hold integer"),
        (-1, EDGES, PROB, r"n_segments=-1 is negative"),
    ],
)
def test_bad_graph_is_rejected_by_every_entry_point(n, edges, prob, message):
    with pytest.raises(ValueError, match=message):
        sample_compositions(n, edges, prob)
    with pytest.raises(ValueError, match=message):
        gibbs_chain(n, edges, prob, n_steps=10)


def test_bad_counts_and_random_numbers_are_rejected():
    with pytest.raises(ValueError, match="n_steps=-5"):
        gibbs_chain(3, EDGES, PROB, n_steps=-5)
    with pytest.raises(ValueError, match=r"start has shape \(3,\)"):
        gibbs_chain(3, EDGES, PROB, n_steps=5, start=np.zeros(3, bool))
    with pytest.raises(ValueError, match=r"w=2 is not a connection index in \[0, 2\)"):
        sample_step(3, EDGES, PROB, np.zeros(2, bool), 2, 0.5)
    with pytest.raises(ValueError, match=r"q=1.0 is outside \[0, 1\)"):
        sample_step(3, EDGES, PROB, np.zeros(2, bool), 0, 1.0)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"n_ess": 0}, "n_ess=0"),
        ({"n_start": 1}, "n_start=1 must be at least 2"),
        ({"n_particles": -3}, "n_particles=-3"),
        ({"t_max": 100}, "t_max=100 is smaller than n_particles=2000"),
        ({"cftp_max_horizon": 1}, "cftp_max_horizon=1"),
        ({"eps": 0.7}, "eps=0.7"),
        ({"n_ess": 2.5}, "n_ess=2.5 must be an integer"),
    ],
)
def test_bad_config_is_rejected(kwargs, message):
    with pytest.raises(ValueError, match=message):
        SamplerConfig(**kwargs)


def test_config_from_string():
    config = SamplerConfig.from_string("n_ess=50, n_start=10,eps=1e-4,parallel=true")
    assert config == SamplerConfig(n_ess=50, n_start=10, eps=1e-4, parallel=True)
    assert SamplerConfig.from_string("") == SamplerConfig()
    for text, message in [
        ("n_es=5", "unknown sampler setting 'n_es'"),
        ("n_ess", "not of the form name=value"),
        ("n_ess=5,n_ess=6", "given twice"),
        ("n_ess=abc", "n_ess='abc' is not a valid int"),
        ("n_start=1", "n_start=1 must be at least 2"),
    ]:
        with pytest.raises(ValueError, match=message):
            SamplerConfig.from_string(text)


def test_probabilities_of_zero_or_one_are_clamped_with_a_warning():
    prob = np.array([[1.0, 1.0, 0.0], [1.0, 1.0, 0.5], [0.0, 0.5, 1.0]])
    with pytest.warns(RuntimeWarning, match=r"2 segment pair\(s\) have P outside"):
        chain = gibbs_chain(3, EDGES, prob, n_steps=20_000, seed=1, eps=1e-2)
    # P(0,1) = 1 - eps: the connection is off about eps of the time, not never (ergodic).
    off = 1.0 - chain[:, 0].mean()
    assert 0.0 < off < 0.05


def test_connected_groups_match_scipy_on_random_graphs():
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    from sampler.graph import connected_groups

    rng = np.random.default_rng(11)
    for n in (1, 2, 5, 17, 60, 200):
        for density in (0.0, 0.5 / n, 1.5 / n, 4.0 / n):
            pairs = np.array([(i, j) for i in range(n) for j in range(i + 1, n)], np.int64)
            pairs = pairs.reshape(-1, 2)
            edges = pairs[rng.random(len(pairs)) < density]
            edges = edges[rng.permutation(len(edges))][:, rng.permutation(2)]  # any order
            adj = coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(n, n))
            _, comp = connected_components(adj, directed=False)
            expected = sorted(
                (np.flatnonzero(comp == c) for c in np.unique(comp)), key=lambda g: int(g[0])
            )
            got = connected_groups(n, edges)
            assert len(got) == len(expected)
            for g, e in zip(got, expected, strict=True):
                assert g.dtype == np.int64
                np.testing.assert_array_equal(g, e)
    # Hand-made: {0, 3}, {1, 2, 4} through a chain whose larger ends come first, {5} alone.
    got = connected_groups(6, np.array([[4, 2], [2, 1], [0, 3]]))
    assert [g.tolist() for g in got] == [[0, 3], [1, 2, 4], [5]]
    assert connected_groups(0, np.zeros((0, 2), np.int64)) == []


@pytest.mark.parametrize("bad", [[[0, 3]], [[-1, 1]]])
def test_connected_groups_refuse_indices_outside_the_graph(bad):
    from sampler.graph import connected_groups

    with pytest.raises(ValueError, match=r"edges\[0\]=.* outside \[0, 3\)"):
        connected_groups(3, np.array(bad))
