"""Target selection over a window of the run (T_int study) and per segment (segments study)
against brute-force ranking of hand-computed window chi_z."""

import numpy as np
import pytest
import xarray as xr

from test_analysis import fake_run
from turbnav.study.selection_studies import (
    interception_window,
    target_overlap,
    tint_population,
)
from turbnav.study.targets import (
    build_target_population,
    segment_populations,
    segment_windows,
    window_chi,
)
from turbnav.swim.modes import MODE_INTERCEPT, MODE_TRACK


def _pool():
    """Three runs whose paths bend (a random amplitude of sin(pi t) per path), so that the
    ranking over part of the run differs from the ranking over the whole run."""
    runs = [
        fake_run("up", 0, seed=0, nt=21),
        fake_run("cga", 30, seed=1, shift=0.3, nt=21),
        fake_run("surf", 1.0, seed=2, nt=21),
    ]
    rng = np.random.default_rng(9)
    for r in runs:
        amp = rng.normal(0.0, 0.5, size=(r.sizes["trajectory"], 1))
        r["z"] = r.z + amp * np.sin(np.pi * r.time.values)[None]
    return runs


def _brute_window_chi(runs, ka, kb):
    out = []
    for r in runs:
        t = r.time.values
        for j in range(r.sizes["trajectory"]):
            dz = r.z.values[j, kb] - r.z.values[j, ka]
            dt = t[kb] - t[ka]
            out.append((dz - r.attrs["v_s"] * dt) / (r.attrs["u_rms"] * dt))
    return np.array(out)


def test_window_selection_ranks_by_the_window():
    runs = _pool()
    ka, kb = 6, 20
    ref = _brute_window_chi(runs, ka, kb)
    np.testing.assert_allclose(window_chi(runs, (ka, kb)), ref, rtol=0, atol=1e-12)
    ds = build_target_population(runs, 30, window=(ka, kb))
    best = np.sort(ref)[::-1][:30]
    np.testing.assert_allclose(ds.selection_chi_z.values, best, rtol=0, atol=1e-12)
    assert ds.attrs["threshold_chi_z"] == pytest.approx(best[-1])
    assert ds.attrs["selection_window"] == [ka, kb]
    # the whole-run chi_z of each selected target is still the path's own
    whole = build_target_population(runs, 30)
    assert "selection_chi_z" not in whole
    assert target_overlap(ds, ds) == 1.0
    assert 0.0 <= target_overlap(ds, whole) < 1.0  # this pool's ranking changes
    # the window over the whole run is the paper's selection
    full = build_target_population(runs, 30, window=(0, 20))
    np.testing.assert_array_equal(full.source_trajectory.values, whole.source_trajectory.values)


def test_segment_windows_partition_the_run():
    assert segment_windows(20, 4) == [(0, 5), (5, 10), (10, 15), (15, 20)]
    w = segment_windows(653, 8)
    assert w[0][0] == 0 and w[-1][1] == 653
    assert all(a[1] == b[0] for a, b in zip(w[:-1], w[1:]))
    assert max(b - a for a, b in w) - min(b - a for a, b in w) <= 1
    with pytest.raises(ValueError, match="n_segments"):
        segment_windows(5, 6)


def test_segment_populations_rank_each_window():
    runs = _pool()
    pops = segment_populations(runs, 25, 4)
    assert [(a, b) for a, b, _ in pops] == segment_windows(20, 4)
    for a, b, ds in pops:
        ref = np.sort(_brute_window_chi(runs, a, b))[::-1][:25]
        np.testing.assert_allclose(ds.selection_chi_z.values, ref, rtol=0, atol=1e-12)


def _guided(first_track, nt=21, dt=0.5):
    n = len(first_track)
    mode = np.full((n, nt), MODE_INTERCEPT, dtype=np.int8)
    for i, k in enumerate(first_track):
        if k is not None:
            mode[i, k:] = MODE_TRACK
    return xr.Dataset(
        {"mode": (("trajectory", "time"), mode)},
        coords={"time": dt * np.arange(nt)},
        attrs={"tau_eta": 0.25, "T_E": 2.0, "run_key": "paper/vs1/pred"},
    )


def test_tint_window_is_the_median_first_tracking_time():
    g = _guided([2, 4, 8, None, 6])  # times 1, 2, 4, 3 -> median 2.5 over the 4 that track
    k, T_int = interception_window(g)
    assert T_int == pytest.approx(2.5) and k == 5
    k, T_int = interception_window(g, "mean")
    assert T_int == pytest.approx(2.5)
    # a T_int near the end leaves a window of two intervals
    assert interception_window(_guided([20, 20]))[0] == 18
    ds = tint_population(_pool(), g, 30)
    assert ds.attrs["selection_window"] == [5, 20]
    assert ds.attrs["T_int_tau_eta"] == pytest.approx(10.0)
    assert ds.attrs["T_int_T_E"] == pytest.approx(1.25)
