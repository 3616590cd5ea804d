"""The flow card: the scales of a stored velocity series, and its spectrum plot.

The card converts between the paper's units (u_rms, eta, tau_eta, T_E) and the simulation
units of a flow; :mod:`turbnav.pipeline.config` reads it. Every number is in simulation
units (box length unit, simulation time unit) unless its name says otherwise
(``*_tau_eta``, ``*_T_L``, ``*_over_eta``, ``k_max_eta``, ``Re_lambda``).

Estimators (time-means over the frames, each frame read once, one at a time):

- ``u_rms = <|u|^2>^(1/2)`` (3-component norm, the paper's speed unit), ``u_prime = u_rms/sqrt(3)``.
- ``epsilon = 2 nu sum_k |k|^2 |u_k|^2/2`` summed mode by mode (not over rounded shells,
  which reads ~5 % low at 64^3), time-averaged; for the turbnav DNS its expectation is the
  injected power P (measured 0.0980 for P = 0.1 over 5 T_L at 64^3).
- ``eta = (nu^3/eps)^(1/4)``, ``tau_eta = (nu/eps)^(1/2)``, ``u_eta = (nu eps)^(1/4)``,
  ``taylor_lambda = (15 nu u'^2/eps)^(1/2)``, ``Re_lambda = u' lambda/nu``.
- ``integral_length = pi/(2 u'^2) sum E(k)/k dk`` (mode by mode), ``T_L = L_int/u'``.
- ``T_E``, the Eulerian integral time: the temporal autocorrelation at fixed grid points
  ``R(s) = <u_i(x, t) u_i(x, t+s)> / <u_i(x, t)^2>``, averaged over components, over a
  regular sub-grid of points (stride chosen so at most ``max_points`` points are used) and
  over all frame pairs at lag s (so each lag uses the ``nt - s`` available pairs), after
  removing each frame's spatial mean (zero for the DNS). ``T_E`` is the trapezoidal
  integral of R from 0 to its first zero crossing (located by linear interpolation), or to
  the end of the record if R stays positive (``T_E_integration_limit`` says which lag was
  used; ``T_E_reached_zero`` is 1.0 or 0.0). With a record of a few T_L the tail of R is
  noisy and this truncated integral is an estimate within ~10-20 %.
- ``k_max``: the largest resolved wavenumber, by default ``(n/3) 2pi/L`` for the spherical
  2/3 truncation of :mod:`turbnav.flows.dns` (pass ``k_max`` for other data, e.g.
  ``sqrt(2) n/3`` for JHTDB's phase-shifted dealiasing).
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from pathlib import Path

import numpy as np

from turbnav.flows.spectral import frame_statistics, gradient_power_split
from turbnav.flows.card_notes import override_note

TWO_PI = 2.0 * math.pi

__all__ = [
    "compute_flow_card",
    "check_card",
    "override_note",
    "plot_spectrum",
    "write_flow_card_json",
    "temporal_autocorrelation",
    "integral_time",
]


def _frame(velocity, it) -> np.ndarray:
    f = velocity[it]
    if hasattr(f, "values"):  # xarray DataArray: load just this frame
        f = f.values
    return np.asarray(f, dtype=np.float64)


def temporal_autocorrelation(series: np.ndarray) -> np.ndarray:
    """``R[s]`` for lags s = 0..nt-1 of ``series[nt, P]`` (P independent signals, zero mean
    assumed): ``R[s] = mean_{t, p} x[t, p] x[t+s, p] / mean_{t, p} x[t, p]^2`` over the
    ``nt - s`` pairs at each lag (zero-padded FFT along time, exact)."""
    x = np.asarray(series, dtype=np.float64)
    nt = x.shape[0]
    nfft = 1 << int(math.ceil(math.log2(2 * nt)))
    X = np.fft.rfft(x, n=nfft, axis=0)
    c = np.fft.irfft(np.sum(X.real**2 + X.imag**2, axis=1), n=nfft)[:nt]
    c /= nt - np.arange(nt)  # unbiased: mean over the available pairs
    return c / c[0]


def integral_time(R: np.ndarray, dt: float) -> tuple[float, float, bool]:
    """Trapezoidal integral of ``R`` (sampled every ``dt``) up to its first zero crossing
    (linear interpolation) or the end. Returns ``(T, lag_limit, reached_zero)``."""
    R = np.asarray(R, dtype=np.float64)
    neg = np.nonzero(R <= 0.0)[0]
    if neg.size:
        j = int(neg[0])  # R[j-1] > 0 >= R[j]
        frac = R[j - 1] / (R[j - 1] - R[j])
        T = float(np.trapezoid(R[:j], dx=dt)) + 0.5 * R[j - 1] * frac * dt
        return T, (j - 1 + frac) * dt, True
    return float(np.trapezoid(R, dx=dt)), (R.size - 1) * dt, False


#: bytes of frames (as float64) that the default thread count of :func:`compute_flow_card`
#: lets be analysed at once: each costs several times its size in transforms
CARD_FRAME_BUDGET = 2**28


def _card_threads(threads, frame_bytes: int) -> int:
    if threads is None:
        import numba

        threads = min(numba.get_num_threads(), CARD_FRAME_BUDGET // max(1, frame_bytes))
    return max(1, int(threads))


def _in_order(work, items, threads: int):
    """``(key, work(key, value))`` for the ``(key, value)`` pairs of ``items``, in their
    order, with up to ``threads`` calls running at once in a thread pool (numpy's and
    scipy.fft's array work releases the GIL) and at most ``threads`` items taken ahead,
    so that only a few frames are in memory. An exception of ``work`` is raised here, for
    the first item that failed."""
    if threads <= 1:
        for key, value in items:
            yield key, work(key, value)
        return
    from collections import deque
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(threads, thread_name_prefix="flowcard") as pool:
        pending = deque()
        for key, value in items:
            pending.append((key, pool.submit(work, key, value)))
            if len(pending) >= threads:
                k, fut = pending.popleft()
                yield k, fut.result()
        while pending:
            k, fut = pending.popleft()
            yield k, fut.result()


def compute_flow_card(
    velocity,
    times,
    L: float,
    nu: float,
    *,
    k_max: float | None = None,
    k_force: float = 2.0,
    max_points: int = 8192,
    progress=None,
    threads: int | None = None,
) -> dict:
    """The flow card of a velocity series.

    ``velocity``: anything with ``velocity[it] -> (3, n, n, n)`` (numpy array, zarr array,
    xarray DataArray with dims (time, component, z, y, x)); frames are read one at a time.
    ``times``: frame times (uniform spacing), ``L``: box side, ``nu``: viscosity. See the module
    docstring for the estimators. Returns a dict of floats plus ``spectrum_k`` /
    ``spectrum_E`` (time-mean shell spectrum, lists) and ``autocorr_lag`` / ``autocorr``
    (the Eulerian autocorrelation used for T_E, lists). ``k_force`` (rad per length unit):
    the forcing band ``|k| <= k_force`` whose share of the rms of grad u_z is reported
    (``graduz_rms_share_forced``); default 2, the shells JHTDB and the embedded DNS force.
    ``threads``: frames analysed at once (default: the numba thread count, which the
    workflow sets to the job's ``threads``, at most as many frames as make
    :data:`CARD_FRAME_BUDGET` bytes: one at a time from 256^3 up); frames are still read one
    at a time, in order, and their statistics summed in frame order, so the card is the same
    for any count.
    """
    times = np.asarray(times, dtype=np.float64)
    nt = times.size
    if nt < 1:
        raise ValueError("empty velocity series")
    if nt > 1:
        dts = np.diff(times)
        frame_interval = float(np.mean(dts))
        if not (frame_interval > 0 and np.allclose(dts, frame_interval, rtol=1e-6, atol=0)):
            raise ValueError("frame times must be uniform and increasing")
    else:
        frame_interval = float("nan")
    L = float(L)
    nu = float(nu)

    first = _frame(velocity, 0)
    n = first.shape[1]
    stride = max(1, math.ceil((n**3 / max_points) ** (1.0 / 3.0) - 1e-12))
    sub_shape = first[:, ::stride, ::stride, ::stride].shape
    series = np.empty((nt, int(np.prod(sub_shape))), dtype=np.float32)

    sums = {
        "mean_u2": 0.0,
        "epsilon": 0.0,
        "sum_E_over_k": 0.0,
        "skewness": 0.0,
        "column_uz2": 0.0,
        "graduz2_forced": 0.0,
        "graduz2": 0.0,
    }
    col_series = None
    E_sum = None

    def analyse(it, u):
        if u.shape != first.shape:
            raise ValueError(f"frame {it} has shape {u.shape}, expected {first.shape}")
        if not np.all(np.isfinite(u)):
            raise ValueError(
                f"frame {it} (t = {times[it]:.6g}) holds "
                f"{int(np.count_nonzero(~np.isfinite(u)))} non-finite values: "
                "no flow card of non-finite data"
            )
        st = frame_statistics(u, nu, L)
        # Vertical-column average of u_z (the k_z = 0 part): in a periodic box a swimmer
        # moving up through one column samples it again every box height, so its strength
        # bounds what fast swimmers can gain (see docs/results.md).
        column = np.mean(u[2], axis=0, dtype=np.float64)
        st["column_uz2"] = float(np.mean(column**2))
        st["graduz2_forced"], st["graduz2"] = gradient_power_split(u[2], L, k_force)
        st["column_sub"] = column[::stride, ::stride].ravel()
        sub = u[:, ::stride, ::stride, ::stride]
        sub = sub - u.mean(axis=(1, 2, 3))[:, None, None, None]
        st["sub"] = sub.ravel()
        return st

    def frames_read():
        for it in range(nt):
            yield it, (first if it == 0 else _frame(velocity, it))

    threads = _card_threads(threads, 8 * first.size)
    for it, st in _in_order(analyse, frames_read(), threads):
        if col_series is None:
            col_series = np.empty((nt, st["column_sub"].size))
        col_series[it] = st["column_sub"]
        for key in sums:
            sums[key] += st[key]
        E_sum = st["E"].copy() if E_sum is None else E_sum + st["E"]
        series[it] = st["sub"]
        if progress is not None and (it % 50 == 0 or it == nt - 1):
            progress(f"[flowcard] frame {it + 1}/{nt}")
    m = {k: v / nt for k, v in sums.items()}
    k_shell = np.arange(E_sum.size) * (TWO_PI / L)
    E_mean = E_sum / nt

    if not (m["mean_u2"] > 0 and m["epsilon"] > 0):
        raise ValueError(
            f"flow card: u_rms^2 = {m['mean_u2']!r}, epsilon = {m['epsilon']!r}; "
            "a flow card needs a moving flow (both > 0)"
        )
    u_rms = math.sqrt(m["mean_u2"])
    u_prime = u_rms / math.sqrt(3.0)
    eps = m["epsilon"]
    eta = (nu**3 / eps) ** 0.25
    tau_eta = math.sqrt(nu / eps)
    u_eta = (nu * eps) ** 0.25
    lam = math.sqrt(15.0 * nu * u_prime**2 / eps)
    re_lam = u_prime * lam / nu
    L_int = math.pi / (2.0 * u_prime**2) * m["sum_E_over_k"]
    T_L = L_int / u_prime
    if k_max is None:
        k_max = (n / 3.0) * TWO_PI / L

    if nt > 1:
        R = temporal_autocorrelation(series)
        T_E, T_E_lim, reached = integral_time(R, frame_interval)
        # persistence of the box columns: integral time of the autocorrelation of the
        # z-averaged u_z at fixed (x, y) (up to its first zero, or the whole record)
        R_col = temporal_autocorrelation(col_series)
        T_col, _, col_reached = integral_time(R_col, frame_interval)
    else:
        R = np.array([1.0])
        T_E, T_E_lim, reached = float("nan"), float("nan"), False
        T_col, col_reached = float("nan"), False
    duration = float(times[-1] - times[0])

    card = {
        "u_rms": u_rms,
        "u_prime": u_prime,
        "epsilon": eps,
        "eta": eta,
        "tau_eta": tau_eta,
        "u_eta": u_eta,
        "taylor_lambda": lam,
        "Re_lambda": re_lam,
        "integral_length": L_int,
        "T_L": T_L,
        "T_E": T_E,
        "T_E_tau_eta": T_E / tau_eta,
        "T_E_integration_limit": T_E_lim,
        "T_E_reached_zero": 1.0 if reached else 0.0,
        "T_E_points": float(series.shape[1] // 3),
        "k_max": float(k_max),
        "k_max_eta": float(k_max) * eta,
        "L_box_over_eta": L / eta,
        "column_uz_rms_over_u_prime": math.sqrt(m["column_uz2"]) / u_prime,
        "column_persistence_time": T_col,
        "column_persistence_T_L": T_col / T_L,
        "column_persistence_reached_zero": 1.0 if col_reached else 0.0,
        "graduz_rms_share_forced": math.sqrt(m["graduz2_forced"] / m["graduz2"])
        if m["graduz2"] > 0
        else float("nan"),
        "k_force": float(k_force),
        "u_rms_over_u_eta": u_rms / u_eta,
        "L_over_eta": L_int / eta,
        "duration": duration,
        "duration_tau_eta": duration / tau_eta,
        "duration_T_L": duration / T_L,
        "frame_interval": frame_interval,
        "frame_interval_tau_eta": frame_interval / tau_eta,
        "n_frames": nt,
        "derivative_skewness": m["skewness"],
        "grid_n": n,
        "nu": nu,
        "box_size": L,
        "spectrum_k": k_shell.tolist(),
        "spectrum_E": E_mean.tolist(),
        "autocorr_lag": (np.arange(R.size) * (frame_interval if nt > 1 else 0.0)).tolist(),
        "autocorr": R.tolist(),
    }
    check_card(card)
    return card


#: card entries every downstream stage divides by or converts with
ESSENTIAL = ("u_rms", "epsilon", "eta", "tau_eta", "u_eta", "T_L", "k_max_eta", "box_size", "nu")


def check_card(card: dict, source: str = "the flow") -> None:
    """Raise ValueError unless every :data:`ESSENTIAL` entry of ``card`` is finite and > 0
    (a zero or non-finite u_rms, epsilon, ... would turn every result into NaN or inf)."""
    bad = {
        k: card.get(k)
        for k in ESSENTIAL
        if not (isinstance(card.get(k), (int, float)) and math.isfinite(card[k]) and card[k] > 0)
    }
    if bad:
        raise ValueError(f"flow card of {source}: entries not finite and > 0: {bad}")


def plot_spectrum(card: dict, path_stem) -> list[str]:
    """Plot the card's energy spectrum in Kolmogorov units, plain and compensated.

    Writes ``<path_stem>.pdf`` and ``<path_stem>.png`` (two log-log panels, ``0 < k <= k_max``:
    ``E(k)/(eps nu^5)^(1/4)`` vs ``k eta`` with a -5/3 reference line, and the compensated
    ``E(k) eps^(-2/3) k^(5/3)`` vs ``k eta``). Returns the written paths.
    """
    from matplotlib.figure import Figure  # no pyplot: no global state, any backend

    k = np.asarray(card["spectrum_k"], dtype=np.float64)
    E = np.asarray(card["spectrum_E"], dtype=np.float64)
    eps, nu, eta = card["epsilon"], card["nu"], card["eta"]
    # beyond k_max there is only the round-off of the (float32) frames: not plotted
    sel = (k > 0) & (E > 0) & (k <= card.get("k_max", np.inf) * (1 + 1e-9))
    k, E = k[sel], E[sel]
    keta = k * eta
    Ek = E / (eps * nu**5) ** 0.25
    comp = E * eps ** (-2.0 / 3.0) * k ** (5.0 / 3.0)

    fig = Figure(figsize=(9.0, 3.8), constrained_layout=True)
    ax1, ax2 = fig.subplots(1, 2)
    ax1.loglog(keta, Ek, "o-", ms=3, lw=1.2, label="DNS" if card.get("grid_n") else "data")
    # -5/3 reference line, anchored a factor 1.5 above the spectrum at k eta ~ 0.1
    j = int(np.argmin(np.abs(np.log(keta / 0.1))))
    kr = np.array([keta[0], max(keta[0] * 1.01, min(keta[-1], 0.5))])
    ax1.loglog(
        kr,
        1.5 * Ek[j] * (kr / keta[j]) ** (-5.0 / 3.0),
        "k--",
        lw=1,
        label=r"$\propto (k\eta)^{-5/3}$",
    )
    ax1.set_xlabel(r"$k\eta$")
    ax1.set_ylabel(r"$E(k)/(\epsilon\nu^5)^{1/4}$")
    ax1.legend(frameon=False)
    ax1.set_title(
        rf"$Re_\lambda$ = {card['Re_lambda']:.0f}, $k_{{max}}\eta$ = "
        f"{card['k_max_eta']:.2f}, n = {card.get('grid_n', '?')}" + override_note(card),
        fontsize=10,
    )
    ax2.loglog(keta, comp, "o-", ms=3, lw=1.2)
    ax2.axhline(1.6, color="k", ls="--", lw=1, label=r"$C_K = 1.6$")
    ax2.set_xlabel(r"$k\eta$")
    ax2.set_ylabel(r"$E(k)\,\epsilon^{-2/3}k^{5/3}$")
    ax2.legend(frameon=False)
    ax2.set_title("compensated", fontsize=10)
    stem = str(path_stem)
    Path(stem).parent.mkdir(parents=True, exist_ok=True)
    paths = [stem + ".pdf", stem + ".png"]
    fig.savefig(paths[0])
    fig.savefig(paths[1], dpi=150)
    return paths


def _jsonable(o):
    if isinstance(o, dict):
        return {str(k): _jsonable(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_jsonable(v) for v in o]
    if isinstance(o, np.ndarray):
        return [_jsonable(v) for v in o.tolist()]
    if isinstance(o, np.generic):
        o = o.item()
    if isinstance(o, float) and not math.isfinite(o):
        return None  # strict JSON has no NaN/inf
    return o


def write_flow_card_json(card: dict, path) -> None:
    """Write the card as JSON atomically (temporary file in the same directory, then
    ``os.replace``), so a reader never sees a half-written card. Non-finite floats become
    ``null``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w") as f:
            json.dump(_jsonable(card), f, indent=1, allow_nan=False)
            f.write("\n")
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
