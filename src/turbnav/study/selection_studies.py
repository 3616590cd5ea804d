"""Two target-selection studies of the paper's Discussion (issue 25):

- targets chosen by their exploitable performance: rank the baseline trajectories by chi_z
  over ``[T_int, T]`` instead of ``[0, T]``, where ``T_int`` is the typical time a guided
  swimmer needs to reach tracking (measured from the ordinary guided run of the same speed
  and strategy), config/studies/tint_selection.yaml;
- segments and switching: populations of trajectory segments ranked over windows of
  ``T_seg`` (:func:`turbnav.study.targets.segment_populations`; the runs switch population
  at the boundaries), config/studies/segments.yaml.

Tables only (the runs are the ordinary guided job); no kernel.
"""

from __future__ import annotations

import math

import numpy as np

from turbnav.study.population_studies import first_tracking_times, paired_rows
from turbnav.study.targets import build_target_population

__all__ = [
    "interception_window",
    "tint_population",
    "target_overlap",
    "tint_rows",
    "segments_rows",
]


def interception_window(guided_ds, statistic: str = "median"):
    """``(k_int, T_int)``: the typical time to first tracking of a guided run (the
    ``statistic``, ``median`` or ``mean``, over the swimmers that ever track; simulation
    units) and the control index nearest to it, at most two before the run's end so that
    a window of selection is left."""
    t = first_tracking_times(guided_ds)
    t = t[np.isfinite(t)]
    times = np.asarray(guided_ds["time"].values, dtype=np.float64)
    if statistic not in ("median", "mean"):
        raise ValueError(f"statistic = {statistic!r} (allowed: median, mean)")
    if not t.size:
        return 0, math.nan
    T_int = float(np.median(t) if statistic == "median" else t.mean())
    dt = float(times[1] - times[0])
    return int(min(round(T_int / dt), times.size - 3)), T_int


def tint_population(pool, guided_ds, n_target: int, statistic: str = "median"):
    """The ``n_target`` baseline trajectories of ``pool`` with the largest chi_z over
    ``[T_int, T]`` (:func:`interception_window` of ``guided_ds``); the dataset of
    :func:`turbnav.study.targets.build_target_population` with the window, plus the
    attributes ``T_int`` (simulation units), ``T_int_tau_eta``, ``T_int_T_E`` and
    ``T_int_statistic``."""
    k_int, T_int = interception_window(guided_ds, statistic)
    n_t = pool[0].sizes["time"]
    ds = build_target_population(pool, n_target, window=(k_int, n_t - 1))
    ds.attrs |= {
        "T_int": T_int,
        "T_int_tau_eta": T_int / float(guided_ds.attrs["tau_eta"]),
        "T_int_T_E": T_int / float(guided_ds.attrs["T_E"]),
        "T_int_statistic": statistic,
        "T_int_from": str(guided_ds.attrs.get("run_key", "")),
    }
    return ds


def target_overlap(a, b) -> float:
    """The fraction of the targets of population ``a`` that are also in ``b`` (the same
    trajectory of the same source run; both drawn from one pool)."""

    def keys(ds):
        runs = list(ds.attrs["source_runs"])
        return {
            (runs[int(r)], int(t))
            for r, t in zip(ds["source_run"].values, ds["source_trajectory"].values)
        }

    ka = keys(a)
    return len(ka & keys(b)) / len(ka)


def tint_rows(pairs, cards):
    """The per-flow rows of the T_int study: :func:`paired_rows` of each pair (keys flow,
    v_s, strategy, alt, ref: the guided runs; alt_targets, ref_targets: the two
    populations) with the populations' T_int (``T_int_tau_eta``, ``T_int_T_E``), their
    :func:`target_overlap`, the selection threshold over [T_int, T]
    (``threshold_window``) and both populations' mean whole-run chi_z."""
    from turbnav.io.results import open_dataset

    keep = ("flow", "v_s", "strategy", "alt", "ref")
    rows = paired_rows([{k: p[k] for k in keep} for p in pairs], cards)
    extra = []
    for p in pairs:
        alt, ref = open_dataset(p["alt_targets"]), open_dataset(p["ref_targets"])
        extra.append(
            {
                "T_int_tau_eta": alt.attrs["T_int_tau_eta"],
                "T_int_T_E": alt.attrs["T_int_T_E"],
                "overlap": target_overlap(alt, ref),
                "threshold_window": alt.attrs["threshold_chi_z"],
                "mean_chi_targets_alt": float(alt["chi_z"].mean()),
                "mean_chi_targets_ref": float(ref["chi_z"].mean()),
            }
        )
    for k in extra[0]:
        rows[k] = [e[k] for e in extra]
    return rows


def segments_rows(pairs, cards):
    """The per-flow rows of the segments study: :func:`paired_rows` of each pair (keys
    flow, v_s, strategy, n_segments, alt, ref) with the segment length ``T_seg_T_E`` and
    ``T_seg_tau_eta`` (the card's ``duration`` over ``n_segments``, in the card's T_E and
    tau_eta), plus one row per flow, speed and strategy for the ordinary population
    (``n_segments`` 1, T_seg = T): the reference itself, difference 0, its own interception
    statistics. ``cards``: flow name -> flow card."""
    import pandas as pd

    rows = paired_rows(pairs, cards)
    keys = ["flow", "v_s", "strategy"]
    whole = rows.drop_duplicates(keys).copy()
    whole["n_segments"] = 1
    whole["mean_alt"] = whole["mean_ref"]
    whole["diff"] = 0.0
    whole["se_within"] = 0.0
    for c in [c for c in rows.columns if c.endswith("_ref") and c != "mean_ref"]:
        whole[c[: -len("_ref")] + "_alt"] = whole[c]
    out = pd.concat([rows, whole], ignore_index=True)
    seg = [float(cards[f]["duration"]) / n for f, n in zip(out["flow"], out["n_segments"])]
    out["T_seg_T_E"] = [t / float(cards[f]["T_E"]) for t, f in zip(seg, out["flow"])]
    out["T_seg_tau_eta"] = [t / float(cards[f]["tau_eta"]) for t, f in zip(seg, out["flow"])]
    return out.sort_values(keys + ["n_segments"]).reset_index(drop=True)
