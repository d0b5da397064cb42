"""Private numba kernels of the Swendsen-Wang-cut sampler of the partition law.

They work on a prepared group (see :mod:`sampler.graph`): segments ``0..m-1``, the CSR adjacency
(``ptr``, ``nbr``, ``eid``) of the candidate connections, the log-odds matrix ``lo`` and per
connection the bond probability ``q`` and ``l1q = log(1 - q)``.

A state is a vector ``obj`` (m,) of object ids in ``0..m-1`` with ``size[id]`` the number of
segments holding it (ids are bookkeeping only: :func:`_canonical_row` turns a row into the labels
the rest of the sampler uses, the smallest member of each object). Random numbers are never drawn
here: one step receives the picked segment ``v``, a 64-bit ``key`` from which the bond of
connection ``e`` is drawn as ``splitmix64(key, e) < q_e`` (so the same ``(state, v, key, u)``
always gives the same move, whatever order the bonds are looked at in; the acceptance uniform is
``splitmix64(key, E)``) and the uniform ``u`` of the label proposal. :func:`_options` can take
the bonds from an explicit mask instead, which is how the tests enumerate a step's exact
transition probabilities (:func:`_move_options`).

The public, validating wrappers are in :mod:`sampler.partition`.
"""

from __future__ import annotations

import numpy as np
from numba import njit

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)


