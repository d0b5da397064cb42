"""Slow, obviously-correct references for the sampler tests (pure Python / NumPy)."""

from __future__ import annotations

import itertools

import numpy as np

# A 5-segment graph with a cycle (6 connections, 64 states) and mixed probabilities, shared by
# the exact-enumeration tests of the chain and of Algorithm 2.
CYCLE_EDGES = np.array([[0, 1], [1, 2], [0, 2], [2, 3], [3, 4], [1, 4]])
CYCLE_PROB = np.array(
    [
        [0.5, 0.8, 0.3, 0.2, 0.6],
        [0.8, 0.5, 0.7, 0.4, 0.25],
        [0.3, 0.7, 0.5, 0.9, 0.35],
        [0.2, 0.4, 0.9, 0.5, 0.15],
        [0.6, 0.25, 0.35, 0.15, 0.5],
    ]
)


def objects_of(n: int, edges, state) -> list[int]:
    """Root label (smallest member) of every segment's object under ``state``."""
    label = list(range(n))
    changed = True
    while changed:  # propagate the minimum label along enabled connections until stable
        changed = False
        for (i, j), on in zip(edges, state, strict=True):
            if on and label[i] != label[j]:
                low = min(label[i], label[j])
                label[i] = label[j] = low
                changed = True
    return label


def conditional_on(n: int, edges, prob, state, w: int) -> float:
    """Algorithm 1 line 8: P(delta_w = 1 | h-hat) with literal products (small graphs only)."""
    hat = list(state)
    hat[w] = False
    i, j = (int(x) for x in edges[w])
    label = objects_of(n, edges, hat)
    if label[i] == label[j]:
        return float(prob[i][j])
    U = [u for u in range(n) if label[u] == label[i]]
    V = [v for v in range(n) if label[v] == label[j]]
    p1 = 1.0
    p0 = 1.0
    for u in U:
        for v in V:
            p1 *= prob[u][v]
            p0 *= 1.0 - prob[u][v]
    return p1 / (p1 + p0)


def naive_step(n: int, edges, prob, state, w: int, q: float) -> list[bool]:
    """Algorithm 1 exactly as written in the paper."""
    new = [bool(x) for x in state]
    new[w] = conditional_on(n, edges, prob, state, w) > q
    return new


def all_states(e_count: int) -> np.ndarray:
    """(2^E, E) bool, row s holds the bits of s (connection k = bit k)."""
    return np.array(list(itertools.product([False, True], repeat=e_count)))[:, ::-1].copy()


def state_index(states: np.ndarray) -> np.ndarray:
    """Row index in :func:`all_states` of each state row."""
    weights = 1 << np.arange(states.shape[-1])
    return (np.asarray(states, dtype=np.int64) * weights).sum(axis=-1)


def update_matrix(n: int, edges, prob, w: int) -> np.ndarray:
    """Exact (2^E, 2^E) kernel K_w of one Algorithm-1 update of connection ``w``."""
    states = all_states(len(edges))
    size = states.shape[0]
    K = np.zeros((size, size))
    for s in range(size):
        p_on = conditional_on(n, edges, prob, states[s], w)
        K[s, s | (1 << w)] += p_on
        K[s, s & ~(1 << w)] += 1.0 - p_on
    return K


def transition_matrix(n: int, edges, prob) -> np.ndarray:
    """Exact (2^E, 2^E) transition matrix of Algorithm 1 (uniform pick of the connection)."""
    e_count = len(edges)
    return sum(update_matrix(n, edges, prob, w) for w in range(e_count)) / e_count


def composition_law(n: int, edges, prob) -> dict[tuple[int, ...], float]:
    """The closed-form law over compositions the paper describes, over the labelings reachable
    with ``edges``: Q(h) proportional to prod_{u, v together} p_uv prod_{u, v apart} (1 - p_uv)."""
    out: dict[tuple[int, ...], float] = {}
    for state in all_states(len(edges)):
        h = tuple(objects_of(n, edges, state.tolist()))
        if h not in out:
            value = 1.0
            for u in range(n):
                for v in range(u + 1, n):
                    value *= prob[u][v] if h[u] == h[v] else 1.0 - prob[u][v]
            out[h] = value
    total = sum(out.values())
    return {h: value / total for h, value in out.items()}


def stationary(P: np.ndarray) -> np.ndarray:
    """Stationary distribution of an ergodic transition matrix."""
    size = P.shape[0]
    A = P.T - np.eye(size)
    A[-1, :] = 1.0
    b = np.zeros(size)
    b[-1] = 1.0
    pi = np.linalg.solve(A, b)
    return np.clip(pi, 0.0, None) / np.clip(pi, 0.0, None).sum()


def asymptotic_variances(P: np.ndarray, pi: np.ndarray) -> np.ndarray:
    """Asymptotic variance of the empirical frequency of each state (per sample, x N).

    From the fundamental matrix Z = (I - P + 1 pi)^-1: sigma_s^2 = pi_s (2 Z_ss - 1 - pi_s).
    """
    size = P.shape[0]
    Z = np.linalg.inv(np.eye(size) - P + np.outer(np.ones(size), pi))
    return np.clip(pi * (2.0 * np.diag(Z) - 1.0 - pi), 0.0, None)


def tv_bound(sigma2: np.ndarray, n_samples: int) -> float:
    """Jensen bound on the expected total-variation error: E TV <= 1/2 sum_s sqrt(var_s)."""
    return 0.5 * float(np.sum(np.sqrt(sigma2 / n_samples)))


def empirical(states: np.ndarray, e_count: int) -> np.ndarray:
    """Empirical distribution over all 2^E states of the state rows."""
    return np.bincount(state_index(states), minlength=1 << e_count) / states.shape[0]


