"""Summary tables of the guided and swarm runs beside the baseline of each speed.

A configuration (guided: variant, speed, strategy; swarm: variant, J_stay reading, swarm
size, speed, p_target, T_p) may be run from several independent initial-position seeds,
its *replicates* (config ``guided.replicates``, ``swarm.replicates``). The run tables
(:func:`guided_run_table`, :func:`swarm_run_table`) have one row per run; the summaries
(:func:`guided_summary`, :func:`swarm_summary`) one row per configuration, from
:func:`replicate_stats`:

- ``mean``: the mean over replicates of each run's <chi_z> (with one replicate, that run's);
- ``n_replicates``, ``sd_replicates`` (SD over replicates of the run means, ddof 1) and
  ``se_replicates`` = ``sd_replicates / sqrt(n_replicates)``, NaN with one replicate;
- ``se_within_run``: the per-swimmer SE of one run's <chi_z> (SD over its swimmers /
  sqrt(N)), averaged over replicates; ``std`` likewise the per-swimmer SD, ``n`` the
  swimmers per run. For the swarm, whose swimmers are coupled, this understates the
  uncertainty of ``mean``;
- ``se``: the SE the table's other columns use (``diff_se``, Fig. 5, the headline):
  ``se_replicates`` where there are two replicates or more, else ``se_within_run``;
  ``se_source`` says which (``replicates`` or ``within_run``).

With one replicate every column of the table before replicates existed keeps its value.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from turbnav.study.stats import chi_stats, speed_columns

__all__ = [
    "baseline_stats",
    "replicate_stats",
    "guided_run_table",
    "guided_summary",
    "swarm_run_table",
    "swarm_summary",
]

#: the columns of a run table that :func:`replicate_stats` turns into replicate statistics
#: (the others of a configuration are the same in each of its runs, or averaged)
REPLICATE_COLUMNS = ("mean", "std", "se", "n", "replicate", "run_key")


def baseline_stats(optimum: pd.DataFrame, v_s: float) -> tuple[float, float]:
    """Mean and SE of chi_z of the baseline at ``v_s`` in an optimum table (NaN if absent)."""
    b = optimum[(optimum["baseline"]) & np.isclose(optimum["v_s"], v_s, rtol=1e-9)]
    if not len(b):
        return float("nan"), float("nan")
    return float(b["mean"].iloc[0]), float(b["se"].iloc[0])


def replicate_stats(runs: pd.DataFrame) -> dict:
    """Statistics over the replicates of one configuration: ``runs`` has one row per run
    with its ``mean``, ``std``, ``se`` and ``n`` of chi_z over swimmers (and ``replicate``,
    ``run_key``). Returns ``mean, std, se, n, n_replicates, sd_replicates, se_replicates,
    se_within_run, se_source, replicates, run_key`` (see the module docstring); ``run_key``
    is the key of the lowest replicate (replicate 0: the configuration's key)."""
    runs = runs.sort_values("replicate") if "replicate" in runs else runs
    means = runs["mean"].to_numpy(dtype=np.float64)
    r = means.size
    sd = float(means.std(ddof=1)) if r > 1 else float("nan")
    se_rep = sd / np.sqrt(r) if r > 1 else float("nan")
    se_within = float(runs["se"].to_numpy(dtype=np.float64).mean())
    n = runs["n"].to_numpy()
    return {
        "mean": float(means.mean()),
        "std": float(runs["std"].to_numpy(dtype=np.float64).mean()),
        "se": se_rep if r > 1 else se_within,
        "n": int(n[0]) if (n == n[0]).all() else int(round(n.mean())),
        "n_replicates": int(r),
        "sd_replicates": sd,
        "se_replicates": se_rep,
        "se_within_run": se_within,
        "se_source": "replicates" if r > 1 else "within_run",
        "replicates": " ".join(str(int(v)) for v in runs.get("replicate", pd.Series([0] * r))),
        "run_key": str(runs["run_key"].iloc[0]),
    }


def _summarize(runs: pd.DataFrame, keys: list, sort: list, extra) -> pd.DataFrame:
    """One row per configuration ``keys`` of a run table: its constant columns, the
    replicate statistics, the replicate means of the columns in ``extra`` (NaN-skipping)
    and ``diff``-style columns computed by the caller."""
    rows = []
    for _, g in runs.groupby(keys, sort=False, dropna=False):
        row = {c: g[c].iloc[0] for c in runs.columns if c not in REPLICATE_COLUMNS}
        row.update(replicate_stats(g))
        for c in extra:
            v = g[c].to_numpy(dtype=np.float64)
            row[c] = float(np.nanmean(v)) if np.isfinite(v).any() else float("nan")
        rows.append(row)
    df = pd.DataFrame(rows)
    return df.sort_values(sort, ignore_index=True, kind="stable")


def guided_run_table(datasets, optimum: pd.DataFrame) -> pd.DataFrame:
    """One row per guided run: chi_z statistics over its swimmers beside the baseline of
    that speed (columns as :func:`guided_summary`, with ``mean, std, se, n`` over the
    swimmers of the run, and ``replicate``)."""
    from turbnav.swim.modes import MODE_BASELINE, MODE_TRACK

    rows = []
    for ds in datasets:
        st = chi_stats(ds["chi_z"].values)
        sc = speed_columns(ds)
        v_s = sc["v_s"]
        bm, bse = baseline_stats(optimum, v_s)
        mode = ds["mode"].values
        track = mode == MODE_TRACK
        nz = ds["n_z"].values
        R = ds["R"].values
        rows.append(
            {
                "variant": ds.attrs["variant"],
                "heading": ds.attrs.get("heading", ""),
                **sc,
                "strategy": ds.attrs["strategy"],
                **st,
                "baseline_strategy": ds.attrs["baseline_strategy"],
                "baseline_param": float(ds.attrs["baseline_param"]),
                "baseline_mean": bm,
                "baseline_se": bse,
                "f_track_t0": float(track[:, 0].mean()),
                "f_track_end": float(track[:, -1].mean()),
                "f_baseline_end": float((mode[:, -1] == MODE_BASELINE).mean()),
                "track_nz": float(nz[track].mean()) if track.any() else float("nan"),
                "track_R_eta": float(R[track].mean() / ds.attrs["eta"])
                if track.any()
                else float("nan"),
                "replicate": int(ds.attrs.get("replicate", 0)),
                "run_key": ds.attrs["run_key"],
            }
        )
    if not rows:
        return pd.DataFrame(columns=["variant", "heading", "v_s", "strategy", "replicate"])
    return pd.DataFrame(rows).sort_values(
        ["variant", "v_s", "strategy", "replicate"], ignore_index=True
    )


GUIDED_DIAGNOSTICS = ("f_track_t0", "f_track_end", "f_baseline_end", "track_nz", "track_R_eta")


def guided_summary(datasets, optimum: pd.DataFrame, runs: pd.DataFrame | None = None):
    """One row per guided configuration (variant, speed, strategy) over its replicates:
    chi_z statistics beside the baseline of that speed.

    Columns: ``variant, heading, v_s, strategy``; the replicate statistics of
    :func:`replicate_stats` (``mean, std, se, n, n_replicates, sd_replicates,
    se_replicates, se_within_run, se_source``); the baseline's ``baseline_strategy,
    baseline_mean, baseline_se``; ``ratio`` = mean / baseline mean and ``diff_se`` (the
    combined SE of the difference, ``se`` and the baseline's, independent ensembles);
    tracking diagnostics (means over replicates): ``f_track_t0`` (fraction already
    tracking at t = 0), ``f_track_end``, ``f_baseline_end``, ``track_nz`` (mean heading n_z
    of tracking swimmers, over all control times) and ``track_R_eta`` (their mean |R| in
    eta). ``runs``: the run table (:func:`guided_run_table`) instead of ``datasets``.
    """
    runs = guided_run_table(datasets, optimum) if runs is None else runs
    if not len(runs):  # no guided runs configured (guided.strategies: [], config/paper.yaml)
        return pd.DataFrame(columns=["variant", "heading", "v_s", "strategy"])
    df = _summarize(
        runs,
        ["variant", "speed", "strategy"],
        ["variant", "v_s", "strategy"],
        GUIDED_DIAGNOSTICS,
    )
    bm = df["baseline_mean"].to_numpy(dtype=np.float64)
    with np.errstate(invalid="ignore", divide="ignore"):
        df["ratio"] = np.where(bm != 0, df["mean"] / np.where(bm != 0, bm, 1.0), np.nan)
    df["diff_se"] = np.hypot(df["se"], df["baseline_se"])
    first = [
        "variant", "heading", "speed", "v_s", "v_s_u_eta", "strategy",
        "mean", "std", "se", "n",
        "baseline_strategy", "baseline_param", "baseline_mean", "baseline_se",
        "ratio", "diff_se", *GUIDED_DIAGNOSTICS, "run_key",
    ]  # fmt: skip
    return df[first + [c for c in df.columns if c not in first]]


def swarm_run_table(datasets, optimum: pd.DataFrame) -> pd.DataFrame:
    """One row per swarm run: chi_z statistics over its swimmers beside the baseline of
    that speed, the time-averaged fraction of targets, ``n_swimmers`` and ``replicate``."""
    rows = []
    for ds in datasets:
        st = chi_stats(ds["chi_z"].values)
        sc = speed_columns(ds)
        bm, bse = baseline_stats(optimum, sc["v_s"])
        role = ds["role"].values
        rows.append(
            {
                "variant": ds.attrs["variant"],
                "j_stay": ds.attrs["j_stay"],
                "n_swimmers": int(ds.sizes["trajectory"]),
                **sc,
                "p_target": float(ds.attrs["p_target"]),
                "T_p_T_E": float(ds.attrs["T_p_T_E"]),
                **st,
                "baseline_mean": bm,
                "baseline_se": bse,
                "f_target_time": float(role.mean()),
                "replicate": int(ds.attrs.get("replicate", 0)),
                "run_key": ds.attrs["run_key"],
            }
        )
    df = pd.DataFrame(rows)
    if df.empty:
        return df
    return df.sort_values(
        ["variant", "j_stay", "n_swimmers", "v_s", "T_p_T_E", "p_target", "replicate"],
        ignore_index=True,
    )


def swarm_summary(datasets, optimum: pd.DataFrame, runs: pd.DataFrame | None = None):
    """One row per swarm configuration (variant, J_stay reading, swarm size, speed,
    p_target, T_p) over its replicates: chi_z of the whole swarm beside the baseline of
    that speed, the difference ``diff`` with its SE ``diff_se`` (``se`` and the baseline's
    SE combined), the time-averaged fraction of targets ``f_target_time`` (mean over
    replicates) and the replicate statistics of :func:`replicate_stats`. ``runs``: the run
    table (:func:`swarm_run_table`) instead of ``datasets``."""
    runs = swarm_run_table(datasets, optimum) if runs is None else runs
    if runs.empty:
        return runs
    keys = ["variant", "j_stay", "n_swimmers", "speed", "p_target", "T_p_T_E"]
    df = _summarize(
        runs,
        keys,
        ["variant", "j_stay", "n_swimmers", "v_s", "T_p_T_E", "p_target"],
        ("f_target_time",),
    )
    df["diff"] = df["mean"] - df["baseline_mean"]
    df["diff_se"] = np.hypot(df["se"], df["baseline_se"])
    first = [
        "variant", "j_stay", "speed", "v_s", "v_s_u_eta", "p_target", "T_p_T_E",
        "mean", "std", "se", "n",
        "baseline_mean", "baseline_se", "diff", "diff_se", "f_target_time", "run_key",
    ]  # fmt: skip
    return df[first + [c for c in df.columns if c not in first]]
