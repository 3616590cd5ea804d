"""Pseudo-spectral DNS of forced, statistically stationary homogeneous isotropic turbulence.

The embedded default flow source of turbnav (the others: JHTDB, :mod:`turbnav.jhtdb`, and
users' stores): the paper's flow is of this kind, at 1024^3. Everything is in simulation
units: a 2*pi-periodic box (wavenumbers are integers) and the DNS time unit.

This module runs a DNS and records its frames (:func:`run_dns`). The pieces:

- :mod:`turbnav.flows.dns_params`: :class:`DNSParams` and :func:`dealias_k_max` (no numba,
  no FFT: what configuration checks need);
- :mod:`turbnav.flows.dns_solver`: :class:`SpectralNS`, the spectral state and its RK4
  step, with the numerics and the forcing described in its docstring;
- :mod:`turbnav.flows.dns_fft`: the batched (pruned) real FFTs on pyfftw or scipy;
- :mod:`turbnav.flows.dns_kernels`: the fused element-wise numba kernels.

:class:`DNSParams`, :class:`SpectralNS` and :func:`dealias_k_max` are importable from here.

Initial field, spin-up, recording
---------------------------------
- Initial field: a random solenoidal field from ``numpy.random.default_rng(seed)`` (white
  noise, projected, each shell rescaled to ``E0(k) ~ k^4 exp(-2 (k/k0)^2)``), with total
  energy ``init_energy``. Same seed and same FFT backend give bit-identical frames, also
  across thread counts (the default store on 1 and on 2 threads, and thread switches
  mid-run, ``tests/test_dns.py``: the transforms split the same 1-D lines over threads,
  the numba kernels never reduce across threads).
- Spin-up criterion (``spinup_*`` parameters): the elapsed number of large-eddy times is
  ``int dt / T_L(t)`` with ``T_L = L_int/u'`` from the instantaneous spectrum. After at least
  ``spinup_min_T_L`` of them, the flow is declared stationary at the first step where, with a
  window ``W = spinup_window_T_L * T_L``, the time-means of the energy E and of the
  dissipation epsilon over ``[t-W, t]`` differ from those over ``[t-2W, t-W]`` by less than
  ``spinup_tol`` (relative, default 0.1), and the mean epsilon over ``[t-2W, t]`` is within
  ``spinup_tol_power`` (default 0.05) of P, its stationary value under constant power (the
  energy keeps drifting while the cascade is still building up, with epsilon below P). The
  spin-up stops anyway after ``spinup_max_T_L`` (``meta["spinup_converged"]`` is then
  False). At 64^3, nu = 0.012 this gives ~6 T_L (~14 time units, ~1100 steps).
- Recording: the frame interval is ``dt_store`` (simulation time) if given, else
  ``dt_store_tau_eta * tau_eta`` with ``tau_eta = (nu/eps)^(1/2)`` from the last spin-up
  window. The duration is ``duration`` in units of ``duration_unit`` ("T_L" or "tau_eta",
  measured the same way). Each frame interval is an integer number of RK4 steps: the CFL
  step is computed at the start of the interval and shrunk to ``dt_store / ceil(...)``.
  Recorded times start at 0.
"""

from __future__ import annotations

import math
import os
import time as _time
from dataclasses import asdict
from typing import Callable

import numpy as np

from turbnav import __version__
from turbnav.flows.dns_params import TWO_PI, DNSParams, dealias_k_max
from turbnav.flows.dns_solver import SpectralNS

__all__ = [
    "COMPILING_BESIDE_ENV",
    "DNSParams",
    "SpectralNS",
    "run_dns",
    "run_dns_arrays",
    "dealias_k_max",
    "TWO_PI",
]

#: environment variable naming a file that exists while the workflow compiles the swimmer
#: kernels in a background thread beside the flow job (``turbnav.pipeline.warmup``)
COMPILING_BESIDE_ENV = "TURBNAV_COMPILING_BESIDE"


class _CoresShared:
    """The DNS on one thread while a compilation runs beside it, on its own threads after.

    On this project's 2-core machine the second FFT thread costs 25-40 % more CPU per step
    for 0-15 % less wall, and beside the compilation one thread stepped faster than two
    (docs/history/2026-12-25-cold-workflow-states.md): the core is better left to the
    compilation. The results do not depend on the thread count
    (:meth:`SpectralNS.set_threads`)."""

    def __init__(self, ns: SpectralNS, log):
        self.ns, self.log, self.threads = ns, log, ns.threads
        self.marker = os.environ.get(COMPILING_BESIDE_ENV, "")
        self.reduced = self.threads > 1 and self._compiling()
        if self.reduced:
            ns.set_threads(1)
            log("[dns] 1 thread while the swimmer kernels compile beside this job")

    def _compiling(self) -> bool:
        return bool(self.marker) and os.path.exists(self.marker)

    def check(self, steps: int) -> None:
        if self.reduced and not self._compiling():
            self.ns.set_threads(self.threads)
            self.reduced = False
            self.log(f"[dns] compilation done: {self.threads} threads from step {steps}")


