"""Benchmark: guided and swarm control steps against a local step, and the target search.

Prints per-swimmer-step costs (ns) measured in the same process on the same 64^3 gridded
flow, as ratios to a local (surfing) step (run alternately with each, so that a drift of the
machine's speed cancels), for greedy and predictive control at the target counts of
``--targets`` (default 1e3 and 1e4; predictive also without its neighbour lists, every
search in the cell list), and for the swarm at the swarm sizes of ``--sizes`` (default 1e3,
1e4, 3e4) and at the target counts of ``--targets`` (p_target 0.5, N = 2 N_target; but for
``--quick`` also p_target 0.1, N = 10 N_target); the local step is measured at each size,
so every ratio is against a local step of the same N in the same run. A table of these
ratios by case and target count follows; with ``--before SRC`` the same ratios of another
version (the source tree SRC, e.g. ``git archive`` of an older commit), measured by this
script in a process of its own just before, stand beside them.

Then the crossover of the target search: brute force against the cell list and the
neighbour lists, per search, over the number of targets (the nearest and the 50 nearest),
warm and with a swimmer interval's worth of memory traffic between two searches, beside the
switch of ``search_cells.brute_is_faster``; the cost of finding the nearest and the 50
nearest of M targets per swimmer: the cell-list search (``search_cells.cell_search``, its
fill per control time shown apart), the brute-force numba search (same result exactly,
image rule included), and ``scipy.spatial.cKDTree(boxsize=L)`` (minimum image only: it
cannot express the rule, so it is a lower bound for a tree-based search); the selection of
the 50 smallest of n distances, ``search_brute.select_smallest`` against Wirth's selection
(its predecessor); and the Eq. 8 solves of 50 candidates in
``interception.intercept_candidates`` (one vector loop), with the count of packed square
roots in its assembly (0: LLVM did not vectorise it).

    python benchmarks/bench_guided.py [--quick] [--targets 1000,10000]
        [--sizes 1000,10000,30000] [--swarm-only | --steps-only] [--clock wall|cpu]
        [--before SRC]

``--clock cpu`` times the steps in CPU seconds of the process (``time.process_time``,
summed over its threads), which leaves out the time other jobs hold the cores of a shared
machine; with one thread it is the step's cost, with more the total work (a serial part
shows as no saving, not as a longer wait).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time

import numpy as np
from _timing import best_of, interleaved_best, paired_best
from numba import njit

from turbnav.swim import guidance as G
from turbnav.swim import headings as S
from turbnav.swim import search_brute as SB
from turbnav.swim import search_cells as SC
from turbnav.swim import search_lists as SL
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
        "--targets",
        default="1000,10000",
        help="comma-separated target counts of the guided and the per-target swarm rows",
    )
    ap.add_argument(
        "--swarm-only",
        action="store_true",
        help="only the local and swarm steps (no guided runs, searches, selections)",
    )
    ap.add_argument(
        "--steps-only",
        action="store_true",
        help="only the step ratios (no searches, selections, solves)",
    )
    ap.add_argument("--clock", choices=("wall", "cpu"), default="wall")
    ap.add_argument(
        "--before",
        default=None,
        metavar="SRC",
        help="a source tree of another version (its src/ is put first on PYTHONPATH): its "
        "step ratios are measured by this script in a process of their own right before "
        "this one's, and printed beside them",
    )
    ap.add_argument("--json", default=None, help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    before = _run_before(a, argv) if a.before else None
    clock = time.process_time if a.clock == "cpu" else time.perf_counter
    sizes = (
        [int(float(v)) for v in a.sizes.split(",")]
        if a.sizes
        else ([1000] if a.quick else [1000, 10000, 30000])
    )
    targets = [int(float(v)) for v in a.targets.split(",")]
    set_threads(a.threads)
    flow = _flow()
    dt, n_ctrl, sub = 0.005, (10 if a.quick else 40), 10
    T = n_ctrl * dt
    times = np.arange(n_ctrl + 1) * dt
    rep = 4 if a.quick else 6
    # radii as in the embedded flow: r_track = 10 eta ~ 0.64 (paper variant) and a small one
    # (0.05) where nobody tracks, so that every decision searches its K nearest (most then
    # swim the baseline: within this short run few interceptions can end in time)
    params = {
        "r_track 0.64": GuidedParams(0.64, math.inf, 0.64, 1.2, 50),
        "r_track 0.05": GuidedParams(0.05, math.inf, 0.05, 1.2, 50),
    }
    kw = dict(T_E=2.3, baseline_code=S.SURF, baseline_param=0.7, substeps=sub, t_start=0.0)
    print(
        f"per swimmer-step cost, {a.threads} thread(s), 64^3 grid flow, {n_ctrl} control "
        f"intervals x {sub} substeps, {a.clock} clock; load average "
        + " ".join(f"{v:.2f}" for v in os.getloadavg())
    )
    summary = {}

    def local_of(pos0):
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

        def local():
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

        return local

    def swarm_row(N, p_t, local, steps):
        pos0 = np.random.default_rng(0).uniform(0, L, (3, N))
        p = params["r_track 0.64"]
        W.simulate_swarm(flow, pos0[:, :20], 1.0, 2 * dt, dt, p, p_t, 1.0, **kw)
        t, t_ref = paired_best(
            lambda: W.simulate_swarm(flow, pos0, 1.0, T, dt, p, p_t, 1.0, **kw),
            local,
            rep,
            clock=clock,
        )
        m = W.n_targets_of(p_t, N)
        print(
            f"  swarm N = {N:6d}, p_target = {p_t} (N_target = {m}): "
            f"{t / steps * 1e9:6.0f} ns = {t / t_ref:.2f} x local"
        )
        return m, t / t_ref

    for N in sizes:
        pos0 = np.random.default_rng(0).uniform(0, L, (3, N))
        steps = N * n_ctrl * sub
        local = local_of(pos0)
        t_loc = best_of(local, rep, clock=clock) / steps
        print(f"N = {N}: local (surf) step {t_loc * 1e9:.0f} ns")
        if N == 1000 and not a.swarm_only:
            for M in targets:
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
                            clock=clock,
                        )
                        print(
                            f"  guided {label:14s} N_target = {M:5d}, {name}: "
                            f"{t / steps * 1e9:6.0f} ns = {t / t_ref:.2f} x local"
                        )
                        if lists_on:
                            summary[f"guided {label}, {name}", M] = t / t_ref
        for p_t in (0.1, 0.5):
            swarm_row(N, p_t, local, steps)
    # the swarm at given target counts: p_target 0.5 (N = 2 N_target) and, but for --quick,
    # 0.1 (N = 10 N_target); each against a local step of its own N
    for M in targets:
        for p_t in (0.5,) if a.quick else (0.5, 0.1):
            N = int(round(M / p_t))
            pos0 = np.random.default_rng(0).uniform(0, L, (3, N))
            m, r = swarm_row(N, p_t, local_of(pos0), N * n_ctrl * sub)
            summary[f"swarm, p_target {p_t}", m] = r
    _print_summary(summary, targets, before, a.before)
    if a.json:
        with open(a.json, "w") as f:
            json.dump([[k[0], k[1], v] for k, v in summary.items()], f)
    if a.swarm_only or a.steps_only:
        return
    _crossover(a.quick)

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


def _run_before(a, argv):
    """The step ratios of the source tree ``a.before``: this script with the same options
    in a process whose ``PYTHONPATH`` starts with that tree's ``src``."""
    argv = list(sys.argv[1:] if argv is None else argv)
    i = argv.index("--before")
    del argv[i : i + 2]
    env = dict(os.environ)
    env["PYTHONPATH"] = os.path.join(a.before, "src") + os.pathsep + env.get("PYTHONPATH", "")
    env.pop("NUMBA_CACHE_DIR", None)  # each tree's own cache (keyed by its source digest)
    with tempfile.TemporaryDirectory() as d:
        out = os.path.join(d, "before.json")
        cmd = [sys.executable, os.path.abspath(__file__), *argv, "--steps-only", "--json", out]
        print(f"before: {a.before} (a process of its own, run first)", flush=True)
        subprocess.run(cmd, env=env, check=True, stdout=subprocess.DEVNULL)
        with open(out) as f:
            return {(k, m): v for k, m, v in json.load(f)}


