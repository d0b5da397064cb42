"""Private numba kernels of the sampler.

Everything here works on a *prepared* problem (see :mod:`sampler.graph`): segments ``0..n-1``,
candidate connections ``ei[e] < ej[e]``, a CSR adjacency (``ptr``, ``nbr``, ``eid``) listing for
every segment its neighbours and the connection index leading to them, and the log-odds matrix
``L[u, v] = log(P(c_uv = 1) / P(c_uv = 0))``.

A state is a ``bool`` vector over the candidate connections (``delta``). Random numbers are never
drawn here: every kernel receives the connection indices ``w`` and the thresholds ``r`` it uses,
so that the same inputs always give the same outputs (which coupling from the past needs).

``r`` is the uniform threshold ``q`` of Algorithm 1 line 9 mapped to log-odds,
``r = log(q) - log(1 - q)``. Line 8 is ``P = sigmoid(S)`` with ``S = sum_{u in U, v in V} L[u, v]``
(the ratio ``prod p / (prod p + prod (1 - p))`` written in log space), and ``P > q`` is tested as
``S > r``, which is the same event for every ``q`` in ``[0, 1)`` and never under- or overflows.

The public wrappers that validate input live in :mod:`sampler.gibbs` and :mod:`sampler.cftp`.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange


@njit(cache=True, inline="always")
def _log_odds_sum(s, e, ei, ej, ptr, nbr, eid, lo, mark, queue, stamp):
    """Return ``S`` of Algorithm 1 lines 4-8 for connection ``e`` with ``s[e]`` already 0.

    ``mark`` holds visit stamps; ``stamp`` and ``stamp + 1`` must be unused values in it.
    """
    i = ei[e]
    j = ej[e]
    # Line 4: U = the object of i in h-hat (BFS over enabled direct connections).
    queue[0] = i
    mark[i] = stamp
    head = 0
    tail = 1
    while head < tail:
        x = queue[head]
        head += 1
        for k in range(ptr[x], ptr[x + 1]):
            if s[eid[k]]:
                y = nbr[k]
                if mark[y] != stamp:
                    if y == j:
                        # c_ij = 1 in h-hat: U = {i}, V = {j}.
                        return lo[i, j]
                    mark[y] = stamp
                    queue[tail] = y
                    tail += 1
    # Line 5: V = the object of j (disjoint from U, since j was not reached).
    n_u = tail
    stamp_v = stamp + 1
    queue[tail] = j
    mark[j] = stamp_v
    tail += 1
    head = n_u
    while head < tail:
        x = queue[head]
        head += 1
        for k in range(ptr[x], ptr[x + 1]):
            if s[eid[k]]:
                y = nbr[k]
                if mark[y] != stamp_v:
                    mark[y] = stamp_v
                    queue[tail] = y
                    tail += 1
    # Lines 6-8 in log space: S = log P(h|d=1) - log P(h|d=0) = sum of log-odds over U x V.
    total = 0.0
    for a in range(n_u):
        row = queue[a]
        for b in range(n_u, tail):
            total += lo[row, queue[b]]
    return total


@njit(cache=True, inline="always")
def _step(s, e, r, ei, ej, ptr, nbr, eid, lo, mark, queue, stamp):
    """One Algorithm-1 update of connection ``e`` with log-odds threshold ``r``, in place."""
    s[e] = False  # line 3: h-hat
    total = _log_odds_sum(s, e, ei, ej, ptr, nbr, eid, lo, mark, queue, stamp)
    s[e] = total > r  # line 9: P(d=1|h-hat) > q  <=>  S > logit(q)


@njit(cache=True)
def _chain(start, w, r, ei, ej, ptr, nbr, eid, lo, out):
    """Run ``len(w)`` steps from ``start``; ``out[t]`` is the state after step ``t + 1``."""
    n = ptr.shape[0] - 1
    mark = np.zeros(n, dtype=np.int64)
    queue = np.empty(n, dtype=np.int64)
    s = start.copy()
    stamp = 1
    for t in range(w.shape[0]):
        _step(s, w[t], r[t], ei, ej, ptr, nbr, eid, lo, mark, queue, stamp)
        stamp += 2
        out[t] = s
    return s


@njit(cache=True)
def _advance(states, w, r, ei, ej, ptr, nbr, eid, lo):
    """Apply the steps ``w, r`` to every row of ``states`` in place (no recording)."""
    n = ptr.shape[0] - 1
    mark = np.zeros(n, dtype=np.int64)
    queue = np.empty(n, dtype=np.int64)
    stamp = 1
    for m in range(states.shape[0]):
        s = states[m]
        for t in range(w.shape[0]):
            _step(s, w[t], r[t], ei, ej, ptr, nbr, eid, lo, mark, queue, stamp)
            stamp += 2


@njit(cache=True, parallel=True)
def _advance_parallel(states, w, r, ei, ej, ptr, nbr, eid, lo):
    """Like :func:`_advance`, with the rows split over threads."""
    n = ptr.shape[0] - 1
    for m in prange(states.shape[0]):
        mark = np.zeros(n, dtype=np.int64)
        queue = np.empty(n, dtype=np.int64)
        s = states[m]
        stamp = 1
        for t in range(w.shape[0]):
            _step(s, w[t], r[t], ei, ej, ptr, nbr, eid, lo, mark, queue, stamp)
            stamp += 2


@njit(cache=True)
def _row_hashes(states):
    """FNV-1a hash of every row (bool vector) of ``states``."""
    out = np.empty(states.shape[0], dtype=np.uint64)
    for m in range(states.shape[0]):
        h = np.uint64(14695981039346656037)
        for k in range(states.shape[1]):
            h = (h ^ np.uint64(states[m, k])) * np.uint64(1099511628211)
        out[m] = h
    return out


@njit(cache=True)
def _dedupe(states, mult, first):
    """Merge identical rows of ``states``; multiplicities add, ``first`` keeps the minimum.

    Returns ``(states, mult, first)`` with distinct rows in order of first appearance.
    """
    m_count = states.shape[0]
    hashes = _row_hashes(states)
    order = np.argsort(hashes, kind="mergesort")
    keep = np.ones(m_count, dtype=np.bool_)
    new_mult = mult.copy()
    new_first = first.copy()
    a = 0
    while a < m_count:
        b = a + 1
        while b < m_count and hashes[order[b]] == hashes[order[a]]:
            b += 1
        # rows order[a:b] share a hash: merge exact duplicates into the earliest row
        for x in range(a, b):
            rx = order[x]
            if not keep[rx]:
                continue
            for y in range(x + 1, b):
                ry = order[y]
                if not keep[ry]:
                    continue
                same = True
                for k in range(states.shape[1]):
                    if states[rx, k] != states[ry, k]:
                        same = False
                        break
                if same:
                    lo_row = min(rx, ry)
                    hi_row = max(rx, ry)
                    keep[hi_row] = False
                    new_mult[lo_row] += new_mult[hi_row]
                    new_first[lo_row] = min(new_first[lo_row], new_first[hi_row])
                    if hi_row == rx:
                        break
        a = b
    n_keep = 0
    for m in range(m_count):
        if keep[m]:
            n_keep += 1
    out_s = np.empty((n_keep, states.shape[1]), dtype=np.bool_)
    out_m = np.empty(n_keep, dtype=np.int64)
    out_f = np.empty(n_keep, dtype=np.int64)
    c = 0
    for m in range(m_count):
        if keep[m]:
            out_s[c] = states[m]
            out_m[c] = new_mult[m]
            out_f[c] = new_first[m]
            c += 1
    return out_s, out_m, out_f


@njit(cache=True)
def _labels(delta, ei, ej, n):
    """Canonical object labels (smallest segment index of the object) for every state row."""
    k_count = delta.shape[0]
    out = np.empty((k_count, n), dtype=np.int64)
    parent = np.empty(n, dtype=np.int64)
    for k in range(k_count):
        for v in range(n):
            parent[v] = v
        for e in range(delta.shape[1]):
            if delta[k, e]:
                a = ei[e]
                while parent[a] != a:
                    a = parent[a]
                b = ej[e]
                while parent[b] != b:
                    b = parent[b]
                if a < b:
                    parent[b] = a
                elif b < a:
                    parent[a] = b
        for v in range(n):
            root = v
            while parent[root] != root:
                root = parent[root]
            out[k, v] = root
    return out


@njit(cache=True)
def _cftp_run(states, mult, first, w, r, ei, ej, ptr, nbr, eid, lo, chunk):
    """Run all distinct ``states`` through the steps ``w, r``, merging chains that meet.

    Chains that have met stay together (the update is a function of ``(state, w, q)``), so each
    distinct state is simulated once; duplicates are merged every ``chunk`` steps.

    Returns:
        ``(states, mult, first, work)``: the distinct final states, how many start states
        reached each, the smallest start index reaching each, and the chain-steps simulated.
    """
    total = w.shape[0]
    work = 0
    t = 0
    while t < total:
        stop = min(t + chunk, total)
        if states.shape[0] == 1:
            stop = total
        _advance(states, w[t:stop], r[t:stop], ei, ej, ptr, nbr, eid, lo)
        work += states.shape[0] * (stop - t)
        t = stop
        if states.shape[0] > 1:
            states, mult, first = _dedupe(states, mult, first)
    return states, mult, first, work


@njit(cache=True)
def _cftp_run_parallel(states, mult, first, w, r, ei, ej, ptr, nbr, eid, lo, chunk):
    """:func:`_cftp_run` with the distinct chains of each chunk split over threads."""
    total = w.shape[0]
    work = 0
    t = 0
    while t < total:
        stop = min(t + chunk, total)
        if states.shape[0] == 1:
            stop = total
            _advance(states, w[t:stop], r[t:stop], ei, ej, ptr, nbr, eid, lo)
        else:
            _advance_parallel(states, w[t:stop], r[t:stop], ei, ej, ptr, nbr, eid, lo)
        work += states.shape[0] * (stop - t)
        t = stop
        if states.shape[0] > 1:
            states, mult, first = _dedupe(states, mult, first)
    return states, mult, first, work
