"""Tests of the DNS (turbnav.flows.dns): solenoidality, energy budget, spectrum, time
stepping, reproducibility.

Small grids (16^3-24^3) so the whole file runs in a few seconds; the 32^3 physics check is
marked slow.
"""

import math

import numpy as np
import pytest

from turbnav.flows import dns
from turbnav.flows import spectral
from turbnav.flows.dns import DNSParams, SpectralNS, run_dns, run_dns_arrays

# 24^3 with k_max eta ~ 1.37 (eta scales as n^-1 at fixed k_max eta: nu ~ n^(-4/3))
SMALL = dict(
    n=24, nu=0.045, duration=1.0, spinup_min_T_L=3.0, spinup_max_T_L=12.0, log_interval_s=1e9
)


@pytest.fixture(scope="module")
def small_run():
    times, frames, meta = run_dns_arrays(DNSParams(**SMALL))
    return times, frames, meta


def _rel_div(u):
    d = spectral.longitudinal_derivatives(u)
    return spectral.divergence_max(u) / math.sqrt(np.mean(d**2))


def test_frames_layout_and_times(small_run):
    times, frames, meta = small_run
    n = SMALL["n"]
    assert frames.dtype == np.float32 and frames.shape[1:] == (3, n, n, n)
    assert frames.shape[0] == meta["n_frames"] == times.size >= 2
    assert times[0] == 0.0
    np.testing.assert_allclose(np.diff(times), meta["dt_store"], rtol=1e-12)
    # each frame interval is an integer number of steps of equal length
    assert all(isinstance(m, int) and m >= 1 for m in meta["steps_per_frame"])
    assert meta["dt_store"] == pytest.approx(meta["dt_store_tau_eta"] * meta["tau_eta_spinup"])
    # duration: 1 T_L measured at the end of spin-up, rounded to whole frames
    assert times[-1] == pytest.approx(meta["T_L_spinup"], abs=meta["dt_store"] / 2 + 1e-12)
    prov = meta["provenance"]
    assert prov["generator"] == "turbnav.dns" and prov["seed"] == 0
    from turbnav import __version__

    assert prov["turbnav_version"] == __version__


def test_spinup_reaches_stationarity(small_run):
    _, _, meta = small_run
    assert meta["spinup_converged"]
    assert SMALL["spinup_min_T_L"] <= meta["spinup_T_L"] <= SMALL["spinup_max_T_L"]
    assert abs(meta["eps_spinup"] - meta["power"]) < 0.1 * meta["power"]


def test_divergence_round_off(small_run):
    _, frames, _ = small_run
    # stored float32 frames: divergence at the float32 round-off of the values
    # (~6e-8 relative, amplified by the spectral derivative up to the Nyquist wavenumber)
    for f in frames[[0, -1]]:
        assert _rel_div(f.astype(np.float64)) < 2e-5
    # float64 internal state after many steps
    ns = SpectralNS(16, 0.06, 0.1)
    ns.set_random_initial(1, 0.5, 2.5)
    for _ in range(50):
        ns.step_cfl(0.5)
    kz, ky, kx = np.meshgrid(ns.kz, ns.ky, ns.kx, indexing="ij")
    kdotu = np.abs(kx * ns.uh[0] + ky * ns.uh[1] + kz * ns.uh[2])
    scale = np.sqrt(kx**2 + ky**2 + kz**2) * np.sqrt(np.sum(np.abs(ns.uh) ** 2, axis=0))
    assert kdotu.max() < 1e-13 * scale.max()
    assert _rel_div(ns.velocity()) < 1e-10


def test_energy_budget_closes(small_run):
    """dE/dt = P - eps. The injection is exactly P at every state (by construction), and the
    nonlinear term conserves energy exactly (dealiased rotational form), so the only errors
    are the RK4 error (O(dt^4)) and the trapezoidal quadrature of eps(t) on the step times:
    |err| <~ T dt^2 max|eps''| / 12. With dt ~ 0.05 tau_eta and eps varying by ~20 % over a
    few tau_eta this is ~1e-5 of int eps dt (measured 6e-6 at 32^3); the tolerance 2e-4
    leaves an order of magnitude."""
    _, _, meta = small_run
    t = np.array(meta["series_time"])
    E = np.array(meta["series_energy"])
    eps = np.array(meta["series_dissipation"])
    inj = np.array(meta["series_injection"])
    np.testing.assert_allclose(inj, meta["power"], rtol=1e-12)
    lhs = E[-1] - E[0]
    rhs = np.trapezoid(inj - eps, t)
    assert abs(lhs - rhs) < 2e-4 * np.trapezoid(eps, t)
    # also step by step: finite difference vs midpoint of P - eps (local O(dt^2) error)
    dEdt = np.diff(E) / np.diff(t)
    mid = 0.5 * ((inj - eps)[1:] + (inj - eps)[:-1])
    assert np.max(np.abs(dEdt - mid)) < 5e-3 * np.mean(eps)


