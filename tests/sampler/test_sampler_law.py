"""Which law Algorithm 1's chain samples, by exact enumeration (the derivation is in sampler.gibbs).

On a forest the chain is the Gibbs sampler of the closed-form composition law Q and every single
update keeps Q. Once the candidate graph has a cycle, the stationary law pi has no closed form:
it is not Q (not even on compositions), not a product of bond factors given the composition,
and no single update, nor a fixed-order sweep of them, keeps it. Only kernels built from the
whole random-scan chain (mixtures of its powers) do. Each test also checks the opposite case
or a plausible wrong law, so it can fail.
"""

from __future__ import annotations

import numpy as np
import pytest
from sampler_reference import (
    CYCLE_EDGES,
    CYCLE_PROB,
    all_states,
    composition_law,
    objects_of,
    random_graph,
    stationary,
    transition_matrix,
    update_matrix,
)

FOREST_EDGES = np.array([[0, 1], [1, 2], [1, 3], [3, 4]])


def _tv(a: np.ndarray, b: np.ndarray) -> float:
    return 0.5 * float(np.abs(a - b).sum())


def _cyclic_graphs():
    rng = np.random.default_rng(3)
    # 7 connections between 5 segments always close a cycle (a forest has at most 4).
    return [(CYCLE_EDGES, CYCLE_PROB)] + [random_graph(rng, 5, 7) for _ in range(3)]


CYCLIC = _cyclic_graphs()


def _partition_marginal(edges, pi: np.ndarray) -> dict[tuple[int, ...], float]:
    out: dict[tuple[int, ...], float] = {}
    for state, mass in zip(all_states(len(edges)), pi, strict=True):
        h = tuple(objects_of(5, edges.tolist(), state.tolist()))
        out[h] = out.get(h, 0.0) + float(mass)
    return out


def test_on_a_forest_the_chain_is_reversible_and_samples_the_composition_law():
    P = transition_matrix(5, FOREST_EDGES, CYCLE_PROB)
    pi = stationary(P)
    flow = pi[:, None] * P
    assert np.abs(flow - flow.T).max() < 1e-15
    law = composition_law(5, FOREST_EDGES.tolist(), CYCLE_PROB.tolist())
    states = all_states(len(FOREST_EDGES))
    closed_form = [law[tuple(objects_of(5, FOREST_EDGES.tolist(), s.tolist()))] for s in states]
    assert np.allclose(pi, closed_form, rtol=0, atol=1e-14)
    for w in range(len(FOREST_EDGES)):  # every single update keeps it
        K = update_matrix(5, FOREST_EDGES, CYCLE_PROB, w)
        assert np.allclose(pi @ K, pi, rtol=0, atol=1e-14)


@pytest.mark.parametrize(("edges", "prob"), CYCLIC)
def test_with_a_cycle_the_stationary_law_is_not_the_composition_law(edges, prob):
    P = transition_matrix(5, edges, prob)
    pi = stationary(P)
    flow = pi[:, None] * P
    assert np.abs(flow - flow.T).max() > 1e-4  # not reversible
    law = composition_law(5, edges.tolist(), prob.tolist())
    marginal = _partition_marginal(edges, pi)
    assert set(marginal) == set(law)
    assert 0.5 * sum(abs(marginal[h] - law[h]) for h in law) > 0.2


@pytest.mark.parametrize(("edges", "prob"), CYCLIC)
def test_with_a_cycle_the_law_given_the_composition_is_not_a_product_of_bond_factors(edges, prob):
    # Within one composition h, a product law would make pi(delta) / w(delta) constant, with
    # w(delta) = prod over the connections inside objects of p^delta (1 - p)^(1 - delta).
    pi = stationary(transition_matrix(5, edges, prob))
    ratios: dict[tuple[int, ...], list[float]] = {}
    for state, mass in zip(all_states(len(edges)), pi, strict=True):
        h = tuple(objects_of(5, edges.tolist(), state.tolist()))
        w = 1.0
        for (i, j), on in zip(edges, state, strict=True):
            if h[i] == h[j]:
                w *= prob[i, j] if on else 1.0 - prob[i, j]
        ratios.setdefault(h, []).append(float(mass) / w)
    spread = max(max(r) / min(r) for r in ratios.values())
    assert spread > 2.0
    # Compositions reached by a single configuration have nothing to spread: the test looks
    # at the ones with several, which exist because of the cycle.
    assert max(len(r) for r in ratios.values()) > 1


@pytest.mark.parametrize(("edges", "prob"), CYCLIC)
def test_only_the_whole_random_scan_keeps_the_law(edges, prob):
    e_count = len(edges)
    kernels = [update_matrix(5, edges, prob, w) for w in range(e_count)]
    P = sum(kernels) / e_count
    pi = stationary(P)
    # Mixtures of powers of the chain keep pi ...
    mixture = 0.5 * P + 0.3 * P @ P + 0.2 * np.linalg.matrix_power(P, 5)
    assert np.allclose(pi @ mixture, pi, rtol=0, atol=1e-13)
    # ... but no single update does (a blocked or cluster move built from Algorithm 1's
    # conditionals is a product of such updates), ...
    moved = [_tv(pi @ K, pi) for K in kernels]
    assert min(moved) > 1e-3 and max(moved) > 0.03
    # ... and a fixed-order sweep over all connections has a different stationary law.
    sweep = np.eye(P.shape[0])
    for K in kernels:
        sweep = sweep @ K
    assert _tv(stationary(sweep), pi) > 0.05