def random_graph(rng: np.random.Generator, n: int, e_count: int):
    """Random connected-or-not graph with ``e_count`` distinct edges and P in (0.05, 0.95)."""
    pairs = [(i, j) for i in range(n) for j in range(i + 1, n)]
    pick = rng.choice(len(pairs), size=min(e_count, len(pairs)), replace=False)
    edges = np.array([pairs[k] for k in sorted(pick)], dtype=np.int64).reshape(-1, 2)
    prob = np.full((n, n), 0.5)
    iu = np.triu_indices(n, 1)
    values = rng.uniform(0.05, 0.95, size=iu[0].shape[0])
    prob[iu] = values
    prob.T[iu] = values
    return edges, prob


# --- the partition law and its SW-cut move, by hand -------------------------------------------


def connected(members, edges) -> bool:
    """Whether ``members`` induce a connected subgraph of the candidate ``edges``."""
    members = set(members)
    start = min(members)
    seen, todo = {start}, [start]
    while todo:
        x = todo.pop()
        for i, j in edges:
            for a, b in ((i, j), (j, i)):
                if a == x and b in members and b not in seen:
                    seen.add(b)
                    todo.append(b)
    return seen == members


def connected_partitions(n: int, edges) -> list[tuple[int, ...]]:
    """Every partition of ``0..n-1`` into objects connected in ``edges``, as canonical labels
    (each segment labelled by its object's smallest member), by brute force over set partitions."""
    edges = [tuple(int(x) for x in e) for e in edges]
    out = []

    def grow(v, blocks):
        if v == n:
            if all(connected(b, edges) for b in blocks):
                label = [0] * n
                for b in blocks:
                    for x in b:
                        label[x] = min(b)
                out.append(tuple(label))
            return
        for b in blocks:
            b.append(v)
            grow(v + 1, blocks)
            b.pop()
        blocks.append([v])
        grow(v + 1, blocks)
        blocks.pop()

    grow(0, [])
    return sorted(out)


def partition_weight(h, prob) -> float:
    """The issue's product: p over pairs in one object, (1 - p) over the other pairs."""
    n = len(h)
    value = 1.0
    for u in range(n):
        for v in range(u + 1, n):
            value *= prob[u][v] if h[u] == h[v] else 1.0 - prob[u][v]
    return value


def partition_law(n: int, edges, prob) -> dict[tuple[int, ...], float]:
    """The partition law over every connected partition, normalised."""
    weights = {h: partition_weight(h, prob) for h in connected_partitions(n, edges)}
    total = sum(weights.values())
    return {h: w / total for h, w in weights.items()}


def canonical(label) -> tuple[int, ...]:
    """Relabel every segment by the smallest member of its object."""
    low: dict[int, int] = {}
    for v, lab in enumerate(label):
        low.setdefault(lab, v)
    return tuple(low[lab] for lab in label)


def swc_transitions_by_hand(n: int, edges, prob, q) -> dict:
    """Exact one-step SW-cut kernel ``K[(A, B)]`` over connected partitions, from the module
    docstring's description alone: pick ``v`` (1/n), draw every bond (q_e on, 1 - q_e off),
    V0 = the bond component of ``v`` inside its object; blocked when the rest of the object is
    not connected; else, with ``w(X) = partition_weight(X) * prod over cut(X) (1 - q_e)`` over
    the options X (V0 joins an object next to it, or goes alone; one of them is A itself), a
    Metropolised Gibbs choice: propose X != A with probability ``w(X) / (W - w(A))`` and accept
    with ``min(1, (W - w(A)) / (W - w(X)))``."""
    edges = [tuple(int(x) for x in e) for e in edges]
    e_count = len(edges)
    K: dict = {}
    for A in connected_partitions(n, edges):
        for v in range(n):
            for bits in itertools.product([False, True], repeat=e_count):
                p_mask = 1.0
                for k in range(e_count):
                    p_mask *= q[k] if bits[k] else 1.0 - q[k]
                V0, todo = {v}, [v]
                while todo:
                    x = todo.pop()
                    for k, (i, j) in enumerate(edges):
                        for a, b in ((i, j), (j, i)):
                            if a == x and A[b] == A[v] and bits[k] and b not in V0:
                                V0.add(b)
                                todo.append(b)
                rest = [x for x in range(n) if A[x] == A[v] and x not in V0]
                weight = p_mask / n
                if rest and not connected(rest, edges):
                    K[(A, A)] = K.get((A, A), 0.0) + weight
                    continue
                others = sorted({A[y] for y in range(n) if y not in V0})
                options = []
                for lab in others:
                    cut = [
                        k
                        for k, (i, j) in enumerate(edges)
                        if (i in V0 and j not in V0 and A[j] == lab)
                        or (j in V0 and i not in V0 and A[i] == lab)
                    ]
                    if not cut:
                        continue  # not next to V0
                    X = canonical([lab if x in V0 else A[x] for x in range(n)])
                    w = partition_weight(X, prob)
                    for k in cut:
                        w *= 1.0 - q[k]
                    options.append((X, w))
                alone = canonical([-1 if x in V0 else A[x] for x in range(n)])
                options.append((alone, partition_weight(alone, prob)))
                total = sum(w for _, w in options)
                w_a = sum(w for X, w in options if X == A)
                stay = 1.0
                for X, w in options:
                    if X != A:
                        move = w / (total - w_a) * min(1.0, (total - w_a) / (total - w))
                        K[(A, X)] = K.get((A, X), 0.0) + weight * move
                        stay -= move
                K[(A, A)] = K.get((A, A), 0.0) + weight * stay
    return K
