"""The spectral Navier-Stokes solver of the DNS (:mod:`turbnav.flows.dns`): state, forcing,
RK4 time step and diagnostics, in simulation units (box 2*pi, integer wavenumbers).

Numerics
--------
- Incompressible Navier-Stokes in rotational form,
  ``du/dt = P[u x omega] - nu k^2 u + f``, where ``P`` is the projection onto solenoidal
  fields (it also absorbs the pressure and the kinetic-energy gradient ``grad |u|^2/2``).
- Real FFTs on an ``n^3`` grid (n even), float64 internally. Spectral arrays have the
  layout ``(component, kz, ky, kx)`` with ``kx`` the half (rfft) axis, so that physical
  arrays come out as ``(component, z, y, x)`` with x contiguous.
- Dealiasing: **spherical 2/3 truncation**, every mode with ``|k| >= n/3`` is zeroed (strict
  inequality: ``|p_i|, |q_i| < n/3`` guarantees that no alias of a quadratic product lands on
  a kept mode). The nominal resolved wavenumber is therefore ``k_max = n/3`` (the
  ``sqrt(2) n/3`` of JHTDB needs phase-shift dealiasing, which is not done here). The
  truncation also removes every Nyquist mode.
- Viscosity by an integrating factor ``exp(-nu k^2 t)`` (exact for the linear term, so the
  time step is limited by advection only), classical RK4 (4 stages) for the rest.
- Time step from the CFL condition ``dt = cfl * dx / max_x(|u|+|v|+|w|)`` (default 0.5).
- The nonlinear term is projected at every stage and the state is re-projected after every
  step, so the divergence stays at round-off.
- FFT backend (:mod:`turbnav.flows.dns_fft`): pyfftw (FFTW, ``FFTW_ESTIMATE`` plans, which
  are deterministic and measured within ~10-20 % of ``FFTW_MEASURE`` plans at 64^3) if
  importable, else ``scipy.fft`` with ``workers``. On the project's 2-core machines one
  pyfftw transform is 3-4x faster, a whole RK4 step 1.5-3x faster (2 threads:
  2.7/28/149/408 ms per step at n = 32/64/96/128 with pyfftw, 9/56/224/871 ms with
  scipy.fft; ``benchmarks/bench_dns.py``). ``threads`` is the FFT thread count (FFTW
  threads or scipy workers). With pyfftw the transforms are *pruned* by the truncation: all
  modes with some ``|k_i| >= n/3`` are zero on input (inverse) or discarded on output
  (forward), so the 1-D passes over those lines are skipped (``BatchedFFT``; same values as
  the full 3-D plan to round-off, bit for bit where measured). Per step the 8 batched
  transforms (36 scalar 3-D FFTs) are then ~25-30 % cheaper, and they remain 70-85 % of the
  step (``benchmarks/bench_dns_fft.py``, docs/history/2026-12-14-dns-speed.md).
- The element-wise work (curl, cross product, projection, RK stage updates) is done in
  fused *serial* numba kernels (:mod:`turbnav.flows.dns_kernels`). Why serial: on 2 shared
  cores numba's OpenMP workers spin-wait after each parallel region and starve FFTW's
  worker thread (measured: 32^3 step 2.6 ms with 1 thread, 64-212 ms with 2); serial
  kernels are immune and, with FFTW on 2 threads, as fast at 64^3 (25 ms/step) as parallel
  ones with ``OMP_WAIT_POLICY=passive``. The large arrays have padded component strides
  (see ``dns_fft.alloc_padded``). Results do not depend on the numba thread count at all.
  ``OMP_WAIT_POLICY=PASSIVE`` is set, unless already set, when turbnav is imported
  (``turbnav._numba``) and again by :mod:`turbnav.flows.dns_fft` (pyfftw's FFTW runs on
  OpenMP; see the comment there).
- The dealiased rotational nonlinear term conserves energy exactly (``u.(u x omega) = 0``
  pointwise, and no alias reaches a kept mode), so ``dE/dt = P - epsilon`` holds to the
  RK4 error.

Forcing
-------
Modes with ``k_force_min <= |k| <= k_force`` (default ``0 < |k| <= 2``) get
``f_hat = P u_hat / (2 E_f)``, with ``E_f`` the kinetic energy in that band, evaluated at
every RK stage. This is deterministic and injects exactly ``<f.u> = P`` at every instant.
Why constant *power* rather than JHTDB's constant energy in the forced shells: the mean
dissipation of the stationary state is then known a priori (``epsilon = P``), and the
energy budget ``dE/dt = P - epsilon`` closes exactly (up to the RK4 time-step error),
which makes the budget test sharp. The physics of the small scales is the same
(large-scale forcing in both cases).
"""

