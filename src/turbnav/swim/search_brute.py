"""Target search, part 1: the metric of every target search, the brute-force search of the
nearest targets and the selection of the ``K`` smallest distances.

The metric (:func:`separation`): the minimum-image separation ``R = x_target - x`` in the
periodic box, then, if ``R_z`` exceeds ``image_dz``, the image one box below (``R_z -
L_box``), the paper's image rule. Every search returns the ``K`` nearest targets under it,
ordered by distance, then target index (:func:`precedes`; or, where so stated, the same set
with the ``K``-th last), and every one computes each distance with :func:`separation2`, so
they all return the brute-force result bit for bit:

* :func:`target_distances`, :func:`select_nearest`, :func:`nearest_targets` (here): brute
  force over all targets (the test reference, and the fastest search below about
  max(100, 6 K) targets); :func:`select_smallest`: the same ``K`` in linear time (a
  histogram selection), unordered but for the ``K``-th, for callers that need the set (the
  controller ranks the candidates itself);
* :mod:`turbnav.swim.search_cells`: a cell list of the targets, cells visited nearest first
  until no unvisited cell can hold a nearer target;
* :mod:`turbnav.swim.search_lists`: per-swimmer neighbour lists of a fixed set of moving
  targets, for the predictive controller, which needs the ``K`` nearest at most control
  times.

Used by :mod:`turbnav.swim.decision` (the guided control of :mod:`turbnav.swim.guidance`
and :mod:`turbnav.swim.swarm`). Simulation units: lengths in box units.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = [
    "wrap_coordinate",
    "separation",
    "min_image",
    "separation2",
    "precedes",
    "insert_nearest",
    "target_distances",
    "select_nearest",
    "select_smallest",
    "SELECT_BUCKETS",
    "selection_counts",
    "nearest_targets",
]


@njit(cache=True)
def wrap_coordinate(x, L):
    """``x`` mapped into ``[0, L)`` (``L`` itself for tiny negative x is harmless here)."""
    return x - L * np.floor(x / L)


@njit(cache=True)
def separation(sx, sy, sz, tx, ty, tz, L, image_dz):
    """``R = x_target - x`` (minimum image per component, then the image rule).

    Arguments are any finite coordinates (unwrapped is fine). If the minimum-image ``R_z``
    exceeds ``image_dz`` the image one box below is used: ``R_z - L``. With
    ``image_dz >= L/2`` the rule never fires.
    """
    # a product with 1/L, as in separation2, so that both choose the same image (and the
    # division by L leaves the callers' loops)
    inv_L = 1.0 / L
    dx = min_image(tx - sx, L, inv_L)
    dy = min_image(ty - sy, L, inv_L)
    dz = min_image(tz - sz, L, inv_L)
    if dz > image_dz:
        dz -= L
    return dx, dy, dz


@njit(cache=True, inline="always")
def min_image(d, L, inv_L):
    """``d`` minus the nearest multiple of ``L`` (``inv_L = 1/L``): the minimum image of a
    coordinate difference, by a rounding (branch-free). ``np.floor``, not ``math.floor``:
    numba's ``math.floor`` returns an integer, a round trip of two conversions per
    component in the searches' innermost loops (same value for ``|d/L| < 2^63``)."""
    return d - L * np.floor(d * inv_L + 0.5)


@njit(cache=True, inline="always")
def separation2(tw, m, sx, sy, sz, L, inv_L, image_dz):
    """Squared separation from the swimmer to target ``m`` under the metric of
    :func:`separation`, branch-free minimum image (a rounding, not comparisons: the sign of
    a raw difference is random, and mispredicted branches cost more than the arithmetic).

    Callers index targets with ``np.uint64``: numba then omits its negative-index
    wraparound (a shift, a mask and an add per index, in loops of a few dozen
    instructions)."""
    dx = min_image(tw[0, m] - sx, L, inv_L)
    dy = min_image(tw[1, m] - sy, L, inv_L)
    dz = min_image(tw[2, m] - sz, L, inv_L)
    dz = dz - L if dz > image_dz else dz
    return dx * dx + dy * dy + dz * dz


@njit(cache=True, inline="always")
def insert_nearest(idx, d2, cnt, K, q, m):
    """Insert ``(q, m)`` into the list ``idx[:cnt], d2[:cnt]`` sorted by distance, then index
    (dropping the last entry when the list already holds ``K``); returns the new count. The
    caller has checked that ``(q, m)`` belongs in the list."""
    if cnt < K:
        j = cnt
        cnt += 1
    else:
        j = K - 1
    while j > 0 and (d2[j - 1] > q or (d2[j - 1] == q and idx[j - 1] > m)):
        d2[j] = d2[j - 1]
        idx[j] = idx[j - 1]
        j -= 1
    d2[j] = q
    idx[j] = m
    return cnt


@njit(cache=True, inline="always")
def precedes(qa, ma, qb, mb):
    """Whether ``(qa, ma)`` comes before ``(qb, mb)`` in the order of every target search:
    squared distance, then target index."""
    return qa < qb or (qa == qb and ma < mb)


@njit(cache=True)
def target_distances(sx, sy, sz, tw, L, image_dz, dq):
    """Squared distances ``dq (M,)`` from the swimmer to every target under the metric of
    :func:`separation`; returns ``(index, squared distance)`` of the nearest (lowest index
    among equals).

    ``tw (3, M)``: target positions (any finite coordinates).
    """
    inv_L = 1.0 / L
    best = math.inf
    m_best = -1
    for m in range(tw.shape[1]):
        q = separation2(tw, m, sx, sy, sz, L, inv_L, image_dz)
        dq[m] = q
        if q < best:
            best = q
            m_best = m
    return m_best, best


