"""Algorithm 2 of the paper: a set of object compositions with a minimum effective sample size.

For each independent segment group (see :mod:`sampler.distribution`):

1. CFTP (Algorithm 3) gives the first composition ``h_1`` and a horizon ``T`` (if it did not
   coalesce by ``cftp_max_horizon``, ``h_1`` is the state most start states reached and
   ``cftp_coalesced`` is False);
2. starting from ``h_1``, Algorithm 1 generates compositions until ``t = min(T, t_max)``, then
   ``T`` doubles; this repeats while the minimum ESS over the group's direct connections (see
   :mod:`sampler.ess`) is below ``n_ess`` — or fewer than ``n_particles`` compositions exist,
   so that pruning can keep ``n_particles`` of them — and fewer than ``t_max`` were generated;
3. if it stopped at ``t_max`` with the ESS still below ``n_ess``, the group is marked not
   converged (``GroupStats.converged``, ``CompositionDistribution.converged``) and
   :func:`sample_compositions` warns (``UserWarning``) naming the ESS reached and the target;
4. the generated sequence is pruned evenly to ``n_particles``: particle ``k`` is composition
   ``floor(k t / n_particles)`` (``h_1`` is always kept).

The loop's conditions differ from the paper's in two documented ways: ``t_max`` caps the number
of compositions generated (the paper compares the horizon ``T`` with it), and sampling also
continues until ``n_particles`` compositions exist, without which "prune to ``|H|``" is
impossible. The trajectory is stored as 1 byte per step and replayed at the states needed.

Why per group is still Algorithm 2: the whole-scene chain restricted to one group's connections
is that group's chain slowed down by the steps spent on other groups (a lazy version of it), and
the whole stationary law is the product of the groups' laws. Running each group's chain on its
own therefore targets the same distribution, and asking every group for ``n_ess`` is the same as
the whole-scene rule "minimum ESS over all connections >= n_ess". ``t_max`` applies per group,
counted in that group's steps. Each group draws its random numbers from its own Generator, seeded
from the caller's in group order, so results are reproducible bit for bit.
"""

from __future__ import annotations

import time
import warnings

import numpy as np
from numpy.typing import ArrayLike

from sampler import _kernels, partition
from sampler.cftp import cftp_group
from sampler.config import AUTO_MAX_STEPS, SamplerConfig
from sampler.distribution import CompositionDistribution, GroupStats
from sampler.ess import indicator_ess
from sampler.gibbs import as_generator, draw_steps
from sampler.graph import GroupGraph, prepare_graph


class SamplerConvergenceWarning(UserWarning):
    """A run of :func:`sample_compositions` stopped at ``t_max`` below its ESS target (its
    ``CompositionDistribution.converged`` is ``False``). A ``UserWarning``, so it shows by
    default; filter it by this category where the flag is recorded instead."""


