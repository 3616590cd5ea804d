"""Time series of guided runs for Figs. 3 and 4: mode fractions and interception statistics
per control time, mean vertical velocity over each control interval, and the running mean
that smooths them."""

from __future__ import annotations

import numpy as np


def running_mean(y, window: int):
    """Centred running mean over ``window`` samples that skips NaN (NaN where a window has
    no finite value); edges use the samples available."""
    y = np.asarray(y, dtype=np.float64)
    w = max(1, int(window))
    ok = np.isfinite(y)
    c = np.concatenate([[0.0], np.cumsum(np.where(ok, y, 0.0))])
    n = np.concatenate([[0], np.cumsum(ok)])
    i = np.arange(y.size)
    lo = np.clip(i - w // 2, 0, y.size)
    hi = np.clip(i - w // 2 + w, 0, y.size)
    cnt = n[hi] - n[lo]
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(cnt > 0, (c[hi] - c[lo]) / np.maximum(cnt, 1), np.nan)


def guided_time_series(ds) -> dict:
    """Per control time of a guided run (paper Fig. 4): fractions in tracking, baseline and
    interception mode, and over swimmers in interception mode the mean |R| (in eta), mean
    heading n_z and mean R_z/|R| (NaN where nobody intercepts). Times in tau_eta."""
    from turbnav.swim.modes import MODE_BASELINE, MODE_INTERCEPT, MODE_TRACK

    mode = ds["mode"].values
    inter = mode == MODE_INTERCEPT
    cnt = inter.sum(axis=0)

    def mean_int(v):
        v = np.where(inter, v, 0.0)
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(cnt > 0, v.sum(axis=0) / np.maximum(cnt, 1), np.nan)

    t = (ds["time"].values - ds["time"].values[0]) / ds.attrs["tau_eta"]
    return {
        "t_tau_eta": t,
        "f_track": (mode == MODE_TRACK).mean(axis=0),
        "f_baseline": (mode == MODE_BASELINE).mean(axis=0),
        "f_intercept": inter.mean(axis=0),
        "R_int_eta": mean_int(ds["R"].values.astype(np.float64)) / ds.attrs["eta"],
        "nz_int": mean_int(ds["n_z"].values.astype(np.float64)),
        "Rz_over_R_int": mean_int(ds["Rz_over_R"].values.astype(np.float64)),
    }


def interval_vz(ds) -> tuple[np.ndarray, np.ndarray]:
    """Interval-mean vertical velocity of every swimmer (or target) of a run dataset: over
    each control interval ``[t_k, t_{k+1}]``, ``(z_{k+1} - z_k) / (t_{k+1} - t_k)`` from the
    stored unwrapped ``z`` (simulation units), the velocity actually swum over the interval
    (v_z sampled at ``t_k`` differs where headings are re-aimed within it). Returns
    ``(t_k / tau_eta from the first time, v_z of shape (swimmers, intervals))``."""
    time = ds["time"].values.astype(np.float64)
    z = ds["z"].values.astype(np.float64)
    t = (time[:-1] - time[0]) / ds.attrs["tau_eta"]
    return t, np.diff(z, axis=-1) / np.diff(time)


def mean_vz_series(ds) -> tuple[np.ndarray, np.ndarray]:
    """``(t_k / tau_eta, <v_z> / u_rms)`` of a run or a target population: the mean over
    swimmers of the interval-mean vertical velocity over each control interval, at the
    interval's start ``t_k`` (:func:`interval_vz`)."""
    t, vz = interval_vz(ds)
    return t, vz.mean(axis=0) / ds.attrs["u_rms"]


def mean_over_replicates(series: list[dict]) -> dict:
    """The key-by-key mean of the series dicts of several replicates of one configuration
    (same time axis; NaN-skipping, NaN where no replicate has a value); ``t_tau_eta`` from
    the first; ``n_replicates`` added."""
    if not series:
        raise ValueError("no series to average")
    t = np.asarray(series[0]["t_tau_eta"])
    for s in series[1:]:
        if np.asarray(s["t_tau_eta"]).shape != t.shape or not np.allclose(s["t_tau_eta"], t):
            raise ValueError("replicates with different time axes")
    out = {"t_tau_eta": t}
    for k in series[0]:
        if k == "t_tau_eta":
            continue
        v = np.stack([np.asarray(s[k], dtype=np.float64) for s in series])
        ok = np.isfinite(v)
        with np.errstate(invalid="ignore", divide="ignore"):
            out[k] = np.where(
                ok.any(0), np.where(ok, v, 0.0).sum(0) / np.maximum(ok.sum(0), 1), np.nan
            )
    out["n_replicates"] = len(series)
    return out
