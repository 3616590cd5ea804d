"""Paired tables of the target-population studies (issue 25: the paper's Discussion).

Every study compares guided runs against an alternative target population (chosen over
another time window, cut into segments, with random-direction trajectories in the pool,
denser) with the guided runs against the paper's population. The two runs of a pair start
from the same initial positions (the guided seed key depends on speed and replicate only),
so the difference of their ``chi_z`` is paired per swimmer; its per-swimmer SE is the
within-flow SE. Over flows, :func:`flow_spread` gives the flow-to-flow SD of a quantity and
the SE of its ensemble mean, which is the uncertainty of any statement about the flow
class (within-flow SEs understate it, docs/results.md).

Reads run datasets only (no kernel): in no swimmer stage's code digest.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "paired_guided_row",
    "first_tracking_times",
    "interception_stats",
    "flow_spread",
]


def paired_guided_row(alt_ds, ref_ds) -> dict:
    """The paired comparison of two guided runs from the same initial positions.

    Returns ``mean_alt``, ``mean_ref`` (<chi_z>, u_rms units), ``diff`` = mean of the
    per-swimmer differences (equal to ``mean_alt - mean_ref``), ``se_within`` (the SE of
    ``diff`` over swimmers: SD of the differences / sqrt(n)), ``se_alt`` (the per-swimmer SE
    of ``mean_alt``) and ``n``. Raises ValueError if the runs did not start from the same
    positions (the pairing would be void)."""
    a = np.asarray(alt_ds["chi_z"].values, dtype=np.float64)
    b = np.asarray(ref_ds["chi_z"].values, dtype=np.float64)
    if a.shape != b.shape:
        raise ValueError(f"paired runs have {a.size} and {b.size} swimmers")
    for c in ("x", "y", "z"):
        if not np.array_equal(alt_ds[c].values[:, 0], ref_ds[c].values[:, 0]):
            raise ValueError(
                f"paired runs start from different positions ({c}): "
                f"{alt_ds.attrs.get('run_key')} vs {ref_ds.attrs.get('run_key')}"
            )
    d = a - b
    n = a.size
    return {
        "mean_alt": float(a.mean()),
        "mean_ref": float(b.mean()),
        "diff": float(d.mean()),
        "se_within": float(d.std(ddof=1) / math.sqrt(n)) if n > 1 else math.nan,
        "se_alt": float(a.std(ddof=1) / math.sqrt(n)) if n > 1 else math.nan,
        "n": int(n),
    }


def first_tracking_times(ds) -> np.ndarray:
    """Per swimmer, the time (simulation units, from the run's start) of its first control
    time in tracking mode; NaN for a swimmer that never tracks."""
    from turbnav.swim.modes import MODE_TRACK

    mode = np.asarray(ds["mode"].values)  # (trajectory, time)
    t = np.asarray(ds["time"].values, dtype=np.float64)
    tracked = mode == MODE_TRACK
    first = np.argmax(tracked, axis=1)
    out = t[first] - t[0]
    out[~tracked.any(axis=1)] = math.nan
    return out


def interception_stats(ds, integral_length: float | None = None) -> dict:
    """How a guided run reaches its targets.

    ``T_int_median``/``T_int_mean``: the time to first tracking over the swimmers that ever
    track, in tau_eta (``_tau_eta``) and T_E (``_T_E``); ``frac_never_track``; the fractions
    of swimmer control times in track / intercept / baseline mode (``frac_track``,
    ``frac_intercept``, ``frac_baseline``; every recorded time but the final one, at which
    no interval follows); ``R_first``: mean |R| to the chosen target at t0 over the swimmers
    that chose one, in eta (``R_first_eta``) and, with ``integral_length`` (simulation
    units, the card's), in L (``R_first_L``)."""
    from turbnav.swim.modes import MODE_BASELINE, MODE_INTERCEPT, MODE_TRACK

    tau_eta = float(ds.attrs["tau_eta"])
    T_E = float(ds.attrs["T_E"])
    eta = float(ds.attrs["eta"])
    t_first = first_tracking_times(ds)
    hit = t_first[np.isfinite(t_first)]
    mode = np.asarray(ds["mode"].values)[:, :-1]
    R0 = np.asarray(ds["R"].values[:, 0], dtype=np.float64)
    R0 = R0[np.isfinite(R0)]
    r_mean = float(R0.mean()) if R0.size else math.nan
    med = float(np.median(hit)) if hit.size else math.nan
    mean = float(hit.mean()) if hit.size else math.nan
    return {
        "T_int_median_tau_eta": med / tau_eta,
        "T_int_mean_tau_eta": mean / tau_eta,
        "T_int_median_T_E": med / T_E,
        "T_int_mean_T_E": mean / T_E,
        "frac_never_track": float(1.0 - hit.size / t_first.size),
        "frac_track": float(np.mean(mode == MODE_TRACK)),
        "frac_intercept": float(np.mean(mode == MODE_INTERCEPT)),
        "frac_baseline": float(np.mean(mode == MODE_BASELINE)),
        "R_first_eta": r_mean / eta,
        "R_first_L": r_mean / integral_length if integral_length else math.nan,
    }


def flow_spread(df, by, value: str, se: str | None = "se_within"):
    """Statistics over flows of the column ``value`` of ``df`` (one row per flow and group
    of ``by``; column ``flow``), by :func:`turbnav.study.flowsets.ensemble_stats`: ``mean``
    (the ensemble mean), ``sd_flows`` (the flow-to-flow SD, ddof 1), ``se_flows`` (=
    sd_flows / sqrt(n_flows), the SE of the ensemble mean; ``se_mean`` there),
    ``mean_se_within`` (the mean of the column ``se``, the typical within-flow SE; NaN
    without it) and ``n_flows``. Returns a DataFrame with one row per group."""
    from turbnav.study.flowsets import ensemble_stats

    by = [by] if isinstance(by, str) else list(by)
    if not se or se not in df:
        df = df.assign(_no_se=np.nan)
        se = "_no_se"
    out = ensemble_stats(df, by, value=value, se=se).rename(columns={"se_mean": "se_flows"})
    return out[[*by, "mean", "sd_flows", "se_flows", "mean_se_within", "n_flows"]]


def paired_rows(pairs, cards=None):
    """One row per pair of guided runs: ``pairs`` is an iterable of dicts with the keys
    ``alt`` and ``ref`` (the two datasets, or paths to them) and labels (flow, v_s,
    strategy, ...), which are copied into the row (``v_s``, a speed token, as a float in
    u_rms). A row holds the labels, :func:`paired_guided_row` and
    :func:`interception_stats` of both runs (the latter's columns suffixed ``_alt`` and
    ``_ref``). ``cards``: a mapping flow name -> flow card, whose integral length gives
    ``R_first_L``."""
    import pandas as pd

    from turbnav.io.results import open_dataset

    rows = []
    for p in pairs:
        labels = {k: v for k, v in p.items() if k not in ("alt", "ref")}
        if "v_s" in labels:
            labels["v_s"] = float(labels["v_s"])
        alt, ref = (open_dataset(p[k]) if isinstance(p[k], str) else p[k] for k in ("alt", "ref"))
        card = (cards or {}).get(labels.get("flow"))
        L = card["integral_length"] if card else None
        row = labels | paired_guided_row(alt, ref)
        for name, ds in (("alt", alt), ("ref", ref)):
            row |= {f"{k}_{name}": v for k, v in interception_stats(ds, L).items()}
        rows.append(row)
    return pd.DataFrame(rows)


def pair_summary(rows, by, extra=()):
    """The ensemble table of :func:`paired_rows` (one row per flow and group of ``by``):
    per group the means over flows of ``mean_ref`` and ``mean_alt``, the paired difference
    ``diff`` with its flow-to-flow SD ``sd_flows``, the SE of its ensemble mean
    ``se_flows``, the mean within-flow SE ``mean_se_within`` and ``n_flows``
    (:func:`flow_spread`), and the mean over flows of each column in ``extra``."""
    by = [by] if isinstance(by, str) else list(by)
    out = flow_spread(rows, by, "diff").rename(columns={"mean": "diff"})
    means = rows.groupby(by, sort=True)[["mean_ref", "mean_alt", *extra]].mean().reset_index()
    cols = ["mean_ref", "mean_alt", "diff", "sd_flows", "se_flows", "mean_se_within", "n_flows"]
    merged = means.merge(out, on=by)
    return merged[by + cols + list(extra)]
