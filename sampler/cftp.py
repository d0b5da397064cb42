"""Algorithm 3 of the paper: coupling from the past (CFTP) from a dispersed set of start states.

Start states: all connected, all disconnected and ``n_start - 2`` uniformly random ones (or any
set the caller gives). With horizon ``T`` every start state is run from time ``-T`` to 0 with the
same random numbers ``(w_t, q_t)``, ``t = T..1``; if all runs end in one state, that state is the
sample. Otherwise ``T`` doubles: the random numbers of times ``-T/2..-1`` are **reused** and only
the earlier block ``-T..-T/2-1`` is fresh — reusing them is what makes this coupling *from the
past*. When the start states cover the whole state space the sample is exact [Propp & Wilson].

Speed-ups that do not change the result: chains that meet stay together (the update is a function
of ``(state, w, q)``), so each distinct state is simulated once and duplicates are merged every
few steps; the distinct chains can be spread over numba's threads; and a horizon in which some
connection that differs between start states is never picked (so it cannot coalesce; with E
connections that holds for horizons below about E ln E) is not simulated at all.

The horizon is capped (``max_horizon``): at the cap the run is reported as not coalesced and the
state reached by the most start states (ties: the earliest start state) is returned.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from sampler import _kernels
from sampler.gibbs import as_generator, draw_steps
from sampler.graph import DEFAULT_EPS, GroupGraph, prepare_graph

_MERGE_EVERY = 64
"""Steps between merges of chains that have met (a speed setting only)."""


@dataclass(frozen=True, eq=False)
class CFTPResult:
    """Outcome of one CFTP run.

    Attributes:
        state: (E,) bool the sample at time 0.
        horizon: the last horizon ``T`` tried.
        coalesced: whether every start state ended in ``state``.
        n_distinct: number of distinct states at time 0 (1 when coalesced).
        chain_steps: Algorithm-1 steps simulated in total over all horizons and chains.
    """

    state: np.ndarray
    horizon: int
    coalesced: bool
    n_distinct: int
    chain_steps: int


def start_states(n_edges: int, n_start: int, rng: np.random.Generator) -> np.ndarray:
    """Algorithm 3 lines 2-3: all connected, all disconnected, then ``n_start - 2`` random."""
    init = np.empty((n_start, n_edges), dtype=np.bool_)
    init[0] = True
    init[1] = False
    if n_start > 2:
        init[2:] = rng.random((n_start - 2, n_edges)) < 0.5
    return init


def _cannot_coalesce(init: np.ndarray, w_past: np.ndarray, e_count: int) -> bool:
    """True when some connection is never picked in the horizon yet differs between start
    states: it keeps its start values to time 0, so the runs cannot all end in one state."""
    never = np.bincount(w_past, minlength=e_count) == 0
    return bool(np.any(never & init.any(axis=0) & ~init.all(axis=0)))


def cftp_group(
    group: GroupGraph,
    n_start: int,
    max_horizon: int,
    rng: np.random.Generator,
    init: np.ndarray | None = None,
    parallel: bool = False,
) -> CFTPResult:
    """Run Algorithm 3 on a prepared group (no validation; see :func:`cftp_sample`)."""
    e_count = group.n_edges
    if init is None:
        init = start_states(e_count, n_start, rng)
    init = np.ascontiguousarray(init, dtype=np.bool_)
    mult0 = np.ones(init.shape[0], dtype=np.int64)
    first0 = np.arange(init.shape[0], dtype=np.int64)
    labs0 = _kernels._all_labels(init, group.ei, group.ej, group.segments.shape[0])
    init, _, mult0, first0 = _kernels._dedupe(init, labs0, mult0, first0)
    args = group.kernel_args()
    w_past = np.zeros(0, dtype=np.int64)  # w_past[t - 1] is used at time -t
    r_past = np.zeros(0, dtype=np.float64)
    horizon = 1
    work = 0
    states, mult, first = init, mult0, first0
    while 2 * horizon <= max_horizon:
        new_horizon = 2 * horizon
        w_new, r_new = draw_steps(rng, e_count, new_horizon - w_past.shape[0])
        w_past = np.concatenate([w_past, w_new])
        r_past = np.concatenate([r_past, r_new])
        horizon = new_horizon
        if 2 * horizon <= max_horizon and _cannot_coalesce(init, w_past, e_count):
            continue  # certain failure: skip simulating it (the random numbers are kept)
        states, mult, first, steps = _kernels._cftp_run(
            init.copy(),
            mult0.copy(),
            first0.copy(),
            np.ascontiguousarray(w_past[::-1]),
            np.ascontiguousarray(r_past[::-1]),
            *args,
            _MERGE_EVERY,
            bool(parallel),
        )
        work += int(steps)
        if states.shape[0] == 1:
            return CFTPResult(states[0].copy(), horizon, True, 1, work)
    if horizon == 1:  # max_horizon < 2 never ran: nothing coalesced
        states, mult, first = init, mult0, first0
    best = int(np.lexsort((first, -mult))[0])
    return CFTPResult(states[best].copy(), horizon, False, int(states.shape[0]), work)


def cftp_sample(
    n_segments: int,
    edges: ArrayLike,
    prob: ArrayLike,
    n_start: int = 100,
    max_horizon: int = 65536,
    seed: int | np.random.Generator | None = 0,
    init: ArrayLike | None = None,
    eps: float = DEFAULT_EPS,
    parallel: bool = False,
) -> CFTPResult:
    """Draw one sample of the whole-scene chain by CFTP (Algorithm 3).

    Args:
        n_segments: number of segments.
        edges: (E, 2) candidate connections, E >= 1.
        prob: (n, n) symmetric ``P(c_uv = 1)``.
        n_start: number of start states (>= 2) when ``init`` is None.
        max_horizon: the largest horizon tried (>= 2).
        seed: seed or Generator; random start states are drawn first, then each horizon's fresh
            block of ``w`` and then ``q``.
        init: (S, E) bool start states to use instead (e.g. all 2^E states for an exact sample).
        eps: clamping margin for the probabilities.
        parallel: spread the distinct chains over numba's threads (same result).

    Returns:
        The :class:`CFTPResult`.

    Raises:
        ValueError: invalid graph or settings.
    """
    graph = prepare_graph(n_segments, edges, prob, eps)
    e_count = graph.edges.shape[0]
    if e_count == 0:
        raise ValueError("CFTP needs at least one candidate connection (edges is empty)")
    if isinstance(max_horizon, bool) or not isinstance(max_horizon, int) or max_horizon < 2:
        raise ValueError(f"max_horizon={max_horizon!r} must be an integer >= 2")
    if init is None:
        if isinstance(n_start, bool) or not isinstance(n_start, int) or n_start < 2:
            raise ValueError(f"n_start={n_start!r} must be an integer >= 2")
        init_arr = None
    else:
        init_arr = np.asarray(init)
        if init_arr.ndim != 2 or init_arr.shape[1] != e_count or init_arr.shape[0] < 1:
            raise ValueError(f"init has shape {init_arr.shape}, expected (S, {e_count})")
        if init_arr.dtype != np.bool_ and not np.all((init_arr == 0) | (init_arr == 1)):
            raise ValueError("init must hold booleans (0 or 1 per connection)")
        init_arr = init_arr.astype(np.bool_)
    return cftp_group(graph.whole, n_start, max_horizon, as_generator(seed), init_arr, parallel)
