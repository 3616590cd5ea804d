"""Tables of the swarm studies: remedies against the paper's rule and swarms of several
sizes, as paired differences over initial-position replicates.

Every swarm of a speed, size and replicate starts from the same positions whatever its
variant, p_target or T_p (:class:`turbnav.swim.swarm_runs.SwarmRunSpec`), and the swarm at
p_target = 1 is the baseline strategy from those positions (every swimmer a target). So a
difference between two configurations of the same replicate is paired: its SE over
replicates (SD of the per-replicate differences / sqrt(R)) is the uncertainty of the
difference in this flow. Swarm swimmers are coupled, so the per-swimmer SE of one run
understates the spread of a swarm's mean over replicates; it is given beside, labelled.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

__all__ = ["paired_swarm_table", "tracking_onset", "size_table"]

_CONFIG = ["variant", "j_stay", "n_swimmers", "speed", "v_s", "T_p_T_E", "p_target"]


def _mean_se(x) -> tuple[float, float, float]:
    x = np.asarray(x, dtype=np.float64)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return float("nan"), float("nan"), float("nan")
    sd = float(x.std(ddof=1)) if x.size > 1 else float("nan")
    return float(x.mean()), sd, sd / math.sqrt(x.size)


def paired_swarm_table(runs: pd.DataFrame, reference_variant: str) -> pd.DataFrame:
    """One row per swarm configuration of a run table
    (:func:`turbnav.study.summaries.swarm_run_table`: one row per run, with ``mean`` the
    run's <chi_z>, ``se`` its per-swimmer SE and ``replicate``):

    - ``chi``, ``sd_replicates``, ``se_replicates``, ``n_replicates``: mean of the runs'
      <chi_z> over replicates, SD and SD / sqrt(R); ``se_within_run``: mean per-swimmer SE;
    - ``diff_reference``, ``diff_reference_se``: paired difference to the same configuration
      of ``reference_variant`` (same size, speed, T_p, p_target and replicate), mean and SE
      over replicates (NaN for the reference itself);
    - ``diff_baseline``, ``diff_baseline_se``: paired difference to the baseline from the
      same positions, the reference variant's swarm at p_target = 1 of the same size, speed
      and replicate (any T_p: every swimmer is a target, so T_p plays no part); NaN where
      the table has no such run;
    - ``f_replicates_above_baseline``: the fraction of replicates whose run beats it.
    """
    runs = runs.copy()
    base = runs[(runs["variant"] == reference_variant) & np.isclose(runs["p_target"], 1.0)]
    base = base.sort_values("T_p_T_E").drop_duplicates(["n_swimmers", "speed", "replicate"])
    base_chi = base.set_index(["n_swimmers", "speed", "replicate"])["mean"]
    ref = runs[runs["variant"] == reference_variant].set_index(
        ["j_stay", "n_swimmers", "speed", "T_p_T_E", "p_target", "replicate"]
    )["mean"]
    rows = []
    for key, g in runs.groupby(_CONFIG, sort=False):
        cfg = dict(zip(_CONFIG, key))
        chi, sd, se = _mean_se(g["mean"])
        row = {
            **cfg,
            "chi": chi,
            "sd_replicates": sd,
            "se_replicates": se,
            "n_replicates": int(len(g)),
            "se_within_run": float(g["se"].mean()),
        }
        d_ref, d_base = [], []
        for _, r in g.iterrows():
            k = (r["j_stay"], r["n_swimmers"], r["speed"], r["T_p_T_E"], r["p_target"])
            if cfg["variant"] != reference_variant and (*k, r["replicate"]) in ref.index:
                d_ref.append(r["mean"] - ref.loc[(*k, r["replicate"])])
            bk = (r["n_swimmers"], r["speed"], r["replicate"])
            if bk in base_chi.index:
                d_base.append(r["mean"] - base_chi.loc[bk])
        row["diff_reference"], _, row["diff_reference_se"] = _mean_se(d_ref)
        row["diff_baseline"], _, row["diff_baseline_se"] = _mean_se(d_base)
        row["f_replicates_above_baseline"] = (
            float(np.mean(np.asarray(d_base) > 0)) if d_base else float("nan")
        )
        rows.append(row)
    return pd.DataFrame(rows).sort_values(
        ["variant", "n_swimmers", "v_s", "T_p_T_E", "p_target"], ignore_index=True
    )


def tracking_onset(ds) -> dict:
    """How long pursuers take to reach a target, from one swarm run's record.

    For every swimmer that is a pursuer at the first control time: the time until it first
    tracks (mode track; ``T_int_tau_eta``, mean over those that track at all, in tau_eta),
    the fraction that never tracks (``f_never_track``), and the distance to the chosen
    target at the first control time among those that intercept then (``R0_eta``, mean, in
    eta)."""
    from turbnav.study.population_studies import first_tracking_times
    from turbnav.swim.modes import MODE_INTERCEPT, ROLE_PURSUER

    mode = ds["mode"].values
    pursuer0 = ds["role"].values[:, 0] == ROLE_PURSUER
    t_first = first_tracking_times(ds)[pursuer0] / ds.attrs["tau_eta"]
    ever = np.isfinite(t_first)
    R0 = ds["R"].values[pursuer0, 0]
    icp = mode[pursuer0, 0] == MODE_INTERCEPT
    return {
        "T_int_tau_eta": float(t_first[ever].mean()) if ever.any() else float("nan"),
        "f_never_track": float(1.0 - ever.mean()) if ever.size else float("nan"),
        "R0_eta": float(np.nanmean(R0[icp]) / ds.attrs["eta"]) if icp.any() else float("nan"),
    }


def size_table(runs: pd.DataFrame, onsets: pd.DataFrame, reference_variant: str) -> pd.DataFrame:
    """:func:`paired_swarm_table` of runs of several sizes, with the mean over replicates
    of each configuration's :func:`tracking_onset` columns (``onsets``: one row per run,
    keyed by ``run_key`` and ``n_swimmers``: a run key does not name the size)."""
    tab = paired_swarm_table(runs, reference_variant)
    keys = ["run_key", "n_swimmers"]
    on = runs[[*_CONFIG, "run_key"]].merge(onsets, on=keys, validate="one_to_one")
    cols = [c for c in onsets.columns if c not in keys]
    agg = on.groupby(_CONFIG, sort=False)[cols].mean().reset_index()
    return tab.merge(agg, on=_CONFIG, how="left")
