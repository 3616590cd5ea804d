"""Tests of the flow card (turbnav.flows.card) on synthetic series whose card is known in
closed form."""

import json
import math
import os

import numpy as np
import pytest

from turbnav.flows import card as flowcard
from turbnav.flows import spectral

TWO_PI = 2 * math.pi


def _travelling_mode(n, k, a, w, times):
    """u(x, t) = a cos(k.x - w t) on an n^3 grid (box 2 pi), frames (nt, 3, n, n, n)."""
    x = np.arange(n) * (TWO_PI / n)
    Z, Y, X = np.meshgrid(x, x, x, indexing="ij")
    kx = k[0] * X + k[1] * Y + k[2] * Z
    return np.stack([np.stack([a[i] * np.cos(kx - w * t) for i in range(3)]) for t in times])


class CountingSeries:
    """Indexable like a stored velocity variable; records which frames were read."""

    def __init__(self, frames):
        self.frames = frames
        self.reads = []

    def __getitem__(self, it):
        assert isinstance(it, (int, np.integer)), "frames must be read one at a time"
        self.reads.append(int(it))
        return self.frames[it]


@pytest.fixture(scope="module")
def mode_case():
    n, nu = 16, 0.01
    k = np.array([1.0, 2.0, 3.0])
    a = np.array([1.0, 1.0, -1.0])  # a.k = 0, a_i k_i != 0 for every i
    w = math.pi  # period 2: R(s) = cos(pi s), first zero at s = 0.5, T_E = 1/w
    times = np.arange(200) * 0.02
    frames = _travelling_mode(n, k, a, w, times)
    return dict(n=n, nu=nu, k=k, a=a, w=w, times=times, frames=frames)


def test_single_mode_card_closed_form(mode_case):
    c = mode_case
    series = CountingSeries(c["frames"])
    card = flowcard.compute_flow_card(series, c["times"], TWO_PI, c["nu"])
    assert sorted(series.reads) == list(range(len(c["times"])))  # each frame read once
    a2, k2 = np.sum(c["a"] ** 2), np.sum(c["k"] ** 2)
    nu = c["nu"]
    assert card["u_rms"] == pytest.approx(math.sqrt(a2 / 2), rel=1e-12)
    assert card["u_prime"] == pytest.approx(math.sqrt(a2 / 6), rel=1e-12)
    eps = nu * k2 * a2 / 2
    assert card["epsilon"] == pytest.approx(eps, rel=1e-12)
    assert card["eta"] == pytest.approx((nu**3 / eps) ** 0.25, rel=1e-12)
    assert card["tau_eta"] == pytest.approx((nu / eps) ** 0.5, rel=1e-12)
    assert card["u_eta"] == pytest.approx((nu * eps) ** 0.25, rel=1e-12)
    # integral length of one mode at |k|: (pi/(2u'^2)) E/|k| with E = |a|^2/4 -> 3 pi/(4|k|)
    assert card["integral_length"] == pytest.approx(0.75 * math.pi / math.sqrt(k2), rel=1e-12)
    assert card["T_L"] == pytest.approx(card["integral_length"] / card["u_prime"], rel=1e-12)
    # Eulerian autocorrelation cos(w s): T_E = 1/w (trapezoid error ~ (w dt)^2/12 ~ 1e-4)
    assert card["T_E_reached_zero"] == 1.0
    assert card["T_E_integration_limit"] == pytest.approx(0.5, abs=1e-6)
    assert card["T_E"] == pytest.approx(1.0 / c["w"], rel=1e-3)
    lags = np.array(card["autocorr_lag"])
    np.testing.assert_allclose(card["autocorr"], np.cos(c["w"] * lags), atol=1e-6)
    # a sine wave has zero skewness of its derivative
    assert abs(card["derivative_skewness"]) < 1e-10
    # durations and intervals
    assert card["frame_interval"] == pytest.approx(0.02)
    assert card["duration"] == pytest.approx(199 * 0.02)
    assert card["duration_tau_eta"] == pytest.approx(card["duration"] / card["tau_eta"])
    assert card["frame_interval_tau_eta"] == pytest.approx(0.02 / card["tau_eta"])
    assert card["grid_n"] == 16 and card["box_size"] == TWO_PI and card["nu"] == nu
    assert card["k_max"] == pytest.approx(16 / 3) and card["k_max_eta"] == pytest.approx(
        16 / 3 * card["eta"]
    )
    assert card["L_box_over_eta"] == pytest.approx(TWO_PI / card["eta"])
    # spectrum: all energy in the shell |k| = sqrt(14) -> 4
    E = np.array(card["spectrum_E"])
    assert np.argmax(E) == 4 and np.sum(E) == pytest.approx(a2 / 4)


