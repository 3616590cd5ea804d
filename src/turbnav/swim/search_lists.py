"""Target search, part 3: per-swimmer neighbour lists (:class:`NeighbourLists`) of a fixed
set of moving targets, for the predictive controller, which needs the ``K`` nearest at most
control times.

A list holds every target within a reach beyond the ``K``-th distance at its build
(:func:`build_list`, a radius search over the cells of :mod:`turbnav.swim.search_cells`);
while the swimmer's and the targets' displacements since then are smaller than that skin,
the ``K`` nearest are among the members (:func:`list_limit` states the bound), and a search
costs one distance per member (:func:`list_distances`, :func:`list_select`).
:func:`list_search` searches through a new list, :func:`nearest_kept` keeps the nearest
target between control times. Every search returns the brute-force result of
:mod:`turbnav.swim.search_brute` bit for bit (the same set; :func:`list_select` leaves all
but the ``K``-th unordered).

Simulation units: lengths in box units.
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import njit

from turbnav.swim.search_brute import (
    min_image,
    precedes,
    select_smallest,
    separation2,
    wrap_coordinate,
)
from turbnav.swim.search_cells import CELL_MARGIN, axis_gap, cell_search, home_cell, wrap_cell

__all__ = [
    "NeighbourLists",
    "LIST_SKIN",
    "neighbour_lists",
    "no_neighbour_lists",
    "target_drift",
    "list_limit",
    "count_list_use",
    "list_distances",
    "list_distances_to",
    "list_select_from",
    "build_list_to",
    "list_search_to",
    "list_capacity",
    "list_select",
    "build_list",
    "list_search",
    "set_list_skin",
    "uniform_kth_distance",
    "nearest_kept",
]


#: Per-swimmer neighbour lists of a fixed set of moving targets (build with
#: :func:`neighbour_lists`). Swimmer ``i`` holds ``count[i]`` members ``members[i, :count]``
#: (target indices; ``count[i] = -1``: no list), built at control index
#: ``k_built[i]`` with the swimmer at unwrapped position ``origin[i]``: every target whose
#: distance was at most ``reach[i]``, plus, when the image rule is active, every target
#: within ``reach[i]`` of the swimmer in the torus metric whose ``R_z`` lay less than
#: ``skin[i]`` above ``image_dz`` (it may cross the rule's threshold and come near).
#: ``skin[i] = reach[i] - d_K`` at the build, ``d_K`` the ``K``-th distance then;
#: ``skin_fraction`` = skin / d_K; ``reuse``: whether a list serves later control times.
#: ``drift (n_t,)``: ``drift[k] - drift[j]`` bounds the
#: displacement of every target between control indices ``j <= k``
#: (:func:`target_drift`). ``dist2 (N, capacity)``: rows for the members' distances of the
#: functions not given a scratch for them (the controllers pass one of their own,
#: :func:`list_distances_to`). Members are int32 (half the memory a list search reads). ``last_dK (N,)``: the K-th distance at the last build (0: none).
#: ``uses``/``builds (N,)``: searches answered from the list and lists built, per swimmer.
#: The members are a set (in no order). ``near``, ``near_runner_up``, ``near_origin``,
#: ``near_k`` (N,): the nearest target found by the last search of :func:`nearest_kept`,
#: the second-nearest distance then, and where and when that search was made;
#: ``near_uses``: nearest-target searches it saved.
NeighbourLists = namedtuple(
    "NeighbourLists",
    [
        "members",
        "dist2",
        "count",
        "origin",
        "k_built",
        "reach",
        "skin",
        "drift",
        "skin_fraction",
        "reuse",
        "last_dK",
        "uses",
        "builds",
        "near",
        "near_runner_up",
        "near_origin",
        "near_k",
        "near_uses",
    ],
)

#: skin of a neighbour list as a fraction of the K-th distance at its build: the list
#: holds about (1 + f)^3 K members and lasts while the displacements stay below f d_K
#: (measured with benchmarks/bench_guided_jobs.py, docs/history/2026-12-15-neighbour-lists.md)
LIST_SKIN = 0.15


def neighbour_lists(
    n_swimmers: int, K: int, drift=None, skin_fraction: float = LIST_SKIN, reuse: bool = True
):
    """Empty :class:`NeighbourLists` for ``n_swimmers`` swimmers searching ``K`` nearest
    targets, room for four times the expected ``(1 + skin_fraction)^3 K`` members (a
    build that finds more, counting the last column of cells it reads, leaves the swimmer
    without a list until its next build). ``reuse=False``: a list serves only the search
    that built it (a target set that changes between control times, as the swarm's; no
    ``drift`` needed); each search is then a radius search from the swimmer's previous
    ``K``-th distance and a selection, cheaper than the cell search's sorted insertion."""
    n, K = int(n_swimmers), int(K)
    f = float(skin_fraction)
    if not (math.isfinite(f) and f > 0):
        raise ValueError(f"skin_fraction must be finite and > 0, got {skin_fraction}")
    capacity = list_capacity(K, f)
    if reuse and drift is None:
        raise ValueError("neighbour lists kept between control times need the targets' drift")
    drift = np.zeros(1) if drift is None else np.ascontiguousarray(drift, dtype=np.float64)
    return _lists(n, capacity, drift, f, bool(reuse))


