"""Algorithm 1 of the paper (one Gibbs / Glauber update of the direct connections) and chains of it.

One step, given the current connections ``delta`` and random numbers ``(w, q)``:

1. take the ``w``-th candidate connection ``(i, j)`` (``w`` uniform over the E connections);
2. disable it (``h-hat``);
3. if ``i`` and ``j`` are still in the same object, ``U = {i}``, ``V = {j}``; otherwise ``U`` and
   ``V`` are the objects of ``i`` and ``j``;
4. ``P(delta_ij = 1 | h-hat) = prod_{U x V} p / (prod_{U x V} p + prod_{U x V} (1 - p))``,
   computed as ``sigmoid(sum_{U x V} log(p / (1 - p)))`` so long products never underflow;
5. enable the connection iff that probability exceeds ``q`` (uniform on [0, 1)).

The chain is not reversible in general; its target is its own stationary distribution, unique
when all probabilities lie strictly inside (0, 1).

Which law that is (checked by exact enumeration in ``tests/sampler/test_sampler_law.py``). Write
``K_e`` for one update of connection ``e`` (it redraws ``delta_e`` from ``c_e(delta_-e)``, the
probability of step 4) and ``P = (1/E) sum_e K_e`` for the chain; ``pi`` is its fixed point,
``pi P = pi``. Let ``Q(h) = prod_{u,v together} p_uv prod_{u,v apart} (1 - p_uv) / Z`` be the
composition law whose conditionals the paper's lines 6-8 (step 4 here) write down.

* Forest: every enabled connection is the only link between its ``U`` and ``V``, ``delta`` and
  the composition ``h`` determine each other, and ``c_e = Q(h_on) / (Q(h_on) + Q(h_off))``. So
  each ``K_e`` is the Gibbs update of ``Q``, the chain is reversible and ``pi(delta) = Q(h)``.
* A cycle: when ``i`` and ``j`` stay joined through it, ``c_e = p_ij`` whatever the rest,
  while merging ``U`` and ``V`` weighs all of ``U x V``. No joint law has these conditionals
  (detailed balance fails), so ``pi`` exists only as ``P``'s fixed point. It is not ``Q``, not
  even on compositions (total variation 0.23-0.68 on the 5-segment test graphs), and given
  ``h`` it is not a product of bond factors ``p^delta (1 - p)^(1 - delta)``.
* What can keep ``pi``: a Metropolis correction needs ratios ``pi(x') / pi(x)``, and a blocked
  or Swendsen-Wang update needs ``pi``'s conditionals; neither has a closed form here. Single
  updates ``K_e`` move ``pi`` (the most-moving one by 0.06-0.09 in total variation on the test
  graphs), and so does a fixed-order sweep of them (0.08-0.13). The kernels that keep ``pi``
  without knowing it are the ones built from ``P`` itself: mixtures of its powers, and the
  product over independent segment groups that :mod:`sampler.compositions` uses. None of them
  mixes faster per Algorithm-1 step than ``P``, so the chain's law can only be reached faster
  by making its steps cheaper, not by a different move.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from sampler import _kernels
from sampler.graph import DEFAULT_EPS, GroupGraph, prepare_graph


def as_generator(seed: int | np.random.Generator | None) -> np.random.Generator:
    """Return ``seed`` if it is a Generator, else ``numpy.random.default_rng(seed)``."""
    if isinstance(seed, np.random.Generator):
        return seed
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int | np.integer)):
        raise ValueError(f"seed={seed!r} must be an int, a numpy Generator or None")
    return np.random.default_rng(seed)


def draw_steps(rng: np.random.Generator, n_edges: int, n_steps: int) -> tuple[np.ndarray, ...]:
    """Draw Algorithm 1's random numbers for ``n_steps`` steps.

    Returns:
        ``(w, r)``: connection indices (uniform on ``0..n_edges-1``) and thresholds
        ``r = logit(q)`` with ``q`` uniform on [0, 1).
    """
    w = rng.integers(0, n_edges, size=n_steps, dtype=np.int64)
    q = rng.random(n_steps)
    return w, logit_thresholds(q)


def logit_thresholds(q: np.ndarray) -> np.ndarray:
    """Map uniforms ``q`` in [0, 1) to ``log(q / (1 - q))`` (``-inf`` at 0)."""
    with np.errstate(divide="ignore"):
        return np.log(q) - np.log1p(-q)


def run_chain(group: GroupGraph, start: np.ndarray, w: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Run Algorithm 1 with given random numbers; row ``t`` is the state after step ``t + 1``."""
    out = np.empty((w.shape[0], group.n_edges), dtype=np.bool_)
    if w.shape[0]:
        _kernels._chain(
            np.ascontiguousarray(start, dtype=np.bool_), w, r, *group.kernel_args(), out
        )
    return out


