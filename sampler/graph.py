"""Validation of the sampler's input and its split into independent segment groups.

The sampler's input is a segment graph: ``n_segments`` segments, ``edges`` (E, 2) the candidate
direct connections (segments that touch) and ``prob`` (n, n) the symmetric prior probabilities
``P(c_uv = 1)`` of every segment pair being part of the same object.

:func:`prepare_graph` validates all of it, raising :class:`ValueError` that names the problem, and
returns a :class:`PreparedGraph`: the clamped probabilities as a log-odds matrix, and the graph's
*groups* — connected components of the candidate-connection graph — each as a
:class:`GroupGraph` with local indices, a CSR adjacency and its own log-odds submatrix.

Clamping: ``P = 0`` or ``P = 1`` makes Algorithm 1's chain non-ergodic (a connection could never
switch), so probabilities are clamped to ``[eps, 1 - eps]`` with a :class:`RuntimeWarning` when
any off-diagonal value lies outside that range. The default ``eps = 1e-6`` (log-odds ±13.8)
changes no value a calibrated classifier produces. The diagonal of ``prob`` is never used.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

DEFAULT_EPS = 1e-6
"""Default clamping margin: probabilities are clamped to ``[eps, 1 - eps]``."""

_SYMMETRY_TOL = 1e-9


@dataclass(frozen=True, eq=False)
class GroupGraph:
    """One connected component of the candidate-connection graph, in local indices.

    Attributes:
        segments: (m,) int64 global segment indices, ascending (local index = position).
        edge_index: (E_g,) int64 positions of the group's connections in the global edge list.
        ei: (E_g,) int64 local first endpoint (``ei < ej``).
        ej: (E_g,) int64 local second endpoint.
        ptr: (m + 1,) int64 CSR row pointers of the adjacency.
        nbr: (2 E_g,) int64 CSR neighbour of each adjacency entry.
        eid: (2 E_g,) int64 CSR connection index of each adjacency entry.
        log_odds: (m, m) float64 log-odds ``log(p / (1 - p))`` of the group's segment pairs.
    """

    segments: np.ndarray
    edge_index: np.ndarray
    ei: np.ndarray
    ej: np.ndarray
    ptr: np.ndarray
    nbr: np.ndarray
    eid: np.ndarray
    log_odds: np.ndarray

    @property
    def n_edges(self) -> int:
        """Number of candidate connections in the group."""
        return int(self.ei.shape[0])

    def kernel_args(self) -> tuple[np.ndarray, ...]:
        """The arrays the kernels take after the state and random numbers."""
        return (self.ei, self.ej, self.ptr, self.nbr, self.eid, self.log_odds)


@dataclass(frozen=True, eq=False)
class PreparedGraph:
    """A validated segment graph.

    Attributes:
        n_segments: number of segments ``n``.
        edges: (E, 2) int64 candidate connections with ``edges[:, 0] < edges[:, 1]``.
        log_odds: (n, n) float64 log-odds of the clamped, symmetrised probabilities.
        groups: the connected components of the candidate graph (singletons included), ordered
            by their smallest segment.
        whole: the whole graph as one :class:`GroupGraph` (identity segment map), used by
            :func:`sampler.gibbs_chain`, which runs the literal whole-scene chain.
    """

    n_segments: int
    edges: np.ndarray
    log_odds: np.ndarray
    groups: tuple[GroupGraph, ...]
    whole: GroupGraph


def _as_count(name: str, value: object) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise ValueError(f"{name}={value!r} must be an integer")
    if value < 0:
        raise ValueError(f"{name}={value} is negative")
    return int(value)


def _check_indices(n_segments: int, edges: np.ndarray) -> None:
    """``ValueError`` naming the first row of (E, 2) int ``edges`` with an index outside
    ``[0, n_segments)``."""
    bad = np.flatnonzero(np.any((edges < 0) | (edges >= n_segments), axis=1))
    if bad.size:
        k = int(bad[0])
        raise ValueError(
            f"edges[{k}]={edges[k].tolist()} has a segment index outside [0, {n_segments})"
        )


def validate_edges(n_segments: int, edges: ArrayLike) -> np.ndarray:
    """Check candidate connections and return them as (E, 2) int64 with ``i < j``.

    Raises:
        ValueError: wrong shape, non-integer values, an index outside ``[0, n)``, ``i == j``,
            or a connection listed twice (in either orientation).
    """
    arr = np.asarray(edges)
    if arr.size == 0:
        return np.zeros((0, 2), dtype=np.int64)
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise ValueError(f"edges has shape {arr.shape}, expected (E, 2)")
    if not np.issubdtype(arr.dtype, np.integer):
        if (
            not np.issubdtype(arr.dtype, np.floating)
            or not np.all(np.isfinite(arr))
            or np.any(arr != np.round(arr))
        ):
            raise ValueError(f"edges must hold integer segment indices, got dtype {arr.dtype}")
    arr = arr.astype(np.int64)
    _check_indices(n_segments, arr)
    loops = np.flatnonzero(arr[:, 0] == arr[:, 1])
    if loops.size:
        k = int(loops[0])
        raise ValueError(f"edges[{k}]={arr[k].tolist()} connects a segment to itself (i == j)")
    arr = np.sort(arr, axis=1)
    keys = arr[:, 0] * n_segments + arr[:, 1]
    order = np.argsort(keys, kind="stable")
    dup = np.flatnonzero(np.diff(keys[order]) == 0)
    if dup.size:
        a, b = int(order[dup[0]]), int(order[dup[0] + 1])
        raise ValueError(f"edges[{a}] and edges[{b}] are the same connection {arr[a].tolist()}")
    return arr


def validate_prob(n_segments: int, prob: ArrayLike, eps: float = DEFAULT_EPS) -> np.ndarray:
    """Check ``prob`` and return its clamped, exactly symmetric float64 copy.

    Raises:
        ValueError: not (n, n), NaN or infinite values, values outside [0, 1], or asymmetry
            beyond 1e-9.
    """
    if not 0.0 < eps < 0.5:
        raise ValueError(f"eps={eps} must lie in (0, 0.5)")
    arr = np.asarray(prob, dtype=np.float64)
    if arr.shape != (n_segments, n_segments):
        raise ValueError(f"prob has shape {arr.shape}, expected ({n_segments}, {n_segments})")
    if n_segments == 0:
        return arr.copy()
    nonfinite = np.argwhere(~np.isfinite(arr))
    if nonfinite.size:
        u, v = nonfinite[0]
        raise ValueError(f"prob[{u},{v}]={arr[u, v]} is not a finite number")
    outside = np.argwhere((arr < 0.0) | (arr > 1.0))
    if outside.size:
        u, v = outside[0]
        raise ValueError(f"prob[{u},{v}]={arr[u, v]} is outside [0, 1]")
    asym = np.abs(arr - arr.T)
    if asym.max() > _SYMMETRY_TOL:
        u, v = np.unravel_index(int(np.argmax(asym)), asym.shape)
        raise ValueError(
            f"prob is not symmetric: prob[{u},{v}]={arr[u, v]} but prob[{v},{u}]={arr[v, u]}"
        )
    arr = 0.5 * (arr + arr.T)
    off = ~np.eye(n_segments, dtype=bool)
    n_clamped = int(np.count_nonzero(((arr < eps) | (arr > 1.0 - eps)) & off))
    if n_clamped:
        warnings.warn(
            f"{n_clamped // 2} segment pair(s) have P outside [{eps}, {1 - eps}]; clamped there "
            "(P = 0 or 1 would make the chain non-ergodic)",
            RuntimeWarning,
            stacklevel=3,
        )
    out = np.clip(arr, eps, 1.0 - eps)
    np.fill_diagonal(out, 0.5)
    return out


def _group_graph(
    segments: np.ndarray, edges: np.ndarray, edge_index: np.ndarray, log_odds: np.ndarray
) -> GroupGraph:
    m = segments.shape[0]
    local = np.full(int(segments.max()) + 1 if m else 0, -1, dtype=np.int64)
    local[segments] = np.arange(m)
    ei = local[edges[edge_index, 0]]
    ej = local[edges[edge_index, 1]]
    e_count = ei.shape[0]
    # CSR adjacency: both directions, entries of each segment in connection order.
    src = np.concatenate([ei, ej])
    dst = np.concatenate([ej, ei])
    ids = np.concatenate([np.arange(e_count), np.arange(e_count)]).astype(np.int64)
    order = np.lexsort((ids, src))
    ptr = np.zeros(m + 1, dtype=np.int64)
    np.cumsum(np.bincount(src, minlength=m), out=ptr[1:])
    return GroupGraph(
        segments=segments.astype(np.int64),
        edge_index=edge_index.astype(np.int64),
        ei=np.ascontiguousarray(ei, dtype=np.int64),
        ej=np.ascontiguousarray(ej, dtype=np.int64),
        ptr=ptr,
        nbr=np.ascontiguousarray(dst[order], dtype=np.int64),
        eid=np.ascontiguousarray(ids[order], dtype=np.int64),
        log_odds=np.ascontiguousarray(log_odds[np.ix_(segments, segments)]),
    )


def connected_groups(n_segments: int, edges: np.ndarray) -> list[np.ndarray]:
    """Connected components of the candidate graph, each sorted, ordered by smallest segment.

    Args:
        n_segments: Number of segments (nodes).
        edges: (E, 2) int segment pairs.

    Returns:
        The components as sorted int64 arrays (``[]`` when there are no segments).
    """
    if n_segments == 0:
        return []
    e = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    _check_indices(n_segments, e)
    # Union-find with path halving over the edge list (a few hundred nodes and edges: well under
    # a millisecond; scipy.sparse.csgraph gives the same sets but costs every process ~0.1 s of
    # imports before its first belief).
    parent = list(range(n_segments))

    def root(a: int) -> int:
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    for a, b in e.tolist():
        ra, rb = root(a), root(b)
        if ra != rb:
            parent[max(ra, rb)] = min(ra, rb)
    comp = np.array([root(a) for a in range(n_segments)], dtype=np.int64)
    # Every root is its component's smallest node (the smaller root always wins), so the
    # components come out ordered by smallest segment; sorting below keeps that explicit.
    groups = [np.flatnonzero(comp == c).astype(np.int64) for c in np.unique(comp)]
    return sorted(groups, key=lambda g: int(g[0]))


def prepare_graph(
    n_segments: int, edges: ArrayLike, prob: ArrayLike, eps: float = DEFAULT_EPS
) -> PreparedGraph:
    """Validate a segment graph and split it into independent groups.

    Args:
        n_segments: number of segments ``n`` (0 allowed).
        edges: (E, 2) candidate direct connections; each row is normalised to ``i < j``.
        prob: (n, n) symmetric ``P(c_uv = 1)``.
        eps: clamping margin (see the module docstring).

    Returns:
        The validated :class:`PreparedGraph`.

    Raises:
        ValueError: on any invalid input, naming the problem.
    """
    n = _as_count("n_segments", n_segments)
    edge_arr = validate_edges(n, edges)
    p = validate_prob(n, prob, eps)
    with np.errstate(divide="ignore"):
        log_odds = np.log(p) - np.log1p(-p)
    if n:
        np.fill_diagonal(log_odds, 0.0)
    all_edges = np.arange(edge_arr.shape[0], dtype=np.int64)
    groups = []
    for segs in connected_groups(n, edge_arr):
        in_group = np.isin(edge_arr[:, 0], segs)
        groups.append(_group_graph(segs, edge_arr, all_edges[in_group], log_odds))
    whole = _group_graph(np.arange(n, dtype=np.int64), edge_arr, all_edges, log_odds)
    return PreparedGraph(n, edge_arr, log_odds, tuple(groups), whole)