def test_spectrum_shape(small_run):
    _, frames, meta = small_run
    u = frames[-1].astype(np.float64)
    k, E = spectral.energy_spectrum(u)
    eta = (meta["nu"] ** 3 / meta["power"]) ** 0.25
    assert np.sum(E[k <= 3]) > 0.8 * np.sum(E)  # most energy at the forced/large scales
    assert np.max(E[(k * eta >= 1.0) & (k < meta["k_max"])]) < 1e-2 * E.max()
    assert np.all(E[k >= meta["k_max"] + 1] < 1e-10 * E.max())  # dealiased
    assert meta["k_max"] == dns.dealias_k_max(meta["n"]) == meta["n"] / 3
    assert 1.2 < meta["k_max"] * eta < 1.5


def test_reproducible_same_seed_and_seed_dependent():
    p = DNSParams(
        n=16,
        nu=0.06,
        spinup_min_T_L=0.5,
        spinup_max_T_L=0.5,
        duration=5.0,
        duration_unit="tau_eta",
        log_interval_s=1e9,
    )
    t1, f1, m1 = run_dns_arrays(p)
    t2, f2, m2 = run_dns_arrays(p)
    assert np.array_equal(t1, t2) and np.array_equal(f1, f2)
    assert m1["series_energy"] == m2["series_energy"]
    p.seed = 1
    _, f3, _ = run_dns_arrays(p)
    assert f3.shape == f1.shape and not np.array_equal(f1, f3)


def test_fft_backends_agree():
    """pyfftw and scipy.fft give the same dynamics to round-off over a few steps."""
    pytest.importorskip("pyfftw")
    states = []
    for be in ("pyfftw", "scipy"):
        ns = SpectralNS(16, 0.06, 0.1, fft_backend=be)
        ns.set_random_initial(3, 0.5, 2.5)
        for _ in range(10):
            ns.step(0.02)
        assert ns.fft.backend == be
        states.append(ns.velocity())
    assert np.max(np.abs(states[0] - states[1])) < 1e-12 * np.max(np.abs(states[0]))


def test_rk4_fourth_order():
    """Integrate to the same time with h, h/2, h/4: the error ratio is ~2^4."""
    T = 0.4
    finals = []
    for m in (4, 8, 16, 64):
        ns = SpectralNS(16, 0.06, 0.1)
        ns.set_random_initial(2, 1.0, 3.0)
        for _ in range(m):
            ns.step(T / m)
        finals.append(ns.uh.copy())
    ref = finals[-1]
    errs = [np.max(np.abs(f - ref)) for f in finals[:3]]
    r1, r2 = errs[0] / errs[1], errs[1] / errs[2]
    assert 11 < r1 < 22 and 11 < r2 < 22, (errs, r1, r2)


def test_dt_store_explicit_and_tau_eta_duration():
    p = DNSParams(
        n=16,
        nu=0.06,
        spinup_min_T_L=0.3,
        spinup_max_T_L=0.3,
        dt_store=0.1,
        duration=10.0,
        duration_unit="tau_eta",
        log_interval_s=1e9,
    )
    seen = []
    meta = run_dns(p, lambda i, t, u: seen.append((i, t, u.shape, u.dtype)), progress=None)
    assert meta["dt_store"] == 0.1
    nf = int(round(10.0 * meta["tau_eta_spinup"] / 0.1)) + 1
    assert meta["n_frames"] == nf == len(seen)
    assert [s[0] for s in seen] == list(range(nf))
    assert seen[0][2] == (3, 16, 16, 16) and seen[0][3] == np.float32
    np.testing.assert_allclose([s[1] for s in seen], 0.1 * np.arange(nf), rtol=0, atol=1e-12)
    # each step is at most the CFL step (cfl 0.5) and the frame interval is whole steps
    for m in meta["steps_per_frame"]:
        assert m * (0.1 / m) == pytest.approx(0.1)


def test_thread_count_changes_nothing(tmp_path, monkeypatch):
    # a solver whose thread count changes between steps (as run_dns does while a
    # compilation runs beside it) gives the same state bit for bit as one that keeps it
    import numba

    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("needs 2 numba threads")

    def run(switch_at):
        ns = SpectralNS(16, 0.06, 0.1, threads=2)
        ns.set_random_initial(3, 0.5, 2.5)
        for i in range(12):
            if i in switch_at:
                assert ns.set_threads(switch_at[i]) == switch_at[i] == ns.fft.threads
            ns.step_cfl(0.5)
            if i % 5 == 0:
                ns.cfl_dt(0.5)  # the cached first stage carried over a switch
        return ns.uh.copy()

    ref = run({})
    for switch in ({3: 1}, {0: 1, 6: 2}, {5: 1, 6: 2}):
        assert np.array_equal(run(switch), ref)

    # run_dns: one thread while the marker file exists, its own threads once it is gone
    p = DNSParams(
        n=16,
        nu=0.06,
        spinup_min_T_L=0.3,
        spinup_max_T_L=0.3,
        duration=2.0,
        duration_unit="tau_eta",
        log_interval_s=1e9,
        threads=2,
    )
    t_ref, f_ref, m_ref = run_dns_arrays(p)
    marker = tmp_path / "compiling"
    marker.touch()
    monkeypatch.setenv(dns.COMPILING_BESIDE_ENV, str(marker))
    lines, frames = [], []

    def on_frame(i, t, u):
        frames.append(u.copy())
        if i == 2:
            marker.unlink()  # the compilation ends during the recording

    meta = run_dns(p, on_frame, progress=lines.append)
    assert np.array_equal(np.stack(frames), f_ref)
    assert meta["series_energy"] == m_ref["series_energy"]
    assert meta["provenance"]["threads"] == 2
    assert any("1 thread while" in s for s in lines)
    assert any("compilation done: 2 threads" in s for s in lines)


