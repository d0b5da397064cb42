"""The partition law (law="partition") and its Swendsen-Wang-cut sampler, by exact enumeration.

* Algorithm 1's conditionals (lines 6-8) are the law's, on every state of graphs with cycles,
  and only with the pairs that have no candidate connection counted too.
* The kernel's exact one-step transition matrix (built from its own move options over every
  segment pick and bond draw) equals the one computed by hand from the docstring's description,
  and satisfies detailed balance against the closed form, to 1e-12.
* Algorithm 2 under the law matches exhaustive enumeration of every connected partition on
  random 4-7-segment graphs with cycles (TV <= 0.03), where the paper's law is farther away.
"""

from __future__ import annotations

import itertools
import math
import warnings

import numpy as np
import pytest
from sampler_reference import (
    CYCLE_EDGES,
    CYCLE_PROB,
    all_states,
    conditional_on,
    connected,
    connected_partitions,
    objects_of,
    partition_law,
    partition_weight,
    random_graph,
    stationary,
    swc_transitions_by_hand,
    transition_matrix,
)

from sampler import SamplerConfig, _swc, partition, sample_compositions
from sampler.graph import prepare_graph
from sampler.partition import partition_log_weight, swc_chain, swc_moves
from sampler.synthetic import pair_probabilities, planar_graph

TRIANGLE = np.array([[0, 1], [1, 2], [0, 2]])
TRIANGLE_PROB = np.array([[0.5, 0.8, 0.3], [0.8, 0.5, 0.6], [0.3, 0.6, 0.5]])
SQUARE = np.array([[0, 1], [1, 2], [2, 3], [0, 3]])  # a 4-cycle: (0, 2) and (1, 3) not adjacent
SQUARE_PROB = np.array(
    [[0.5, 0.7, 0.2, 0.9], [0.7, 0.5, 0.4, 0.35], [0.2, 0.4, 0.5, 0.85], [0.9, 0.35, 0.85, 0.5]]
)
LONG_RUN = pytest.mark.filterwarnings("ignore:the sampler stopped at t_max")


def _tv(a: dict, b: dict) -> float:
    return 0.5 * sum(abs(a.get(h, 0.0) - b.get(h, 0.0)) for h in set(a) | set(b))


def _cyclic(rng, n, e_count):
    """A random graph of ``n`` segments and ``e_count`` connections with at least one cycle."""
    while True:
        edges, prob = random_graph(rng, n, e_count)
        label = objects_of(n, edges.tolist(), [True] * len(edges))
        groups = len(set(label))
        if len(edges) > n - groups:  # more connections than a spanning forest: a cycle
            return edges, prob


def _partition_of(n, edges, state):
    return tuple(objects_of(n, edges.tolist(), list(state)))


@pytest.mark.parametrize("case", range(4))
def test_algorithm1_conditionals_are_the_partition_law_conditionals(case):
    rng = np.random.default_rng(40 + case)
    edges, prob = (CYCLE_EDGES, CYCLE_PROB) if case == 0 else _cyclic(rng, 4 + case, 5 + case)
    n = prob.shape[0]
    checked = 0
    edge_only_worst = 0.0
    for state in all_states(len(edges)):
        for w in range(len(edges)):
            hat = state.copy()
            hat[w] = False
            on = hat.copy()
            on[w] = True
            h_off, h_on = _partition_of(n, edges, hat), _partition_of(n, edges, on)
            p_alg1 = conditional_on(n, edges, prob, state, w)
            if h_on == h_off:  # i, j joined through the rest: the composition does not change
                assert p_alg1 == pytest.approx(prob[edges[w][0], edges[w][1]], abs=1e-15)
                continue
            q_on, q_off = partition_weight(h_on, prob), partition_weight(h_off, prob)
            assert p_alg1 == pytest.approx(q_on / (q_on + q_off), rel=0, abs=1e-12)
            checked += 1
            # The same law with factors only on candidate connections has other conditionals.
            e_on = math.prod(prob[i, j] if h_on[i] == h_on[j] else 1 - prob[i, j] for i, j in edges)
            e_off = math.prod(
                prob[i, j] if h_off[i] == h_off[j] else 1 - prob[i, j] for i, j in edges
            )
            edge_only_worst = max(edge_only_worst, abs(p_alg1 - e_on / (e_on + e_off)))
    assert checked > 20
    assert edge_only_worst > 0.05