@njit(cache=True)
def list_capacity(K, skin_fraction=LIST_SKIN):
    """Members a list of :func:`neighbour_lists` has room for: four times the expected
    ``(1 + skin_fraction)^3 K``, plus 32."""
    return int(math.ceil(4.0 * K * (1.0 + skin_fraction) ** 3)) + 32


def no_neighbour_lists(n_swimmers: int):
    """:class:`NeighbourLists` of capacity 0 and no reuse: every search goes to the cell
    list (the reference that the lists are checked against, ``neighbour_lists_on=False``)."""
    return _lists(int(n_swimmers), 0, np.zeros(1), LIST_SKIN, False)


def _lists(n, capacity, drift, f, reuse):
    return NeighbourLists(
        members=np.zeros((n, capacity), dtype=np.int32),
        dist2=np.zeros((n, capacity)),
        count=np.full(n, -1, dtype=np.int64),
        origin=np.zeros((n, 3)),
        k_built=np.zeros(n, dtype=np.int64),
        reach=np.zeros(n),
        skin=np.zeros(n),
        drift=drift,
        skin_fraction=f,
        reuse=reuse,
        last_dK=np.zeros(n),
        uses=np.zeros(n, dtype=np.int64),
        builds=np.zeros(n, dtype=np.int64),
        near=np.full(n, -1, dtype=np.int64),
        near_runner_up=np.zeros(n),
        near_origin=np.zeros((n, 3)),
        near_k=np.zeros(n, dtype=np.int64),
        near_uses=np.zeros(n, dtype=np.int64),
    )


def target_drift(pos):
    """``drift (n_t,)`` of unwrapped target paths ``pos (n_t, 3, M)``: the cumulative sum of
    the largest displacement of any target per interval, so that ``drift[k] - drift[j]``
    bounds every target's displacement from index ``j`` to ``k`` (triangle inequality)."""
    pos = np.asarray(pos, dtype=np.float64)
    if pos.shape[0] < 2 or pos.shape[2] == 0:
        return np.zeros(pos.shape[0])
    step = np.sqrt(((pos[1:] - pos[:-1]) ** 2).sum(axis=1)).max(axis=1)
    return np.concatenate([[0.0], np.cumsum(step)])


@njit(cache=True, inline="always")
def _moved_since(lists, k, x, y, z, origin, k0):
    """How far any separation from a swimmer now at unwrapped ``(x, y, z)`` (control index
    ``k``) can have moved since it was at ``origin`` at index ``k0``: its own displacement
    plus the targets' drift bound."""
    dx = x - origin[0]
    dy = y - origin[1]
    dz = z - origin[2]
    return math.sqrt(dx * dx + dy * dy + dz * dz) + (lists.drift[k] - lists.drift[k0])


