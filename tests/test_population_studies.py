"""The paired tables of the population studies (turbnav.study.population_studies) against
hand-computed values on small synthetic guided datasets."""

import math

import numpy as np
import pandas as pd
import pytest
import xarray as xr

from turbnav.study.population_studies import (
    first_tracking_times,
    flow_spread,
    interception_stats,
    paired_guided_row,
)
from turbnav.swim.modes import MODE_BASELINE as B
from turbnav.swim.modes import MODE_INTERCEPT as I
from turbnav.swim.modes import MODE_TRACK as T


def _run(chi, mode, R0, x0=None):
    n, nt = mode.shape
    x0 = np.arange(n, dtype=float) if x0 is None else x0
    pos = np.repeat(x0[:, None], nt, axis=1)
    R = np.full((n, nt), np.nan)
    R[:, 0] = R0
    return xr.Dataset(
        {
            "chi_z": ("trajectory", np.asarray(chi, dtype=float)),
            "mode": (("trajectory", "time"), mode.astype(np.int8)),
            "R": (("trajectory", "time"), R),
            "x": (("trajectory", "time"), pos),
            "y": (("trajectory", "time"), pos),
            "z": (("trajectory", "time"), pos),
        },
        coords={"time": 10.0 + 0.5 * np.arange(nt)},
        attrs={"tau_eta": 0.5, "T_E": 2.0, "eta": 0.1, "run_key": "x"},
    )


MODES = np.array(
    [
        [I, I, T, T, B],  # first tracks at t = 1.0
        [I, T, I, T, T],  # at 0.5
        [B, B, B, B, B],  # never
        [I, I, I, I, T],  # only at the final record: 2.0
    ]
)


def test_paired_row_by_hand():
    a = _run([1.0, 2.0, 3.0, 6.0], MODES, [1, 2, np.nan, 3])
    b = _run([0.5, 2.5, 1.0, 4.0], MODES, [1, 2, np.nan, 3])
    row = paired_guided_row(a, b)
    d = np.array([0.5, -0.5, 2.0, 2.0])
    assert row["diff"] == pytest.approx(1.0)
    assert row["mean_alt"] - row["mean_ref"] == pytest.approx(row["diff"])
    # SD of d by hand: deviations -0.5, -1.5, 1, 1 -> sum of squares 4.5, /3 = 1.5
    assert row["se_within"] == pytest.approx(math.sqrt(1.5) / 2)
    assert row["n"] == 4 and d.mean() == pytest.approx(row["diff"])


def test_paired_row_refuses_unpaired_runs():
    a = _run([1.0, 2.0, 3.0, 6.0], MODES, [1, 2, np.nan, 3])
    b = _run([1.0, 2.0, 3.0, 6.0], MODES, [1, 2, np.nan, 3], x0=np.array([0.0, 1, 2, 9]))
    with pytest.raises(ValueError, match="different positions"):
        paired_guided_row(a, b)


def test_first_tracking_and_interception_stats_by_hand():
    ds = _run([0, 0, 0, 0], MODES, [1.0, 2.0, np.nan, 3.0])
    t = first_tracking_times(ds)
    np.testing.assert_array_equal(t[[0, 1, 3]], [1.0, 0.5, 2.0])
    assert np.isnan(t[2])
    s = interception_stats(ds, integral_length=4.0)
    assert s["T_int_median_tau_eta"] == pytest.approx(1.0 / 0.5)
    assert s["T_int_mean_T_E"] == pytest.approx((3.5 / 3) / 2.0)
    assert s["frac_never_track"] == pytest.approx(0.25)
    # the final record (no interval after it) is left out: 16 control times
    assert s["frac_track"] == pytest.approx(4 / 16)
    assert s["frac_intercept"] == pytest.approx(8 / 16)
    assert s["frac_baseline"] == pytest.approx(4 / 16)
    assert s["R_first_eta"] == pytest.approx(2.0 / 0.1)
    assert s["R_first_L"] == pytest.approx(0.5)


def test_flow_spread_against_numpy():
    rng = np.random.default_rng(3)
    v = rng.normal(size=8)
    df = pd.DataFrame(
        {"flow": [f"f{i % 4}" for i in range(8)], "v_s": [1.0] * 4 + [2.0] * 4, "diff": v}
    )
    df["se_within"] = 0.1 * np.arange(8)
    out = flow_spread(df, "v_s", "diff").set_index("v_s")
    for vs, sl in ((1.0, slice(0, 4)), (2.0, slice(4, 8))):
        assert out.loc[vs, "mean"] == pytest.approx(v[sl].mean())
        assert out.loc[vs, "sd_flows"] == pytest.approx(v[sl].std(ddof=1))
        assert out.loc[vs, "se_flows"] == pytest.approx(v[sl].std(ddof=1) / 2)
        assert out.loc[vs, "mean_se_within"] == pytest.approx(df["se_within"][sl].mean())
        assert out.loc[vs, "n_flows"] == 4


def test_pair_summary_means_and_spread():
    from turbnav.study.population_studies import pair_summary

    rows = pd.DataFrame(
        {
            "flow": ["a", "b", "c", "a", "b", "c"],
            "v_s": [1.0, 1.0, 1.0, 2.0, 2.0, 2.0],
            "mean_ref": [1.0, 2.0, 3.0, 0.0, 0.0, 0.0],
            "mean_alt": [1.5, 2.0, 3.5, 0.1, 0.2, 0.3],
            "se_within": [0.01, 0.02, 0.03, 0.01, 0.01, 0.01],
            "T_int": [1.0, 2.0, 3.0, 4.0, 5.0, 6.0],
        }
    )
    rows["diff"] = rows["mean_alt"] - rows["mean_ref"]
    s = pair_summary(rows, "v_s", extra=["T_int"]).set_index("v_s")
    assert s.loc[1.0, "mean_ref"] == pytest.approx(2.0)
    assert s.loc[1.0, "diff"] == pytest.approx(1.0 / 3)
    assert s.loc[1.0, "sd_flows"] == pytest.approx(np.std([0.5, 0.0, 0.5], ddof=1))
    assert s.loc[2.0, "T_int"] == pytest.approx(5.0)
    assert s.loc[2.0, "mean_se_within"] == pytest.approx(0.01)
