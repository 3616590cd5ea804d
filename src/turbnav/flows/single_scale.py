"""A single-scale synthetic flow: random solenoidal Fourier modes on one wavenumber shell
with Ornstein-Uhlenbeck amplitudes, recorded into a flow store.

The flow source ``single_scale`` (config ``flow.single_scale``). It answers the paper's
question whether guidance needs a range of scales: the flow has the box, grid, u_rms,
frame interval and duration of a DNS flow and a chosen Eulerian correlation time, but all
its energy on one shell. Everything is in simulation units of a 2*pi-periodic box
(wavenumbers are integers).

Definition
----------
- Shell: every integer wavevector ``m`` with ``k0 - w <= |m| < k0 + w`` (``w``:
  ``shell_half_width``). With an integer ``k0`` and ``w = 1/2`` that is exactly the shell
  ``round(|m|) = k0`` of the flow card's spectrum; a small ``w`` keeps one ``|m|`` only. One
  of each pair ``+-m`` carries a complex amplitude ``uhat_m(t)``; the field is real,
  ``u(x, t) = sum_m 2 Re(uhat_m(t) exp(i m.x))``, with no mean flow.
- Amplitudes: ``uhat_m = P(m) b_m`` with ``P = I - m m^T/|m|^2`` (divergence-free by
  projection) and ``b_m`` three independent complex Ornstein-Uhlenbeck processes of
  correlation time ``tau_c``, sampled exactly at the frame times:
  ``b(t + dt) = rho b(t) + sqrt(1 - rho^2) sigma xi``, ``rho = exp(-dt/tau_c)``, ``xi``
  complex standard normal (``E|xi|^2 = 1``). ``b(0)`` is drawn from the stationary law
  ``sigma xi``: the flow is statistically stationary from ``t = 0`` and needs no spin-up.
  Every mode has the same variance, ``sigma^2 = u_rms^2 / (4 M)`` for ``M`` carried modes
  (the projection keeps 2 of the 3 components, and each mode carries 2 |uhat|^2 of
  ``<|u|^2>``).
- ``normalise`` (default): the amplitudes of the whole record are multiplied by one constant
  so that the record's time-mean ``<|u|^2>`` is ``u_rms^2`` exactly (a realisation's
  sample energy otherwise scatters by a few per cent around it); a constant factor leaves
  the normalised correlations unchanged.
- Eulerian correlation: at a fixed point ``<u(x, t).u(x, t + s)> / <|u|^2> = exp(-|s|/tau_c)``,
  so the card's ``T_E`` (the integral of the sampled correlation up to its first zero
  crossing) estimates ``tau_c``; over a record of a few ``tau_c`` the estimate scatters
  between realisations. ``T_E_target`` instead solves for the ``tau_c`` at which this
  record's card ``T_E`` takes a given value (:func:`calibrate_tau_c`).
- Small scales: ``tau_eta = (2 <S_ij S_ij>)^(-1/2)`` needs no viscosity; for one shell it is
  ``1/(k u_rms)`` on average. ``eta``, ``epsilon = 2 nu <S_ij S_ij>``, ``u_eta``,
  ``Re_lambda`` need one: the store records the nominal viscosity ``nu`` (a DNS's, so that
  ``eta`` and ``tau_eta`` are those of a viscous flow with this velocity gradient). The
  velocity field does not depend on ``nu``; every card quantity in Kolmogorov units does.
- Grid: the frames are the exact field at the nodes ``i 2 pi/n`` (inverse FFT of the
  amplitudes), float32 like every store. The shell must lie below the 2/3 cutoff ``n/3``.

The store is written in the DNS's format (:class:`turbnav.flows.store.FlowStoreWriter`:
velocity, coordinates, checksums, ``frame_interval``, ``viscosity``, ``provenance``,
``flow_card``), with ``source = "single_scale"``, so :class:`turbnav.flows.storeflow.StoreFlow`,
the flow card and every later stage read it unchanged.
"""

from __future__ import annotations

import math
import time as _time
from dataclasses import asdict, dataclass
from typing import Callable

import numpy as np

from turbnav import __version__

TWO_PI = 2.0 * math.pi

