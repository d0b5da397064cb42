"""Private numba kernels of the sampler.

Everything here works on a *prepared* problem (see :mod:`sampler.graph`): segments ``0..n-1``,
candidate connections ``ei[e] < ej[e]``, a CSR adjacency (``ptr``, ``nbr``, ``eid``) listing for
every segment its neighbours and the connection index leading to them, and the log-odds matrix
``L[u, v] = log(P(c_uv = 1) / P(c_uv = 0))``.

A state is a ``bool`` vector over the candidate connections (``delta``); the kernels also keep
its object labels (smallest member of each object) up to date, which lets a step on a
connection that is off between two segments of one object skip the search. Random numbers are
never drawn here: every kernel receives the connection indices ``w`` and the thresholds ``r``
it uses, so that the same inputs always give the same outputs (which coupling from the past
needs).

``r`` is the uniform threshold ``q`` of Algorithm 1 line 9 mapped to log-odds,
``r = log(q) - log(1 - q)``. Line 8 is ``P = sigmoid(S)`` with ``S = sum_{u in U, v in V} L[u, v]``
(the ratio ``prod p / (prod p + prod (1 - p))`` written in log space), and ``P > q`` is tested as
``S > r``, mathematically the same event for every ``q`` in ``[0, 1)``, and it never under- or
overflows.

The public wrappers that validate input live in :mod:`sampler.gibbs` and :mod:`sampler.cftp`.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

_MIN_PARALLEL_CHAINS = 8
"""Below this many distinct CFTP chains, thread start-up costs more than it saves."""


@njit(cache=True, inline="always")
def _sort_small(queue, a, b):
    """Insertion sort of ``queue[a:b]`` (short runs only)."""
    for x in range(a + 1, b):
        v = queue[x]
        y = x - 1
        while y >= a and queue[y] > v:
            queue[y + 1] = queue[y]
            y -= 1
        queue[y + 1] = v


@njit(cache=True, inline="always")
def _bfs(s, root, stop, ptr, nbr, eid, mark, queue, tail, stamp):
    """Append the object of ``root`` to ``queue[tail:]``; return its end, -1 if ``stop`` is hit."""
    queue[tail] = root
    mark[root] = stamp
    head = tail
    tail += 1
    while head < tail:
        x = queue[head]
        head += 1
        for k in range(ptr[x], ptr[x + 1]):
            if s[eid[k]]:
                y = nbr[k]
                if mark[y] != stamp:
                    if y == stop:
                        return -1
                    mark[y] = stamp
                    queue[tail] = y
                    tail += 1
    return tail


@njit(cache=True, inline="always")
def _step(s, lab, e, r, ei, ej, ptr, nbr, eid, lo, mark, queue, stamp):
    """One Algorithm-1 update of connection ``e`` with log-odds threshold ``r``, in place.

    ``lab`` (2n,) holds the canonical object label (smallest member) of every segment under
    ``s`` in ``lab[:n]`` and each object's size at ``lab[n + label]``, both kept up to date.
    When the connection is off and ``i``, ``j`` already share an object, ``P = p_ij`` without a
    search. Otherwise U and V are collected by BFS (or, for large objects, by scanning the
    labels) and the log-odds are summed over *sorted* U x sorted V, so the result is a function
    of ``(s, e, r)`` alone whichever way U and V were found. ``mark`` holds visit stamps;
    ``stamp`` and ``stamp + 1`` must be unused values in it.
    """
    n = mark.shape[0]
    i = ei[e]
    j = ej[e]
    was_on = s[e]
    s[e] = False  # line 3: h-hat
    if not was_on:
        li = lab[i]
        lj = lab[j]
        if li == lj:
            s[e] = lo[i, j] > r  # indirectly connected: only the pair's own probability
            return
        n_u = lab[n + li]
        tail = n_u + lab[n + lj]
        if 4 * tail >= n:  # large objects: a scan of the labels gives U and V sorted
            a = 0
            b = n_u
            for v in range(n):
                if lab[v] == li:
                    queue[a] = v
                    a += 1
                elif lab[v] == lj:
                    queue[b] = v
                    b += 1
        else:  # lines 4-5 by BFS over enabled direct connections
            _bfs(s, i, -1, ptr, nbr, eid, mark, queue, 0, stamp)
            _bfs(s, j, -1, ptr, nbr, eid, mark, queue, n_u, stamp + 1)
            _sort_small(queue, 0, n_u)
            _sort_small(queue, n_u, tail)
    else:
        # Line 4: U = the object of i in h-hat; reaching j means c_ij = 1 in h-hat, so
        # U = {i}, V = {j} and the objects do not change either way.
        n_u = _bfs(s, i, j, ptr, nbr, eid, mark, queue, 0, stamp)
        if n_u < 0:
            s[e] = lo[i, j] > r
            return
        tail = _bfs(s, j, -1, ptr, nbr, eid, mark, queue, n_u, stamp + 1)  # line 5
        if 4 * tail >= n:
            a = 0
            b = n_u
            for v in range(n):
                if mark[v] == stamp:
                    queue[a] = v
                    a += 1
                elif mark[v] == stamp + 1:
                    queue[b] = v
                    b += 1
        else:
            _sort_small(queue, 0, n_u)
            _sort_small(queue, n_u, tail)
    # Lines 6-8 in log space: S = log P(h|d=1) - log P(h|d=0) = sum of log-odds over U x V.
    total = 0.0
    for a in range(n_u):
        row = queue[a]
        for b in range(n_u, tail):
            total += lo[row, queue[b]]
    now_on = total > r  # line 9: P(d=1|h-hat) > q  <=>  S > logit(q)
    s[e] = now_on
    if now_on and not was_on:  # U and V merge
        low = min(queue[0], queue[n_u])
        for a in range(tail):
            lab[queue[a]] = low
        lab[n + low] = tail
    elif was_on and not now_on:  # the object splits into U and V
        for a in range(n_u):
            lab[queue[a]] = queue[0]
        for b in range(n_u, tail):
            lab[queue[b]] = queue[n_u]
        lab[n + queue[0]] = n_u
        lab[n + queue[n_u]] = tail - n_u


@njit(cache=True)
def _labels_of(s, ei, ej, lab):
    """Fill ``lab[:n]`` with the canonical object labels of state ``s``, ``lab[n:]`` with sizes.

    ``lab`` has length 2n; the size of the object labelled ``l`` is ``lab[n + l]``.
    """
    n = lab.shape[0] // 2
    for v in range(n):
        lab[v] = v
    for e in range(s.shape[0]):
        if s[e]:
            a = ei[e]
            while lab[a] != a:
                a = lab[a]
            b = ej[e]
            while lab[b] != b:
                b = lab[b]
            if a < b:
                lab[b] = a
            elif b < a:
                lab[a] = b
    for v in range(n):
        root = v
        while lab[root] != root:
            root = lab[root]
        lab[v] = root
    for v in range(n):
        lab[n + v] = 0
    for v in range(n):
        lab[n + lab[v]] += 1


@njit(cache=True)
def _chain(start, w, r, ei, ej, ptr, nbr, eid, lo, out):
    """Run ``len(w)`` steps from ``start``; ``out[t]`` is the state after step ``t + 1``."""
    n = ptr.shape[0] - 1
    mark = np.zeros(n, dtype=np.int64)
    queue = np.empty(n, dtype=np.int64)
    lab = np.empty(2 * n, dtype=np.int64)
    s = start.copy()
    _labels_of(s, ei, ej, lab)
    stamp = 1
    for t in range(w.shape[0]):
        _step(s, lab, w[t], r[t], ei, ej, ptr, nbr, eid, lo, mark, queue, stamp)
        stamp += 2
        out[t] = s
    return s


@njit(cache=True)
def _chain_values(start, w, r, ei, ej, ptr, nbr, eid, lo, values):
    """Run ``len(w)`` steps from ``start`` recording only the new value of each picked connection.

    The state after step ``t + 1`` is the state before it with ``s[w[t]] = values[t]``, so the
    whole trajectory is recoverable with :func:`_replay` at 1 byte per step. Returns the final
    state.
    """
    n = ptr.shape[0] - 1
    mark = np.zeros(n, dtype=np.int64)
    queue = np.empty(n, dtype=np.int64)
    lab = np.empty(2 * n, dtype=np.int64)
    s = start.copy()
    _labels_of(s, ei, ej, lab)
    stamp = 1
    for t in range(w.shape[0]):
        _step(s, lab, w[t], r[t], ei, ej, ptr, nbr, eid, lo, mark, queue, stamp)
        stamp += 2
        values[t] = s[w[t]]
    return s


@njit(cache=True)
def _replay(start, w, values, index):
    """States at positions ``index`` (ascending; 0 = ``start``) of a :func:`_chain_values` run."""
    out = np.empty((index.shape[0], start.shape[0]), dtype=np.bool_)
    s = start.copy()
    t = 0
    for k in range(index.shape[0]):
        while t < index[k]:
            s[w[t]] = values[t]
            t += 1
        out[k] = s
    return out


@njit(cache=True)
def _advance_row(s, lab, w, r, ei, ej, ptr, nbr, eid, lo, mark, queue, stamp):
    """Apply the steps ``w, r`` to one state ``s`` (and its labels) in place.

    ``mark`` entries below ``stamp`` are free; returns the next free stamp.
    """
    for t in range(w.shape[0]):
        _step(s, lab, w[t], r[t], ei, ej, ptr, nbr, eid, lo, mark, queue, stamp)
        stamp += 2
    return stamp


@njit(cache=True)
def _advance(states, labs, w, r, ei, ej, ptr, nbr, eid, lo):
    """Apply the steps ``w, r`` to every row of ``states`` (and its labels) in place."""
    n = ptr.shape[0] - 1
    mark = np.zeros(n, dtype=np.int64)
    queue = np.empty(n, dtype=np.int64)
    stamp = 1
    for m in range(states.shape[0]):
        stamp = _advance_row(
            states[m], labs[m], w, r, ei, ej, ptr, nbr, eid, lo, mark, queue, stamp
        )


@njit(cache=True, parallel=True)
def _advance_parallel(states, labs, w, r, ei, ej, ptr, nbr, eid, lo):
    """Like :func:`_advance`, with the rows split over threads (scratch arrays per row)."""
    n = ptr.shape[0] - 1
    for m in prange(states.shape[0]):
        mark = np.zeros(n, dtype=np.int64)
        queue = np.empty(n, dtype=np.int64)
        _advance_row(states[m], labs[m], w, r, ei, ej, ptr, nbr, eid, lo, mark, queue, 1)


@njit(cache=True)
def _all_labels(states, ei, ej, n):
    """(M, 2n) labels and object sizes (see :func:`_labels_of`) of every state row."""
    out = np.empty((states.shape[0], 2 * n), dtype=np.int64)
    for m in range(states.shape[0]):
        _labels_of(states[m], ei, ej, out[m])
    return out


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
def _dedupe(states, labs, mult, first):
    """Merge identical rows of ``states``; multiplicities add, ``first`` keeps the minimum.

    ``labs`` (the rows' object labels, a function of the row) follows its row. Returns
    ``(states, labs, mult, first)`` with distinct rows in order of first appearance.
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
    out_l = np.empty((n_keep, labs.shape[1]), dtype=np.int64)
    out_m = np.empty(n_keep, dtype=np.int64)
    out_f = np.empty(n_keep, dtype=np.int64)
    c = 0
    for m in range(m_count):
        if keep[m]:
            out_s[c] = states[m]
            out_l[c] = labs[m]
            out_m[c] = new_mult[m]
            out_f[c] = new_first[m]
            c += 1
    return out_s, out_l, out_m, out_f


@njit(cache=True)
def _labels(delta, ei, ej, n):
    """Canonical object labels (smallest segment index of the object) for every state row."""
    return np.ascontiguousarray(_all_labels(delta, ei, ej, n)[:, :n])


@njit(cache=True)
def _cftp_run(states, mult, first, w, r, ei, ej, ptr, nbr, eid, lo, chunk, parallel):
    """Run all distinct ``states`` through the steps ``w, r``, merging chains that meet.

    Chains that have met stay together (the update is a function of ``(state, w, q)``), so each
    distinct state is simulated once; duplicates are merged every ``chunk`` steps. With
    ``parallel``, the distinct chains of a chunk are split over threads while at least
    ``_MIN_PARALLEL_CHAINS`` remain (each row's result does not depend on the split).

    Returns:
        ``(states, mult, first, work)``: the distinct final states, how many start states
        reached each, the smallest start index reaching each, and the chain-steps simulated.
    """
    labs = _all_labels(states, ei, ej, ptr.shape[0] - 1)
    total = w.shape[0]
    work = 0
    t = 0
    while t < total:
        stop = min(t + chunk, total)
        if states.shape[0] == 1:
            stop = total
        if parallel and states.shape[0] >= _MIN_PARALLEL_CHAINS:
            _advance_parallel(states, labs, w[t:stop], r[t:stop], ei, ej, ptr, nbr, eid, lo)
        else:
            _advance(states, labs, w[t:stop], r[t:stop], ei, ej, ptr, nbr, eid, lo)
        work += states.shape[0] * (stop - t)
        t = stop
        if states.shape[0] > 1:
            states, labs, mult, first = _dedupe(states, labs, mult, first)
    return states, mult, first, work


@njit(cache=True)
def _geyer_tau(acov):
    """Geyer initial monotone sequence: integrated autocorrelation time of each row of ``acov``.

    ``acov[k, t]`` is the lag-``t`` autocovariance of series ``k`` (``acov[k, 0] > 0``). Pair sums
    ``G_m = rho_2m + rho_2m+1`` are summed while positive and forced non-increasing;
    ``tau = -1 + 2 sum_m G_m``.
    """
    out = np.empty(acov.shape[0], dtype=np.float64)
    n_pairs = acov.shape[1] // 2
    for k in range(acov.shape[0]):
        var = acov[k, 0]
        total = 0.0
        prev = np.inf
        for m in range(n_pairs):
            pair = (acov[k, 2 * m] + acov[k, 2 * m + 1]) / var
            if pair <= 0.0:
                break
            if pair > prev:
                pair = prev
            total += pair
            prev = pair
        out[k] = -1.0 + 2.0 * total
    return out


@njit(cache=True)
def _object_keys(rows, z1, z2):
    """Objects of each label row as (row, label, hash1, hash2), one entry per object.

    ``rows`` (R, m) holds labels in ``0..m-1`` (``len(z1) == m``); an object's hashes are the
    wrapping sums of its members' random keys (``z1[member position]``, ``z2[...]``), so equal
    member sets get equal hashes in every row.
    """
    n_rows, m = rows.shape
    n_labels = z1.shape[0]
    acc1 = np.zeros(n_labels, dtype=np.uint64)
    acc2 = np.zeros(n_labels, dtype=np.uint64)
    seen = np.zeros(n_labels, dtype=np.bool_)
    out_row = np.empty(n_rows * m, dtype=np.int64)
    out_label = np.empty(n_rows * m, dtype=np.int64)
    out_h = np.empty((n_rows * m, 2), dtype=np.uint64)
    c = 0
    for r in range(n_rows):
        for a in range(m):
            lab = rows[r, a]
            acc1[lab] += z1[a]
            acc2[lab] += z2[a]
        for a in range(m):
            lab = rows[r, a]
            if not seen[lab]:
                seen[lab] = True
                out_row[c] = r
                out_label[c] = lab
                out_h[c, 0] = acc1[lab]
                out_h[c, 1] = acc2[lab]
                c += 1
        for a in range(m):
            lab = rows[r, a]
            acc1[lab] = 0
            acc2[lab] = 0
            seen[lab] = False
    return out_row[:c], out_label[:c], out_h[:c]
