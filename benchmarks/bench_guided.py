"""Benchmark: guided and swarm control steps against a local step, and the target search.

Prints per-swimmer-step costs (ns) measured in the same process on the same 64^3 gridded
flow, as ratios to a local (surfing) step (run alternately with each, so that a drift of the
machine's speed cancels), for greedy and predictive control at
N_target = 1e3 and 1e4 (predictive also without its neighbour lists, every search in the
cell list), and for the swarm at the swarm sizes of ``--sizes`` (default 1e3, 1e4, 3e4;
the local step is measured at each size, so every ratio is against a local step of the
same N in the same run); and the cost of finding the
nearest and the 50 nearest of M targets per swimmer: the cell-list search
(``search_cells.cell_search``, its fill per control time shown apart), the brute-force numba
search (same result exactly, image rule included; ``search_cells.cell_nearest`` hands it the
small-M cases where it is faster), and
``scipy.spatial.cKDTree(boxsize=L)`` (minimum image only: it cannot express the rule, so it
is a lower bound for a tree-based search); and the selection of the 50 smallest of n
distances, ``search_brute.select_smallest`` against Wirth's selection (its predecessor); and
the Eq. 8 solves of 50 candidates in ``interception.intercept_candidates`` (one vector
loop), with the count of packed square roots in its assembly (0: LLVM did not vectorise it).

    python benchmarks/bench_guided.py [--quick] [--sizes 1000,10000,30000] [--swarm-only]
        [--clock wall|cpu]

``--clock cpu`` times the local and swarm steps in CPU seconds of the process
(``time.process_time``, summed over its threads), which leaves out the time other jobs hold
the cores of a shared machine; with one thread it is the step's cost, with more the total
work (a serial part shows as no saving, not as a longer wait).
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np
from _timing import best_of, paired_best
from numba import njit

from turbnav.swim import guidance as G
from turbnav.swim import headings as S
from turbnav.swim import search_brute as SB
from turbnav.swim import search_cells as SC
from turbnav.swim import swarm as W
from turbnav.swim.guided_params import GuidedParams
from turbnav.swim.interception import intercept_candidates
from turbnav.swim.modes import GREEDY, PRED
from turbnav._numba import set_threads
from turbnav.flows.analytic import random_modes, sample_on_grid
from turbnav.flows.fields import GridFlow
from turbnav.swim.integrate import simulate

L = 2 * np.pi


def _flow(n=64, frames=6, dt=0.05):
    times = np.arange(frames) * dt
    return GridFlow(
        sample_on_grid(random_modes(40, 6, seed=1, amplitude=1.0), n, times, L), times, dt, L
    )


def _targets(M, times, seed=2):
    rng = np.random.default_rng(seed)
    start = rng.uniform(0, L, (3, M))
    v = rng.normal(size=(3, M)) * 0.5
    v[2] += 1.0
    pos = start[None] + times[:, None, None] * v[None]
    return G.TargetPaths(times=times, pos=pos, vel=np.repeat(v[None], times.size, axis=0))


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument(
        "--sizes",
        default=None,
        help="comma-separated swarm sizes N (default 1000,10000,30000; --quick: 1000)",
    )
    ap.add_argument(
        "--swarm-only",
        action="store_true",
        help="only the local and swarm steps (no guided runs, searches, selections)",
    )
    ap.add_argument("--clock", choices=("wall", "cpu"), default="wall")
    a = ap.parse_args(argv)
    clock = time.process_time if a.clock == "cpu" else time.perf_counter
    sizes = (
        [int(float(v)) for v in a.sizes.split(",")]
        if a.sizes
        else ([1000] if a.quick else [1000, 10000, 30000])
    )
    set_threads(a.threads)
    flow = _flow()
    dt, n_ctrl, sub = 0.005, (10 if a.quick else 40), 10
    T = n_ctrl * dt
    times = np.arange(n_ctrl + 1) * dt
    rep = 4 if a.quick else 6
    # radii as in the embedded flow: r_track = 10 eta ~ 0.64 (paper variant) and a small one
    # (0.05) where almost every swimmer intercepts: the expensive case
    params = {
        "r_track 0.64": GuidedParams(0.64, math.inf, 0.64, 1.2, 50),
        "r_track 0.05": GuidedParams(0.05, math.inf, 0.05, 1.2, 50),
    }
    kw = dict(T_E=2.3, baseline_code=S.SURF, baseline_param=0.7, substeps=sub, t_start=0.0)
    print(
        f"per swimmer-step cost, {a.threads} thread(s), 64^3 grid flow, {n_ctrl} control "
        f"intervals x {sub} substeps, {a.clock} clock"
    )
    for N in sizes:
        pos0 = np.random.default_rng(0).uniform(0, L, (3, N))
        steps = N * n_ctrl * sub
        simulate(
            flow,
            pos0[:, :10],
            1.0,
            2 * dt,
            dt,
            substeps=sub,
            strategy_code=S.SURF,
            strategy_param=0.7,
            t_start=0.0,
        )

        def local(pos0=pos0):
            simulate(
                flow,
                pos0,
                1.0,
                T,
                dt,
                substeps=sub,
                strategy_code=S.SURF,
                strategy_param=0.7,
                t_start=0.0,
            )

        t_loc = best_of(local, rep, clock=clock) / steps
        print(f"N = {N}: local (surf) step {t_loc * 1e9:.0f} ns")
        if N == 1000 and not a.swarm_only:
            for M in (1000, 10000):
                tg = _targets(M, times)
                for name, p in params.items():
                    for strat, label, lists_on in (
                        (GREEDY, "greedy", True),
                        (PRED, "pred", True),
                        (PRED, "pred, no lists", False),
                    ):
                        G.simulate_guided(
                            flow,
                            pos0[:, :10],
                            1.0,
                            2 * dt,
                            dt,
                            _targets(M, times[:3]),
                            p,
                            strat,
                            neighbour_lists_on=lists_on,
                            **kw,
                        )
                        t, t_ref = paired_best(
                            lambda: G.simulate_guided(
                                flow,
                                pos0,
                                1.0,
                                T,
                                dt,
                                tg,
                                p,
                                strat,
                                neighbour_lists_on=lists_on,
                                **kw,
                            ),
                            local,
                            rep,
                        )
                        print(
                            f"  guided {label:14s} N_target = {M:5d}, {name}: "
                            f"{t / steps * 1e9:6.0f} ns = {t / t_ref:.2f} x local"
                        )
        for p_t in (0.1, 0.5):
            p = params["r_track 0.64"]
            W.simulate_swarm(flow, pos0[:, :20], 1.0, 2 * dt, dt, p, p_t, 1.0, **kw)
            t, t_ref = paired_best(
                lambda: W.simulate_swarm(flow, pos0, 1.0, T, dt, p, p_t, 1.0, **kw),
                local,
                rep,
                clock=clock,
            )
            print(
                f"  swarm N = {N:5d}, p_target = {p_t}: {t / steps * 1e9:6.0f} ns "
                f"= {t / t_ref:.2f} x local"
            )
    if a.swarm_only:
        return

    # the search alone: nearest and 50 nearest of M targets for N swimmers, per swimmer
    from scipy.spatial import cKDTree

    rng = np.random.default_rng(5)
    N = 1000
    for M in (100, 300, 1000, 10000):
        sw = rng.uniform(0, L, (3, N))
        tw = rng.uniform(0, L, (3, M))
        cells = SC.target_cells(M, L)
        t_fill = best_of(lambda: SC.fill_target_cells(tw, L, cells), 3)
        tree_build = best_of(lambda: cKDTree(tw.T, boxsize=L), 3)
        tree = cKDTree(tw.T, boxsize=L)
        for K in (1, 50):
            brute, cell = _searches(sw, tw, cells, K)
            t_b = best_of(brute, 3) / N
            t_c = best_of(cell, 3) / N
            t_q = best_of(lambda: tree.query(sw.T, k=K), 3) / N
            print(
                f"{K} nearest of {M}: cell list ({cells.n_per_axis}^3 cells) "
                f"{t_c * 1e6:.2f} us/swimmer, brute force {t_b * 1e6:.2f} us "
                f"(brute/cells {t_b / t_c:.1f}); cKDTree {t_q * 1e6:.2f} us; per control "
                f"time: cell fill {t_fill * 1e3:.3f} ms, tree build {tree_build * 1e3:.2f} ms"
            )
    # the unordered K smallest of n distances (the controller's candidate set): the
    # library's histogram selection against Wirth's selection (its predecessor, kept here)
    for n, K in ((100, 50), (300, 50), (1000, 50)):
        q_rows = (rng.uniform(-L / 2, L / 2, (2000, 3, n)) ** 2).sum(axis=1)
        hist, wirth = _selections(q_rows, K)
        t_h = best_of(hist, 5) / q_rows.shape[0]
        t_w = best_of(wirth, 5) / q_rows.shape[0]
        print(
            f"{K} smallest of {n}: histogram selection {t_h * 1e9:.0f} ns, Wirth "
            f"{t_w * 1e9:.0f} ns (Wirth/histogram {t_w / t_h:.2f}; copies of the row included)"
        )
    # Eq. 8 for the 50 candidates of a decision in the vector loop, and whether LLVM
    # vectorised it (a fresh compile: numba does not disassemble code loaded from its cache)
    K, rows = 50, 4000
    cand_rows = np.zeros((rows, 8, K))
    cand_rows[:, :6] = rng.normal(size=(rows, 6, K)) * rng.choice([0.3, 1.0, 3.0], (rows, 1, K))
    _solve_rows(cand_rows)
    t_v = best_of(lambda: _solve_rows(cand_rows), 5) / (rows * K)
    fresh = njit(error_model="numpy")(intercept_candidates.py_func)
    fresh(cand_rows[0], K, 1.0, 0.3)
    asm = fresh.inspect_asm(fresh.signatures[0])
    packed = sum(
        line.split()[0] == "vsqrtpd"
        for line in asm.splitlines()
        if line.strip() and not line.strip().startswith((".", "#"))
    )
    print(
        f"Eq. 8 solves in intercept_candidates: {t_v * 1e9:.1f} ns per candidate; packed "
        f"square roots (vsqrtpd) in its assembly: {packed}"
    )


@njit(cache=True)
def _solve_rows(cand_rows):
    s = 0.0
    for r in range(cand_rows.shape[0]):
        cand = cand_rows[r]
        intercept_candidates(cand, cand.shape[1], 1.0, 0.3)
        s += cand[7, 0]
    return s


@njit(cache=True)
def _wirth_select(q, m, n, K, idx, d2):
    """Wirth's selection of the K smallest (distance, then index), the K-th last: the
    reference of the histogram selection (reorders ``q``, ``m``)."""
    cnt = min(K, n)
    if cnt < n:
        kth = cnt - 1
        lo = 0
        hi = n - 1
        while lo < hi:
            pq = q[kth]
            pm = m[kth]
            a = lo
            b = hi
            while a <= b:
                while SB.precedes(q[a], m[a], pq, pm):
                    a += 1
                while SB.precedes(pq, pm, q[b], m[b]):
                    b -= 1
                if a <= b:
                    q[a], q[b] = q[b], q[a]
                    m[a], m[b] = m[b], m[a]
                    a += 1
                    b -= 1
            if b < kth:
                lo = a
            if kth < a:
                hi = b
    last = 0
    for p in range(cnt):
        idx[p] = m[p]
        d2[p] = q[p]
        if SB.precedes(d2[last], idx[last], d2[p], idx[p]):
            last = p
    if cnt > 0:
        d2[last], d2[cnt - 1] = d2[cnt - 1], d2[last]
        idx[last], idx[cnt - 1] = idx[cnt - 1], idx[last]
    return cnt


@njit(cache=True)
def _select_rows(q_rows, K, wirth):
    n = q_rows.shape[1]
    q = np.empty(n)
    m = np.empty(n, np.int64)
    idx = np.empty(K, np.int64)
    d2 = np.empty(K)
    counts = SB.selection_counts()
    s = 0.0
    for r in range(q_rows.shape[0]):
        q[:] = q_rows[r]
        m[:] = np.arange(n)
        if wirth:
            c = _wirth_select(q, m, n, K, idx, d2)
        else:
            c = SB.select_smallest(q, m, n, K, idx, d2, counts)
        s += d2[c - 1]
    return s


def _selections(q_rows, K):
    a = _select_rows(q_rows, K, False)
    b = _select_rows(q_rows, K, True)
    assert a == b, "the two selections disagree on the K-th"
    return lambda: _select_rows(q_rows, K, False), lambda: _select_rows(q_rows, K, True)


def _searches(sw, tw, cells, K):
    @njit(cache=True)
    def brute(sw, tw, K, idx, d2):
        s = 0
        for i in range(sw.shape[1]):
            s += SB.nearest_targets(sw[0, i], sw[1, i], sw[2, i], tw, L, np.inf, K, idx, d2)
        return s

    @njit(cache=True)
    def cell(sw, tw, cells, K, idx, d2):
        s = 0
        for i in range(sw.shape[1]):
            s += SC.cell_search(sw[0, i], sw[1, i], sw[2, i], tw, L, np.inf, cells, K, idx, d2)
        return s

    idx = np.zeros(K, np.int64)
    d2 = np.zeros(K)
    brute(sw, tw, K, idx, d2)
    cell(sw, tw, cells, K, idx, d2)
    return lambda: brute(sw, tw, K, idx, d2), lambda: cell(sw, tw, cells, K, idx, d2)


if __name__ == "__main__":
    main()
