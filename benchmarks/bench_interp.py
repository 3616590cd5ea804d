"""Benchmark of turbnav.interp.grid_eval (Lagrange-4 u and A, linear in time).

Run: ``python benchmarks/bench_interp.py [--quick]``

A 64^3 random solenoidal field (40 modes, |k| <= 4) in a window of 2 frames; random points
uniform in the box and random times between the frames. For N = 1e3, 1e4, 1e5 points and
1 and 2 numba threads it prints the cost in ns per point per core (wall time x threads / N,
best of 5 after a warm-up) for u only and u+A, with the default locality sort and without it,
next to the NumPy-vectorised reference of the same scheme (N = 1e4, 1 process) measured in
the same run, and the ratio NumPy / numba (1 thread).

Timings on a shared 2-core machine are noisy: the best of 5 is the least disturbed sample.
"""
from __future__ import annotations

import argparse
import time

import numba
import numpy as np

from turbnav import analytic, fields, interp
from turbnav._numba import set_threads


def best_of(fn, repeats=5):
    fn()  # warm-up (compilation, caches, page faults)
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="N up to 1e4 only, 3 repeats")
    args = ap.parse_args(argv)
    repeats = 3 if args.quick else 5
    sizes = [1_000, 10_000] if args.quick else [1_000, 10_000, 100_000]

    L = 2 * np.pi
    n = 64
    modes = analytic.random_modes(40, 4, seed=7, time_dependent=True)
    dt = 0.1
    frames = analytic.sample_on_grid(modes, n, [0.0, dt], L)
    rng = np.random.default_rng(1)
    max_threads = numba.config.NUMBA_NUM_THREADS
    thread_counts = [c for c in (1, 2) if c <= max_threads]

    print(f"grid {n}^3, 2 frames ({frames.nbytes / 2**20:.1f} MiB float32), numba {numba.__version__}, "
          f"up to {max_threads} threads; ns/point/core = wall * threads / N, best of {repeats}")

    # NumPy reference at N = 1e4 (u only and u+A)
    nref = 10_000
    xr, yr, zr = rng.uniform(0, L, (3, nref))
    tr = rng.uniform(0, dt, nref)
    ref = {}
    for grad in (False, True):
        sec = best_of(lambda: interp.grid_eval_numpy(frames, 0.0, dt, L, tr, xr, yr, zr, want_grad=grad), repeats)
        ref[grad] = sec / nref * 1e9
    print(f"numpy reference (N={nref}): u only {ref[False]:.0f} ns/point, u+A {ref[True]:.0f} ns/point")

    header = f"{'N':>7} {'threads':>7} {'u only':>9} {'u+A':>9} {'u+A unsorted':>13} {'numpy/numba u':>14} {'numpy/numba u+A':>16}"
    print(header)
    for N in sizes:
        x, y, z = rng.uniform(0, L, (3, N))
        t = rng.uniform(0, dt, N)
        for nt in thread_counts:
            set_threads(nt)
            res = {}
            for grad in (False, True):
                sec = best_of(lambda: fields.grid_eval(frames, 0.0, dt, L, t, x, y, z, want_grad=grad), repeats)
                res[grad] = sec * nt / N * 1e9
            sec = best_of(lambda: fields.grid_eval(frames, 0.0, dt, L, t, x, y, z, want_grad=True, sort=False), repeats)
            uns = sec * nt / N * 1e9
            print(f"{N:>7} {nt:>7} {res[False]:>9.0f} {res[True]:>9.0f} {uns:>13.0f} "
                  f"{ref[False] / res[False]:>14.0f} {ref[True] / res[True]:>16.0f}")
    set_threads(max_threads)


if __name__ == "__main__":
    main()
