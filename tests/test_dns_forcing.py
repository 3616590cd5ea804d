"""The DNS forcing band measured from the dynamics: which modes the forcing feeds, and how much.

Independent of the band's construction (``SpectralNS._band``, checked by brute force in
``tests/test_dns.py``): two solvers start from the same field, one forced at power P and one
with P = 0, and take the same short RK4 step. Viscous decay (an exact integrating factor)
and the nonlinear transfer are the same in both to first order in the step, so the
difference of their mode energies, divided by the step, is the forcing's injection rate
per mode: ``P E(k) / E_f`` for a mode of the band (``f_hat = P u_hat / (2 E_f)``, with
``E_f`` the energy in the band, recomputed here from the field), zero elsewhere. Summed, it
is the total injection P; binned in shells, it lives only in the shells of the band.
"""

import numpy as np
import pytest

from turbnav.flows.dns import SpectralNS
from turbnav.flows.spectral import energy_spectrum


def mode_energy(uh, n):
    """Energy ``<|u|^2>/2`` carried by each rfft mode of ``uh (3, n, n, n//2+1)`` (numpy's
    unnormalised forward transform; the modes kx = 1 .. n/2-1 stand for two)."""
    w = np.full(n // 2 + 1, 2.0)
    w[0] = w[-1] = 1.0
    return 0.5 * w * np.sum(np.abs(np.asarray(uh)) ** 2, axis=0) / float(n) ** 6


def wavenumbers(n):
    kz = np.fft.fftfreq(n, 1.0 / n)
    kx = np.arange(n // 2 + 1, dtype=float)
    return np.sqrt(kz[:, None, None] ** 2 + kz[None, :, None] ** 2 + kx[None, None, :] ** 2)


@pytest.mark.parametrize("k_force, k_force_min", [(2.0, 0.0), (4.0, 3.0)])
def test_forcing_injects_P_into_the_band_only(k_force, k_force_min):
    """Forced minus unforced mode energies after one step h = 1e-5 (16^3, a random field
    with energy at the forced and unforced scales; the default band 0 < |k| <= 2 and the
    Reynolds ladder's 3 <= |k| <= 4). Per forced mode the rate is P E(k)/E_f; every other
    mode gains less than 1e-3 of what it would gain if it were forced; the total is P; in
    shells (|k| rounded) the injection spectrum vanishes outside the band's shells. The
    differences are of O(h) (the coupling of the forcing with the transfer within the
    step), measured at h = 1e-5: 8e-5 relative per forced mode, 5e-5 of its own forced
    rate for an unforced mode, 5e-6 in the total, 2.4e-7 P in a shell outside; the
    tolerances leave a factor >= 12. The band's edges, where a wrong comparison would
    show, are inside the checked set: |k| = k_force, and |k| = k_force_min when > 0."""
    n, nu, P, h = 16, 0.05, 0.1, 1e-5
    kw = dict(k_force=k_force, k_force_min=k_force_min, fft_backend="scipy")
    forced = SpectralNS(n, nu, P, **kw)
    free = SpectralNS(n, nu, 0.0, **kw)
    forced.set_random_initial(1, 0.5, 2.5)
    free.set_random_initial(1, 0.5, 2.5)
    assert np.array_equal(np.asarray(forced.uh), np.asarray(free.uh))
    e0 = mode_energy(forced.uh, n)
    kmag = wavenumbers(n)
    live = (kmag > 0) & (kmag < n / 3)  # the modes the dealiased solver keeps
    band = live & (kmag <= k_force * (1 + 1e-12)) & (kmag >= k_force_min * (1 - 1e-12))
    assert np.all(e0[live] > 0) and (live & ~band).sum() > 100
    assert np.any(np.isclose(kmag[band], k_force))
    if k_force_min > 0:
        assert np.any(np.isclose(kmag[band], k_force_min))
    E_f = e0[band].sum()
    forced.step(h)
    free.step(h)
    rate = (mode_energy(forced.uh, n) - mode_energy(free.uh, n)) / h
    if_forced = P * e0 / E_f  # the rate of every mode, were it in the band
    np.testing.assert_allclose(rate[band], if_forced[band], rtol=1e-3)
    outside = live & ~band
    assert np.max(np.abs(rate[outside]) / if_forced[outside]) < 1e-3
    assert np.all(rate[~live] == 0.0)
    assert rate.sum() == pytest.approx(P, rel=1e-4)
    # the injection spectrum: the time derivative of the shell spectrum, forced - unforced
    k, E_forced = energy_spectrum(forced.velocity())
    _, E_free = energy_spectrum(free.velocity())
    inj = (E_forced - E_free) / h
    shells = set(np.rint(kmag[band]).astype(int).ravel())
    off = np.array([int(j) not in shells for j in np.rint(k)])
    assert np.max(np.abs(inj[off])) < 1e-5 * P
    assert inj[~off].sum() == pytest.approx(P, rel=1e-4)