def _window_mean(t, y, t0, t1):
    """Time-mean of the step series y(t) over [t0, t1] (trapezoid on the samples inside)."""
    t = np.asarray(t)
    y = np.asarray(y)
    sel = (t >= t0) & (t <= t1)
    if sel.sum() < 2:
        return float("nan")
    ts, ys = t[sel], y[sel]
    return float(np.trapezoid(ys, ts) / (ts[-1] - ts[0]))


def run_dns(
    params: DNSParams,
    on_frame: Callable[[int, float, np.ndarray], None],
    progress: Callable[[str], None] | None = print,
) -> dict:
    """Spin up a forced DNS to stationarity, then record velocity frames.

    ``on_frame(index, time, u)`` receives each frame: ``u`` float32 (3, n, n, n) in
    (component, z, y, x) order (component 0 = x-velocity, ``u[c, k, j, i]`` at
    ``x = i dx, y = j dx, z = k dx``, ``dx = 2 pi/n``); ``time`` starts at 0 with the
    recording. ``progress`` gets a log line every ``params.log_interval_s`` wall seconds.

    Returns a metadata dict: every parameter, the spin-up outcome (``spinup_time``,
    ``spinup_T_L`` (elapsed large-eddy times), ``spinup_converged``), the stationary
    estimates used for the recording (``eps_spinup``, ``tau_eta_spinup``, ``T_L_spinup``),
    ``dt_store``, ``n_frames``, ``dt`` (mean recording step), ``dt_min``/``dt_max``,
    ``n_steps_spinup``, ``n_steps_recording``, wall times, the FFT backend and thread count,
    ``provenance`` (generator, seed, version) and the per-step time series as lists
    ``series_time`` (simulation time since the start of spin-up, step ends, the first entry
    the initial state), ``series_energy``, ``series_dissipation``, ``series_injection``;
    ``recording_start_time`` is the spin-up end on that time axis.
    """
    params.validate()
    log = progress or (lambda s: None)
    wall0 = _time.perf_counter()
    ns = SpectralNS(
        params.n,
        params.nu,
        params.power,
        params.k_force,
        params.threads,
        params.fft_backend,
        k_force_min=params.k_force_min,
    )
    cores = _CoresShared(ns, log)
    ns.set_random_initial(params.seed, params.init_energy, params.init_k0)
    log(
        f"[dns] n={params.n}^3 nu={params.nu} P={params.power} cfl={params.cfl} "
        f"fft={ns.fft.backend} threads={cores.threads} seed={params.seed}"
    )

    ts, Es, eps_s, inj_s, TLs = [], [], [], [], []

    def record_diag():
        d = ns.diagnostics()
        ts.append(ns.time)
        Es.append(d["energy"])
        eps_s.append(d["dissipation"])
        inj_s.append(d["injection"])
        TLs.append(d["T_L"])
        if not math.isfinite(d["energy"]):
            raise FloatingPointError(f"DNS blew up at t={ns.time} (energy {d['energy']})")
        return d

    d = record_diag()
    # ---- spin-up ------------------------------------------------------------------------
    turnovers, steps, converged = 0.0, 0, False
    last_log = _time.perf_counter()
    W = params.spinup_window_T_L
    while True:
        cores.check(steps)
        h = ns.step_cfl(params.cfl)
        steps += 1
        TL_prev = d["T_L"]
        d = record_diag()
        turnovers += h / (0.5 * (TL_prev + d["T_L"]))
        if turnovers >= params.spinup_min_T_L:
            w = W * d["T_L"]
            t = ns.time
            mE1 = _window_mean(ts, Es, t - w, t)
            mE0 = _window_mean(ts, Es, t - 2 * w, t - w)
            me1 = _window_mean(ts, eps_s, t - w, t)
            me0 = _window_mean(ts, eps_s, t - 2 * w, t - w)
            tol = params.spinup_tol
            me = 0.5 * (me0 + me1)
            if (
                abs(mE1 - mE0) < tol * mE1
                and abs(me1 - me0) < tol * me1
                and abs(me - params.power) < params.spinup_tol_power * params.power
            ):
                converged = True
                break
            if turnovers >= params.spinup_max_T_L:
                log(
                    f"[dns] WARNING: not stationary by the criterion after "
                    f"{turnovers:.1f} T_L; recording anyway"
                )
                break
        now = _time.perf_counter()
        if now - last_log >= params.log_interval_s:
            last_log = now
            log(
                f"[dns] spin-up t={ns.time:.3f} ({turnovers:.2f} T_L, min "
                f"{params.spinup_min_T_L:g}) steps={steps} "
                f"{steps / (now - wall0):.1f} steps/s E={d['energy']:.4f} "
                f"eps={d['dissipation']:.4f} dt={h:.4g}"
            )
    spin_wall = _time.perf_counter() - wall0
    t_rec0 = ns.time
    w = W * d["T_L"]
    eps_m = _window_mean(ts, eps_s, t_rec0 - w, t_rec0)
    E_m = _window_mean(ts, Es, t_rec0 - w, t_rec0)
    TL_m = _window_mean(ts, TLs, t_rec0 - w, t_rec0)
    tau_eta = math.sqrt(params.nu / eps_m)
    eta = (params.nu**3 / eps_m) ** 0.25
    dt_store = (
        float(params.dt_store) if params.dt_store is not None else params.dt_store_tau_eta * tau_eta
    )
    unit = TL_m if params.duration_unit == "T_L" else tau_eta
    n_frames = int(round(params.duration * unit / dt_store)) + 1
    n_frames = max(n_frames, 2)
    log(
        f"[dns] spin-up done ({'stationary' if converged else 'NOT converged'}): "
        f"t={t_rec0:.3f} = {turnovers:.2f} T_L, {steps} steps, {spin_wall:.1f} s wall; "
        f"eps={eps_m:.4f} E={E_m:.4f} T_L={TL_m:.3f} tau_eta={tau_eta:.4f} "
        f"k_max*eta={dealias_k_max(params.n) * eta:.3f}; recording {n_frames} frames "
        f"every {dt_store:.4g} ({dt_store / tau_eta:.3g} tau_eta)"
    )

    # ---- recording ----------------------------------------------------------------------
    wall1 = _time.perf_counter()
    rec_steps = 0
    dts, steps_per_frame = [], []
    frame_times = []
    last_log = wall1
    for i in range(n_frames):
        if i > 0:
            h_cfl = ns.cfl_dt(params.cfl)
            m = max(1, math.ceil(dt_store / h_cfl * (1.0 - 1e-12)))
            h = dt_store / m
            for _ in range(m):
                cores.check(steps + rec_steps)
                ns.step(h)
                record_diag()
            rec_steps += m
            dts.append(h)
            steps_per_frame.append(m)
            ns.time = t_rec0 + i * dt_store  # remove the round-off of m additions
            ts[-1] = ns.time
        t_frame = i * dt_store
        frame_times.append(t_frame)
        on_frame(i, t_frame, ns.velocity().astype(np.float32))
        now = _time.perf_counter()
        if now - last_log >= params.log_interval_s or i == n_frames - 1:
            last_log = now
            el = now - wall1
            eta_s = el / max(i, 1) * (n_frames - 1 - i)
            log(
                f"[dns] recording frame {i + 1}/{n_frames} t={t_frame:.3f} "
                f"steps={rec_steps} {rec_steps / max(el, 1e-9):.1f} steps/s "
                f"E={Es[-1]:.4f} eps={eps_s[-1]:.4f} ETA {eta_s:.0f} s"
            )
    rec_wall = _time.perf_counter() - wall1

    meta = asdict(params)
    meta.update(
        {
            "box_size": TWO_PI,
            "dealiasing": "spherical 2/3 truncation: modes with |k| >= n/3 zeroed",
            "k_max": dealias_k_max(params.n),
            "time_stepping": "RK4 with viscous integrating factor",
            "forcing": (
                f"constant power P={params.power} on 0<|k|<={params.k_force}"
                if params.k_force_min <= 0
                else f"constant power P={params.power} on {params.k_force_min}<=|k|<={params.k_force}"
            ),
            "fft_backend": ns.fft.backend,
            "threads": cores.threads,
            "spinup_time": t_rec0,
            "spinup_T_L": turnovers,
            "spinup_converged": converged,
            "n_steps_spinup": steps,
            "n_steps_recording": rec_steps,
            "eps_spinup": eps_m,
            "energy_spinup": E_m,
            "tau_eta_spinup": tau_eta,
            "T_L_spinup": TL_m,
            "dt_store": dt_store,
            "n_frames": n_frames,
            "dt": float(np.mean(dts)) if dts else float("nan"),
            "dt_min": float(np.min(dts)) if dts else float("nan"),
            "dt_max": float(np.max(dts)) if dts else float("nan"),
            "wall_time_spinup_s": spin_wall,
            "wall_time_recording_s": rec_wall,
            "recording_start_time": t_rec0,
            "provenance": {
                "generator": "turbnav.dns",
                "seed": params.seed,
                "turbnav_version": __version__,
                "fft_backend": ns.fft.backend,
                "threads": cores.threads,
            },
            "frame_times": frame_times,
            "steps_per_frame": steps_per_frame,
            "series_time": list(ts),
            "series_energy": list(Es),
            "series_dissipation": list(eps_s),
            "series_injection": list(inj_s),
        }
    )
    return meta


def run_dns_arrays(params: DNSParams, progress: Callable[[str], None] | None = None):
    """Run :func:`run_dns` keeping every frame in memory (small grids only).

    Returns ``(times (nt,), frames (nt, 3, n, n, n) float32, meta)``.
    """
    frames, times = [], []

    def keep(i, t, u):
        frames.append(u)
        times.append(t)

    meta = run_dns(params, keep, progress=progress)
    return np.array(times), np.stack(frames), meta
