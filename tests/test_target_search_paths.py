"""The target searches' newer paths against brute force: the neighbour lists with the
decision's scratch for their distances (``*_to``), kept between control times and built for
one search, a swimmer's first list build from the uniform estimate of its K-th distance and
its fallbacks, the cell list's fill and the radius count of de-clumping; random
configurations with exact ties, swimmers and targets outside the box (wrap-around) and the
image rule."""

import math

import numpy as np
import pytest
from numba import njit

from periodic_reference import brute_nearest, brute_separation

from turbnav.swim import search_brute as SB
from turbnav.swim import search_cells as SC
from turbnav.swim import search_lists as SL


def test_cell_list_fill_sorts_the_targets_into_their_cells():
    """After a fill, each target (unwrapped ones too) lies in the range of the cell of its
    wrapped position, computed here with numpy; within a cell the targets are in index
    order."""
    rng = np.random.default_rng(1)
    Lb = 2.5
    for M, per_cell in ((1, 2.0), (37, 1.0), (2000, 2.0), (2000, 0.3)):
        tw = rng.uniform(-3 * Lb, 4 * Lb, (3, M))
        if M >= 3:
            tw[0, :3] = [0.0, Lb, -Lb]  # on the seam, from both sides
        cells = SC.target_cells(M, Lb, per_cell=per_cell)
        SC.fill_target_cells(tw, Lb, cells)
        nb = cells.n_per_axis
        w = tw - Lb * np.floor(tw / Lb)
        ijk = np.minimum((w * (nb / Lb)).astype(np.int64), nb - 1)
        cell_of = (ijk[0] * nb + ijk[1]) * nb + ijk[2]
        assert np.array_equal(np.sort(cells.items[:M]), np.arange(M))
        for c in np.unique(cell_of):
            run = cells.items[cells.start[c] : cells.start[c + 1]]
            assert np.array_equal(run, np.flatnonzero(cell_of == c))


@njit
def _decision_search(lists, i, k, x, y, z, tw, Lb, image_dz, cells, K, idx, d2, dq):
    """The K nearest the way a predictive decision searches them, with its scratch ``dq``
    for the members' distances: the list when its limit allows, else a new one. Returns
    ``(count, answered from the list)``."""
    sx = SB.wrap_coordinate(x, Lb)
    sy = SB.wrap_coordinate(y, Lb)
    sz = SB.wrap_coordinate(z, Lb)
    counts = SB.selection_counts()
    limit = SL.list_limit(lists, i, k, x, y, z, Lb)
    if limit > 0.0:
        SL.list_distances_to(lists, i, sx, sy, sz, tw, Lb, image_dz, dq)
        cnt = SL.list_select_from(lists, i, K, idx, d2, counts, dq)
        if cnt == K and d2[K - 1] <= limit * limit:
            return cnt, True
    cnt = SL.list_search_to(
        lists, i, k, x, y, z, sx, sy, sz, tw, Lb, image_dz, cells, K, idx, d2, counts, dq
    )
    return cnt, False


def _check_against_brute_force(s, tw, Lb, image_dz, K, cnt, idx, d2, independent=True):
    """The search's K (a set; the K-th last) are the brute-force K nearest, bit for bit,
    and (``independent``) the all-images search of the tests gives the same indices."""
    ref_i, ref_d = np.zeros(K, np.int64), np.zeros(K)
    ref = SB.nearest_targets(*s, tw, Lb, image_dz, K, ref_i, ref_d)
    assert cnt == ref == min(K, tw.shape[1])
    order = np.lexsort((idx[:cnt], d2[:cnt]))
    assert np.array_equal(idx[:cnt][order], ref_i[:cnt])
    assert np.array_equal(d2[:cnt][order], ref_d[:cnt])
    assert idx[cnt - 1] == ref_i[cnt - 1] and d2[cnt - 1] == ref_d[cnt - 1]
    if independent:
        ind, _ = brute_nearest(np.asarray(s, float), tw, Lb, image_dz, K)
        assert sorted(ind) == sorted(ref_i[:cnt].tolist())