def test_the_log_weight_is_the_issues_product():
    for h in connected_partitions(4, SQUARE):
        expected = math.log(partition_weight(h, SQUARE_PROB))
        assert partition_log_weight(4, SQUARE, SQUARE_PROB, h) == pytest.approx(expected, 1e-12)
    with pytest.raises(ValueError, match=r"segments \[0, 2\] in one object, which is not conn"):
        partition_log_weight(4, SQUARE, SQUARE_PROB, [0, 1, 0, 3])


def _kernel_matrix(n, edges, prob, q):
    """The kernel's one-step matrix from its own options, over every pick and bond draw."""
    whole = prepare_graph(n, edges, prob).whole
    q = np.asarray(q, dtype=np.float64)
    args = (whole.ptr, whole.nbr, whole.eid, q, np.log1p(-q), whole.log_odds)
    K: dict = {}
    for A in connected_partitions(n, edges):
        for v in range(n):
            for bits in itertools.product([False, True], repeat=len(edges)):
                weight = math.prod(q[k] if b else 1 - q[k] for k, b in enumerate(bits)) / n
                mask = np.array(bits)
                _, _, probs, states = _swc._move_options(np.array(A), v, mask, *args)
                if not len(probs):
                    K[(A, A)] = K.get((A, A), 0.0) + weight
                for labels, p in zip(states, probs, strict=True):
                    key = (A, tuple(labels.tolist()))
                    K[key] = K.get(key, 0.0) + weight * p
    return K


@pytest.mark.parametrize(
    ("n", "edges", "prob", "q"),
    [
        (3, TRIANGLE, TRIANGLE_PROB, None),
        (4, SQUARE, SQUARE_PROB, None),
        (4, SQUARE, SQUARE_PROB, [0.3, 0.9, 0.5, 0.15]),
    ],
)
def test_the_kernel_is_the_move_by_hand_and_keeps_the_law_in_detailed_balance(n, edges, prob, q):
    q = [prob[i, j] for i, j in edges] if q is None else q
    hand = swc_transitions_by_hand(n, edges, prob, q)
    kernel = _kernel_matrix(n, edges, prob, np.array(q))
    assert set(kernel) == set(hand)
    assert max(abs(kernel[k] - hand[k]) for k in hand) < 1e-12
    law = partition_law(n, edges, prob)
    for A in law:
        assert sum(p for (a, _), p in kernel.items() if a == A) == pytest.approx(1.0, abs=1e-12)
    for (A, B), p in kernel.items():  # pi(A) K(A, B) = pi(B) K(B, A): the MH ratio is 1
        assert abs(law[A] * p - law[B] * kernel.get((B, A), 0.0)) < 1e-12
    pi = np.array([law[h] for h in sorted(law)])
    P = np.array([[kernel.get((a, b), 0.0) for b in sorted(law)] for a in sorted(law)])
    assert np.allclose(pi @ P, pi, rtol=0, atol=1e-14)


def test_one_triangle_move_computed_by_hand():
    # All three together, v = 0, every bond off: V0 = {0}; the rest {1, 2} is connected; the
    # options are to rejoin it (weight P(together) (1 - q01)(1 - q02), the current state) or to
    # go alone (weight P({0}, {1, 2})), with the default bonds q = 1/4 + p/2. Two options:
    # Metropolised Gibbs proposes the other one and accepts it with min(1, w_alone / w_rejoin).
    p = TRIANGLE_PROB
    _, outcomes = swc_moves(3, TRIANGLE, p, [0, 0, 0], 0, [False, False, False])
    q01, q02 = 0.25 + 0.5 * p[0, 1], 0.25 + 0.5 * p[0, 2]
    rejoin = p[0, 1] * p[0, 2] * p[1, 2] * (1 - q01) * (1 - q02)
    alone = (1 - p[0, 1]) * (1 - p[0, 2]) * p[1, 2]
    assert [h.tolist() for h, _ in outcomes] == [[0, 0, 0], [0, 1, 1]]
    assert outcomes[1][1] == pytest.approx(min(1.0, alone / rejoin), rel=0, abs=1e-15)
    assert outcomes[0][1] == pytest.approx(1.0 - min(1.0, alone / rejoin), rel=0, abs=1e-15)
    # The 4-cycle with 0 and 2 in one object through 1: moving {1} away would disconnect it.
    cluster, blocked = swc_moves(4, SQUARE, SQUARE_PROB, [0, 0, 0, 3], 1, [False] * 4)
    assert cluster.tolist() == [1] and blocked == []


