"""Compile every numba kernel once, on tiny inputs, so later parallel jobs only load caches.

Run by the workflow's ``numba_warmup`` rule before any simulation rule: parallel first
compilations into one cache directory can crash (numba issues #4807, #10128, #10434).
The argument types here must match those of real runs (float32 C-contiguous frame windows,
float64 positions), or the real runs would compile again.
"""

from __future__ import annotations

import time

import numpy as np


def _guided_and_swarm(flow, pos0) -> None:
    """One tiny guided run per strategy and one swarm: the guided and swarm jobs compile
    nothing of their own either (their kernels are not in :func:`simulate`'s closure)."""
    from . import guidance as G
    from . import strategies as S
    from .swarm import simulate_swarm

    times = np.arange(3) * 0.1
    tpos = np.repeat(pos0[None], times.size, axis=0)
    targets = G.TargetPaths(times=times, pos=tpos, vel=np.zeros_like(tpos))
    params = G.GuidedParams(
        r_track=0.3,
        image_dz=np.inf,
        aim_margin=0.3,
        smoothing_time=0.5,
        n_candidates=2,
        reaim=True,
    )
    kw = dict(T_E=1.0, baseline_code=S.SURF, baseline_param=0.1, substeps=2, t_start=0.0)
    for strategy in (G.GREEDY, G.PRED):
        G.simulate_guided(flow, pos0, 0.5, 0.2, 0.1, targets, params, strategy, **kw)
    simulate_swarm(flow, pos0, 0.5, 0.2, 0.1, params, p_target=0.5, T_p=0.2, **kw)


def compile_all(verbose: bool = True) -> float:
    """Trigger compilation (or cache loading) of every kernel; returns the seconds taken."""
    from .analytic import random_modes, sample_on_grid
    from .fields import GridFlow, ModeFlow
    from .integrate import simulate

    t0 = time.perf_counter()
    modes = random_modes(4, 2, seed=0)
    n, L = 8, 2 * np.pi
    times = np.arange(4) * 0.1
    grid = GridFlow(sample_on_grid(modes, n, times, L), times, 0.1, L)
    pos0 = np.random.default_rng(0).uniform(0, L, (3, 4))
    code = np.array([0, 1, 2, 2], dtype=np.int64)
    param = np.array([0.0, 0.5, 0.1, 0.0])
    for flow in (grid, ModeFlow(modes, L)):
        flow.evaluate(0.05, pos0[0], pos0[1], pos0[2])
        for sampling in ("every_step", "paper"):
            simulate(
                flow,
                pos0,
                0.5,
                0.2,
                0.1,
                substeps=2,
                strategy_code=code,
                strategy_param=param,
                sampling=sampling,
                t_start=0.0,
            )
        _guided_and_swarm(flow, pos0)
    from .dns import SpectralNS

    ns = SpectralNS(8, 0.1, 0.1)
    ns.set_random_initial(0, 0.5, 2.0)
    ns.step_cfl(0.5)
    ns.diagnostics()
    dt = time.perf_counter() - t0
    if verbose:
        print(f"[warmup] numba kernels ready in {dt:.1f} s", flush=True)
    return dt