__all__ = [
    "TWO_PI",
    "SingleScaleParams",
    "SingleScaleSeries",
    "shell_wavevectors",
    "complex_normals",
    "ou_series",
    "eulerian_T_E",
    "calibrate_tau_c",
    "generate",
    "run_single_scale",
    "make_single_scale_flow",
]


@dataclass
class SingleScaleParams:
    """Parameters of the single-scale flow (simulation units: box 2*pi, time unit of the
    DNS it is matched to).

    n: grid points per side. k0, shell_half_width: the shell ``k0 - w <= |m| < k0 + w`` of
    integer wavevectors. u_rms: target ``<|u|^2>^(1/2)`` (3-D norm). tau_c: correlation time
    of the amplitudes. nu: nominal viscosity (card scales only; the field does not depend on
    it). seed: ``numpy.random.default_rng`` seed (same seed, same frames). dt_store: frame
    interval. duration: recorded length (``round(duration/dt_store) + 1`` frames, times from
    0). normalise: rescale the record to ``u_rms`` exactly (module docstring). T_E_target:
    if given, ``tau_c`` is solved for this record (:func:`calibrate_tau_c`) so that the
    flow card's ``T_E`` equals it; ``tau_c`` is then only the start of the search.
    log_interval_s: wall seconds between progress lines.
    """

    n: int = 64
    k0: float = 2.0
    shell_half_width: float = 0.5
    u_rms: float = 1.0
    tau_c: float = 1.0
    nu: float = 0.012
    seed: int = 0
    dt_store: float = 0.05
    duration: float = 10.0
    normalise: bool = True
    T_E_target: float | None = None
    log_interval_s: float = 10.0

    @property
    def n_frames(self) -> int:
        return max(2, int(round(self.duration / self.dt_store)) + 1)

    def validate(self) -> None:
        if self.n < 8 or self.n % 2:
            raise ValueError(f"SingleScaleParams.n must be even and >= 8, got {self.n}")
        for name in ("k0", "shell_half_width", "u_rms", "tau_c", "nu", "dt_store", "duration"):
            v = float(getattr(self, name))
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"SingleScaleParams.{name} must be finite and > 0, got {v}")
        if self.T_E_target is not None and not (
            math.isfinite(float(self.T_E_target)) and self.T_E_target > 0
        ):
            raise ValueError(f"SingleScaleParams.T_E_target must be > 0, got {self.T_E_target}")
        if self.k0 + self.shell_half_width > self.n / 3:
            raise ValueError(
                f"SingleScaleParams: the shell k0 + w = {self.k0 + self.shell_half_width} "
                f"must lie below the 2/3 cutoff n/3 = {self.n / 3:.4g} of the grid"
            )
        if self.k0 - self.shell_half_width < 0:
            raise ValueError("SingleScaleParams: k0 - shell_half_width must be >= 0")


def shell_wavevectors(k0: float, half_width: float) -> np.ndarray:
    """Integer wavevectors ``m`` with ``k0 - w <= |m| < k0 + w``, one of each pair ``+-m``
    (the first nonzero component positive), sorted by ``|m|^2`` then lexicographically.
    Returns int64 ``(M, 3)`` (columns m_x, m_y, m_z); raises ValueError for an empty shell."""
    r = int(math.ceil(k0 + half_width))
    g = np.arange(-r, r + 1)
    m = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)
    m2 = np.sum(m * m, axis=1)
    lo, hi = max(k0 - half_width, 0.0), k0 + half_width
    # compare squares of integers with squares of the bounds (no sqrt round-off at |m| = k0)
    keep = (m2 >= lo * lo * (1 - 1e-12)) & (m2 < hi * hi * (1 - 1e-12)) & (m2 > 0)
    first = np.where(m[:, 0] != 0, m[:, 0], np.where(m[:, 1] != 0, m[:, 1], m[:, 2]))
    out = m[keep & (first > 0)]
    if out.shape[0] == 0:
        raise ValueError(f"no integer wavevector with {lo} <= |m| < {hi}")
    order = np.lexsort((out[:, 2], out[:, 1], out[:, 0], np.sum(out * out, axis=1)))
    return out[order].astype(np.int64)


