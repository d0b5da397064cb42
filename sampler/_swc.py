"""Private numba kernels of the Swendsen-Wang-cut sampler of the partition law.

They work on a prepared group (see :mod:`sampler.graph`): segments ``0..m-1``, the CSR adjacency
(``ptr``, ``nbr``, ``eid``) of the candidate connections, the log-odds matrix ``lo`` and per
connection the bond probability ``q`` and ``l1q = log(1 - q)``.

A chain's state is one int64 array ``st`` of shape ``(_ROWS, m + 1)`` (:func:`_new_state`):
``st[_OBJ]`` the object id of every segment (ids ``0..m-1`` are bookkeeping only:
:func:`_canonical_row` turns them into the labels the rest of the sampler uses, the smallest
member of each object), ``st[_SIZE]`` the segments holding each id, ``st[_HEAD]`` /
``st[_NEXT]`` / ``st[_PREV]`` every object's members as a doubly linked list (so a move's
weights cost the sizes of the objects next to the moved cluster, not the whole group),
``st[_MARK]`` / ``st[_ADJ]`` visit stamps (``st[_MARK, m]`` the next free stamp),
``st[_QUEUE]`` the moved cluster and ``st[_CAND]`` the option ids of the last step. ``fl`` (3,
m + 1) float64 holds the option log weights and the per-object cut sums.

Random numbers are never drawn here: one step receives the picked segment ``v``, a 64-bit
``key`` from which the bond of connection ``e`` is drawn as ``splitmix64(key, e) < q_e`` (so
the same ``(state, v, key, u)`` always gives the same move, whatever order the bonds are looked
at in; the acceptance uniform is ``splitmix64(key, E)`` and the choice between the two bond
sets ``splitmix64(key, E + 1)``) and the uniform ``u`` of the label proposal. :func:`_options`
can take the bonds from an explicit mask instead, which is how the tests enumerate a step's
exact transition probabilities (:func:`_move_options`).

The public, validating wrappers are in :mod:`sampler.partition`.
"""

from __future__ import annotations

import numpy as np
from numba import njit

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)

_OBJ, _SIZE, _HEAD, _NEXT, _PREV, _MARK, _ADJ, _QUEUE, _CAND = range(9)
_ROWS = 9
_LOGW, _CUT = 0, 1


