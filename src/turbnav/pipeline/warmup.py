"""Compile every numba kernel once, on tiny inputs, so later parallel jobs only load caches.

Run in the workflow's ``onstart`` before any job: parallel first compilations into one cache
directory can crash (numba issues #4807, #10128, #10434). The argument types here must match
those of real runs (float32 C-contiguous frame windows, float64 positions), or the real runs
would compile again.

Two parts: the DNS kernels (:func:`compile_dns`, the only kernels the flow jobs run, in
processes of their own) and the swimmer kernels (:func:`compile_swimmers`). Where every job
that runs swimmer kernels is a thread of the Snakemake process (in-process swimmer jobs, no
JHTDB speed jobs), :func:`start_background` compiles the DNS kernels at once and the swimmer
kernels in a background thread, so a cold cache (a fresh machine, or any edit of the package,
which keys the cache directory) compiles while the DNS job runs instead of before it; the
in-process jobs call :func:`wait_ready` first. No other process compiles swimmer kernels in
that case, so nothing races for the cache.
"""

from __future__ import annotations

import atexit
import os
import tempfile
import threading
import time
import traceback
from pathlib import Path

import numpy as np

from turbnav.pipeline.warmup_wait import BACKGROUND, wait_ready

__all__ = ["compile_all", "compile_dns", "compile_swimmers", "start_background", "wait_ready"]


def _guided_and_swarm(flow, pos0) -> None:
    """One tiny guided run per strategy and one swarm: the guided and swarm jobs compile
    nothing of their own either (their kernels are not in :func:`simulate`'s closure)."""
    from turbnav.swim.guidance import TargetPaths, simulate_guided
    from turbnav.swim.guided_params import GuidedParams
    from turbnav.swim.headings import SURF
    from turbnav.swim.modes import GREEDY, PRED
    from turbnav.swim.swarm import simulate_swarm

    times = np.arange(3) * 0.1
    tpos = np.repeat(pos0[None], times.size, axis=0)
    targets = TargetPaths(times=times, pos=tpos, vel=np.zeros_like(tpos))
    params = GuidedParams(
        r_track=0.3,
        image_dz=np.inf,
        aim_margin=0.3,
        smoothing_time=0.5,
        n_candidates=2,
        reaim=True,
    )
    kw = dict(T_E=1.0, baseline_code=SURF, baseline_param=0.1, substeps=2, t_start=0.0)
    for strategy in (GREEDY, PRED):
        simulate_guided(flow, pos0, 0.5, 0.2, 0.1, targets, params, strategy, **kw)
    simulate_swarm(flow, pos0, 0.5, 0.2, 0.1, params, p_target=0.5, T_p=0.2, **kw)


def compile_swimmers(evaluate: bool = True) -> None:
    """Compile (or load) the kernels of local, guided and swarm runs, and those of the
    registered plug-in strategies (config ``plugins``, loaded before); with ``evaluate``
    also the public many-point evaluation (``Flow.evaluate``), which no store-flow job of
    the workflow calls (the lockstep drivers of point-query flows do), so the background
    warm-up leaves it out: in that case nothing but the Snakemake process compiles, and a
    caller that needs it compiles it there under numba's compiler lock."""
    from turbnav.flows.analytic import random_modes, sample_on_grid
    from turbnav.flows.fields import GridFlow, ModeFlow
    from turbnav.swim.integrate import simulate
    from turbnav.swim.registry import plugin_strategies

    modes = random_modes(4, 2, seed=0)
    n, L = 8, 2 * np.pi
    times = np.arange(4) * 0.1
    grid = GridFlow(sample_on_grid(modes, n, times, L), times, 0.1, L)
    pos0 = np.random.default_rng(0).uniform(0, L, (3, 4))
    codes = [np.array([0, 1, 2, 2], dtype=np.int64)]
    plugins = plugin_strategies()
    if plugins:  # one kernel module serves every plug-in (turbnav.swim.plugin_kernels)
        codes.append(np.array([plugins[i % len(plugins)].code for i in range(4)]))
    param = np.array([0.0, 0.5, 0.1, 0.0])
    for flow in (grid, ModeFlow(modes, L)):
        if evaluate:
            flow.evaluate(0.05, pos0[0], pos0[1], pos0[2])
        for code in codes:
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


def compile_dns() -> None:
    """Compile (or load) the kernels of the DNS (the flow jobs)."""
    from turbnav.flows.dns import SpectralNS

    ns = SpectralNS(8, 0.1, 0.1)
    ns.set_random_initial(0, 0.5, 2.0)
    ns.step_cfl(0.5)
    ns.diagnostics()


def compile_all(verbose: bool = True) -> float:
    """Trigger compilation (or cache loading) of every kernel; returns the seconds taken."""
    t0 = time.perf_counter()
    compile_swimmers()
    compile_dns()
    dt = time.perf_counter() - t0
    if verbose:
        print(f"[warmup] numba kernels ready in {dt:.1f} s", flush=True)
    return dt


def _compiling_marker() -> Path:
    """A file that exists while the background compilation runs, named to the flow jobs
    (processes started by this one) by :data:`turbnav.flows.dns.COMPILING_BESIDE_ENV`: a
    DNS steps on one thread meanwhile. Removed when the compilation ends, or at exit."""
    from turbnav.flows.dns import COMPILING_BESIDE_ENV

    fd, name = tempfile.mkstemp(prefix="turbnav-compiling-")
    os.close(fd)
    marker = Path(name)
    os.environ[COMPILING_BESIDE_ENV] = name
    atexit.register(marker.unlink, missing_ok=True)
    return marker


def start_background(verbose: bool = True) -> threading.Thread:
    """Compile the DNS kernels now and the swimmer kernels in a daemon thread (see the
    module docstring for when that is safe); :func:`wait_ready` waits for the thread."""
    t0 = time.perf_counter()
    compile_dns()
    if verbose:
        print(f"[warmup] DNS kernels ready in {time.perf_counter() - t0:.1f} s", flush=True)

    marker = _compiling_marker()

    def run():
        t1 = time.perf_counter()
        try:
            compile_swimmers(evaluate=False)
        except BaseException as e:  # noqa: BLE001 - handed to every waiting job
            BACKGROUND["error"] = e
            if verbose:
                print("[warmup] compiling the swimmer kernels failed:", flush=True)
                traceback.print_exc()
            return
        finally:
            marker.unlink(missing_ok=True)
        if verbose:
            dt = time.perf_counter() - t1
            print(f"[warmup] swimmer kernels ready in {dt:.1f} s (background)", flush=True)

    th = threading.Thread(target=run, name="turbnav-warmup", daemon=True)
    BACKGROUND.update(thread=th, error=None)
    th.start()
    return th