def _print_summary(summary, targets, before=None, before_src=None):
    """The step ratios to a local step of the same N, by case and target count (with
    ``before``: that version's, measured in its own process, beside them)."""
    cases = list(dict.fromkeys(k for k, _ in summary))
    head = "".join(f" | N_target {m:g}" for m in targets)
    print(f"\nstep / local step of the same N{' (before -> after)' if before else ''}:")
    print(f"  {'case':34s}{head}")
    for c in cases:
        cols = []
        for m in targets:
            v = summary.get((c, m))
            if v is None:
                cols.append(f" | {'':>11s}")
            elif before and (c, m) in before:
                cols.append(f" | {before[c, m]:.2f} -> {v:.2f}")
            else:
                cols.append(f" | {v:11.2f}")
        print(f"  {c:34s}" + "".join(cols))
    if before:
        print(f"  (before: {before_src})")


def _crossover(quick):
    """Brute force against the cell list, per search, over the number of targets M: the
    nearest (K = 1) and the 50 nearest (K = 50), as a decision makes them (brute force:
    every distance, then for K > 1 the linear-time selection; the cell list: its search of
    the K nearest, sorted; for K = 50 also the neighbour lists: a new list from the previous
    K-th distance and a selection, as the swarm searches, and the mix of a guided run, 4 of
    5 searches answered by a list query), warm and "in a run" (``STREAM_BYTES`` read
    between two searches, as a swimmer's interval reads the flow; that reading's own time
    taken off), and the M below which brute force is faster, beside the switch of
    ``search_cells.brute_is_faster``."""
    rng = np.random.default_rng(7)
    N = 1000 if quick else 3000
    grid = (25, 50, 75, 100, 150, 200, 300, 400, 600, 1000, 3000)
    none = np.zeros(0)
    big = rng.uniform(0, 1, 8 << 20)  # 64 MB, beyond the caches
    print(
        f"\ncrossover, brute force against the cell list ({N} random swimmers, uniform "
        f"targets, us per search, best of 7, CPU clock):"
    )
    for label, buf in (("warm", none), ("in a run", big)):
        for K in (1, 50):
            rows, cross = [], {}
            for M in grid:
                if M < K:
                    continue
                sw = rng.uniform(0, L, (3, N))
                tw = rng.uniform(0, L, (3, M))
                cells = SC.target_cells(M, L)
                SC.fill_target_cells(tw, L, cells)
                dq = np.empty(M)
                order = np.arange(M)
                idx = np.empty(max(K, 2), np.int64)
                d2 = np.empty(max(K, 2))
                counts = SB.selection_counts()
                fns = {
                    "stream": lambda: _stream_only(buf, N),
                    "brute": lambda: _brute_path(sw, tw, K, dq, order, idx, d2, counts, buf),
                    "cells": lambda: _cell_path(sw, tw, cells, K, idx, d2, buf),
                }
                if K > 1:
                    lists = SL.neighbour_lists(N, K, reuse=False)
                    dql = np.empty(SL.list_capacity(K))
                    _list_path(sw, tw, cells, lists, K, idx, d2, counts, dql, True, buf)
                    fns["list build"] = lambda: _list_path(
                        sw, tw, cells, lists, K, idx, d2, counts, dql, True, buf
                    )
                    fns["list query"] = lambda: _list_path(
                        sw, tw, cells, lists, K, idx, d2, counts, dql, False, buf
                    )
                t = interleaved_best(fns, 7, warm=True, clock=time.process_time)
                t = {k: (v - t["stream"]) / N * 1e6 for k, v in t.items()}
                if K > 1:
                    t["guided lists"] = 0.8 * t["list query"] + 0.2 * t["list build"]
                cols = (
                    ("brute", "cells", "list build", "guided lists")
                    if K > 1
                    else ("brute", "cells")
                )
                rows.append(f"M {M}: " + " / ".join(f"{t[c]:.2f}" for c in cols))
                for c in cols[1:]:
                    if c not in cross and t[c] < t["brute"]:
                        cross[c] = M
            print(f"  {label}, K = {K} ({' / '.join(cols)}): " + ", ".join(rows))
            print(
                f"  {label}, K = {K}: faster than brute force from M = "
                + ", ".join(f"{cross.get(c)} ({c})" for c in cols[1:])
                + f"; the code searches by brute force up to M = "
                f"{max(SC.BRUTE_MAX_TARGETS, SC.BRUTE_PER_CANDIDATE * K)}"
            )