def complex_normals(rng, shape) -> np.ndarray:
    """Complex standard normals (``E|xi|^2 = 1``, independent real and imaginary parts) of
    ``shape``, drawn from ``rng`` as one real array of ``shape + (2,)``."""
    z = rng.standard_normal(tuple(shape) + (2,))
    return (z[..., 0] + 1j * z[..., 1]) * math.sqrt(0.5)


def ou_series(xi: np.ndarray, dt: float, tau_c: float, sigma: float) -> np.ndarray:
    """Stationary complex OU processes sampled every ``dt`` from the complex standard
    normals ``xi (nt, ...)``: ``b[0] = sigma xi[0]`` (the stationary law),
    ``b[j] = rho b[j-1] + sqrt(1 - rho^2) sigma xi[j]``, ``rho = exp(-dt/tau_c)``. Each entry
    has ``E|b|^2 = sigma^2`` and ``E[conj(b(t)) b(t + s)] = sigma^2 exp(-|s|/tau_c)``.
    Returns complex128 of the shape of ``xi``."""
    rho = math.exp(-dt / tau_c)
    kick = math.sqrt(max(0.0, 1.0 - rho * rho)) * sigma
    b = np.empty(xi.shape, dtype=np.complex128)
    b[0] = sigma * xi[0]
    for j in range(1, xi.shape[0]):
        b[j] = rho * b[j - 1] + kick * xi[j]
    return b


def eulerian_T_E(uhat: np.ndarray, dt: float) -> float:
    """The flow card's ``T_E`` of a record from its amplitudes ``uhat (nt, M, 3)``: the
    fixed-point autocorrelation over the box, ``R(s) = sum 2 Re(conj(uhat(t)).uhat(t + s))``
    averaged over the available pairs and normalised, integrated to its first zero crossing
    (:func:`turbnav.flows.card.temporal_autocorrelation`, :func:`~turbnav.flows.card.integral_time`).
    Equal to the card's estimate on its sub-grid of points wherever that sub-grid resolves
    the shell (every mode distinct and orthogonal on it, as for the 16^3 points of a 64^3
    card with |m_i| <= 3)."""
    from turbnav.flows.card import integral_time, temporal_autocorrelation

    nt = uhat.shape[0]
    x = np.concatenate([uhat.real, uhat.imag], axis=2).reshape(nt, -1)
    return integral_time(temporal_autocorrelation(x), dt)[0]


@dataclass
class SingleScaleSeries:
    """A generated single-scale record: integer wavevectors ``m (M, 3)``, frame ``times
    (nt,)``, amplitudes ``uhat (nt, M, 3)`` (complex, ``m . uhat = 0``), the grid ``n`` and
    the normalisation factor applied (``scale``; 1 without ``normalise``) and the
    correlation time used (``tau_c``: the parameter, or its calibrated value)."""

    m: np.ndarray
    times: np.ndarray
    uhat: np.ndarray
    n: int
    scale: float
    tau_c: float

    def mean_u2(self, j: int | None = None) -> float:
        """``<|u|^2>`` over the box of frame ``j`` (None: time-mean over the record), exact
        from the amplitudes (each carried mode gives ``2 |uhat|^2``)."""
        e = 2.0 * np.sum(np.abs(self.uhat) ** 2, axis=(1, 2))
        return float(e.mean() if j is None else e[j])

    def frame(self, j: int) -> np.ndarray:
        """Frame ``j`` on the grid: float64 ``(3, n, n, n)``, (component, z, y, x) order, the
        exact field at the nodes ``x = i 2 pi/n`` (inverse FFT)."""
        n = self.n
        U = np.zeros((3, n, n, n), dtype=np.complex128)
        mx, my, mz = self.m[:, 0], self.m[:, 1], self.m[:, 2]
        for c in range(3):
            U[c, mz % n, my % n, mx % n] = self.uhat[j, :, c]
            U[c, (-mz) % n, (-my) % n, (-mx) % n] = np.conj(self.uhat[j, :, c])
        return np.fft.ifftn(U, axes=(1, 2, 3), norm="forward").real

    def modes(self, j: int) -> np.ndarray:
        """Frame ``j`` as the rows of a steady mode flow (:mod:`turbnav.flows.analytic`:
        ``u = a cos(k.x) + b sin(k.x)``, ``a = 2 Re uhat``, ``b = -2 Im uhat``, ``w = 0``):
        float64 ``(M, 10)``, for exact evaluation at any point."""
        M = self.m.shape[0]
        out = np.zeros((M, 10))
        out[:, 0:3] = self.m
        out[:, 3:6] = 2.0 * self.uhat[j].real
        out[:, 6:9] = -2.0 * self.uhat[j].imag
        return out


