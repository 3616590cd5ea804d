"""Target search, part 2: a cell list of the targets (:class:`TargetCells`, filled once per
control time by :func:`fill_target_cells`) and the search of the ``K`` nearest through it
(:func:`cell_nearest`, :func:`cell_search`): cells are visited nearest first until no
unvisited cell can hold a nearer target. The metric, the order and every distance are those
of :mod:`turbnav.swim.search_brute`, so the result is the brute-force one bit for bit.

Simulation units: lengths in box units.
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import njit

from turbnav.swim.search_brute import (
    insert_nearest,
    nearest_targets,
    separation2,
    wrap_coordinate,
)

__all__ = [
    "TargetCells",
    "TARGETS_PER_CELL",
    "target_cells",
    "fill_target_cells",
    "BRUTE_MAX_TARGETS",
    "BRUTE_PER_CANDIDATE",
    "brute_is_faster",
    "CELL_MARGIN",
    "axis_gap",
    "wrap_cell",
    "home_cell",
    "cell_nearest",
    "cell_search",
    "count_within",
]


#: Cell list of target positions for :func:`cell_nearest` (build with :func:`target_cells`,
#: fill per snapshot with :func:`fill_target_cells`). The box is cut into ``n_per_axis^3``
#: cubic cells; ``start (n_cells + 1,)`` and ``items (M,)`` list the targets of cell ``c`` as
#: ``items[start[c]:start[c + 1]]`` (``fill`` is scratch of the fill); ``offsets (3, n_cells)``
#: are cell offsets, each cell of the periodic box once, ordered by ``loose_bound2``, a
#: lower bound of the squared distance from any point of the home cell to any point of the
#: offset cell (box units; lowered by a round-off margin).
TargetCells = namedtuple(
    "TargetCells", ["start", "items", "fill", "n_per_axis", "offsets", "loose_bound2"]
)

#: targets per cell of :func:`target_cells` (measured fastest for K = 1 and K = 50 at
#: M = 1e3 and 1e4 in benchmarks/bench_guided.py)
TARGETS_PER_CELL = 2.0


def target_cells(
    n_targets: int, box_size: float, per_cell: float = TARGETS_PER_CELL, capacity=None
):
    """An empty :class:`TargetCells` for ``n_targets`` targets (room for ``capacity``,
    default ``n_targets``) in a periodic cube of side ``box_size``:
    ``round((n_targets / per_cell)^(1/3))`` cells per axis (1 to 64)."""
    n_targets = int(n_targets)
    capacity = n_targets if capacity is None else int(capacity)
    nb = int(min(64, max(1, round((max(n_targets, 1) / float(per_cell)) ** (1.0 / 3.0)))))
    # offsets -floor((nb-1)/2) .. floor(nb/2): every cell once. Along an axis, a point of
    # the cell at offset j is at least (|j| - 1) cells from the home cell, under the
    # minimum image too, since |j| <= nb/2.
    r = np.arange(-((nb - 1) // 2), nb // 2 + 1)
    ox, oy, oz = (a.ravel() for a in np.meshgrid(r, r, r, indexing="ij"))
    cells2 = sum(np.maximum(np.abs(o) - 1, 0) ** 2 for o in (ox, oy, oz))
    # in the order of the bound, and among equal bounds nearest offset first (the home
    # cell, then faces, edges, corners): the first targets found are near, so the search
    # radius shrinks early (the result does not depend on the order)
    centre2 = ox * ox + oy * oy + oz * oz
    order = np.lexsort((centre2, cells2))
    cell = float(box_size) / nb
    bound = np.maximum(np.sqrt(cells2[order]) * cell - CELL_MARGIN * float(box_size), 0.0)
    return TargetCells(
        start=np.zeros(nb**3 + 1, dtype=np.int64),
        items=np.zeros(max(capacity, 1), dtype=np.int64),
        fill=np.zeros(nb**3, dtype=np.int64),
        n_per_axis=nb,
        offsets=np.ascontiguousarray(np.stack([ox[order], oy[order], oz[order]]), np.int64),
        loose_bound2=bound * bound,
    )


#: below these target counts :func:`cell_nearest` searches by brute force (measured
#: crossovers at K = 1 and K = 50, benchmarks/bench_guided.py: M ~ 100 and M ~ 6 K)
BRUTE_MAX_TARGETS = 100
BRUTE_PER_CANDIDATE = 6

#: round-off margin of the cell bounds, in box units: far above the error of a wrapped
#: coordinate or of a computed distance (~1e-15), far below any cell
CELL_MARGIN = 1e-9


@njit(cache=True, inline="always")
def _cell_index(x, cells_per_length, nb):
    i = int(x * cells_per_length)
    if i >= nb:
        return nb - 1
    if i < 0:
        return 0
    return i


@njit(cache=True, inline="always")
def _target_cell(tw, m, L, f, nb):
    return (
        _cell_index(wrap_coordinate(tw[0, m], L), f, nb) * nb
        + _cell_index(wrap_coordinate(tw[1, m], L), f, nb)
    ) * nb + _cell_index(wrap_coordinate(tw[2, m], L), f, nb)


@njit(cache=True)
def fill_target_cells(tw, L, cells):
    """Sort the targets ``tw (3, M)`` (any finite coordinates; a target's cell is that of its
    position wrapped into the box) into ``cells`` (counting sort; within a cell in index
    order). ``M`` must not exceed ``cells.items.size``."""
    start, items, fill, nb = cells.start, cells.items, cells.fill, cells.n_per_axis
    if tw.shape[1] > items.shape[0]:
        raise ValueError("fill_target_cells: more targets than the cell list has room for")
    f = nb / L
    start[:] = 0
    for m in range(tw.shape[1]):
        start[_target_cell(tw, m, L, f, nb) + 1] += 1
    for c in range(nb * nb * nb):
        start[c + 1] += start[c]
        fill[c] = start[c]
    for m in range(tw.shape[1]):
        c = _target_cell(tw, m, L, f, nb)
        items[fill[c]] = m
        fill[c] += 1


@njit(cache=True, inline="always")
def axis_gap(j, frac, nb):
    """Cells between a point at fraction ``frac`` of its cell and the cell at offset ``j``
    (minimum image; at ``j = nb/2`` the cell is as far one way as the other)."""
    if j > 0:
        gap = j - frac
        if 2 * j == nb:
            gap = min(gap, j - 1 + frac)
        return gap
    if j < 0:
        return -j - 1 + frac
    return 0.0


@njit(cache=True, inline="always")
def wrap_cell(c, nb):
    if c >= nb:
        return c - nb
    if c < 0:
        return c + nb
    return c


@njit(cache=True, inline="always")
def home_cell(sx, sy, sz, L, nb):
    """Cell ``(ix, iy, iz)`` of a point (any finite coordinates) and its fractions
    ``(fx, fy, fz)`` within that cell, each in [0, 1]."""
    f = nb / L
    gx = wrap_coordinate(sx, L) * f
    gy = wrap_coordinate(sy, L) * f
    gz = wrap_coordinate(sz, L) * f
    ix = _cell_index(gx, 1.0, nb)
    iy = _cell_index(gy, 1.0, nb)
    iz = _cell_index(gz, 1.0, nb)
    fx = min(max(gx - ix, 0.0), 1.0)
    fy = min(max(gy - iy, 0.0), 1.0)
    fz = min(max(gz - iz, 0.0), 1.0)
    return ix, iy, iz, fx, fy, fz


@njit(cache=True, inline="always")
def _cell_gap2(jx, jy, jz, fx, fy, fz, nb):
    """Squared distance, in cells, from the point at fractions ``f`` of its home cell to the
    cell at offset ``j`` (minimum image): the exact bound of the cell walk."""
    ax = axis_gap(jx, fx, nb)
    ay = axis_gap(jy, fy, nb)
    az = axis_gap(jz, fz, nb)
    return ax * ax + ay * ay + az * az


@njit(cache=True, inline="always")
def _offset_cell(ix, iy, iz, jx, jy, jz, nb):
    return (wrap_cell(ix + jx, nb) * nb + wrap_cell(iy + jy, nb)) * nb + wrap_cell(iz + jz, nb)


@njit(cache=True, inline="always")
def brute_is_faster(n_targets, K):
    return n_targets <= max(BRUTE_MAX_TARGETS, BRUTE_PER_CANDIDATE * K)


@njit(cache=True)
def cell_nearest(sx, sy, sz, tw, L, image_dz, cells, K, idx, d2):
    """The ``K`` nearest targets of a swimmer at ``(sx, sy, sz)`` (any finite coordinates),
    nearest first, equal distances lower index first, into ``idx[:count]`` with squared
    distances in ``d2[:count]``; returns ``count = min(K, M)``.

    Same metric, same floating-point distances and same result as
    :func:`turbnav.swim.search_brute.nearest_targets` (the brute-force reference).
    ``cells`` holds ``tw`` (:func:`fill_target_cells`). Cells are visited in the order of
    their loose bound; once ``K`` are found, a cell whose exact bound from the swimmer's
    position exceeds the ``K``-th distance is skipped, and the search ends at the first
    loose bound beyond it. The image rule only lengthens a
    separation, so the minimum-image bounds hold under it. With few targets for ``K``
    (``M <= max(BRUTE_MAX_TARGETS, BRUTE_PER_CANDIDATE K)``) the brute-force search is
    faster and is used instead.
    """
    if brute_is_faster(tw.shape[1], K):
        return nearest_targets(sx, sy, sz, tw, L, image_dz, K, idx, d2)
    return cell_search(sx, sy, sz, tw, L, image_dz, cells, K, idx, d2)


@njit(cache=True)
def cell_search(sx, sy, sz, tw, L, image_dz, cells, K, idx, d2):
    """The cell-list search of :func:`cell_nearest` whatever the number of targets."""
    start, items, nb, offsets, loose = (
        cells.start,
        cells.items,
        cells.n_per_axis,
        cells.offsets,
        cells.loose_bound2,
    )
    cell2 = (L / nb) ** 2
    margin = CELL_MARGIN * L
    inv_L = 1.0 / L
    ix, iy, iz, fx, fy, fz = home_cell(sx, sy, sz, L, nb)
    cnt = 0
    worst = math.inf
    worst_m = -1
    reach2 = math.inf
    for o in range(offsets.shape[1]):
        if loose[o] > reach2:
            break
        jx = offsets[0, o]
        jy = offsets[1, o]
        jz = offsets[2, o]
        if cnt == K and _cell_gap2(jx, jy, jz, fx, fy, fz, nb) * cell2 > reach2:
            continue
        c = _offset_cell(ix, iy, iz, jx, jy, jz, nb)
        for p in range(start[c], start[c + 1]):
            m = items[np.uint64(p)]
            q = separation2(tw, np.uint64(m), sx, sy, sz, L, inv_L, image_dz)
            if cnt == K and (q > worst or (q == worst and m > worst_m)):
                continue
            cnt = insert_nearest(idx, d2, cnt, K, q, m)
            if cnt == K:
                worst = d2[K - 1]
                worst_m = idx[K - 1]
                reach = math.sqrt(worst) + margin
                reach2 = reach * reach
    return cnt


@njit(cache=True)
def count_within(sx, sy, sz, tw, L, cells, r, below):
    """How many of the points ``tw[:, m]``, ``m < below``, lie within distance ``r`` of
    ``(sx, sy, sz)`` (any finite coordinates; minimum image, no image rule; ``<= r``),
    through the cell list ``cells`` of ``tw`` (:func:`fill_target_cells`): the cells whose
    exact bound lies within ``r`` (plus a round-off margin) are read."""
    start, items, nb, offsets, loose = (
        cells.start,
        cells.items,
        cells.n_per_axis,
        cells.offsets,
        cells.loose_bound2,
    )
    cell2 = (L / nb) ** 2
    reach = r + CELL_MARGIN * L
    reach2 = reach * reach
    r2 = r * r
    inv_L = 1.0 / L
    ix, iy, iz, fx, fy, fz = home_cell(sx, sy, sz, L, nb)
    cnt = 0
    for o in range(offsets.shape[1]):
        if loose[o] > reach2:
            break
        jx = offsets[0, o]
        jy = offsets[1, o]
        jz = offsets[2, o]
        if _cell_gap2(jx, jy, jz, fx, fy, fz, nb) * cell2 > reach2:
            continue
        c = _offset_cell(ix, iy, iz, jx, jy, jz, nb)
        for p in range(start[c], start[c + 1]):
            m = items[np.uint64(p)]
            if m >= below:
                continue
            if separation2(tw, np.uint64(m), sx, sy, sz, L, inv_L, math.inf) <= r2:
                cnt += 1
    return cnt