@njit(cache=True)
def _stream_only(buf, n):
    s = 0.0
    for i in range(n):
        s += _stream(buf, i)
    return s


#: bytes read between two searches in the crossover's "in a run" rows: about what a swimmer's
#: control interval reads of the flow (12 Lagrange-4 evaluations of ~50 cache lines)
STREAM_BYTES = 32 * 1024


@njit(cache=True, inline="always")
def _stream(buf, i):
    """Read ``STREAM_BYTES`` of ``buf`` (one float per cache line), a different stretch for
    each ``i``: what the flow evaluations of a swimmer's interval do to the caches between
    two of its searches. 0 for an empty ``buf``."""
    n = buf.shape[0]
    if n == 0:
        return 0.0
    step = STREAM_BYTES // 8
    off = (i * step) % (n - step)
    s = 0.0
    for j in range(off, off + step, 8):
        s += buf[j]
    return s


@njit(cache=True)
def _brute_path(sw, tw, K, dq, order, idx, d2, counts, buf):
    s = 0.0
    M = tw.shape[1]
    for i in range(sw.shape[1]):
        s += _stream(buf, i)
        m, q = SB.target_distances(sw[0, i], sw[1, i], sw[2, i], tw, L, np.inf, dq)
        s += q
        if K > 1:
            c = SB.select_smallest(dq, order, M, K, idx, d2, counts)
            s += d2[c - 1]
    return s


