"""Random-direction trajectories in the target pool (issue 25, item 3; the paper's
Discussion: "including trajectories with fixed random swimming directions could broaden the
target population").

The pool of a speed is its ordinary pool (the runs of the built-in local strategies) plus
runs of swimmers with fixed isotropic random headings (strategy ``random_dir``,
:mod:`turbnav.swim.random_direction`); the target population is selected from it by the
paper's rule (:func:`turbnav.study.targets.build_target_population`). This module measures
how the selected population changes and tabulates the guided gain against the paper's
population:

* ``share_<strategy>``: the fraction of the targets from each source strategy (variable
  ``source_strategy``, named by the dataset's ``flag_values``/``flag_meanings``);
* ``sep_L``, ``sep_eta``: the mean pairwise separation of the targets, minimum image in the
  periodic box, averaged over all pairs and over ``n_times`` equally spaced times of the run
  (first and last included), in the integral length L (flow card ``integral_length``) and
  in eta; for points uniform in a periodic cube it is 0.4803 L_box;
* ``corr_vz``: the mean over target pairs of the Pearson correlation (over the recorded
  times) of their vertical velocities v_z(t): how much the targets rise and fall together;
  ``corr_dz``: the same for z(t) - z(0), the vertical path from the start (a rising path
  shares the trend of every other, so it stays close to 1; ``corr_vz`` separates them);
* ``threshold_chi_z``: the selection threshold (the n_target-th largest chi_z of the pool).

Reads datasets and tables only (no kernel).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "POPULATIONS",
    "RANDOM_STRATEGY",
    "label_sources",
    "source_shares",
    "sample_times",
    "mean_pairwise_separation",
    "mean_pairwise_correlation",
    "population_metrics",
    "population_row",
    "guided_rows",
    "summary_table",
]

#: the two target populations of a speed: the paper's pool, the pool with random runs
POPULATIONS = ("paper", "random")
#: the registry name of the random-direction strategy
RANDOM_STRATEGY = "random_dir"
#: the population metrics whose random - paper difference the summary gives
METRICS = ("threshold_chi_z", "sep_L", "sep_eta", "corr_vz", "corr_dz")


def label_sources(targets, codes: dict):
    """Set the ``flag_values``/``flag_meanings`` of ``source_strategy`` to ``codes``
    (name -> registry code; the default attributes list the listed strategies only, not
    an unlisted one such as ``random_dir``). Returns ``targets`` (changed in place)."""
    targets["source_strategy"].attrs.update(
        flag_values=" ".join(str(int(c)) for c in codes.values()),
        flag_meanings=" ".join(codes),
    )
    return targets


def source_shares(targets, names=None) -> dict:
    """``{strategy name: fraction of the targets from it}`` over the strategies of the
    dataset's flags (and ``names``, which get 0 if absent); a code without a flag name is
    counted as ``code<c>``."""
    attrs = targets["source_strategy"].attrs
    values = [int(v) for v in str(attrs.get("flag_values", "")).split()]
    meanings = str(attrs.get("flag_meanings", "")).split()
    name_of = dict(zip(values, meanings))
    code = np.asarray(targets["source_strategy"].values).astype(np.int64)
    out = {n: 0.0 for n in (names or ())}
    out.update({name_of[c]: 0.0 for c in values})
    for c in np.unique(code):
        out[name_of.get(int(c), f"code{int(c)}")] = float(np.mean(code == c))
    return out


def sample_times(n_time: int, n_times: int = 5) -> np.ndarray:
    """Indices of ``n_times`` equally spaced recorded times, the first and last included
    (fewer if the run has fewer)."""
    return np.unique(np.linspace(0, n_time - 1, max(1, min(n_times, n_time))).round().astype(int))


def mean_pairwise_separation(x, y, z, box_size: float, chunk: int = 256) -> float:
    """Mean minimum-image distance over all pairs i < j of the points ``(x[i], y[i],
    z[i])`` (unwrapped coordinates, shape (M,)) in a periodic cube of side ``box_size``."""
    p = np.stack([np.asarray(c, dtype=np.float64) for c in (x, y, z)], axis=1)  # (M, 3)
    m = p.shape[0]
    if m < 2:
        return math.nan
    total = 0.0
    for a in range(0, m, chunk):
        d = p[a : a + chunk, None, :] - p[None, :, :]  # (c, M, 3)
        d -= box_size * np.round(d / box_size)
        r = np.sqrt(np.sum(d * d, axis=2))
        i = np.arange(a, min(a + chunk, m))[:, None]
        total += float(r[np.arange(m)[None, :] > i].sum())
    return total / (m * (m - 1) / 2)


def mean_pairwise_correlation(series) -> float:
    """Mean over pairs i < j of the Pearson correlation of the rows ``series[i]`` and
    ``series[j]`` (shape (M, n_time)); rows without variance are left out.

    With the standardised rows ``s_i`` (mean 0, mean square 1 over time), the correlation
    of a pair is ``s_i . s_j / n_time`` and the sum over all ordered pairs i != j is
    ``(|sum_i s_i|^2 - sum_i |s_i|^2) / n_time``, so no M x M matrix is formed."""
    a = np.asarray(series, dtype=np.float64)
    a = a - a.mean(axis=1, keepdims=True)
    sd = np.sqrt(np.mean(a * a, axis=1))
    keep = sd > 0
    s = a[keep] / sd[keep, None]
    m, nt = s.shape
    if m < 2:
        return math.nan
    tot = s.sum(axis=0)
    pairs = (float(tot @ tot) - float(np.sum(s * s))) / nt
    return pairs / (m * (m - 1))


def population_metrics(targets, box_size: float, integral_length: float, n_times: int = 5):
    """The metrics of one target population (module docstring) as a dict: the shares,
    ``sep_L``, ``sep_eta``, ``corr_vz``, ``corr_dz``, ``threshold_chi_z``, ``n_pool``,
    ``n_target``."""
    eta = float(targets.attrs["eta"])
    idx = sample_times(targets.sizes["time"], n_times)
    x, y, z = (np.asarray(targets[c].values) for c in ("x", "y", "z"))
    sep = float(
        np.mean([mean_pairwise_separation(x[:, k], y[:, k], z[:, k], box_size) for k in idx])
    )
    return {
        "n_pool": int(targets.attrs["n_pool"]),
        "n_target": int(targets.sizes["target"]),
        "threshold_chi_z": float(targets.attrs["threshold_chi_z"]),
        "mean_chi_z": float(np.mean(targets["chi_z"].values)),
        **{
            f"share_{k}": v
            for k, v in source_shares(targets, ["up", "cga", "surf", RANDOM_STRATEGY]).items()
        },
        "sep_L": sep / integral_length,
        "sep_eta": sep / eta,
        "corr_vz": mean_pairwise_correlation(targets["v_z"].values),
        "corr_dz": mean_pairwise_correlation(z - z[:, :1]),
    }


def population_row(flow: str, vs: str, population: str, targets, card: dict, n_times=5):
    """One row of the population table: flow, speed token, population and its metrics."""
    return {
        "flow": flow,
        "vs": vs,
        "v_s": float(targets.attrs["v_s_u_rms"]),
        "population": population,
        **population_metrics(
            targets, float(card["box_size"]), float(card["integral_length"]), n_times
        ),
    }


def guided_rows(flow: str, vs: str, strategy: str, alt_ds, ref_ds) -> dict:
    """One row of the guided table: the paired comparison of the guided run against the
    population with random runs (``alt_ds``) and against the paper's (``ref_ds``),
    :func:`turbnav.study.population_studies.paired_guided_row`."""
    from turbnav.study.population_studies import paired_guided_row

    return {
        "flow": flow,
        "vs": vs,
        "v_s": float(ref_ds.attrs["v_s_u_rms"]),
        "strategy": strategy,
        **paired_guided_row(alt_ds, ref_ds),
    }


def summary_table(populations, guided):
    """Per speed, over flows (:func:`turbnav.study.population_studies.flow_spread`): the
    share of random-direction targets, each population metric of the paper's population
    and its paired change with random runs (random - paper, per flow), and per guided
    strategy the paired gain ``diff`` (random - paper) with the mean within-flow SE and the
    flow-to-flow SD. One row per (v_s, quantity); columns ``quantity``, ``mean``,
    ``sd_flows``, ``se_flows``, ``mean_se_within``, ``n_flows``, and ``paper`` (the mean
    over flows of the paper's value, NaN for the shares and gains)."""
    import pandas as pd

    from turbnav.study.population_studies import flow_spread

    pop = populations.pivot_table(index=["flow", "vs", "v_s"], columns="population")
    rows = []
    share = f"share_{RANDOM_STRATEGY}"
    rand = pop[share]["random"].rename("value").reset_index()
    rows.append(_spread(flow_spread(rand, "v_s", "value", se=None), share))
    for m in METRICS:
        d = (pop[m]["random"] - pop[m]["paper"]).rename("value").reset_index()
        d["paper"] = pop[m]["paper"].to_numpy()
        s = flow_spread(d, "v_s", "value", se=None)
        s["paper"] = d.groupby("v_s")["paper"].mean().to_numpy()
        rows.append(_spread(s, f"d_{m}"))
    for strategy, g in guided.groupby("strategy", sort=False):
        s = flow_spread(g, "v_s", "diff", se="se_within")
        s["paper"] = g.groupby("v_s")["mean_ref"].mean().to_numpy()
        rows.append(_spread(s, f"gain_{strategy}"))
    out = pd.concat(rows, ignore_index=True)
    cols = ["v_s", "quantity", "mean", "sd_flows", "se_flows", "mean_se_within", "n_flows"]
    return out[cols + ["paper"]].sort_values(["quantity", "v_s"], kind="stable")


def _spread(df, quantity: str):
    df = df.copy()
    df.insert(1, "quantity", quantity)
    if "paper" not in df:
        df["paper"] = math.nan
    return df
