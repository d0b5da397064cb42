"""The partition law (``SamplerConfig(law="partition")``), sampled by Swendsen-Wang cuts.

The law. A composition ``h`` is a partition of the segments into objects, each object connected
in the candidate graph (so every object lies inside one segment group). With ``p_uv = P(c_uv = 1)``
for *every* pair of segments (with or without a candidate connection between them)::

    P(h) ∝ prod_{u<v, same object} p_uv * prod_{u<v, different objects, same group} (1 - p_uv)

(pairs in different groups are never together, so they would only add a constant factor). Up to
that constant, ``log P(h) = sum_{u < v, same object} L_uv`` with ``L = log(p / (1 - p))``.

Its conditionals are Algorithm 1's. Take a composition, a candidate connection ``(i, j)`` and the
objects ``U`` of ``i`` and ``V`` of ``j`` in it once ``i`` and ``j`` are apart (lines 3-5). Of the
two compositions that differ only in whether ``U`` and ``V`` are one object, the law gives the
joined one the probability ``prod_{U x V} p / (prod_{U x V} p + prod_{U x V} (1 - p))``: every
other pair is together in both or apart in both, so only the ``U x V`` factors differ. That is
lines 6-8 over the same ``U x V`` (all pairs of it, whether or not they have a candidate
connection). When ``i`` and ``j`` stay in one object either way (line 4's first case) the
composition does not change, and the law says nothing about ``delta_ij``: the paper's chain lives
on direct connections, this law on compositions. On a forest the two coincide (the chain's
stationary law is this law, ``tests/sampler/test_sampler_law.py``); with cycles they differ,
and this is the one with a closed form. ``tests/sampler/test_sampler_partition.py`` checks the
conditional claim on every state of small graphs with cycles.

The move (Barbu & Zhu, "Generalizing Swendsen-Wang to sampling arbitrary posterior
probabilities", PAMI 2005, their SW-cut with the posterior-weighted label choice). From ``h``:

1. pick a segment ``v`` uniformly; inside the object of ``v`` turn every candidate connection
   "on" with probability ``q_e`` independently (any fixed ``q`` in (0, 1) keeps the law); the
   component of ``v`` in the "on" connections is the moved cluster ``V0``. The bonds are
   ``q_e = 1/4 + p_ij / 2`` in a step with probability ``1 - SMALL_BONDS_SHARE`` and
   ``q_e = SMALL_BONDS`` otherwise, chosen independently of the state: a mixture of two
   kernels that each keep the law. The first mixed best of the single rules measured on the
   coupled 40-patch graph, where objects are small (its moved clusters hold 1.7 segments on
   average there). On decision graphs with large confident objects they hold 4-16, so a pair
   inside such an object is rarely on the cut, and an indicator that never changes is
   re-decided rarely (its ESS is the count of re-decisions, :mod:`sampler.ess`): there the
   small clusters of the second cut the steps per unit of ESS by 3-400 times (BENCHMARKS.md),
   at 1.5 times the steps on the coupled graph;
2. if the rest of ``v``'s object would not be connected in the candidate graph, keep ``h``;
3. otherwise the options are the compositions ``X`` where ``V0`` joins one of the objects
   next to it (the rest of its own object is one of them) or is an object of its own; one of
   them is ``h`` itself. With ``w(X) = P(X) * prod_{e in cut(X)} (1 - q_e)``, where ``cut(X)``
   are the candidate connections between ``V0`` and the object it joins in ``X`` (none when
   alone), and ``W`` their total, propose ``X != h`` with probability ``w(X) / (W - w(h))`` and
   accept it with probability ``min(1, (W - w(h)) / (W - w(X)))`` (a Metropolised Gibbs choice,
   Liu 1996: it moves more often than drawing ``X`` with probability ``w(X) / W``, which halved
   the steps per unit of ESS on the coupled 40-patch graph).

Metropolis-Hastings. Moving ``V0`` from ``A`` to ``B`` is proposed with probability
``|V0|/n * c(V0) * prod_{cut(A)} (1 - q) * w(B) / (W - w(A))``: ``c(V0)`` (the "on" connections
inside ``V0`` connect it) and the options with their weights (hence ``W``) are the same from
``A`` and from ``B``, because the partition of the other segments is the same in both; the
cut of ``V0`` in ``A`` is ``cut(A)``. Barbu & Zhu's acceptance ratio, the cut ratio times the
proposal and posterior ratios,
``[prod_{cut(B)} (1 - q) * P(B)] / [prod_{cut(A)} (1 - q) * P(A)] * [w(A) / (W - w(B))] /
[w(B) / (W - w(A))]``, is therefore ``(W - w(A)) / (W - w(B))``: the kernel accepts with
``min(1, that)``. The tests build the kernel's exact one-step transition matrix on a triangle
and a 4-cycle, compute the same proposals and acceptances by hand from this description, and
check detailed balance against the closed form to 1e-12. Blocked moves (step 2) are
rejections: from a state whose rest is disconnected every option but the current one would
leave the law's support.

No coupling from the past. Propp-Wilson CFTP needs a coupling whose coalescence can be detected
from few chains: a partial order the update keeps (monotone or anti-monotone chains) or a
bounding chain. SW-cut relabelling of connected objects keeps no order we know of (joining
``V0`` to a neighbour can split what another start state had joined), and the known bounding
chain for Swendsen-Wang (Huber, 2003) is for the Potts model's fixed label set, not for this
move. Running every start state is exact but the connected partitions grow like the Bell
numbers. Start-state rule and burn-in instead (:func:`burn_in`): the chains from "every segment
alone" and "all in one object" (the paper's two extreme starts) run with the same random numbers
until they agree, at least ``BURN_IN_MIN_PER_SEGMENT * m`` steps, and sampling starts from the
common state. On the coupled 40-patch graphs they met in every benchmark run, after 640-840
steps at mean degree 4 (640 is the floor) and 1 280-101 240 at 5.4 (BENCHMARKS.md); on a
first-decision graph with two large objects competing for a segment (osd-t1-bin-1colour, scene
14) they had not met after ``COUPLING_CAP`` steps, and the chain then starts from the all-apart
chain's state (``burn_in_met=False``). On the 4-7-segment test graphs the particles after it
match the exact law within TV 0.03.
"""