@njit(cache=True, inline="always")
def _bond_uniform(key, e):
    """A uniform in [0, 1) from ``key`` and connection ``e`` (the splitmix64 finaliser)."""
    x = key + np.uint64(e + 1) * _GOLDEN
    x = (x ^ (x >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    x = (x ^ (x >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    x = x ^ (x >> np.uint64(31))
    return float(x >> np.uint64(11)) * (1.0 / 9007199254740992.0)


@njit(cache=True, inline="always")
def _bond_row(key, n_edges, mix):
    """The bond set of a step: 1 (the small-cluster bonds) when ``splitmix64(key, E + 1) <
    mix``, else 0."""
    return 1 if _bond_uniform(key, n_edges + 1) < mix else 0


@njit(cache=True, inline="always")
def _link(st, x, b):
    """Put segment ``x`` at the head of object ``b``'s member list."""
    head = st[_HEAD, b]
    st[_OBJ, x] = b
    st[_PREV, x] = -1
    st[_NEXT, x] = head
    if head >= 0:
        st[_PREV, head] = x
    st[_HEAD, b] = x
    st[_SIZE, b] += 1


@njit(cache=True, inline="always")
def _unlink(st, x):
    """Take segment ``x`` out of its object's member list."""
    b = st[_OBJ, x]
    before = st[_PREV, x]
    after = st[_NEXT, x]
    if before >= 0:
        st[_NEXT, before] = after
    else:
        st[_HEAD, b] = after
    if after >= 0:
        st[_PREV, after] = before
    st[_SIZE, b] -= 1


@njit(cache=True)
def _new_state(obj):
    """The state array of a chain at the object ids ``obj`` (m,)."""
    m = obj.shape[0]
    st = np.zeros((_ROWS, m + 1), dtype=np.int64)
    st[_HEAD, :] = -1
    st[_MARK, m] = 1
    for x in range(m - 1, -1, -1):  # lists in ascending order
        _link(st, x, obj[x])
    return st


@njit(cache=True, inline="always")
def _options(st, fl, v, key, mask, use_mask, ptr, nbr, eid, qs, l1qs, row, lo, picks):
    """One SW-cut proposal from segment ``v`` with the bonds ``qs[row]``: the moved cluster and
    its label choices.

    Fills ``st[_QUEUE, :n0]`` with the cluster V0 (the bond component of ``v`` inside its
    object) and ``st[_CAND, :n_cand]`` / ``fl[_LOGW, :n_cand]`` with the objects V0 may join
    (ids; ``-1`` = V0 alone) and their log weights ``log pi(X) + log q_cut(X)`` relative to "V0
    alone". When the rest of V0's object would not be connected, returns ``n_cand = 0`` (the
    step keeps the state). Edges with exactly one end in V0 get ``picks[e] += 1`` when the move
    is not blocked (their indicator is re-decided). (The state is indexed in two dimensions
    throughout: a row view per access would cost a reference count each, most of a step.)

    Returns:
        ``(n0, n_cand)``.
    """
    m = ptr.shape[0] - 1
    stamp = st[_MARK, m]
    st[_MARK, m] = stamp + 2
    lab = st[_OBJ, v]
    st[_QUEUE, 0] = v
    st[_MARK, v] = stamp
    head = 0
    tail = 1
    while head < tail:  # V0: bonds drawn inside the object of v only
        x = st[_QUEUE, head]
        head += 1
        for k in range(ptr[x], ptr[x + 1]):
            y = nbr[k]
            if st[_OBJ, y] == lab and st[_MARK, y] != stamp:
                e = eid[k]
                if use_mask:
                    on = mask[e]
                else:
                    on = _bond_uniform(key, e) < qs[row, e]
                if on:
                    st[_MARK, y] = stamp
                    st[_QUEUE, tail] = y
                    tail += 1
    n0 = tail
    n_rest = st[_SIZE, lab] - n0
    if n_rest > 0:  # the rest of the object must stay connected in the candidate graph
        root = -1
        for a in range(n0):
            x = st[_QUEUE, a]
            for k in range(ptr[x], ptr[x + 1]):
                y = nbr[k]
                if st[_OBJ, y] == lab and st[_MARK, y] != stamp:
                    root = y
                    break
            if root >= 0:
                break
        st[_MARK, root] = stamp + 1
        st[_QUEUE, n0] = root
        head = n0
        tail = n0 + 1
        while head < tail:
            x = st[_QUEUE, head]
            head += 1
            for k in range(ptr[x], ptr[x + 1]):
                y = nbr[k]
                if st[_OBJ, y] == lab and st[_MARK, y] < stamp:
                    st[_MARK, y] = stamp + 1
                    st[_QUEUE, tail] = y
                    tail += 1
        if tail - n0 != n_rest:
            return n0, 0
    n_cand = 0
    for a in range(n0):  # the objects next to V0 and the cut to each
        x = st[_QUEUE, a]
        for k in range(ptr[x], ptr[x + 1]):
            y = nbr[k]
            if st[_MARK, y] != stamp:
                b = st[_OBJ, y]
                if st[_ADJ, b] != stamp:
                    st[_ADJ, b] = stamp
                    st[_CAND, n_cand] = b
                    fl[_CUT, b] = 0.0
                    n_cand += 1
                fl[_CUT, b] += l1qs[row, eid[k]]
                picks[eid[k]] += 1
    for c in range(n_cand):  # log pi(V0 joins b) - log pi(V0 alone) = sum over V0 x (b - V0)
        b = st[_CAND, c]
        total = 0.0
        x = st[_HEAD, b]
        while x >= 0:
            if st[_MARK, x] != stamp:
                for a in range(n0):
                    total += lo[x, st[_QUEUE, a]]
            x = st[_NEXT, x]
        fl[_LOGW, c] = total + fl[_CUT, b]
    st[_CAND, n_cand] = -1
    fl[_LOGW, n_cand] = 0.0
    return n0, n_cand + 1


@njit(cache=True, inline="always")
def _choose_other(fl, n_cand, current, u, a):
    """Metropolised Gibbs (Liu 1996): propose an option other than ``current`` with probability
    ``w / (W - w_current)``, accept it when ``a < (W - w_current) / (W - w_proposed)``.

    Overwrites ``fl[_LOGW, :n_cand]`` with the weights relative to the largest. Returns the option
    drawn (``current`` when the proposal is refused or there is none).
    """
    if n_cand < 2:
        return current
    top = fl[_LOGW, 0]
    for c in range(1, n_cand):
        if fl[_LOGW, c] > top:
            top = fl[_LOGW, c]
    rest = 0.0  # W - w(current), summed rather than subtracted (no cancellation)
    for c in range(n_cand):
        fl[_LOGW, c] = np.exp(fl[_LOGW, c] - top)
        if c != current:
            rest += fl[_LOGW, c]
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
        run += fl[_LOGW, c]
        if threshold < run:
            pick = c
            break
    if pick < 0:
        pick = last
    without = 0.0  # W - w(pick)
    for c in range(n_cand):
        if c != pick:
            without += fl[_LOGW, c]
    if a * without < rest:
        return pick
    return current


@njit(cache=True, inline="always")
def _current(st, n_cand, lab, n0):
    """Index of the option that keeps the state: the rest of V0's object, or "alone"."""
    if st[_SIZE, lab] > n0:
        for c in range(n_cand - 1):
            if st[_CAND, c] == lab:
                return c
    return n_cand - 1


@njit(cache=True, inline="always")
def _apply(st, n0, lab, target):
    """Move V0 (``st[_QUEUE, :n0]``, now in object ``lab``) to ``target`` (-1: alone).

    Returns the id V0 now holds, or -1 when nothing changed.
    """
    if target == -1:
        if st[_SIZE, lab] == n0:
            return -1
        target = 0
        while st[_SIZE, target] != 0:
            target += 1
    elif target == lab:
        return -1
    for a in range(n0):
        x = st[_QUEUE, a]
        _unlink(st, x)
        _link(st, x, target)
    return target


@njit(cache=True)
def _advance(st, fl, vs, keys, us, ptr, nbr, eid, qs, l1qs, mix, lo, picks, log):
    """Run ``len(vs)`` SW-cut steps on the state ``st`` in place.

    Each step uses the bond set ``qs[1]`` (with its ``l1qs[1]``) when ``splitmix64(key, E + 1)
    < mix``, else ``qs[0]``: a mixture of two kernels, each in detailed balance with the law,
    chosen independently of the state. With ``log = (log_ptr, log_v, log_to, pos)`` (arrays of
    ``len(vs) + 1``, a growable buffer and ``len(vs)``; ``pos`` the used length of ``log_v``),
    step ``t`` appends the segments it moved to ``log_v[log_ptr[t]:log_ptr[t + 1]]`` and the id
    they took to ``log_to[t]`` (nothing moved: an empty range and -1); pass ``log_ptr`` of
    length 0 to keep no log. Returns ``(log_v, pos)``.
    """
    log_ptr, log_v, log_to, pos = log
    logging = log_ptr.shape[0] > 0
    n_edges = qs.shape[1]
    mask = np.zeros(1, dtype=np.bool_)
    for t in range(vs.shape[0]):
        v = vs[t]
        key = keys[t]
        lab = st[_OBJ, v]
        row = _bond_row(key, n_edges, mix)
        n0, n_cand = _options(st, fl, v, key, mask, False, ptr, nbr, eid, qs, l1qs, row, lo, picks)
        if logging:
            log_ptr[t] = pos
            log_to[t] = -1
        if n_cand == 0:
            continue
        current = _current(st, n_cand, lab, n0)
        c = _choose_other(fl, n_cand, current, us[t], _bond_uniform(key, n_edges))
        moved = _apply(st, n0, lab, st[_CAND, c])
        if moved < 0 or not logging:
            continue
        if pos + n0 > log_v.shape[0]:
            grown = np.empty(2 * log_v.shape[0] + n0, dtype=log_v.dtype)
            grown[:pos] = log_v[:pos]
            log_v = grown
        for a in range(n0):
            log_v[pos + a] = st[_QUEUE, a]
        pos += n0
        log_to[t] = moved
    if logging:
        log_ptr[vs.shape[0]] = pos
    return log_v, pos


@njit(cache=True)
def _canonical_row(obj, out):
    """Labels of one id row: every segment labelled by the smallest member of its object."""
    m = out.shape[0]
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
    st = _new_state(obj)
    fl = np.zeros((2, m + 1), dtype=np.float64)
    picks = np.zeros(eid.shape[0], dtype=np.int64)
    qs = q.reshape(1, -1)
    l1qs = l1q.reshape(1, -1)
    key = np.uint64(0)
    n0, n_cand = _options(st, fl, v, key, mask, True, ptr, nbr, eid, qs, l1qs, 0, lo, picks)
    prob = np.zeros(n_cand, dtype=np.float64)
    states = np.empty((n_cand, m), dtype=np.int64)
    lab = obj[v]
    if n_cand:
        current = _current(st, n_cand, lab, n0)
        logw = fl[_LOGW, :n_cand]
        w = np.exp(logw - logw.max())
        rest = w.sum() - w[current]
        for c in range(n_cand):
            if c != current and rest > 0.0:
                without = w.sum() - w[c]
                prob[c] = w[c] / rest * min(1.0, rest / without)
        prob[current] = 1.0 - (prob.sum() - prob[current])
    for c in range(n_cand):
        trial = st.copy()
        _apply(trial, n0, lab, st[_CAND, c])
        _canonical_row(trial[_OBJ], states[c])
    return st[_QUEUE, :n0].copy(), st[_CAND, :n_cand].copy(), prob, states


@njit(cache=True)
def _coupled_burn_in(a, b, vs, keys, us, block, ptr, nbr, eid, qs, l1qs, mix, lo):
    """Run the chains of the states ``a`` and ``b`` (in place) with the same random numbers,
    comparing their compositions every ``block`` steps.

    Returns the steps taken when they first agree at a check, or -1 when they have not met
    after ``len(vs)`` steps.
    """
    m = ptr.shape[0] - 1
    fl = np.zeros((2, m + 1), dtype=np.float64)
    picks = np.zeros(eid.shape[0], dtype=np.int64)
    none = (np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64), picks, 0)
    la = np.empty(m, dtype=np.int64)
    lb = np.empty(m, dtype=np.int64)
    t = 0
    while t < vs.shape[0]:
        stop = min(t + block, vs.shape[0])
        for st in (a, b):
            _advance(
                st, fl, vs[t:stop], keys[t:stop], us[t:stop], ptr, nbr, eid, qs, l1qs, mix, lo,
                picks, none,
            )  # fmt: skip
        t = stop
        _canonical_row(a[_OBJ], la)
        _canonical_row(b[_OBJ], lb)
        same = True
        for v in range(m):
            if la[v] != lb[v]:
                same = False
                break
        if same:
            return t
    return -1