def _project(b: np.ndarray, m: np.ndarray) -> np.ndarray:
    mf = m.astype(np.float64)
    mhat = mf / np.linalg.norm(mf, axis=1, keepdims=True)
    return b - np.sum(b * mhat[None], axis=2, keepdims=True) * mhat[None]


def calibrate_tau_c(
    xi: np.ndarray, m: np.ndarray, dt: float, T_E_target: float, tau_start: float
) -> float:
    """The ``tau_c`` at which the record made from the normals ``xi`` has the card's
    ``T_E`` (:func:`eulerian_T_E`) equal to ``T_E_target`` (relative tolerance 1e-6).

    The normals are fixed, so ``T_E`` is a deterministic function of ``tau_c`` (continuous
    except where the first zero crossing of R appears or vanishes); Brent's method on
    ``log tau_c`` between ``tau_start/8`` and ``8 tau_start``. Raises ValueError when
    ``T_E_target`` is not bracketed there or the solution misses it by more than 1 %."""
    from scipy.optimize import brentq

    def f(log_tau):
        tau = math.exp(log_tau)
        return eulerian_T_E(_project(ou_series(xi, dt, tau, 1.0), m), dt) - T_E_target

    lo, hi = math.log(tau_start / 8.0), math.log(tau_start * 8.0)
    flo, fhi = f(lo), f(hi)
    if not flo < 0 < fhi:
        raise ValueError(
            f"T_E_target {T_E_target} is not reached for tau_c in "
            f"[{tau_start / 8:.4g}, {tau_start * 8:.4g}] (card T_E {flo + T_E_target:.4g} .. "
            f"{fhi + T_E_target:.4g}): the record is too short for it"
        )
    tau = math.exp(brentq(f, lo, hi, rtol=1e-10, xtol=1e-10))
    err = f(math.log(tau))
    if abs(err) > 0.01 * T_E_target:
        raise ValueError(
            f"tau_c calibration: T_E jumps across {T_E_target} (closest {err + T_E_target:.4g} "
            f"at tau_c {tau:.4g})"
        )
    return tau


def generate(params: SingleScaleParams) -> SingleScaleSeries:
    """The amplitudes of a single-scale record (no grid work): the shell, the OU processes
    (``tau_c``, or the ``tau_c`` calibrated to ``T_E_target``), the projection and the
    normalisation of the module docstring. The normals are drawn once from
    ``default_rng(seed)`` as one ``(nt, M, 3, 2)`` array."""
    params.validate()
    m = shell_wavevectors(params.k0, params.shell_half_width)
    M = m.shape[0]
    nt = params.n_frames
    xi = complex_normals(np.random.default_rng(params.seed), (nt, M, 3))
    tau_c = float(params.tau_c)
    if params.T_E_target is not None:
        tau_c = calibrate_tau_c(xi, m, params.dt_store, float(params.T_E_target), tau_c)
    sigma = params.u_rms / math.sqrt(4.0 * M)
    uhat = _project(ou_series(xi, params.dt_store, tau_c, sigma), m)
    times = np.arange(nt) * float(params.dt_store)
    series = SingleScaleSeries(m=m, times=times, uhat=uhat, n=int(params.n), scale=1.0, tau_c=tau_c)
    if params.normalise:
        scale = params.u_rms / math.sqrt(series.mean_u2())
        series.uhat *= scale
        series.scale = scale
    return series