from __future__ import annotations

import time

import numpy as np
from numpy.typing import ArrayLike

from sampler import _swc
from sampler.distribution import GroupStats
from sampler.ess import indicator_ess
from sampler.gibbs import as_generator
from sampler.graph import DEFAULT_EPS, GroupGraph, prepare_graph

BURN_IN_MIN_PER_SEGMENT = 16
"""The coupled start runs at least this many steps per segment of the group."""

COUPLING_CAP = 2**17
"""The coupled start gives up (``burn_in_met=False``) after this many steps."""


SMALL_BONDS = 0.2
"""Bond probability of every connection in the small-cluster kernel of the mixture."""

SMALL_BONDS_SHARE = 0.3
"""Probability that a step uses the small-cluster bonds instead of :func:`bond_probabilities`."""

HORIZON_MARGIN = 1.15
"""How far past the proportional prediction of :func:`next_horizon` the next look is."""

_THIN_PER_SEGMENT = 2
"""The ESS observes every ``_THIN_PER_SEGMENT * m``-th state of an m-segment group: the minimum
ESS from every 2 m-th state is within 4% of that from every m / 4-th on the coupled 40-patch
graph and three decision graphs (120 k steps, two seeds each), at an eighth of the cost."""


def bond_probabilities(group: GroupGraph) -> tuple[np.ndarray, np.ndarray]:
    """``q_e = 1/4 + p_ij / 2`` of every connection of the group, and ``log(1 - q_e)``."""
    p = 1.0 / (1.0 + np.exp(-group.log_odds[group.ei, group.ej]))
    q = 0.25 + 0.5 * p
    return np.ascontiguousarray(q), np.ascontiguousarray(np.log1p(-q))