@njit(cache=True)
def _cell_path(sw, tw, cells, K, idx, d2, buf):
    s = 0.0
    for i in range(sw.shape[1]):
        s += _stream(buf, i)
        c = SC.cell_search(sw[0, i], sw[1, i], sw[2, i], tw, L, np.inf, cells, K, idx, d2)
        s += d2[c - 1]
    return s


@njit(cache=True)
def _list_path(sw, tw, cells, lists, K, idx, d2, counts, dq, build, buf):
    """Per swimmer the K nearest through its neighbour list: ``build``, a new list from
    its previous K-th distance and a selection (as the swarm searches, and a guided
    swimmer whose list expired), else the query of the list it holds (its members'
    distances and the selection)."""
    s = 0.0
    for i in range(sw.shape[1]):
        s += _stream(buf, i)
        x, y, z = sw[0, i], sw[1, i], sw[2, i]
        if build:
            c = SL.list_search_to(
                lists, i, 0, x, y, z, x, y, z, tw, L, np.inf, cells, K, idx, d2, counts, dq
            )
        else:
            SL.list_distances_to(lists, i, x, y, z, tw, L, np.inf, dq)
            c = SL.list_select_from(lists, i, K, idx, d2, counts, dq)
        s += d2[c - 1]
    return s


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