@njit(cache=True)
def list_limit(lists, i, k, x, y, z, L):
    """For swimmer ``i`` at unwrapped ``(x, y, z)`` at control index ``k``: a distance
    ``limit`` such that every target outside its list is farther than ``limit``, or -1
    when it holds no list or its list has expired.

    Why it holds: with ``delta`` = the swimmer's displacement since the build plus the
    targets' drift bound, a separation vector has moved by at most ``delta``. A non-member
    that stays on the same side of the image threshold was farther than ``reach`` and is
    now farther than ``reach - delta``. One that crossed the threshold downwards lay less
    than ``delta < skin`` above it at the build, in the band the list includes, so it was
    farther than ``reach`` in the torus metric, which bounds its distance now. One that
    crossed upwards is now at ``|R_z| > L - image_dz - delta >= L/2 - delta``. Hence
    ``limit = min(reach, L/2) - delta`` (less a round-off margin); a search whose ``K``-th
    member distance is within ``limit`` is exact.
    """
    if not lists.reuse or lists.count[i] < 0:
        return -1.0
    margin = CELL_MARGIN * L
    delta = _moved_since(lists, k, x, y, z, lists.origin[i], lists.k_built[i]) + margin
    if not (delta < lists.skin[i]):
        return -1.0
    return min(lists.reach[i], 0.5 * L) - delta - margin


@njit(cache=True, inline="always")
def count_list_use(lists, i):
    lists.uses[i] += 1


@njit(cache=True)
def list_distances(lists, i, sx, sy, sz, tw, L, image_dz):
    """Squared distances from swimmer ``i`` (any finite coordinates) to the members of its
    list into ``lists.dist2[i]``; returns ``(index, squared distance)`` of the nearest
    member (lowest index among equals)."""
    return list_distances_to(lists, i, sx, sy, sz, tw, L, image_dz, lists.dist2[i])


@njit(cache=True)
def list_distances_to(lists, i, sx, sy, sz, tw, L, image_dz, dq):
    """:func:`list_distances` into ``dq`` (at least the lists' capacity), a scratch of the
    caller's in place of ``lists.dist2[i]``: the distances serve the decision that computes
    them only, and a scratch that every decision reuses stays in the caches."""
    inv_L = 1.0 / L
    members = lists.members[i]
    best = math.inf
    m_best = -1
    for p in range(lists.count[i]):
        m = members[p]
        q = separation2(tw, np.uint64(m), sx, sy, sz, L, inv_L, image_dz)
        dq[p] = q
        if precedes(q, m, best, m_best):
            best = q
            m_best = m
    return m_best, best


@njit(cache=True)
def list_select(lists, i, K, idx, d2, counts):
    """The ``K`` nearest members of swimmer ``i``'s list (distances from
    :func:`list_distances` or :func:`build_list`), as
    :func:`~turbnav.swim.search_brute.select_smallest` gives them (the members are left in
    place; ``counts`` its scratch); returns the count."""
    return select_smallest(lists.dist2[i], lists.members[i], lists.count[i], K, idx, d2, counts)


@njit(cache=True)
def list_select_from(lists, i, K, idx, d2, counts, dq):
    """:func:`list_select` of the distances in ``dq`` (from :func:`list_distances_to` or
    :func:`build_list_to`)."""
    return select_smallest(dq, lists.members[i], lists.count[i], K, idx, d2, counts)