def _as_state(name: str, value: ArrayLike, n_edges: int) -> np.ndarray:
    arr = np.asarray(value)
    if arr.shape != (n_edges,):
        raise ValueError(f"{name} has shape {arr.shape}, expected ({n_edges},)")
    if arr.dtype != np.bool_ and not np.all((arr == 0) | (arr == 1)):
        raise ValueError(f"{name} must hold booleans (0 or 1 per connection)")
    return np.ascontiguousarray(arr, dtype=np.bool_)


def sample_step(
    n_segments: int,
    edges: ArrayLike,
    prob: ArrayLike,
    state: ArrayLike,
    w: int,
    q: float,
    eps: float = DEFAULT_EPS,
) -> np.ndarray:
    """Apply one Algorithm-1 step to ``state`` with the given random numbers.

    Args:
        n_segments: number of segments.
        edges: (E, 2) candidate connections.
        prob: (n, n) symmetric ``P(c_uv = 1)``.
        state: (E,) bool current direct connections.
        w: index of the connection to resample, in ``[0, E)``.
        q: uniform threshold in ``[0, 1)``.
        eps: clamping margin for the probabilities.

    Returns:
        (E,) bool: the new state (``state`` is not modified).

    Raises:
        ValueError: invalid graph, state, ``w`` or ``q``.
    """
    graph = prepare_graph(n_segments, edges, prob, eps)
    e_count = graph.edges.shape[0]
    s = _as_state("state", state, e_count).copy()
    if isinstance(w, bool) or not isinstance(w, int | np.integer) or not 0 <= w < e_count:
        raise ValueError(f"w={w!r} is not a connection index in [0, {e_count})")
    if not 0.0 <= q < 1.0:
        raise ValueError(f"q={q!r} is outside [0, 1)")
    out = run_chain(
        graph.whole,
        s,
        np.array([w], dtype=np.int64),
        logit_thresholds(np.array([q], dtype=np.float64)),
    )
    return out[0]


def gibbs_chain(
    n_segments: int,
    edges: ArrayLike,
    prob: ArrayLike,
    n_steps: int = 100_000,
    seed: int | np.random.Generator | None = 0,
    start: ArrayLike | None = None,
    eps: float = DEFAULT_EPS,
) -> np.ndarray:
    """Run the whole-scene Markov chain of Algorithm 1.

    Args:
        n_segments: number of segments.
        edges: (E, 2) candidate connections.
        prob: (n, n) symmetric ``P(c_uv = 1)``.
        n_steps: number of Algorithm-1 steps.
        seed: seed or Generator for the random numbers (per step: ``w`` then, in bulk, ``q``).
        start: (E,) bool initial connections; all disconnected when None.
        eps: clamping margin for the probabilities.

    Returns:
        (n_steps, E) bool; row ``t`` is the state after step ``t + 1``.

    Raises:
        ValueError: invalid graph, ``n_steps`` or ``start``.
    """
    if isinstance(n_steps, bool) or not isinstance(n_steps, int | np.integer) or n_steps < 0:
        raise ValueError(f"n_steps={n_steps!r} must be a non-negative integer")
    graph = prepare_graph(n_segments, edges, prob, eps)
    e_count = graph.edges.shape[0]
    rng = as_generator(seed)
    s0 = np.zeros(e_count, dtype=np.bool_) if start is None else _as_state("start", start, e_count)
    if e_count == 0:
        return np.zeros((int(n_steps), 0), dtype=np.bool_)
    w, r = draw_steps(rng, e_count, int(n_steps))
    return run_chain(graph.whole, s0, w, r)