@pytest.mark.parametrize("image_dz", [np.inf, 0.4, 1.2, 1.49])
@pytest.mark.parametrize("reuse", [True, False])
def test_lists_with_a_scratch_return_the_brute_force_nearest(image_dz, reuse):
    """Swimmers (unwrapped, far outside the box) and drifting targets (some on a dyadic
    lattice, so that distances tie exactly; some near the box's faces) over many control
    times: every search with the decision's scratch, lists kept (guided) or built for one
    search (swarm), returns exactly the brute-force K nearest; the first search of each
    swimmer builds its list from the uniform estimate."""
    rng = np.random.default_rng(23)
    Lb, M, K, n_t = 3.0, 900, 30, 40
    g = np.arange(6) * 0.5
    lattice = np.stack([a.ravel() for a in np.meshgrid(g, g, g, indexing="ij")])  # 216
    for trial in range(4):
        base = rng.uniform(-Lb, 2 * Lb, (3, M))
        base[:, : lattice.shape[1]] = lattice + rng.integers(-2, 3, (3, 1)) * Lb
        base[0, 300:320] = rng.choice([0.0, Lb, np.nextafter(Lb, 0)], 20)
        step = np.zeros((n_t, 3, M))
        step[1:, :, lattice.shape[1] :] = rng.normal(scale=0.004 * Lb, size=(n_t - 1, 3, 1))
        step[1:, 0, lattice.shape[1] :] += 0.003 * Lb
        pos = base[None] + np.cumsum(step, axis=0)
        tw_all = np.ascontiguousarray(pos - Lb * np.floor(pos / Lb))
        # a lattice point far outside the box, and random walkers
        s0 = np.array([1.0 + 4 * Lb, 1.5 - 7 * Lb, 0.5]) if trial == 0 else rng.uniform(-9, 9, 3)
        v = np.zeros(3) if trial == 0 else rng.normal(scale=0.01 * Lb, size=3)
        drift = SL.target_drift(pos) if reuse else None
        lists = SL.neighbour_lists(1, K, drift, reuse=reuse)
        cells = SC.target_cells(M, Lb)
        dq = np.empty(SL.list_capacity(K))
        idx, d2 = np.zeros(K, np.int64), np.zeros(K)
        hits = 0
        for k in range(n_t):
            SC.fill_target_cells(tw_all[k], Lb, cells)
            x, y, z = s0 + k * v
            cnt, hit = _decision_search(
                lists, 0, k, x, y, z, tw_all[k], Lb, image_dz, cells, K, idx, d2, dq
            )
            hits += hit
            s = [SB.wrap_coordinate(c, Lb) for c in (x, y, z)]
            _check_against_brute_force(s, tw_all[k], Lb, image_dz, K, cnt, idx, d2)
        assert (hits > 0) == reuse


def test_first_list_builds_from_the_uniform_estimate():
    """Uniform targets: a swimmer's first search builds its list from the estimate of its
    K-th distance in one radius search (one build, a valid list) for nearly every swimmer,
    and returns the brute-force K nearest."""
    rng = np.random.default_rng(31)
    Lb, M, K, N = 2 * math.pi, 10000, 50, 300
    tw = rng.uniform(0, Lb, (3, M))
    cells = SC.target_cells(M, Lb)
    SC.fill_target_cells(tw, Lb, cells)
    lists = SL.neighbour_lists(N, K, np.zeros(2))
    dq = np.empty(SL.list_capacity(K))
    idx, d2 = np.zeros(K, np.int64), np.zeros(K)
    for i, s in enumerate(rng.uniform(-Lb, 2 * Lb, (N, 3))):
        cnt, _ = _decision_search(lists, i, 0, *s, tw, Lb, np.inf, cells, K, idx, d2, dq)
        w = [SB.wrap_coordinate(c, Lb) for c in s]
        _check_against_brute_force(w, tw, Lb, np.inf, K, cnt, idx, d2, independent=i < 5)
    one_build = (lists.builds == 1) & (lists.count >= K)
    assert one_build.mean() > 0.95