def test_derived_scales_consistent(mode_case):
    c = mode_case
    card = flowcard.compute_flow_card(c["frames"], c["times"], TWO_PI, c["nu"])
    nu, eps, up = card["nu"], card["epsilon"], card["u_prime"]
    lam = math.sqrt(15 * nu * up**2 / eps)
    assert card["taylor_lambda"] == pytest.approx(lam, rel=1e-12)
    assert card["Re_lambda"] == pytest.approx(up * lam / nu, rel=1e-12)
    assert card["Re_lambda"] == pytest.approx(up**2 * math.sqrt(15 / (nu * eps)), rel=1e-12)
    assert card["eta"] == pytest.approx(card["u_eta"] * card["tau_eta"], rel=1e-12)


def test_xarray_input_gives_same_card(mode_case):
    xr = pytest.importorskip("xarray")
    c = mode_case
    da = xr.DataArray(
        c["frames"][:40].astype(np.float32), dims=("time", "component", "z", "y", "x")
    )
    card_x = flowcard.compute_flow_card(da, c["times"][:40], TWO_PI, c["nu"])
    card_n = flowcard.compute_flow_card(
        c["frames"][:40].astype(np.float32), c["times"][:40], TWO_PI, c["nu"]
    )
    assert card_x == card_n


def test_gaussian_field_skewness_and_point_subsample():
    n = 24
    frames = np.stack(
        [spectral.random_bandlimited_field(n, 8.0, seed=s, slope=0.0) for s in range(4)]
    )
    card = flowcard.compute_flow_card(frames, np.arange(4) * 0.1, TWO_PI, 0.01, max_points=512)
    assert abs(card["derivative_skewness"]) < 0.05
    assert card["u_rms"] == pytest.approx(1.0, rel=1e-12)
    assert card["T_E_points"] == 8**3  # stride 3 gives 8^3 <= 512 points


def test_card_same_for_any_thread_count_and_frames_read_in_order():
    # frames analysed in a thread pool are summed in frame order: the card is bit for bit
    # the serial one, and the frames are still read one at a time, in order
    n, nt = 16, 9
    frames = np.stack(
        [spectral.random_bandlimited_field(n, 5.0, seed=s, slope=-5 / 3) for s in range(nt)]
    )
    times = np.arange(nt) * 0.1
    serial = flowcard.compute_flow_card(CountingSeries(frames), times, TWO_PI, 0.01, threads=1)
    series = CountingSeries(frames)
    pooled = flowcard.compute_flow_card(series, times, TWO_PI, 0.01, threads=3)
    assert pooled == serial
    assert series.reads == list(range(nt))
    bad = frames.copy()
    bad[5, 1, 2, 3, 4] = np.nan
    with pytest.raises(ValueError, match=r"frame 5 .* 1 non-finite"):
        flowcard.compute_flow_card(bad, times, TWO_PI, 0.01, threads=3)


def test_integral_time_without_zero_crossing():
    dt, T = 0.05, 0.7
    s = np.arange(40) * dt
    R = np.exp(-s / T)
    val, lim, reached = flowcard.integral_time(R, dt)
    assert not reached and lim == pytest.approx(s[-1])
    assert val == pytest.approx(T * (1 - math.exp(-s[-1] / T)), rel=1e-3)


def test_nonuniform_times_rejected(mode_case):
    c = mode_case
    t = c["times"][:5].copy()
    t[3] += 0.001
    with pytest.raises(ValueError, match="uniform"):
        flowcard.compute_flow_card(c["frames"][:5], t, TWO_PI, 0.01)