from __future__ import annotations

import math

import numpy as np

from turbnav._numba import set_threads
from turbnav.flows.dns_fft import BatchedFFT, alloc_padded
from turbnav.flows.dns_kernels import (
    band_energy,
    diag_parts,
    half_step_factor,
    prep_inverse,
    rk4_stage,
    u_cross_omega,
)
from turbnav.flows.dns_params import TWO_PI

__all__ = ["SpectralNS"]


class SpectralNS:
    """The spectral Navier-Stokes state and its RK4 integrator (box 2*pi).

    ``uh`` holds the unnormalised forward rfft coefficients (numpy convention) of the
    velocity, shape (3, n, n, n//2+1), axes (component, kz, ky, kx). Use :meth:`step` with a
    given ``h`` or :meth:`cfl_dt` to choose one. ``fft_pruned`` (pyfftw only): transforms
    that skip the lines outside the truncation (see ``BatchedFFT``); False gives the full 3-D
    plans, equal to round-off.
    """

    def __init__(
        self,
        n: int,
        nu: float,
        power: float,
        k_force: float = 2.0,
        threads: int | None = None,
        fft_backend: str = "auto",
        fft_pruned: bool = True,
        k_force_min: float = 0.0,
    ):
        if n % 2:
            raise ValueError("n must be even")
        self.n, self.nu, self.power, self.k_force = int(n), float(nu), float(power), float(k_force)
        self.k_force_min = float(k_force_min)
        self.threads = set_threads(threads)
        # the truncation sphere |k| < n/3 lies inside |k_i| < n/3: the pruned transforms
        # skip only lines that are zero or discarded (fft_pruned=False: full 3-D plans, the
        # reference path of the tests)
        self.fft = BatchedFFT(
            self.n, self.threads, fft_backend, self.n / 3.0 if fft_pruned else None
        )
        n, nh = self.n, self.n // 2 + 1
        self.N = float(n) ** 3
        self.kz = np.fft.fftfreq(n, 1.0 / n).astype(np.float64)
        self.ky = self.kz.copy()
        self.kx = np.arange(nh, dtype=np.float64)
        self.kcut2 = (n / 3.0) ** 2
        self.kf2 = self.k_force**2 * (1.0 + 1e-12)
        # lower edge of the band: 0 forces every mode 0 < |k| <= k_force (the default)
        self.kfmin2 = self.k_force_min**2 * (1.0 - 1e-12)
        self.dx = TWO_PI / n
        # forced band as (a, b, c, rfft weight), a handful of modes
        kk = int(math.floor(self.k_force))
        rows = []
        for a in range(n):
            for b in range(n):
                for c in range(kk + 1):
                    k2 = self.kz[a] ** 2 + self.ky[b] ** 2 + self.kx[c] ** 2
                    if 0 < k2 <= self.kf2 and k2 >= self.kfmin2:
                        rows.append((a, b, c, 1 if c == 0 else 2))
        self._band = np.array(rows, dtype=np.int64)
        shape = (n, n, nh)
        self.uh = alloc_padded(3, shape, np.complex128)
        self._stage_buf = alloc_padded(3, shape, np.complex128)
        self._acc = alloc_padded(3, shape, np.complex128)
        self._nl_keep = alloc_padded(3, shape, np.complex128)
        self._planemax = np.zeros(n, dtype=np.float64)
        self._part = np.zeros((n, 4), dtype=np.float64)
        self.time = 0.0
        self._umax = None  # max(|u|+|v|+|w|) of the current state, from the last rhs pass
        self._nl_cache = None  # transformed u x omega of the current state (from cfl_dt)
        self._prepped = False  # spec6 holds the current state and its vorticity
        self._e1 = np.zeros((n, n, nh), dtype=np.float64)
        self._h_exp = None
        k2 = self.kz[:, None, None] ** 2 + self.ky[None, :, None] ** 2 + self.kx[None, None, :] ** 2
        self._trunc = (k2 == 0) | (k2 >= self.kcut2)  # modes kept at zero

    # --- state ---------------------------------------------------------------------------
    def set_random_initial(self, seed: int, energy: float, k0: float) -> None:
        """Random solenoidal field with shell spectrum ~ k^4 exp(-2 (k/k0)^2), total energy
        ``energy`` (= <|u|^2>/2). numpy's FFT is used so the field does not depend on the
        FFT backend."""
        n = self.n
        rng = np.random.default_rng(seed)
        white = rng.standard_normal((3, n, n, n))
        uh = np.fft.rfftn(white, axes=(1, 2, 3))
        KZ, KY, KX = np.meshgrid(self.kz, self.ky, self.kx, indexing="ij")
        k2 = KZ**2 + KY**2 + KX**2
        kmag = np.sqrt(k2)
        uh = self._project(uh, KZ, KY, KX, k2)
        uh[:, (k2 == 0) | (k2 >= self.kcut2)] = 0.0
        shell = np.rint(kmag).astype(np.int64)
        w = np.where((self.kx == 0) | (self.kx == n // 2), 1.0, 2.0)[None, None, :] * np.ones_like(
            k2
        )
        e_mode = 0.5 * w * np.sum(np.abs(uh) ** 2, axis=0)
        e_shell = np.bincount(shell.ravel(), weights=e_mode.ravel())
        ks = np.arange(e_shell.size, dtype=np.float64)
        target = ks**4 * np.exp(-2.0 * (ks / k0) ** 2)
        fac = np.zeros_like(e_shell)
        ok = e_shell > 0
        fac[ok] = np.sqrt(target[ok] / e_shell[ok])
        uh *= fac[shell][None]
        self.uh[...] = uh
        self.uh *= math.sqrt(energy / self.diagnostics()["energy"])
        self.time = 0.0
        self.invalidate()

    @staticmethod
    def _project(uh, KZ, KY, KX, k2):
        k2s = np.where(k2 == 0, 1.0, k2)
        kd = (KX * uh[0] + KY * uh[1] + KZ * uh[2]) / k2s
        return np.stack([uh[0] - KX * kd, uh[1] - KY * kd, uh[2] - KZ * kd])

    def velocity(self) -> np.ndarray:
        """Physical velocity (3, n, n, n) float64, (component, z, y, x)."""
        return self.fft.inv3(self.uh)

    def diagnostics(self) -> dict:
        """Energy E = <|u|^2>/2, dissipation eps = 2 nu sum k^2 E(k) (mode-exact), injection
        (= P by construction), u' = (2E/3)^(1/2), integral length (pi/(2u'^2)) sum E(k)/k and
        T_L = L_int/u'."""
        nyq_c = self.n // 2
        diag_parts(self.uh, self.kz, self.ky, self.kx, self.kf2, self.kfmin2, nyq_c, self._part)
        s = np.zeros(4)
        for a in range(self.n):  # fixed-order sum: independent of the thread count
            s += self._part[a]
        norm = 0.5 / self.N**2
        E = s[0] * norm
        eps = 2.0 * self.nu * s[1] * norm
        e_over_k = s[2] * norm
        e_band = s[3] * norm
        fcoef = self.power / (2.0 * e_band) if e_band > 0 else 0.0
        inj = fcoef * 2.0 * e_band
        up2 = 2.0 * E / 3.0
        L_int = math.pi / (2.0 * up2) * e_over_k if up2 > 0 else float("nan")
        up = math.sqrt(up2)
        return {
            "energy": E,
            "dissipation": eps,
            "injection": inj,
            "u_prime": up,
            "integral_length": L_int,
            "T_L": L_int / up if up > 0 else float("nan"),
            "band_energy": e_band,
        }

    def set_threads(self, threads: int) -> int:
        """Run from now on with ``threads`` FFT and numba threads (clipped as
        :func:`turbnav._numba.set_threads` does); returns the count. The results do not
        depend on it (the state and the transforms held between steps are carried over)."""
        self.threads = set_threads(threads)
        if self.fft.threads != self.threads:
            self.fft = self.fft.with_threads(self.threads)
        return self.threads

    # --- time stepping ---------------------------------------------------------------------
    def invalidate(self) -> None:
        """Call after changing ``uh`` by hand: zeroes the modes outside the truncation sphere
        (the kernels rely on it) and drops the cached transforms of the state."""
        self.uh[:, self._trunc] = 0.0
        self._prepped = False
        self._umax = None
        self._nl_cache = None

    def _nonlinear(self, us, prepped=False):
        """Forward transform of u x omega for the stage state ``us``; also the CFL speed
        max(|u|+|v|+|w|). ``prepped``: spec6 already holds us and its vorticity."""
        if not prepped:
            prep_inverse(us, self.kz, self.ky, self.kx, self.fft.spec6)
        phys6 = self.fft.inv6()
        u_cross_omega(phys6, self.fft.phys3, 1.0 / self.N**2, self._planemax)
        umax = self._planemax.max() / self.N
        return self.fft.fwd3(), umax

    def _fcoef(self, us):
        e_band = 0.5 * band_energy(us, self._band) / self.N**2
        return self.power / (2.0 * e_band) if e_band > 0 else 0.0

    def _first_nl(self):
        """u x omega of the current state (stage 1), reusing what is cached."""
        if self._nl_cache is not None:
            nl, umax = self._nl_cache, self._umax
        else:
            nl, umax = self._nonlinear(self.uh, prepped=self._prepped)
        self._nl_cache = None
        self._prepped = False
        return nl, umax

    def cfl_dt(self, cfl: float) -> float:
        """Advective time step ``cfl * dx / max(|u|+|v|+|w|)`` of the current state."""
        if self._nl_cache is None:
            nl, self._umax = self._nonlinear(self.uh, prepped=self._prepped)
            self._prepped = False
            # keep the transform: it is the first stage of the next step
            np.copyto(self._nl_keep, nl)
            self._nl_cache = self._nl_keep
        return cfl * self.dx / max(self._umax, 1e-300)

    def _rk4(self, nl, h):
        u, sb, acc, buf = self.uh, self._stage_buf, self._acc, self.fft.spec6
        if h != self._h_exp:  # the integrating factor only changes with h
            half_step_factor(self.kz, self.ky, self.kx, self.nu, h, self._e1)
            self._h_exp = h
        args = (self.kz, self.ky, self.kx, self.kcut2, self.kf2, self.kfmin2)
        zb = self.fft.mx
        rk4_stage(1, nl, u, u, acc, sb, buf, *args, self._fcoef(u), self._e1, h, zb)
        for st in (2, 3, 4):
            nl, _ = self._nonlinear(sb, prepped=True)
            rk4_stage(st, nl, sb, u, acc, sb, buf, *args, self._fcoef(sb), self._e1, h, zb)
        self.time += h
        self._umax = None
        self._nl_cache = None
        self._prepped = True  # stage 4 left the new state's transforms in spec6

    def step(self, h: float) -> None:
        """Advance the state by one RK4 step of length ``h``."""
        nl, _ = self._first_nl()
        self._rk4(nl, h)

    def step_cfl(self, cfl: float) -> float:
        """One step with the CFL time step of the current state (computed in the first
        stage's transforms, so no extra FFT); returns the step used."""
        nl, umax = self._first_nl()
        h = cfl * self.dx / max(umax, 1e-300)
        self._rk4(nl, h)
        return h