@njit(cache=True)
def select_nearest(dq, K, idx, d2):
    """The ``K`` smallest of ``dq`` (nearest first; equal values: lower index first) into
    ``idx[:count]``, ``d2[:count]``; returns ``count = min(K, M)``.

    One pass in index order with a sorted list of the best ``K`` so far (insertion; a value
    not below the current K-th is rejected with one comparison). Measured against a binary
    heap, an introselect (``np.partition``) and a histogram preselection: the fastest or
    within noise at M = 1e3 (benchmarks/bench_guided.py,
    docs/history/2026-12-15-target-search.md). Where the order
    of the ``K`` is not needed, :func:`select_smallest` (the controller's choice).
    """
    cnt = 0
    worst = math.inf
    for m in range(dq.shape[0]):
        q = dq[m]
        if q >= worst:
            continue
        cnt = insert_nearest(idx, d2, cnt, K, q, m)
        if cnt == K:
            worst = d2[K - 1]
    return cnt


@njit(cache=True, inline="always")
def _bucket(q, lo, scale, top):
    """Histogram bucket of ``q`` in :func:`select_smallest`: non-decreasing in ``q`` (a
    subtraction, a product with ``scale >= 0`` and a truncation each keep the order)."""
    x = (q - lo) * scale
    return int(x) if x < top else top


#: most histogram buckets of :func:`select_smallest`: the length of its ``counts`` scratch
SELECT_BUCKETS = 1024


@njit(cache=True)
def selection_counts():
    """Scratch of :func:`select_smallest` (and of the list searches that call it); left
    uninitialised: each call clears the buckets it uses."""
    return np.empty(SELECT_BUCKETS, dtype=np.int64)


@njit(cache=True)
def select_smallest(q, m, n, K, idx, d2, counts):
    """The ``K`` smallest of ``(q[p], m[p])``, ``p < n``, in the order distance, then index,
    into ``idx[:count]``, ``d2[:count]`` (``count = min(K, n)``): **unordered**, but for the
    ``K``-th, which is last. ``q`` finite; ``q`` and ``m`` are read only; ``counts``: int64
    scratch of :data:`SELECT_BUCKETS` (:func:`selection_counts`), so that the hot loops of
    the controllers allocate nothing. Returns the count.

    A histogram selection in linear time: the ``q`` are counted into about ``n`` buckets of
    equal width between their extremes; every entry of a bucket below the one that holds
    the ``K``-th is taken (written unconditionally and counted, since a taken/not-taken
    branch on a random order mispredicts half the time), and the few of that bucket are
    ranked by insertion (its speed against Wirth's selection:
    docs/history/2026-12-21-histogram-selection.md).
    """
    cnt = min(K, n)
    if cnt <= 0:
        return 0
    if cnt == n:
        last = 0
        for p in range(cnt):
            idx[p] = m[p]
            d2[p] = q[p]
            if precedes(d2[last], idx[last], d2[p], idx[p]):
                last = p
        tq = d2[last]
        d2[last] = d2[cnt - 1]
        d2[cnt - 1] = tq
        tm = idx[last]
        idx[last] = idx[cnt - 1]
        idx[cnt - 1] = tm
        return cnt
    lo = math.inf
    hi = -math.inf
    for p in range(n):
        lo = min(lo, q[p])
        hi = max(hi, q[p])
    n_buckets = min(max(n, 16), SELECT_BUCKETS)
    top = n_buckets - 1
    # all in one bucket (equal values, or a range too narrow to divide) stays exact
    scale = n_buckets / (hi - lo) if hi > lo else 0.0
    if not (scale < math.inf):
        scale = 0.0
    counts[:n_buckets] = 0
    for p in range(n):
        counts[_bucket(q[p], lo, scale, top)] += 1
    below = 0
    b_kth = 0
    while below + counts[b_kth] < cnt:
        below += counts[b_kth]
        b_kth += 1
    # below < cnt <= K: the unconditional write stays inside idx, d2
    w = 0
    for p in range(n):
        idx[w] = m[p]
        d2[w] = q[p]
        w += _bucket(q[p], lo, scale, top) < b_kth
    # the K-th's bucket fills the rest, idx[below:cnt], as a sorted list
    need = cnt - below
    tail_idx = idx[below:cnt]
    tail_d2 = d2[below:cnt]
    have = 0
    for p in range(n):
        if _bucket(q[p], lo, scale, top) != b_kth:
            continue
        if have == need and not precedes(q[p], m[p], tail_d2[need - 1], tail_idx[need - 1]):
            continue
        have = insert_nearest(tail_idx, tail_d2, have, need, q[p], m[p])
    return cnt


@njit(cache=True)
def nearest_targets(sx, sy, sz, tw, L, image_dz, K, idx, d2):
    """Indices of the ``K`` nearest targets, nearest first (ties: lower index first), under
    the metric of :func:`separation`; squared distances in ``d2``. Returns the count."""
    dq = np.empty(tw.shape[1])
    m, q = target_distances(sx, sy, sz, tw, L, image_dz, dq)
    if K == 1:
        if m < 0:
            return 0
        idx[0] = m
        d2[0] = q
        return 1
    return select_nearest(dq, K, idx, d2)