def test_json_atomic_and_plot(tmp_path, mode_case):
    c = mode_case
    card = flowcard.compute_flow_card(c["frames"][:30], c["times"][:30], TWO_PI, c["nu"])
    card["something_nan"] = float("nan")
    path = tmp_path / "sub" / "card.json"
    flowcard.write_flow_card_json(card, path)
    back = json.loads(path.read_text())
    assert back["u_rms"] == card["u_rms"] and back["something_nan"] is None
    assert os.listdir(path.parent) == ["card.json"]  # no temporary file left
    paths = flowcard.plot_spectrum(card, tmp_path / "plots" / "spectrum")
    assert [p[-4:] for p in paths] == [".pdf", ".png"]
    assert all(os.path.getsize(p) > 1000 for p in paths)


def test_column_average_of_uz_closed_form():
    """u = (0, 0, a cos x): every vertical column is uniform, column rms = a/sqrt(2) and
    u' = a/sqrt(6), ratio sqrt(3); adding (cos z, 0, 0) changes u' but no column mean."""
    n, L = 16, 2 * np.pi
    x = np.arange(n) * L / n
    Z, Y, X = np.meshgrid(x, x, x, indexing="ij")
    u = np.zeros((3, 3, n, n, n))
    u[:, 2] = 0.7 * np.cos(X)
    card = flowcard.compute_flow_card(u, np.arange(3) * 0.1, L, 0.01)
    assert card["column_uz_rms_over_u_prime"] == pytest.approx(np.sqrt(3.0), rel=1e-6)
    u[:, 0] = 0.7 * np.cos(Z)
    card = flowcard.compute_flow_card(u, np.arange(3) * 0.1, L, 0.01)
    assert card["column_uz_rms_over_u_prime"] == pytest.approx(np.sqrt(1.5), rel=1e-6)


def _uz_only_frames(uz_of_t, n=16, nt=41, dt=0.05):
    """Frames with u = (0, 0, u_z(x, y, t)): solenoidal, and u_z is its own column average."""
    x = np.arange(n) * (TWO_PI / n)
    X, Y = np.meshgrid(x, x, indexing="xy")  # (y, x)
    times = np.arange(nt) * dt
    frames = np.zeros((nt, 3, n, n, n), np.float32)
    for it, t in enumerate(times):
        frames[it, 2] = uz_of_t(X, Y, t)[None, :, :]
    return frames, times


def test_card_gradient_share_of_forced_shells_and_column_persistence():
    # u_z = A sin(x - w t) + B sin(5 y): grad u_z power A^2/2 in |k| = 1 (forced band
    # |k| <= 2) and 25 B^2/2 in |k| = 5 -> share of the rms = sqrt(A^2 / (A^2 + 25 B^2))
    A, B, w = 1.0, 0.3, 2.0

    def uz(X, Y, t):
        return A * np.sin(X - w * t) + B * np.sin(5 * Y)

    frames, times = _uz_only_frames(uz)
    card = flowcard.compute_flow_card(frames, times, TWO_PI, 0.05, k_force=2.0)
    assert card["graduz_rms_share_forced"] == pytest.approx(
        math.sqrt(A**2 / (A**2 + 25 * B**2)), rel=1e-5
    )
    # the column pattern's autocorrelation at fixed (x, y): the steady part B sin(5y) never
    # decorrelates, the travelling part as cos(w s): R(s) = (A^2 cos(w s) + B^2)/(A^2 + B^2)
    # (here with A^2 >> B^2 it crosses zero); integral up to its first zero, closed form
    R = lambda s: (A**2 * np.cos(w * s) + B**2) / (A**2 + B**2)  # noqa: E731
    s0 = np.arccos(-(B**2) / A**2) / w
    ref = (A**2 * np.sin(w * s0) / w + B**2 * s0) / (A**2 + B**2)
    assert R(s0) == pytest.approx(0.0, abs=1e-12)
    assert card["column_persistence_reached_zero"] == 1.0
    assert card["column_persistence_time"] == pytest.approx(ref, rel=0.02)  # trapezoid, dt
    assert card["u_rms_over_u_eta"] == pytest.approx(card["u_rms"] / card["u_eta"])
    assert card["L_over_eta"] == pytest.approx(card["integral_length"] / card["eta"])