@njit(cache=True, inline="always")
def _bond_uniform(key, e):
    """A uniform in [0, 1) from ``key`` and connection ``e`` (the splitmix64 finaliser)."""
    x = key + np.uint64(e + 1) * _GOLDEN
    x = (x ^ (x >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    x = (x ^ (x >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    x = x ^ (x >> np.uint64(31))
    return float(x >> np.uint64(11)) * (1.0 / 9007199254740992.0)


@njit(cache=True)
def _options(
    obj,
    size,
    v,
    key,
    mask,
    use_mask,
    ptr,
    nbr,
    eid,
    q,
    l1q,
    lo,
    mark,
    stamp,
    queue,
    cand,
    logw,
    acc,
    cut,
    adj,
    picks,
):
    """One SW-cut proposal from segment ``v``: the moved cluster and its label choices.

    Fills ``queue[:n0]`` with the cluster V0 (the bond component of ``v`` inside its object) and
    ``cand[:n_cand]`` / ``logw[:n_cand]`` with the objects V0 may join (ids; ``-1`` = V0 alone)
    and their log weights ``log pi(X) + log q_cut(X)`` relative to "V0 alone". ``mark`` entries
    ``stamp`` and ``stamp + 1`` must be unused. When the rest of V0's object would not be
    connected, returns ``n_cand = 0`` (the step keeps the state). Edges with exactly one end in
    V0 get ``picks[e] += 1`` when the move is not blocked (their indicator is re-decided).

    Returns:
        ``(n0, n_cand)``.
    """
    m = obj.shape[0]
    lab = obj[v]
    queue[0] = v
    mark[v] = stamp
    head = 0
    tail = 1
    while head < tail:  # V0: bonds drawn inside the object of v only
        x = queue[head]
        head += 1
        for k in range(ptr[x], ptr[x + 1]):
            y = nbr[k]
            if obj[y] == lab and mark[y] != stamp:
                e = eid[k]
                if use_mask:
                    on = mask[e]
                else:
                    on = _bond_uniform(key, e) < q[e]
                if on:
                    mark[y] = stamp
                    queue[tail] = y
                    tail += 1
    n0 = tail
    n_rest = size[lab] - n0
    if n_rest > 0:  # the rest of the object must stay connected in the candidate graph
        root = -1
        for a in range(n0):
            x = queue[a]
            for k in range(ptr[x], ptr[x + 1]):
                y = nbr[k]
                if obj[y] == lab and mark[y] != stamp:
                    root = y
                    break
            if root >= 0:
                break
        mark[root] = stamp + 1
        queue[n0] = root
        head = n0
        tail = n0 + 1
        while head < tail:
            x = queue[head]
            head += 1
            for k in range(ptr[x], ptr[x + 1]):
                y = nbr[k]
                if obj[y] == lab and mark[y] != stamp and mark[y] != stamp + 1:
                    mark[y] = stamp + 1
                    queue[tail] = y
                    tail += 1
        if tail - n0 != n_rest:
            return n0, 0
    for x in range(m):
        acc[x] = 0.0
    for a in range(n0):  # log pi(V0 joins object k) - log pi(V0 alone) = sum over V0 x A_k
        u = queue[a]
        for x in range(m):
            if mark[x] != stamp:
                acc[obj[x]] += lo[u, x]
    n_cand = 0
    for a in range(n0):  # the objects next to V0 and the cut to each
        x = queue[a]
        for k in range(ptr[x], ptr[x + 1]):
            y = nbr[k]
            if mark[y] != stamp:
                b = obj[y]
                if adj[b] != stamp:
                    adj[b] = stamp
                    cand[n_cand] = b
                    cut[b] = 0.0
                    n_cand += 1
                cut[b] += l1q[eid[k]]
                picks[eid[k]] += 1
    for c in range(n_cand):
        logw[c] = acc[cand[c]] + cut[cand[c]]
    cand[n_cand] = -1
    logw[n_cand] = 0.0
    return n0, n_cand + 1


@njit(cache=True, inline="always")
def _choose_other(logw, n_cand, current, u, a):
    """Metropolised Gibbs (Liu 1996): propose an option other than ``current`` with probability
    ``w / (W - w_current)``, accept it when ``a < (W - w_current) / (W - w_proposed)``.

    Returns the option drawn (``current`` when the proposal is refused or there is none).
    """
    if n_cand < 2:
        return current
    top = logw[0]
    for c in range(1, n_cand):
        if logw[c] > top:
            top = logw[c]
    rest = 0.0  # W - w(current), summed rather than subtracted (no cancellation)
    for c in range(n_cand):
        if c != current:
            rest += np.exp(logw[c] - top)
    if rest <= 0.0:
        return current
    threshold = u * rest
    run = 0.0
    pick = -1
    last = -1
    for c in range(n_cand):
        if c == current:
            continue
        last = c
        run += np.exp(logw[c] - top)
        if threshold < run:
            pick = c
            break
    if pick < 0:
        pick = last
    without = 0.0  # W - w(pick)
    for c in range(n_cand):
        if c != pick:
            without += np.exp(logw[c] - top)
    if a * without < rest:
        return pick
    return current


@njit(cache=True, inline="always")
def _current(cand, n_cand, lab, size, n0):
    """Index of the option that keeps the state: the rest of V0's object, or "alone"."""
    if size[lab] > n0:
        for c in range(n_cand - 1):
            if cand[c] == lab:
                return c
    return n_cand - 1


@njit(cache=True, inline="always")
def _pick(logw, cand, n_cand, lab, size, n0, key, u, n_edges):
    """The option a step takes: Metropolised Gibbs, the acceptance uniform from ``key``."""
    current = _current(cand, n_cand, lab, size, n0)
    return _choose_other(logw, n_cand, current, u, _bond_uniform(key, n_edges))


@njit(cache=True, inline="always")
def _apply(obj, size, queue, n0, lab, target):
    """Move V0 (``queue[:n0]``, now in object ``lab``) to ``target`` (-1: alone).

    Returns the id V0 now holds, or -1 when nothing changed.
    """
    if target == -1:
        if size[lab] == n0:
            return -1
        target = 0
        while size[target] != 0:
            target += 1
    elif target == lab:
        return -1
    for a in range(n0):
        obj[queue[a]] = target
    size[target] += n0
    size[lab] -= n0
    return target


@njit(cache=True)
def _sizes(obj):
    size = np.zeros(obj.shape[0], dtype=np.int64)
    for v in range(obj.shape[0]):
        size[obj[v]] += 1
    return size


@njit(cache=True)
def _run(obj, vs, keys, us, ptr, nbr, eid, q, l1q, lo, picks, log_ptr, log_v, log_to, pos):
    """Run ``len(vs)`` SW-cut steps on ``obj`` in place, logging every move.

    Step ``t`` appends the moved segments to ``log_v[log_ptr[t]:log_ptr[t + 1]]`` and the id they
    took to ``log_to[t]`` (nothing moved: an empty range). ``log_v`` grows as needed; ``pos`` is
    its used length on entry. Returns ``(log_v, pos)``.
    """
    m = obj.shape[0]
    size = _sizes(obj)
    mark = np.zeros(m, dtype=np.int64)
    adj = np.zeros(m, dtype=np.int64)
    queue = np.empty(m, dtype=np.int64)
    cand = np.empty(m + 1, dtype=np.int64)
    logw = np.empty(m + 1, dtype=np.float64)
    acc = np.empty(m, dtype=np.float64)
    cut = np.empty(m, dtype=np.float64)
    mask = np.zeros(1, dtype=np.bool_)
    stamp = 1
    for t in range(vs.shape[0]):
        v = vs[t]
        lab = obj[v]
        n0, n_cand = _options(
            obj,
            size,
            v,
            keys[t],
            mask,
            False,
            ptr,
            nbr,
            eid,
            q,
            l1q,
            lo,
            mark,
            stamp,
            queue,
            cand,
            logw,
            acc,
            cut,
            adj,
            picks,
        )
        stamp += 2
        log_ptr[t] = pos
        log_to[t] = -1
        if n_cand == 0:
            continue
        c = _pick(logw, cand, n_cand, lab, size, n0, keys[t], us[t], q.shape[0])
        moved = _apply(obj, size, queue, n0, lab, cand[c])
        if moved < 0:
            continue
        if pos + n0 > log_v.shape[0]:
            grown = np.empty(2 * log_v.shape[0] + n0, dtype=log_v.dtype)
            grown[:pos] = log_v[:pos]
            log_v = grown
        for a in range(n0):
            log_v[pos + a] = queue[a]
        pos += n0
        log_to[t] = moved
    log_ptr[vs.shape[0]] = pos
    return log_v, pos


@njit(cache=True)
def _canonical_row(obj, out):
    """Labels of one id row: every segment labelled by the smallest member of its object."""
    m = obj.shape[0]
    low = np.full(m, m, dtype=np.int64)
    for v in range(m):
        if v < low[obj[v]]:
            low[obj[v]] = v
    for v in range(m):
        out[v] = low[obj[v]]


@njit(cache=True)
def _replay(obj0, log_ptr, log_v, log_to, index, ei, ej):
    """Canonical labels and connection indicators at positions ``index`` (ascending; 0 = the
    start) of a logged run: ``(labels (K, m), delta (K, E))``."""
    m = obj0.shape[0]
    labels = np.empty((index.shape[0], m), dtype=np.int64)
    delta = np.empty((index.shape[0], ei.shape[0]), dtype=np.bool_)
    obj = obj0.copy()
    t = 0
    for k in range(index.shape[0]):
        while t < index[k]:
            for a in range(log_ptr[t], log_ptr[t + 1]):
                obj[log_v[a]] = log_to[t]
            t += 1
        _canonical_row(obj, labels[k])
        for e in range(ei.shape[0]):
            delta[k, e] = labels[k, ei[e]] == labels[k, ej[e]]
    return labels, delta


@njit(cache=True)
def _move_options(obj, v, mask, ptr, nbr, eid, q, l1q, lo):
    """The moved cluster and the label options of one step with the bonds given by ``mask``.

    Returns ``(cluster, targets, probabilities, states)``: ``targets`` as in :func:`_options`
    (empty when the move is blocked), the probability that the step ends in each (Metropolised
    Gibbs: proposal times acceptance; the option that keeps the state takes the rest) and
    ``states`` (n_cand, m) the canonical labels after each.
    """
    m = obj.shape[0]
    size = _sizes(obj)
    mark = np.zeros(m, dtype=np.int64)
    adj = np.zeros(m, dtype=np.int64)
    queue = np.empty(m, dtype=np.int64)
    cand = np.empty(m + 1, dtype=np.int64)
    logw = np.empty(m + 1, dtype=np.float64)
    acc = np.empty(m, dtype=np.float64)
    cut = np.empty(m, dtype=np.float64)
    picks = np.zeros(eid.shape[0], dtype=np.int64)
    n0, n_cand = _options(
        obj,
        size,
        v,
        np.uint64(0),
        mask,
        True,
        ptr,
        nbr,
        eid,
        q,
        l1q,
        lo,
        mark,
        1,
        queue,
        cand,
        logw,
        acc,
        cut,
        adj,
        picks,
    )
    prob = np.zeros(n_cand, dtype=np.float64)
    states = np.empty((n_cand, m), dtype=np.int64)
    lab = obj[v]
    if n_cand:
        current = _current(cand, n_cand, lab, size, n0)
        top = logw[:n_cand].max()
        w = np.exp(logw[:n_cand] - top)
        rest = w.sum() - w[current]
        for c in range(n_cand):
            if c != current and rest > 0.0:
                without = w.sum() - w[c]
                prob[c] = w[c] / rest * min(1.0, rest / without)
        prob[current] = 1.0 - (prob.sum() - prob[current])
    for c in range(n_cand):
        trial = obj.copy()
        trial_size = size.copy()
        _apply(trial, trial_size, queue, n0, lab, cand[c])
        _canonical_row(trial, states[c])
    return queue[:n0].copy(), cand[:n_cand].copy(), prob, states


@njit(cache=True)
def _steps(
    obj,
    size,
    vs,
    keys,
    us,
    ptr,
    nbr,
    eid,
    q,
    l1q,
    lo,
    picks,
    mark,
    adj,
    queue,
    cand,
    logw,
    acc,
    cut,
    stamp,
):
    """Apply the steps ``vs, keys, us`` to ``obj`` / ``size`` in place without logging;
    returns the next free stamp."""
    mask = np.zeros(1, dtype=np.bool_)
    for t in range(vs.shape[0]):
        v = vs[t]
        lab = obj[v]
        n0, n_cand = _options(
            obj,
            size,
            v,
            keys[t],
            mask,
            False,
            ptr,
            nbr,
            eid,
            q,
            l1q,
            lo,
            mark,
            stamp,
            queue,
            cand,
            logw,
            acc,
            cut,
            adj,
            picks,
        )
        stamp += 2
        if n_cand:
            c = _pick(logw, cand, n_cand, lab, size, n0, keys[t], us[t], q.shape[0])
            _apply(obj, size, queue, n0, lab, cand[c])
    return stamp


@njit(cache=True)
def _coupled_burn_in(a, b, vs, keys, us, block, ptr, nbr, eid, q, l1q, lo):
    """Run the chains ``a`` and ``b`` (object ids, in place) with the same random numbers,
    comparing their compositions every ``block`` steps.

    Returns the steps taken when they first agree at a check, or -1 when they have not met
    after ``len(vs)`` steps.
    """
    m = ptr.shape[0] - 1
    size_a = _sizes(a)
    size_b = _sizes(b)
    mark_a = np.zeros(m, dtype=np.int64)
    mark_b = np.zeros(m, dtype=np.int64)
    adj_a = np.zeros(m, dtype=np.int64)
    adj_b = np.zeros(m, dtype=np.int64)
    queue = np.empty(m, dtype=np.int64)
    cand = np.empty(m + 1, dtype=np.int64)
    logw = np.empty(m + 1, dtype=np.float64)
    acc = np.empty(m, dtype=np.float64)
    cut = np.empty(m, dtype=np.float64)
    picks = np.zeros(eid.shape[0], dtype=np.int64)
    la = np.empty(m, dtype=np.int64)
    lb = np.empty(m, dtype=np.int64)
    stamp_a = 1
    stamp_b = 1
    t = 0
    while t < vs.shape[0]:
        stop = min(t + block, vs.shape[0])
        stamp_a = _steps(
            a,
            size_a,
            vs[t:stop],
            keys[t:stop],
            us[t:stop],
            ptr,
            nbr,
            eid,
            q,
            l1q,
            lo,
            picks,
            mark_a,
            adj_a,
            queue,
            cand,
            logw,
            acc,
            cut,
            stamp_a,
        )
        stamp_b = _steps(
            b,
            size_b,
            vs[t:stop],
            keys[t:stop],
            us[t:stop],
            ptr,
            nbr,
            eid,
            q,
            l1q,
            lo,
            picks,
            mark_b,
            adj_b,
            queue,
            cand,
            logw,
            acc,
            cut,
            stamp_b,
        )
        t = stop
        _canonical_row(a, la)
        _canonical_row(b, lb)
        same = True
        for v in range(m):
            if la[v] != lb[v]:
                same = False
                break
        if same:
            return t
    return -1