def run_single_scale(
    params: SingleScaleParams,
    on_frame: Callable[[int, float, np.ndarray], None],
    progress: Callable[[str], None] | None = print,
) -> dict:
    """Generate the record and hand each frame to ``on_frame(index, time, u)`` (``u``
    float32 (3, n, n, n), times from 0), as :func:`turbnav.flows.dns.run_dns` does.

    Returns a metadata dict: every parameter, the shell (``n_modes``, ``shell_k_min``,
    ``shell_k_max``, ``shell_k2``: the distinct ``|m|^2``), ``tau_c_used`` (the parameter or
    its calibrated value), ``sigma``, ``scale``,
    ``n_frames``, ``mean_u2`` (of the record, from the amplitudes), the wall time and
    ``provenance``."""
    log = progress or (lambda s: None)
    wall0 = _time.perf_counter()
    s = generate(params)
    k2 = np.sum(s.m * s.m, axis=1)
    log(
        f"[single_scale] n={params.n}^3 k0={params.k0} w={params.shell_half_width}: "
        f"{s.m.shape[0]} modes (|m|^2 in {sorted(set(k2.tolist()))}), tau_c={s.tau_c:.6g} "
        f"u_rms={params.u_rms} seed={params.seed}; {params.n_frames} frames every "
        f"{params.dt_store:.6g}"
    )
    last = wall0
    for j, t in enumerate(s.times):
        on_frame(j, float(t), s.frame(j).astype(np.float32))
        now = _time.perf_counter()
        if now - last >= params.log_interval_s or j == s.times.size - 1:
            last = now
            log(f"[single_scale] frame {j + 1}/{s.times.size} t={t:.3f}")
    meta = asdict(params)
    meta.update(
        {
            "box_size": TWO_PI,
            "n_modes": int(s.m.shape[0]),
            "shell_k2": sorted(set(int(v) for v in k2)),
            "shell_k_min": float(np.sqrt(k2.min())),
            "shell_k_max": float(np.sqrt(k2.max())),
            "tau_c_used": s.tau_c,
            "sigma": params.u_rms / math.sqrt(4.0 * s.m.shape[0]),
            "scale": float(s.scale),
            "n_frames": int(s.times.size),
            "mean_u2": s.mean_u2(),
            "wall_time_s": _time.perf_counter() - wall0,
            "spin_up": "none: the OU amplitudes start from their stationary law",
            "provenance": {
                "generator": "turbnav.flows.single_scale",
                "seed": params.seed,
                "turbnav_version": __version__,
            },
        }
    )
    return meta


def make_single_scale_flow(
    store_path, params: SingleScaleParams, card_json=None, spectrum_stem=None, progress=print
) -> dict:
    """Generate the single-scale flow into a new store (atomically) with its flow card, as
    :func:`turbnav.flows.make.make_dns_flow` does for the DNS.

    The card is computed from the frames read back through their checksums (nominal
    viscosity ``params.nu``), stored as the store attribute ``flow_card`` and, where given,
    written to ``card_json``; ``spectrum_stem`` gets the spectrum plot. The card records
    ``spinup_converged = True`` (stationary from t = 0, nothing to converge) and a
    ``single_scale`` entry (shell, modes, tau_c, nominal viscosity). Returns the card.
    """
    from turbnav.flows.card import compute_flow_card
    from turbnav.flows.make import write_generated_flow

    params.validate()

    def card_of(frames, times, box_size, meta):
        card = compute_flow_card(frames, times, box_size, params.nu)
        # no spin-up to converge: the record is stationary from its first frame
        card["spinup_converged"] = True
        card["single_scale"] = {
            "k0": params.k0,
            "shell_half_width": params.shell_half_width,
            "n_modes": meta["n_modes"],
            "shell_k2": meta["shell_k2"],
            "tau_c": meta["tau_c_used"],
            "tau_c_T_E": meta["tau_c_used"] / card["T_E"],
            "T_E_target": params.T_E_target,
            "nominal_viscosity": params.nu,
            "normalise": params.normalise,
            "scale": meta["scale"],
            "seed": params.seed,
        }
        return card

    return write_generated_flow(
        store_path,
        params,
        source="single_scale",
        generator="turbnav.flows.single_scale",
        run=run_single_scale,
        card_of=card_of,
        n_frames=params.n_frames,
        card_json=card_json,
        spectrum_stem=spectrum_stem,
        progress=progress,
    )