@pytest.mark.parametrize("image_dz", [np.inf, 0.5])
def test_first_build_falls_back_when_the_estimate_misses(image_dz):
    """Targets far from uniform: crowded around the swimmer (the estimate reaches more than
    a list holds, and so does any column of cells: no list) or all beyond a ball (it
    reaches too few): the first search still returns the brute-force K nearest (through the
    cell search), and in the second case leaves a valid list around its K-th distance."""
    rng = np.random.default_rng(5)
    Lb, M, K = 4.0, 2000, 20
    s = np.array([1.0, 2.0, 3.0])
    crowded = s[:, None] + rng.normal(scale=0.02, size=(3, M))
    # uniform but for an empty ball of radius 1 around the swimmer
    far = rng.uniform(0, Lb, (3, 4 * M))
    sep = np.array([brute_separation(s, t, Lb, np.inf) for t in far.T])
    far = far[:, np.linalg.norm(sep, axis=1) > 1.0][:, :M]
    for crowd, tw in ((True, crowded), (False, far)):
        tw = np.ascontiguousarray(tw - Lb * np.floor(tw / Lb))
        lists = SL.neighbour_lists(1, K, np.zeros(2))
        cells = SC.target_cells(M, Lb)
        SC.fill_target_cells(tw, Lb, cells)
        idx, d2 = np.zeros(K, np.int64), np.zeros(K)
        dq = np.empty(SL.list_capacity(K))
        cnt, _ = _decision_search(lists, 0, 0, *s, tw, Lb, image_dz, cells, K, idx, d2, dq)
        _check_against_brute_force(s, tw, Lb, image_dz, K, cnt, idx, d2)
        if not crowd:
            assert lists.count[0] >= K and lists.last_dK[0] == math.sqrt(d2[K - 1])


def test_uniform_kth_distance_bounds_the_kth_distance_of_uniform_targets():
    """The estimate is the hand-computed ball radius times (1 + 1/sqrt K); for uniform
    targets the K-th distance exceeds it for well under 1 % of the swimmers (3 standard
    deviations of a Poisson process); no estimate for M <= K or a reach beyond L/2."""
    K, M, Lb = 4, 3000, 1.0
    d = (3 * K / (4 * math.pi * M)) ** (1 / 3) * Lb * 1.5
    assert SL.uniform_kth_distance(K, M, Lb, 0.15) == pytest.approx(d, rel=1e-14)
    assert SL.uniform_kth_distance(50, 50, Lb, 0.15) == 0.0
    assert SL.uniform_kth_distance(50, 60, Lb, 0.15) == 0.0  # the reach would pass L/2
    rng = np.random.default_rng(9)
    K, M, Lb = 50, 10000, 2 * math.pi
    tw = rng.uniform(0, Lb, (3, M))
    est = SL.uniform_kth_distance(K, M, Lb, 0.15)
    idx, d2 = np.zeros(K, np.int64), np.zeros(K)
    cells = SC.target_cells(M, Lb)
    SC.fill_target_cells(tw, Lb, cells)
    over = 0
    n = 1500
    for s in rng.uniform(0, Lb, (n, 3)):
        SC.cell_search(*s, tw, Lb, np.inf, cells, K, idx, d2)
        over += math.sqrt(d2[K - 1]) > est
    assert over < 0.01 * n


def test_count_within_equals_a_direct_count():
    """The radius count of de-clumping through the cell list's copy of the points equals a
    direct count over the all-images separation (minimum image, no image rule), for points
    and centres outside the box and radii across cell sizes; only points of lower index
    count."""
    rng = np.random.default_rng(13)
    Lb, M = 2.0, 1500
    pw = rng.uniform(-Lb, 2 * Lb, (3, M))
    pw[:, :8] = pw[:, 8:16]  # duplicates: at distance 0 from each other
    cells = SC.target_cells(M, Lb)
    SC.fill_target_cells(pw, Lb, cells)
    for r in (0.0, 0.05, 0.3, 0.99):
        for p in rng.integers(0, M, 12):
            got = SC.count_within(*pw[:, p], pw, Lb, cells, r, p)
            ref = sum(
                np.linalg.norm(brute_separation(pw[:, p], pw[:, m], Lb, np.inf)) <= r
                for m in range(p)
            )
            assert got == ref, (r, p)