@njit(cache=True, inline="always")
def _member_distance2(tx, ty, tz, sx, sy, sz, L, inv_L, image_dz, band, width, margin, r2):
    """For a list build: ``(q, inside)``, the squared separation ``q`` to a target at ``(tx,
    ty, tz)`` under the metric of :func:`~turbnav.swim.search_brute.separation` and whether
    the target is a member, i.e. ``q <= r2`` or (``band``) its ``R_z`` lies in ``(image_dz,
    image_dz + width]`` (modulo ``L``, round-off included) and its squared torus distance
    is ``<= r2``.

    Branch-free (selects, no early return): about a quarter of the targets a build reads
    are kept, in no predictable order."""
    dx = min_image(tx - sx, L, inv_L)
    dy = min_image(ty - sy, L, inv_L)
    dz = min_image(tz - sz, L, inv_L)
    dz = dz - L if dz > image_dz else dz
    dxy = dx * dx + dy * dy
    q = dxy + dz * dz
    zb = tz - sz - image_dz
    zb -= L * np.floor(zb * inv_L)
    wrapped = zb >= L - margin
    zb = zb - L if wrapped else zb
    rz = image_dz + zb
    in_band = band & (wrapped | (zb <= width + margin))
    return q, (q <= r2) | (in_band & (dxy + rz * rz <= r2))


@njit(cache=True)
def build_list(lists, i, k, x, y, z, tw, L, image_dz, cells, reach, width):
    """:func:`build_list_to` with the distances into ``lists.dist2[i]``."""
    return build_list_to(lists, i, k, x, y, z, tw, L, image_dz, cells, reach, width, lists.dist2[i])