def test_progress_lines():
    lines = []
    p = DNSParams(
        n=16,
        nu=0.06,
        spinup_min_T_L=0.3,
        spinup_max_T_L=0.3,
        duration=2.0,
        duration_unit="tau_eta",
        log_interval_s=0.0,
    )
    run_dns(p, lambda i, t, u: None, progress=lines.append)
    assert any("spin-up" in s and "steps/s" in s for s in lines)
    assert any("recording" in s and "ETA" in s for s in lines)


@pytest.mark.parametrize(
    "bad",
    [
        dict(n=15),
        dict(nu=0.0),
        dict(duration_unit="s"),
        dict(spinup_min_T_L=5, spinup_max_T_L=4),
        dict(k_force=9.0),
        dict(fft_backend="cufft"),
    ],
)
def test_params_validation(bad):
    with pytest.raises(ValueError):
        DNSParams(**{**dict(n=16), **bad}).validate()


@pytest.mark.slow
def test_32_cubed_turbulence_skewness():
    """A 32^3 run (k_max eta ~ 1.07, Re_lambda ~ 25) spins up to a turbulent state with
    derivative skewness (mean over 2 T_L of frames) in [-0.6, -0.3]. Measured with seeds
    0-3 over 3 T_L: -0.36, -0.28, -0.46, -0.39 (seed 0 over 1 T_L: -0.38); the spread
    between seeds at this Reynolds number is that large, hence the fixed seed."""
    p = DNSParams(n=32, nu=0.022, duration=2.0, seed=0, log_interval_s=1e9)
    skews = []

    def on_frame(i, t, u):
        if i % 3 == 0:
            skews.append(spectral.derivative_skewness(u.astype(np.float64)))

    meta = run_dns(p, on_frame, progress=None)
    assert meta["spinup_converged"]
    s = float(np.mean(skews))
    assert -0.6 < s < -0.3, s


def test_band_forcing_k_force_min():
    """Forcing on 3 <= |k| <= 4 (the Reynolds ladder's control with weaker box columns): the
    forced modes are exactly those of the band (brute force over the grid), the injection is
    P at every state and dE/dt = P - eps holds as for the default band, and the default
    k_force_min = 0 forces every mode 0 < |k| <= k_force as before. Budget tolerance: 40
    CFL steps from a random field at 16^3, measured 1.5e-4 of int eps dt (RK4 and trapezoid
    errors); 1e-3 leaves a factor ~7."""
    from turbnav.flows.dns import SpectralNS

    n, P = 16, 0.1
    ns = SpectralNS(n, 0.05, P, k_force=4.0, k_force_min=3.0, fft_backend="scipy")
    k = np.fft.fftfreq(n, 1.0 / n)
    want = set()
    for a in range(n):
        for b in range(n):
            for c in range(n // 2 + 1):
                k2 = k[a] ** 2 + k[b] ** 2 + c**2
                if 9 <= k2 <= 16:
                    want.add((a, b, c))
    assert {tuple(r[:3]) for r in ns._band} == want and len(want) > 0
    ns0 = SpectralNS(n, 0.05, P, k_force=2.0, fft_backend="scipy")
    assert {tuple(r[:3]) for r in ns0._band} == {
        (a, b, c)
        for a in range(n)
        for b in range(n)
        for c in range(n // 2 + 1)
        if 0 < k[a] ** 2 + k[b] ** 2 + c**2 <= 4
    }
    ns.set_random_initial(1, 0.5, 2.5)
    t, E, eps = [0.0], [ns.diagnostics()["energy"]], [ns.diagnostics()["dissipation"]]
    for _ in range(40):
        d = ns.diagnostics()
        assert d["injection"] == pytest.approx(P, rel=1e-12)
        t.append(t[-1] + ns.step_cfl(0.5))
        d = ns.diagnostics()
        E.append(d["energy"])
        eps.append(d["dissipation"])
    lhs = E[-1] - E[0]
    rhs = np.trapezoid(P - np.array(eps), t)
    assert abs(lhs - rhs) < 1e-3 * np.trapezoid(eps, t)
    with pytest.raises(ValueError, match="k_force_min"):
        DNSParams(n=16, k_force=2.0, k_force_min=2.0).validate()
