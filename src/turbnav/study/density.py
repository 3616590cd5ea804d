"""Denser target populations (issue 25, item 4; the paper's Discussion: "a denser target
population would reduce typical interception distances").

Two designs of a population of ``N_target`` targets at one speed, named ``top<N>`` and
``frac<N>`` (:func:`population_name`):

- ``top`` (fixed pool): the ``N_target`` best of the ordinary pool (every built-in local run
  of the speed, ``n_runs`` x ``n_swimmers`` trajectories). Denser, but at large ``N_target``
  the population reaches further down the chi_z ranking.
- ``frac`` (fixed selected fraction): the pool grows with ``N_target`` so that
  ``N_target / pool`` stays the reference's ``n_reference / (n_runs n_swimmers)``: every
  run contributes ``N_target n_swimmers / n_reference`` trajectories, from initial-position
  replicates of the local runs (replicate 0 is the ordinary run; a contribution below one
  run's size is that run's first trajectories, which are as uniform as the whole run).
  Denser at the same selected fraction.

At ``N_target = n_reference`` both designs are the ordinary population.

The table compares, per flow, speed, design, ``N_target`` and guided strategy, the guided
run against the population with the guided run against the ordinary population (paired per
swimmer, :func:`turbnav.study.population_studies.paired_guided_row`), with the interception
statistics of :func:`turbnav.study.population_studies.interception_stats` and the mean
distance from the guided swimmers' uniform initial positions to the nearest target at t0,
beside its value for uniformly placed targets (:func:`nearest_distance_uniform`).

Reads run and target datasets only (no kernel).
"""

from __future__ import annotations

import math
import re

import numpy as np

from turbnav.study.population_studies import flow_spread, interception_stats, paired_guided_row
from turbnav.study.targets import build_target_population, select_targets

__all__ = [
    "DESIGNS",
    "population_name",
    "parse_population",
    "frac_pool_counts",
    "frac_pool_size",
    "replicates_needed",
    "fraction_pool",
    "density_population",
    "same_selection",
    "selection_matches",
    "nearest_distance_uniform",
    "wrapped",
    "nearest_distances",
    "density_row",
    "SPREAD_VALUES",
    "density_spread",
]

#: the two designs: fixed pool (``top``) and fixed selected fraction (``frac``)
DESIGNS = ("top", "frac")
_NAME = re.compile(r"^(top|frac)([1-9][0-9]*)$")


def population_name(design: str, n_target: int) -> str:
    """The population's name in paths: ``top<N>`` or ``frac<N>``."""
    if design not in DESIGNS:
        raise ValueError(f"design {design!r} unknown (allowed: {', '.join(DESIGNS)})")
    return f"{design}{int(n_target)}"


def parse_population(name: str) -> tuple[str, int]:
    """(design, N_target) of a population name of :func:`population_name`."""
    m = _NAME.match(name)
    if not m:
        raise ValueError(f"population {name!r}: expected top<N> or frac<N>")
    return m.group(1), int(m.group(2))


def frac_pool_counts(n_target: int, n_swimmers: int, n_reference: int) -> list[int]:
    """Trajectories taken from each initial-position replicate of every pool run in the
    fixed-fraction design: ``N_target n_swimmers / n_reference`` per run in all, whole
    replicates first (``n_swimmers`` each), the remainder from the next. E.g. with 1000
    swimmers and reference 1000: N = 250 -> [250], N = 1000 -> [1000], N = 4000 ->
    [1000, 1000, 1000, 1000]. Raises ValueError unless the per-run count is an integer."""
    per_run = int(n_target) * int(n_swimmers)
    if per_run % int(n_reference):
        raise ValueError(
            f"N_target = {n_target}: the fixed fraction {n_reference}/(runs x {n_swimmers}) "
            "gives a fractional number of trajectories per run"
        )
    per_run //= int(n_reference)
    full, rest = divmod(per_run, int(n_swimmers))
    return [int(n_swimmers)] * full + ([rest] if rest else [])


def frac_pool_size(n_target: int, n_runs: int, n_swimmers: int, n_reference: int) -> int:
    """The pool size of the fixed-fraction design (``n_runs`` runs per replicate)."""
    return int(n_runs) * sum(frac_pool_counts(n_target, n_swimmers, n_reference))


def replicates_needed(n_target: int, n_swimmers: int, n_reference: int) -> int:
    """How many initial-position replicates of the pool runs the fixed-fraction design of
    ``n_target`` reads (replicate 0, the ordinary runs, included)."""
    return len(frac_pool_counts(n_target, n_swimmers, n_reference))