@njit(cache=True)
def build_list_to(lists, i, k, x, y, z, tw, L, image_dz, cells, reach, width, dq):
    """Fill swimmer ``i``'s list at control index ``k`` (unwrapped position ``(x, y, z)``,
    targets ``tw`` in ``cells``) with every target within ``reach``, plus, when the image
    rule is active, those within ``reach`` in the torus metric whose ``R_z`` lies less than
    ``width`` above the threshold (radius search over the cells); their distances go to
    ``dq`` (at least the capacity long; see :func:`list_distances_to`). Returns the member
    count, or -1 (no list) when they could exceed the capacity (the members so far plus the
    next column of cells read). The list is not valid before :func:`set_list_skin`."""
    members = lists.members[i]
    capacity = members.shape[0]
    lists.count[i] = -1
    start, items, nb = cells.start, cells.items, cells.n_per_axis
    margin = CELL_MARGIN * L
    # members are taken up to a margin beyond the reach; extra members are harmless
    r_in = reach + margin
    r_in2 = r_in * r_in
    band = image_dz < 0.5 * L
    inv_L = 1.0 / L
    sx = wrap_coordinate(x, L)
    sy = wrap_coordinate(y, L)
    sz = wrap_coordinate(z, L)
    ix, iy, iz, fx, fy, fz = home_cell(sx, sy, sz, L, nb)
    # columns of cells along z: one contiguous run of targets per column (at most two
    # across the seam), cells whose minimum-image gap lies within the reach
    rc = r_in * nb / L
    rc2 = rc * rc
    # under the image rule nothing more than image_dz + width above the swimmer is a member
    # (its image below is farther than L/2 > reach)
    z_cap = rc
    if band and r_in < 0.5 * L:
        z_cap = (image_dz + width + 2.0 * margin) * nb / L
    cnt = 0
    for jx in range(-((nb - 1) // 2), nb // 2 + 1):
        ax = axis_gap(jx, fx, nb)
        if ax > rc:
            continue
        cx = wrap_cell(ix + jx, nb)
        for jy in range(-((nb - 1) // 2), nb // 2 + 1):
            ay = axis_gap(jy, fy, nb)
            rz2 = rc2 - ax * ax - ay * ay
            if rz2 < 0.0:
                continue
            rz = math.sqrt(rz2)
            j_lo = -int(math.floor(rz + 1.0 - fz))
            j_hi = int(math.floor(min(rz, z_cap) + fz))
            column = (cx * nb + wrap_cell(iy + jy, nb)) * nb
            if j_hi - j_lo + 1 >= nb:
                runs = 1
                z_a = 0
                z_b = nb
            else:
                z_a = (iz + j_lo) % nb
                z_b = z_a + j_hi - j_lo + 1
                runs = 2 if z_b > nb else 1
            for run in range(runs):
                if run == 0:
                    p0 = start[column + z_a]
                    p1 = start[column + min(z_b, nb)]
                else:
                    p0 = start[column]
                    p1 = start[column + z_b - nb]
                if cnt + p1 - p0 > capacity:
                    return -1
                # written unconditionally, kept by the count: the test is unpredictable
                for p in range(p0, p1):
                    m = items[np.uint64(p)]
                    mu = np.uint64(m)
                    q, inside = _member_distance2(
                        tw[0, mu],
                        tw[1, mu],
                        tw[2, mu],
                        sx,
                        sy,
                        sz,
                        L,
                        inv_L,
                        image_dz,
                        band,
                        width,
                        margin,
                        r_in2,
                    )
                    members[np.uint64(cnt)] = m
                    dq[np.uint64(cnt)] = q
                    cnt += 1 if inside else 0
    lists.count[i] = cnt
    lists.origin[i, 0] = x
    lists.origin[i, 1] = y
    lists.origin[i, 2] = z
    lists.k_built[i] = k
    lists.reach[i] = reach
    lists.skin[i] = 0.0
    lists.builds[i] += 1
    return cnt


@njit(cache=True)
def list_search(lists, i, k, x, y, z, sx, sy, sz, tw, L, image_dz, cells, K, idx, d2, counts):
    """:func:`list_search_to` with the distances of the list into ``lists.dist2[i]``."""
    return list_search_to(
        lists, i, k, x, y, z, sx, sy, sz, tw, L, image_dz, cells, K, idx, d2, counts, lists.dist2[i]
    )


@njit(cache=True)
def list_search_to(
    lists, i, k, x, y, z, sx, sy, sz, tw, L, image_dz, cells, K, idx, d2, counts, dq
):
    """The ``K`` nearest targets of swimmer ``i`` (unwrapped ``(x, y, z)``, wrapped
    ``(sx, sy, sz)``) through a new list (``counts``: the scratch of
    :func:`~turbnav.swim.search_brute.select_smallest`; ``dq``: the scratch of the list's
    distances, :func:`list_distances_to`); returns the count.

    With a previous ``K``-th distance ``d`` of this swimmer (at its first search, the
    ``K``-th distance of uniformly spread targets, :func:`uniform_kth_distance`), one radius
    search of reach ``(1 + f) d`` (``f = lists.skin_fraction``) builds the list and a
    selection from it gives the ``K`` nearest, exact when the ``K``-th of them lies within
    the reach (unordered but for the ``K``-th, last). Otherwise (the targets thinned out,
    or crowd more than the capacity holds)
    :func:`~turbnav.swim.search_cells.cell_search` gives them (in order) and the list is
    built around its ``K``-th distance. Lists of capacity 0 only do the cell search.
    """
    f = lists.skin_fraction
    prev = lists.last_dK[i]
    if prev <= 0.0:
        prev = uniform_kth_distance(K, tw.shape[1], L, f)
    if lists.members.shape[1] > 0 and prev > 0.0:
        reach = (1.0 + f) * prev
        width = f * prev
        if build_list_to(lists, i, k, x, y, z, tw, L, image_dz, cells, reach, width, dq) >= K:
            cnt = list_select_from(lists, i, K, idx, d2, counts, dq)
            d_K = math.sqrt(d2[K - 1])
            if d_K < reach:
                set_list_skin(lists, i, min(reach - d_K, width), d_K)
                return cnt
        lists.count[i] = -1
    cnt = cell_search(sx, sy, sz, tw, L, image_dz, cells, K, idx, d2)
    if cnt == K and lists.members.shape[1] > 0:
        d_K = math.sqrt(d2[K - 1])
        r = (1.0 + f) * d_K
        if build_list_to(lists, i, k, x, y, z, tw, L, image_dz, cells, r, f * d_K, dq) >= K:
            set_list_skin(lists, i, f * d_K, d_K)
    return cnt


@njit(cache=True)
def uniform_kth_distance(K, M, L, f):
    """An upper estimate of the ``K``-th distance of ``M`` targets spread uniformly over the
    box of side ``L`` (box units): the radius ``d = (3 K L^3 / (4 pi M))^(1/3)`` of the ball
    that holds ``K`` of them on average, plus three standard deviations of the ``K``-th
    neighbour distance of a Poisson process (``d / (3 sqrt(K))``, since ``(r/d)^3 K`` is
    Gamma(K)-distributed). It stands for the previous ``K``-th distance at a swimmer's
    first list build, in place of a cell search. 0 (no estimate) when ``M <= K`` or when
    the reach ``(1 + f)`` times it would exceed ``L/2``."""
    if M <= K:
        return 0.0
    d = (3.0 * K / (4.0 * math.pi * M)) ** (1.0 / 3.0) * L * (1.0 + 1.0 / math.sqrt(K))
    if not ((1.0 + f) * d < 0.5 * L):
        return 0.0
    return d


@njit(cache=True, inline="always")
def set_list_skin(lists, i, skin, d_K):
    """Validate swimmer ``i``'s new list: it lasts while displacements stay below ``skin``;
    ``d_K``, its ``K``-th distance at the build, sets the reach of the next build."""
    lists.skin[i] = skin
    lists.last_dK[i] = d_K


@njit(cache=True)
def nearest_kept(lists, i, k, x, y, z, sx, sy, sz, tw, L, image_dz, cells, idx, d2):
    """The nearest target of swimmer ``i`` (unwrapped ``(x, y, z)``, wrapped ``(sx, sy,
    sz)``) at control index ``k``: ``(index, squared distance)``, ``(-1, inf)`` for none.

    The last search found the nearest target and the second-nearest distance ``d_2``. Since
    then every separation has moved by at most ``delta`` (the swimmer's displacement plus
    the targets' drift bound), so every other target is now farther than
    ``min(d_2, image_dz, L/2) - delta`` (``image_dz`` only under an active image rule: a
    target that crosses it downwards comes no nearer than ``image_dz - delta``; one that
    crosses upwards is farther than ``L/2 - delta``). While the kept target is nearer than
    that, it is still the nearest and costs one distance; otherwise a cell search of the 2
    nearest (scratch ``idx``, ``d2`` of size >= 2) finds it and keeps it. Without ``reuse``,
    a plain search of the nearest.
    """
    inv_L = 1.0 / L
    if not lists.reuse:
        if cell_search(sx, sy, sz, tw, L, image_dz, cells, 1, idx, d2) == 0:
            return -1, math.inf
        return idx[0], d2[0]
    m = lists.near[i]
    if m >= 0:
        margin = CELL_MARGIN * L
        delta = (
            _moved_since(lists, k, x, y, z, lists.near_origin[i], lists.near_k[i]) + 2.0 * margin
        )
        bound = min(lists.near_runner_up[i], 0.5 * L)
        if image_dz < 0.5 * L:
            bound = min(bound, image_dz)
        bound -= delta
        if bound > 0.0:
            q = separation2(tw, m, sx, sy, sz, L, inv_L, image_dz)
            if q < bound * bound:
                lists.near_uses[i] += 1
                return m, q
    cnt = cell_search(sx, sy, sz, tw, L, image_dz, cells, 2, idx, d2)
    if cnt == 0:
        lists.near[i] = -1
        return -1, math.inf
    lists.near[i] = idx[0]
    lists.near_runner_up[i] = math.sqrt(d2[1]) if cnt == 2 else math.inf
    lists.near_origin[i, 0] = x
    lists.near_origin[i, 1] = y
    lists.near_origin[i, 2] = z
    lists.near_k[i] = k
    return idx[0], d2[0]