@LONG_RUN
@pytest.mark.parametrize("n", [4, 5, 6, 7])
def test_algorithm2_under_the_partition_law_matches_exhaustive_enumeration(n):
    rng = np.random.default_rng(100 + n)
    edges, prob = _cyclic(rng, n, min(n + 2, n * (n - 1) // 2 - 1))  # cycles, not complete
    law = partition_law(n, edges, prob)
    config = SamplerConfig(law="partition", n_ess=10**9, n_particles=2**15, t_max=2**18)
    labels = sample_compositions(n, edges, prob, config, seed=n).labels
    found: dict = {}
    for row in labels:
        key = tuple(row.tolist())
        found[key] = found.get(key, 0.0) + 1.0 / len(labels)
    assert set(found) <= set(law)
    assert _tv(found, law) <= 0.03
    # Plausible wrong answers are farther than that: the same product over candidate
    # connections only, and (small graphs) the paper's law, the chain's stationary law.
    edge_only = {
        h: math.prod(prob[i, j] if h[i] == h[j] else 1 - prob[i, j] for i, j in edges) for h in law
    }
    total = sum(edge_only.values())
    assert _tv({h: w / total for h, w in edge_only.items()}, law) > 0.06
    if n <= 5:
        pi = stationary(transition_matrix(n, edges, prob))
        paper: dict = {}
        for state, mass in zip(all_states(len(edges)), pi, strict=True):
            key = _partition_of(n, edges, state)
            paper[key] = paper.get(key, 0.0) + float(mass)
        assert _tv(paper, law) > 0.06


def test_same_seed_same_particles_and_labels_follow_delta():
    rng = np.random.default_rng(6)
    edges, prob = _cyclic(rng, 9, 14)
    config = SamplerConfig(law="partition", n_particles=300, n_ess=50)
    a = sample_compositions(9, edges, prob, config, seed=21)
    b = sample_compositions(9, edges, prob, config, seed=np.random.default_rng(21))
    c = sample_compositions(9, edges, prob, config, seed=22)
    assert a.law == "partition" and a.converged and a.ess_min >= 50
    assert np.array_equal(a.delta, b.delta) and np.array_equal(a.labels, b.labels)
    assert not np.array_equal(a.labels, c.labels)
    stats = a.group_stats[0]
    assert stats.burn_in > 0 and stats.burn_in_met and stats.cftp_chain_steps == 0
    for k in range(0, 300, 11):  # delta: every connection inside an object is on
        row = a.labels[k]
        assert a.delta[k].tolist() == [bool(row[i] == row[j]) for i, j in edges]
        assert row.tolist() == objects_of(9, edges.tolist(), a.delta[k].tolist())
    chain = swc_chain(9, edges, prob, n_steps=50, seed=3)
    assert np.array_equal(chain, swc_chain(9, edges, prob, n_steps=50, seed=3))
    for row in chain:  # every object connected in the candidate graph
        assert all(connected(np.flatnonzero(row == lab).tolist(), edges) for lab in set(row))


def test_bad_partition_input_is_rejected():
    with pytest.raises(ValueError, match="unknown sampler law='gibbs'; known"):
        SamplerConfig(law="gibbs")
    with pytest.raises(ValueError, match="unknown sampler law='gibbs'"):
        SamplerConfig.from_string("law=gibbs")
    assert SamplerConfig.from_string("law=partition") == SamplerConfig(law="partition")
    with pytest.raises(ValueError, match=r"labels has shape \(3,\), expected \(4,\)"):
        swc_chain(4, SQUARE, SQUARE_PROB, n_steps=5, start=[0, 0, 0])
    with pytest.raises(ValueError, match=r"segments \[1, 3\] in one object"):
        swc_chain(4, SQUARE, SQUARE_PROB, n_steps=5, start=[0, 1, 2, 1])
    with pytest.raises(ValueError, match=r"v=4 is not a segment index in \[0, 4\)"):
        swc_moves(4, SQUARE, SQUARE_PROB, [0, 1, 2, 3], 4, [False] * 4)
    with pytest.raises(ValueError, match=r"bonds must be \(4,\) probabilities in \(0, 1\)"):
        swc_moves(4, SQUARE, SQUARE_PROB, [0, 1, 2, 3], 0, [False] * 4, bonds=[1.0, 0.5, 0.5, 0.5])


@pytest.mark.parametrize("law", ["paper", "partition"])
def test_t_max_auto_doubles_until_converged_and_records_its_budget(law):
    rng = np.random.default_rng(77)
    edges = planar_graph(12, rng)
    prob = pair_probabilities(12, "hard", rng)
    fixed = SamplerConfig(law=law, n_ess=400, n_particles=500, n_start=16, t_max=2048)
    with pytest.warns(UserWarning, match="stopped at t_max=2048"):
        short = sample_compositions(12, edges, prob, fixed, seed=3)
    assert not short.converged and short.time_budget is None
    auto = SamplerConfig(
        law=law, n_ess=400, n_particles=500, n_start=16, t_max="auto", time_budget=60.0
    )
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        dist = sample_compositions(12, edges, prob, auto, seed=3)
    assert dist.converged and dist.ess_min >= 400 and dist.n_generated > 2048
    assert dist.time_budget == 60.0 and not dist.group_stats[0].budget_exhausted
    again = sample_compositions(12, edges, prob, auto, seed=3)  # converged: reproducible
    assert np.array_equal(again.delta, dist.delta) and not dist.budget_dependent
    # A budget that every doubling overruns stops as soon as n_particles states exist.
    tiny = SamplerConfig(law=law, n_ess=400, n_particles=500, t_max="auto", time_budget=1e-9)
    with pytest.warns(UserWarning, match=r"stopped at its time budget 1e-09 s with minimum ESS"):
        cut = sample_compositions(12, edges, prob, tiny, seed=3)
    assert not cut.converged and cut.group_stats[0].budget_exhausted and cut.budget_dependent
    assert 500 <= cut.n_generated < dist.n_generated


def test_bad_t_max_and_budget_are_rejected():
    for kwargs, message in [
        ({"t_max": "auto", "time_budget": 0.0}, r"time_budget=0.0 must be a positive number"),
        ({"t_max": "auto", "time_budget": -1}, r"time_budget=-1 must be a positive number"),
        ({"t_max": "sometimes"}, r"t_max='sometimes' must be an integer or 'auto'"),
        ({"time_budget": 2.0}, r"time_budget=2.0 applies only with t_max='auto'"),
    ]:
        with pytest.raises(ValueError, match=message):
            SamplerConfig(**kwargs)
    config = SamplerConfig.from_string("law=partition,t_max=auto,time_budget=0.5")
    assert config == SamplerConfig(law="partition", t_max="auto", time_budget=0.5)
    from experiments.protocol import sampler_string  # what a run records, read back

    assert sampler_string(config) == "t_max=auto,law=partition,time_budget=0.5"
    assert SamplerConfig.from_string(sampler_string(config)) == config
    assert config.budget == 0.5 and SamplerConfig(t_max="auto").budget == 2.0
    assert SamplerConfig().budget is None
    with pytest.raises(ValueError, match=r"time_budget=-3.0 must be a positive"):
        SamplerConfig.from_string("t_max=auto,time_budget=-3")


def test_the_member_lists_follow_the_moves_of_a_long_run():
    # The kernel keeps every object's members as a linked list and reads the move weights off
    # it: after thousands of moves each list must hold exactly the segments of its id.
    rng = np.random.default_rng(5)
    edges, prob = _cyclic(rng, 9, 14)
    group = prepare_graph(9, edges, prob).whole
    chain = partition._Chain(group, np.arange(9))
    chain.run(*partition.draw_moves(rng, 9, 5000))
    assert (chain.log_to >= 0).sum() > 500  # it moved
    st = chain.state
    obj = st[_swc._OBJ, :9]
    for b in range(9):
        members, before, x = [], -1, st[_swc._HEAD, b]
        while x >= 0:
            assert st[_swc._PREV, x] == before
            members.append(int(x))
            before, x = x, st[_swc._NEXT, x]
        assert sorted(members) == np.flatnonzero(obj == b).tolist()
        assert st[_swc._SIZE, b] == len(members)
    labels, _ = chain.states(np.array([5000]))
    low = {int(b): int(np.flatnonzero(obj == b).min()) for b in set(obj.tolist())}
    assert labels[0].tolist() == [low[int(b)] for b in obj]


def test_the_next_look_at_the_ess_is_predicted_from_its_growth():
    # ESS grows in proportion to the states: 1.15 * 1000 * 200 / 100 = 2300 states, bounded
    # to [1.25 t, 4 t].
    assert partition.next_horizon(1000, 100.0, 200) == 2300
    assert partition.next_horizon(1000, 190.0, 200) == 1250
    assert partition.next_horizon(1000, 10.0, 200) == 4000
    assert partition.next_horizon(1000, 0.0, 200) == 4000


def test_the_mixture_uses_the_small_bonds_in_its_share_of_steps():
    # Every step's cluster comes from one bond set, chosen from its key: with all bonds of the
    # second set near 0 and of the first near 1, a step moves the whole object or the single
    # segment, the single one in about 30% of the steps.
    rng = np.random.default_rng(8)
    edges, prob = _cyclic(rng, 6, 8)
    group = prepare_graph(6, edges, prob).whole
    qs = np.stack([np.full(len(edges), 1 - 1e-12), np.full(len(edges), 1e-12)])
    st = _swc._new_state(np.zeros(6, dtype=np.int64))  # one object
    v, key, u = partition.draw_moves(rng, 6, 400)
    fl = np.zeros((2, 7))
    picks = np.zeros(len(edges), dtype=np.int64)
    mask = np.zeros(1, dtype=np.bool_)
    sizes = []
    for t in range(400):
        row = _swc._bond_row(key[t], len(edges), 0.3)
        n0, _ = _swc._options(
            st.copy(), fl, v[t], key[t], mask, False, group.ptr, group.nbr, group.eid, qs,
            np.log1p(-qs), row, group.log_odds, picks,
        )  # fmt: skip
        sizes.append((row, n0))
    assert {n0 for row, n0 in sizes if row == 0} == {6}
    assert {n0 for row, n0 in sizes if row == 1} == {1}
    assert 0.22 < np.mean([row for row, _ in sizes]) < 0.38


def test_a_stretch_the_budget_shortens_marks_the_run_budget_dependent(monkeypatch):
    # A clock that stands still after the loop starts: the budget then always has room for
    # 0.9 * (deadline - now) / (now - t_loop) * t = 0.3 t more states, so every predicted
    # stretch longer than 1.3 t is cut to 1.3 t (never below 1.25 t: never a stop). The run
    # converges, but its looks at the ESS, hence its states, are not those without a budget.
    rng = np.random.default_rng(11)
    edges, prob = _cyclic(rng, 7, 10)
    group = prepare_graph(7, edges, prob).whole
    free, free_stats = partition.sample_group(group, 50, 20, 1 << 20, np.random.default_rng(4))
    ticks = iter([0.0, 0.0, 0.0])  # t0, after the burn-in, the loop's start
    monkeypatch.setattr(partition.time, "perf_counter", lambda: next(ticks, 1.0))
    cut, stats = partition.sample_group(group, 50, 20, 1 << 20, np.random.default_rng(4), 4 / 3)
    assert stats.converged and free_stats.converged
    assert stats.budget_shortened and not stats.budget_exhausted and stats.budget_dependent
    assert not free_stats.budget_dependent
    assert stats.n_generated != free_stats.n_generated