def fraction_pool(runs_by_replicate, n_target: int, n_reference: int):
    """The pool of the fixed-fraction design: ``runs_by_replicate[r]`` are the pool runs of
    replicate r (same runs in the same order for every r); each contributes its first
    :func:`frac_pool_counts` trajectories. Returns the list of (sliced) run datasets."""
    runs_by_replicate = [list(r) for r in runs_by_replicate]
    n_swimmers = int(runs_by_replicate[0][0].sizes["trajectory"])
    counts = frac_pool_counts(n_target, n_swimmers, n_reference)
    if len(runs_by_replicate) < len(counts):
        raise ValueError(
            f"frac{n_target} needs {len(counts)} replicates of the pool runs, "
            f"{len(runs_by_replicate)} given"
        )
    pool = []
    for runs, k in zip(runs_by_replicate, counts):
        for d in runs:
            if d.sizes["trajectory"] != n_swimmers:
                raise ValueError(f"run {d.attrs['run_key']} has {d.sizes['trajectory']} swimmers")
            pool.append(d if k == n_swimmers else d.isel(trajectory=slice(0, k)))
    return pool


def density_population(design: str, n_target: int, runs_by_replicate, n_reference: int):
    """The target dataset of one design and ``n_target`` at one speed
    (:func:`turbnav.study.targets.build_target_population`): ``top`` from the runs of
    replicate 0, ``frac`` from :func:`fraction_pool`. Attributes ``density_design`` and
    ``n_reference`` are added."""
    if design == "top":
        pool = list(runs_by_replicate[0])
    elif design == "frac":
        pool = fraction_pool(runs_by_replicate, n_target, n_reference)
    else:
        raise ValueError(f"design {design!r} unknown (allowed: {', '.join(DESIGNS)})")
    ds = build_target_population(pool, n_target)
    ds.attrs["density_design"] = design
    ds.attrs["n_reference"] = int(n_reference)
    return ds


def same_selection(a, b) -> bool:
    """Whether two target datasets hold the same targets in the same order: equal source run
    keys and trajectories, and equal chi_z."""
    if a.sizes["target"] != b.sizes["target"]:
        return False
    ka = np.asarray(a.attrs["source_runs"])[a["source_run"].values]
    kb = np.asarray(b.attrs["source_runs"])[b["source_run"].values]
    return bool(
        np.array_equal(ka, kb)
        and np.array_equal(a["source_trajectory"].values, b["source_trajectory"].values)
        and np.array_equal(a["chi_z"].values, b["chi_z"].values)
    )


def selection_matches(pool_runs, targets_ds) -> bool:
    """Whether ``targets_ds`` holds the ``n_target`` best of ``pool_runs`` (the selection of
    :func:`turbnav.study.targets.build_target_population`, from the runs' chi_z alone):
    equal source run keys, trajectories and chi_z, in rank order. Checks that the ordinary
    population is the ``N_target = n_reference`` point of both designs without building
    it again."""
    chi = np.concatenate([np.asarray(d["chi_z"].values, dtype=np.float64) for d in pool_runs])
    keys = np.concatenate([[d.attrs["run_key"]] * d.sizes["trajectory"] for d in pool_runs])
    traj = np.concatenate([np.arange(d.sizes["trajectory"]) for d in pool_runs])
    m = int(targets_ds.sizes["target"])
    if m > chi.size:
        return False
    order, _ = select_targets(chi, m)
    tk = np.asarray(targets_ds.attrs["source_runs"])[targets_ds["source_run"].values]
    return bool(
        np.array_equal(keys[order], tk)
        and np.array_equal(traj[order], targets_ds["source_trajectory"].values)
        and np.array_equal(chi[order], targets_ds["chi_z"].values)
    )


def nearest_distance_uniform(m: int, box: float) -> float:
    """Mean distance from a uniform point to the nearest of ``m`` uniform points in a
    periodic cube of side ``box``: Gamma(4/3) (3 / (4 pi n))^(1/3) with n = m / box^3 (the
    Poisson limit; for fixed ``m`` it is exact up to O(1/m) while the nearest point lies well
    within half the box, i.e. m >> 1)."""
    n = float(m) / float(box) ** 3
    return math.gamma(4.0 / 3.0) * (3.0 / (4.0 * math.pi * n)) ** (1.0 / 3.0)


def wrapped(points, box: float) -> np.ndarray:
    """Points (3, n) wrapped into [0, box)."""
    p = np.mod(np.asarray(points, dtype=np.float64), box)
    return np.where(p >= box, p - box, p)  # np.mod can return box for tiny negatives