def bond_sets(group: GroupGraph) -> tuple[np.ndarray, np.ndarray]:
    """The two bond sets of the mixture kernel, ``(qs, log(1 - qs))`` of shape (2, E): row 0
    :func:`bond_probabilities`, row 1 the small-cluster bonds ``SMALL_BONDS``."""
    q, _ = bond_probabilities(group)
    qs = np.ascontiguousarray(np.stack([q, np.full_like(q, SMALL_BONDS)]))
    return qs, np.log1p(-qs)


def draw_moves(rng: np.random.Generator, n_segments: int, n_steps: int) -> tuple[np.ndarray, ...]:
    """Random numbers of ``n_steps`` SW-cut steps: ``(v, key, u)`` (segment, bond key, uniform)."""
    v = rng.integers(0, n_segments, size=n_steps, dtype=np.int64)
    key = rng.integers(0, 2**64, size=n_steps, dtype=np.uint64)
    u = rng.random(n_steps)
    return v, key, u


class _Chain:
    """A group's SW-cut chain with its move log (states are replayed from it on demand).

    ``q`` (E,) replaces the mixture by one bond set (``mix = 0``); by default the steps mix
    :func:`bond_sets` with weight ``SMALL_BONDS_SHARE`` on the small-cluster set.
    """

    def __init__(self, group: GroupGraph, start: np.ndarray, q: np.ndarray | None = None) -> None:
        self.group = group
        if q is None:
            self.qs, self.l1qs = bond_sets(group)
            self.mix = SMALL_BONDS_SHARE
        else:
            self.qs = np.ascontiguousarray(np.stack([q, q]), dtype=np.float64)
            self.l1qs = np.log1p(-self.qs)
            self.mix = 0.0
        self.start = np.ascontiguousarray(start, dtype=np.int64)
        self.state = _swc._new_state(self.start)
        self.fl = np.zeros((2, self.start.shape[0] + 1), dtype=np.float64)
        self.picks = np.zeros(group.n_edges, dtype=np.int64)
        self.log_ptr = np.zeros(1, dtype=np.int64)
        self.log_to = np.zeros(0, dtype=np.int64)
        self.log_v = np.zeros(1024, dtype=np.int64)
        self.used = 0

    @property
    def obj(self) -> np.ndarray:
        """The current object ids (m,)."""
        return self.state[_swc._OBJ, : self.start.shape[0]].copy()

    @property
    def n_steps(self) -> int:
        return int(self.log_to.shape[0])

    def run(self, v: np.ndarray, key: np.ndarray, u: np.ndarray) -> None:
        g = self.group
        ptr = np.empty(v.shape[0] + 1, dtype=np.int64)
        to = np.empty(v.shape[0], dtype=np.int64)
        self.log_v, self.used = _swc._advance(
            self.state, self.fl, v, key, u, g.ptr, g.nbr, g.eid, self.qs, self.l1qs, self.mix,
            g.log_odds, self.picks, (ptr, self.log_v, to, self.used),
        )  # fmt: skip
        self.log_ptr = np.concatenate([self.log_ptr[:-1], ptr])
        self.log_to = np.concatenate([self.log_to, to])

    def states(self, index: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Canonical labels and indicators after ``index`` steps (ascending)."""
        return _swc._replay(
            self.start, self.log_ptr, self.log_v, self.log_to, np.ascontiguousarray(index),
            self.group.ei, self.group.ej,
        )  # fmt: skip


def sample_group(
    group: GroupGraph,
    n_ess: int,
    n_particles: int,
    t_max: int,
    rng: np.random.Generator,
    deadline: float | None = None,
) -> tuple[np.ndarray, GroupStats]:
    """Algorithm 2's loop on one group under the partition law; returns (delta, stats).

    A burn-in replaces CFTP (:func:`burn_in`); then the chain runs until the minimum ESS over
    the group's connection indicators ``[i, j in one object]`` reaches ``n_ess`` (and
    ``n_particles`` states exist) or ``t_max`` states were generated, or (with a ``deadline``, a
    ``perf_counter`` value) the budget left has no room for a stretch to ``1.25 t`` at the
    rate so far (a longer stretch is shortened to what fits, with a 10% margin). The ESS is
    looked at first after ``max(n_particles, 2 * burn-in)`` states, then after each stretch that
    :func:`next_horizon` predicts will reach the target (Algorithm 2 doubles from its CFTP
    horizon, which this law has not; its looks at the ESS would cost 2 times the last one).
    Pruning is Algorithm 2's.
    """
    m = group.segments.shape[0]
    t0 = time.perf_counter()
    start, burn, met = burn_in(group, rng, min(t_max, COUPLING_CAP))
    burn_seconds = time.perf_counter() - t0
    chain = _Chain(group, start)  # h_1: the state after the burn-in
    thin = max(1, _THIN_PER_SEGMENT * m)
    t = 1
    target = min(max(n_particles, 2 * burn), t_max)
    ess_min = 0.0
    budget_stop = shortened = False
    t_loop = time.perf_counter()
    while True:
        if deadline is not None and t >= n_particles:  # the states the budget has room for
            now = time.perf_counter()
            fits = t + int(0.9 * (deadline - now) * t / (now - t_loop))
            if fits < target:  # a shorter stretch, while one is worth a look
                if fits < 1.25 * t:
                    budget_stop = True
                    break
                target, shortened = fits, True
        chain.run(*draw_moves(rng, m, target - t))
        t = target
        _, observed = chain.states(np.arange(0, t, thin))
        ess_min = float(indicator_ess(observed, chain.picks).min())
        if ess_min >= n_ess or t >= t_max:
            break
        target = min(next_horizon(t, ess_min, n_ess), t_max)
    keep = (np.arange(n_particles, dtype=np.int64) * t) // n_particles
    _, particles = chain.states(keep)
    stats = GroupStats(
        group.segments,
        group.n_edges,
        ess_min,
        t,
        0,
        False,
        0,
        0.0,
        converged=bool(ess_min >= n_ess),
        burn_in=burn,
        burn_in_seconds=burn_seconds,
        budget_exhausted=budget_stop,
        burn_in_met=met,
        budget_shortened=shortened,
    )
    return particles, stats


def next_horizon(t: int, ess_min: float, n_ess: int) -> int:
    """The states to have before the next look at the ESS, from ``t`` states of minimum ESS
    ``ess_min``: the ESS grows in proportion to the states, so ``HORIZON_MARGIN * t * n_ess /
    ess_min``, within ``[1.25 t, 4 t]``. A look costs in proportion to ``t`` (the replay and
    the ESS of every indicator), so looks closer than 1.25 t cost more than they save, and
    growing by up to 4 t while the ESS is far below the target makes all looks together cost
    at most 1.33 times the last one (doubling: 2 times).
    """
    factor = 4.0 if ess_min <= 0.0 else HORIZON_MARGIN * n_ess / ess_min
    return int(t * min(4.0, max(1.25, factor)))


def burn_in(group: GroupGraph, rng: np.random.Generator, cap: int) -> tuple[np.ndarray, int, bool]:
    """The start of a group's chain: ``(state, steps discarded, met)``.

    The chains from every segment alone and from all in one object run with the same random
    numbers until their compositions agree at a check (every ``m`` steps, at least
    ``BURN_IN_MIN_PER_SEGMENT * m`` steps, at most ``cap``; ``met`` says whether they did). The
    chain starts from the common state. Meeting is a diagnostic, not a proof (the chain is not
    monotone, so other start states need not have met too), and the state is not an exact
    sample: it is a start after a burn-in whose length was measured on the group itself.
    """
    m = group.segments.shape[0]
    qs, l1qs = bond_sets(group)
    least = BURN_IN_MIN_PER_SEGMENT * m
    cap = max(cap, least)
    apart = _swc._new_state(np.arange(m, dtype=np.int64))
    together = _swc._new_state(np.zeros(m, dtype=np.int64))
    done, block, met = 0, least, False
    while done < cap and not met:  # blocks of doubling length, so small groups draw little
        block = min(block, cap - done)
        v, key, u = draw_moves(rng, m, block)
        args = (group.ptr, group.nbr, group.eid, qs, l1qs, SMALL_BONDS_SHARE, group.log_odds)
        steps = _swc._coupled_burn_in(apart, together, v, key, u, m, *args)
        met = steps >= 0
        done += steps if met else block
        block *= 2
    start = apart[_swc._OBJ, :m].copy()
    if done < least:  # met early: the two chains are one from here
        chain = _Chain(group, start)
        chain.run(*draw_moves(rng, m, least - done))
        start, done = chain.obj, least
    return start, int(done), bool(met)


# --- public, validated entry points ------------------------------------------------------------


def _as_partition(labels: ArrayLike, n: int, graph) -> np.ndarray:
    """Validate ``labels`` (n,) as a partition into connected objects; return object ids."""
    arr = np.asarray(labels)
    if arr.shape != (n,):
        raise ValueError(f"labels has shape {arr.shape}, expected ({n},)")
    if n and not np.issubdtype(arr.dtype, np.integer):
        raise ValueError(f"labels must hold integers, got dtype {arr.dtype}")
    arr = arr.astype(np.int64)
    ids = np.empty(n, dtype=np.int64)
    whole = graph.whole
    for value in np.unique(arr):
        members = np.flatnonzero(arr == value)
        ids[members] = members[0]
        inside = np.zeros(n, dtype=bool)
        inside[members] = True
        seen = {int(members[0])}
        todo = [int(members[0])]
        while todo:
            x = todo.pop()
            for y in whole.nbr[whole.ptr[x] : whole.ptr[x + 1]].tolist():
                if inside[y] and y not in seen:
                    seen.add(y)
                    todo.append(y)
        if len(seen) != members.shape[0]:
            raise ValueError(
                f"labels put segments {members.tolist()} in one object, which is not connected "
                "in the candidate graph (the partition law's objects must be)"
            )
    return ids


def _as_bonds(bonds: ArrayLike | None, group: GroupGraph) -> tuple[np.ndarray, np.ndarray]:
    if bonds is None:
        return bond_probabilities(group)
    q = np.asarray(bonds, dtype=np.float64)
    if q.shape != (group.n_edges,) or not np.all((q > 0.0) & (q < 1.0)):
        raise ValueError(f"bonds must be ({group.n_edges},) probabilities in (0, 1)")
    return np.ascontiguousarray(q), np.log1p(-q)


def partition_log_weight(
    n_segments: int, edges: ArrayLike, prob: ArrayLike, labels: ArrayLike, eps: float = DEFAULT_EPS
) -> float:
    """``log`` of the law's unnormalised weight: ``sum log p`` over pairs in one object plus
    ``sum log(1 - p)`` over pairs of one group in different objects (clamped probabilities).

    Raises:
        ValueError: invalid graph, or ``labels`` not a partition into connected objects.
    """
    graph = prepare_graph(n_segments, edges, prob, eps)
    ids = _as_partition(labels, graph.n_segments, graph)
    lo = graph.log_odds
    total = 0.0
    for segs in (g.segments for g in graph.groups):
        sub = lo[np.ix_(segs, segs)]
        log1m = -np.logaddexp(0.0, sub)  # log(1 - p)
        iu = np.triu_indices(segs.shape[0], 1)
        together = ids[segs][:, None] == ids[segs][None, :]
        total += float(np.sum(np.where(together, sub + log1m, log1m)[iu]))
    return total


def swc_moves(
    n_segments: int,
    edges: ArrayLike,
    prob: ArrayLike,
    labels: ArrayLike,
    v: int,
    on: ArrayLike,
    eps: float = DEFAULT_EPS,
    bonds: ArrayLike | None = None,
) -> tuple[np.ndarray, list[tuple[np.ndarray, float]]]:
    """One SW-cut step's moved cluster and outcomes from segment ``v`` with the bonds ``on``.

    Args:
        labels: (n,) the current composition (any integer labels; objects must be connected).
        v: the picked segment.
        on: (E,) bool the bond of every connection (only those inside ``v``'s object matter).
        bonds: (E,) bond probabilities ``q_e`` in (0, 1) (they enter the label weights through
            the cut); ``1/4 + p_ij / 2`` (:func:`bond_probabilities`) when None.

    Returns:
        ``(cluster, outcomes)``: the sorted moved segments and ``(labels, probability)`` per
        option (canonical labels; empty when the move is blocked and the state is kept).

    Raises:
        ValueError: invalid graph, labels, ``v`` or ``on``.
    """
    graph = prepare_graph(n_segments, edges, prob, eps)
    n, e_count = graph.n_segments, graph.edges.shape[0]
    ids = _as_partition(labels, n, graph)
    if isinstance(v, bool) or not isinstance(v, int | np.integer) or not 0 <= v < n:
        raise ValueError(f"v={v!r} is not a segment index in [0, {n})")
    mask = np.asarray(on)
    bad = mask.dtype != np.bool_ and not np.all((mask == 0) | (mask == 1))
    if mask.shape != (e_count,) or bad:
        raise ValueError(f"on must be ({e_count},) booleans, got shape {mask.shape}")
    whole = graph.whole
    q, l1q = _as_bonds(bonds, whole)
    cluster, _, prob_out, states = _swc._move_options(
        ids, int(v), np.ascontiguousarray(mask, dtype=np.bool_), whole.ptr, whole.nbr, whole.eid,
        q, l1q, whole.log_odds,
    )  # fmt: skip
    return np.sort(cluster), [(states[c].copy(), float(prob_out[c])) for c in range(len(prob_out))]


def swc_chain(
    n_segments: int,
    edges: ArrayLike,
    prob: ArrayLike,
    n_steps: int = 100_000,
    seed: int | np.random.Generator | None = 0,
    start: ArrayLike | None = None,
    eps: float = DEFAULT_EPS,
    bonds: ArrayLike | None = None,
) -> np.ndarray:
    """Run the whole-scene SW-cut chain of the partition law.

    Args:
        n_steps: number of steps.
        seed: seed or Generator (per step ``v``, then the bond keys, then the label uniforms,
            each in bulk: :func:`draw_moves`).
        start: (n,) labels of the first composition (objects connected); all apart when None.
        bonds: (E,) bond probabilities in (0, 1); :func:`bond_probabilities` when None.

    Returns:
        (n_steps, n) int64 canonical labels; row ``t`` is the composition after step ``t + 1``.

    Raises:
        ValueError: invalid graph, ``n_steps`` or ``start``.
    """
    if isinstance(n_steps, bool) or not isinstance(n_steps, int | np.integer) or n_steps < 0:
        raise ValueError(f"n_steps={n_steps!r} must be a non-negative integer")
    graph = prepare_graph(n_segments, edges, prob, eps)
    n = graph.n_segments
    rng = as_generator(seed)
    ids = np.arange(n, dtype=np.int64) if start is None else _as_partition(start, n, graph)
    if n == 0 or n_steps == 0:
        return np.tile(ids, (int(n_steps), 1))
    chain = _Chain(graph.whole, ids, None if bonds is None else _as_bonds(bonds, graph.whole)[0])
    chain.run(*draw_moves(rng, n, int(n_steps)))
    labels, _ = chain.states(np.arange(1, int(n_steps) + 1))
    return labels