def _sample_group(
    group: GroupGraph,
    config: SamplerConfig,
    rng: np.random.Generator,
    t_max: int,
    deadline: float | None = None,
) -> tuple[np.ndarray, GroupStats]:
    """Algorithm 2 on one group with at least one connection; returns (particles, stats).

    The trajectory is kept as (picked connection, its new value) per step and replayed at the
    states needed: every ``thin``-th one for the ESS and the evenly spaced particles. With a
    ``deadline`` (``t_max="auto"``), a doubling predicted to end past it is not started.
    """
    e_count = group.n_edges
    t_cftp = time.perf_counter()
    start = cftp_group(
        group, config.n_start, config.cftp_max_horizon, rng, parallel=config.parallel
    )
    cftp_seconds = time.perf_counter() - t_cftp
    args = group.kernel_args()
    thin = max(1, e_count // 2)
    w_all = np.zeros(0, dtype=np.int64)  # w_all[t] leads from h_{t+1} to h_{t+2}
    v_all = np.zeros(0, dtype=np.bool_)
    picks = np.zeros(e_count, dtype=np.int64)
    current = start.state
    t = 1
    horizon = max(start.horizon, 2)
    ess_min = 0.0
    budget_stop = False
    t_loop = time.perf_counter()
    while (ess_min < config.n_ess or t < config.n_particles) and t < t_max:
        target = min(horizon, t_max)
        if deadline is not None and t >= config.n_particles:
            spent = time.perf_counter() - t_loop
            if time.perf_counter() + spent * (target - t) / t > deadline:
                budget_stop = True
                break
        w, r = draw_steps(rng, e_count, target - t)
        values = np.empty(w.shape[0], dtype=np.bool_)
        current = _kernels._chain_values(current, w, r, *args, values)
        w_all = np.concatenate([w_all, w])
        v_all = np.concatenate([v_all, values])
        picks += np.bincount(w, minlength=e_count)
        t = target
        horizon *= 2
        if t >= config.n_particles or t >= t_max:  # else the loop goes on regardless
            observed = _kernels._replay(start.state, w_all, v_all, np.arange(0, t, thin))
            ess_min = float(indicator_ess(observed, picks).min())
    keep = (np.arange(config.n_particles, dtype=np.int64) * t) // config.n_particles
    particles = _kernels._replay(start.state, w_all, v_all, keep)
    stats = GroupStats(
        group.segments,
        e_count,
        ess_min,
        t,
        start.horizon,
        start.coalesced,
        start.chain_steps,
        cftp_seconds,
        converged=bool(ess_min >= config.n_ess),
        budget_exhausted=budget_stop,
    )
    return particles, stats


def sample_compositions(
    n_segments: int,
    edges: ArrayLike,
    prob: ArrayLike,
    config: SamplerConfig | None = None,
    seed: int | np.random.Generator | None = 0,
) -> CompositionDistribution:
    """Sample a particle distribution over object compositions (the paper's Algorithm 2).

    ``config.law`` chooses the law: ``"paper"`` (Algorithms 1-3) or ``"partition"`` (the
    closed-form composition law of :mod:`sampler.partition`, Swendsen-Wang cuts after a
    burn-in, in the same ESS-driven doubling loop and pruning). ``t_max="auto"`` doubles until
    the ESS target is met within ``config.time_budget`` seconds for the whole call.

    Args:
        n_segments: number of segments ``n`` (0 allowed).
        edges: (E, 2) candidate direct connections (segments that touch), ``i != j``.
        prob: (n, n) symmetric ``P(c_uv = 1)`` for every segment pair.
        config: Algorithm 2 settings; the paper's when None.
        seed: seed or Generator; the same seed gives the same distribution bit for bit.

    Returns:
        The :class:`CompositionDistribution` (one particle of weight 1 without connections).

    Raises:
        ValueError: invalid graph, naming the problem.

    Warns:
        UserWarning: some group's run stopped at ``t_max`` with its minimum ESS below
            ``n_ess``, naming the ESS reached and the target; the result then has
            ``converged=False``.
    """
    t0 = time.perf_counter()
    config = SamplerConfig() if config is None else config
    if not isinstance(config, SamplerConfig):
        raise ValueError(f"config must be a SamplerConfig, got {type(config).__name__}")
    graph = prepare_graph(n_segments, edges, prob, config.eps)
    rng = as_generator(seed)
    n, e_count = graph.n_segments, graph.edges.shape[0]
    active = [g for g in graph.groups if g.n_edges > 0]
    group_seeds = rng.integers(0, 2**63 - 1, size=len(active), dtype=np.int64)
    k_count = config.n_particles if active else 1
    delta = np.zeros((k_count, e_count), dtype=np.bool_)
    stats = []
    budget = config.budget
    if budget is None:
        t_max, deadline = int(config.t_max), None
    else:
        t_max, deadline = AUTO_MAX_STEPS, t0 + budget
    for group, group_seed in zip(active, group_seeds, strict=True):
        group_rng = np.random.default_rng(group_seed)
        if config.law == "partition":
            particles, group_stats = partition.sample_group(
                group, config.n_ess, config.n_particles, t_max, group_rng, deadline
            )
        else:
            particles, group_stats = _sample_group(group, config, group_rng, t_max, deadline)
        delta[:, group.edge_index] = particles
        stats.append(group_stats)
    labels = _kernels._labels(delta, graph.edges[:, 0].copy(), graph.edges[:, 1].copy(), n)
    ess_min = min((s.ess_min for s in stats), default=float("inf"))
    short = [s for s in stats if not s.converged]
    if short:
        if any(s.budget_exhausted for s in short):
            where = f"its time budget {budget:g} s"
        else:
            where = f"t_max={t_max}"
        warnings.warn(
            f"the sampler stopped at {where} with minimum ESS {ess_min:.1f}, below "
            f"the target n_ess={config.n_ess} ({len(short)} of {len(stats)} segment group(s) "
            "short); the particles are autocorrelated (CompositionDistribution.converged=False)",
            SamplerConvergenceWarning,
            stacklevel=2,
        )
    return CompositionDistribution(
        n_segments=n,
        edges=graph.edges,
        delta=delta,
        labels=labels,
        weights=np.full(k_count, 1.0 / k_count),
        ess_min=ess_min,
        n_generated=max((s.n_generated for s in stats), default=0),
        cftp_horizon=max((s.cftp_horizon for s in stats), default=0),
        cftp_coalesced=all(s.cftp_coalesced for s in stats),
        seconds=time.perf_counter() - t0,
        groups=[g.segments.copy() for g in graph.groups],
        group_stats=tuple(stats),
        converged=not short,
        law=config.law,
        time_budget=budget,
    )