def nearest_distances(points, targets, box: float, exclude_self: bool = False) -> np.ndarray:
    """Per point of ``points`` (3, n), the minimum-image distance to the nearest of
    ``targets`` (3, m) in the periodic cube of side ``box``; ``exclude_self``: ``points``
    are ``targets`` and each point's own distance 0 is skipped (nearest-neighbour
    distances within a set)."""
    from scipy.spatial import cKDTree

    tree = cKDTree(wrapped(targets, box).T, boxsize=box)
    k = 2 if exclude_self else 1
    d, _ = tree.query(wrapped(points, box).T, k=k)
    return d[:, 1] if exclude_self else d


def density_row(alt_ds, ref_ds, targets_ds, card: dict) -> dict:
    """One row of the density table: the guided run ``alt_ds`` against ``targets_ds`` beside
    the guided run ``ref_ds`` against the ordinary population, from the same positions.

    Columns: ``n_target``, ``n_pool``, ``threshold_chi_z``, ``targets_mean_chi_z``; the
    density ``n_L3`` (targets per integral-length cube L^3) and ``L_box_L``; the paired
    comparison (``mean_alt``, ``mean_ref``, ``diff``, ``se_within``, ``se_alt``, ``n``); the
    interception statistics (``T_int_*``, ``frac_*``, ``R_first_eta``, ``R_first_L``); and at
    t0 the mean distance from the guided swimmers to the nearest target (``d_near_L``,
    ``d_near_eta``), its value for uniform targets of the same number (``d_near_uniform_L``),
    their ratio ``d_near_ratio`` (above 1: the targets leave voids, i.e. cluster), and the
    same for the targets' nearest-neighbour distance among themselves (``d_tt_L``,
    ``d_tt_uniform_L`` for m - 1 other points, ``d_tt_ratio``; below 1: clustered)."""
    box = float(card["box_size"])
    L = float(card["integral_length"])
    eta = float(card["eta"])
    m = int(targets_ds.sizes["target"])
    tgt0 = np.stack([targets_ds[c].values[:, 0] for c in ("x", "y", "z")])
    sw0 = np.stack([alt_ds[c].values[:, 0] for c in ("x", "y", "z")])
    d_near = float(nearest_distances(sw0, tgt0, box).mean())
    d_tt = float(nearest_distances(tgt0, tgt0, box, exclude_self=True).mean())
    uni = nearest_distance_uniform(m, box)
    uni_tt = nearest_distance_uniform(m - 1, box)
    chi_t = np.asarray(targets_ds["chi_z"].values, dtype=np.float64)
    return {
        "n_target": m,
        "n_pool": int(targets_ds.attrs["n_pool"]),
        "threshold_chi_z": float(targets_ds.attrs["threshold_chi_z"]),
        "targets_mean_chi_z": float(chi_t.mean()),
        "L_box_L": box / L,
        "n_L3": m * (L / box) ** 3,
        **paired_guided_row(alt_ds, ref_ds),
        **interception_stats(alt_ds, integral_length=L),
        "d_near_L": d_near / L,
        "d_near_eta": d_near / eta,
        "d_near_uniform_L": uni / L,
        "d_near_ratio": d_near / uni,
        "d_tt_L": d_tt / L,
        "d_tt_uniform_L": uni_tt / L,
        "d_tt_ratio": d_tt / uni_tt,
    }


#: the columns of the per-flow table summarised over flows by :func:`density_spread`
SPREAD_VALUES = (
    "mean_alt",
    "diff",
    "threshold_chi_z",
    "targets_mean_chi_z",
    "R_first_L",
    "R_first_eta",
    "T_int_median_T_E",
    "T_int_median_tau_eta",
    "frac_never_track",
    "frac_track",
    "d_near_L",
    "d_near_uniform_L",
    "d_near_ratio",
    "d_tt_ratio",
)


def density_spread(table, values=SPREAD_VALUES):
    """Statistics over flows (:func:`turbnav.study.population_studies.flow_spread`) of each
    column in ``values`` of the per-flow table, per speed, design, ``N_target`` and guided
    strategy: one row per group and quantity (column ``quantity``), with ``mean``,
    ``sd_flows`` (flow-to-flow SD), ``se_flows`` (SE of the ensemble mean),
    ``mean_se_within`` (the mean within-flow SE; for ``diff`` the paired SE ``se_within``,
    for ``mean_alt`` the per-swimmer SE ``se_alt``, NaN for the others) and ``n_flows``."""
    import pandas as pd

    by = ["v_s", "design", "n_target", "strategy"]
    se_of = {"diff": "se_within", "mean_alt": "se_alt"}
    parts = []
    for q in values:
        s = flow_spread(table, by, q, se=se_of.get(q))
        s.insert(len(by), "quantity", q)
        parts.append(s)
    return pd.concat(parts, ignore_index=True)
