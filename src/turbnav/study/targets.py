"""The target population: the best trajectories of the baseline runs at one speed."""

from __future__ import annotations


import numpy as np

from turbnav.swim.registry import STRATEGY_CODES, local_strategy


def select_targets(chi, n_target: int):
    """Indices of the ``n_target`` largest chi_z (best first) and the threshold.

    The threshold is the ``n_target``-th largest value, so exactly ``n_target`` trajectories
    have chi_z >= threshold when values are distinct; ties at the threshold are broken by
    position (stable sort) so the count is always exact.
    """
    chi = np.asarray(chi, dtype=np.float64)
    if not 1 <= n_target <= chi.size:
        raise ValueError(f"n_target = {n_target}: must be between 1 and the pool size {chi.size}")
    order = np.argsort(-chi, kind="stable")[:n_target]
    return order, float(chi[order[-1]])


def window_chi(datasets, window):
    """chi_z (paper Eq. 5) of every trajectory of ``datasets`` over the samples
    ``window = (k_a, k_b)`` of their time axis: ``(z[k_b] - z[k_a] - v_s (t_b - t_a)) /
    (u_rms (t_b - t_a))``, concatenated in the order of the datasets."""
    k_a, k_b = (int(k) for k in window)
    out = []
    for d in datasets:
        t = d["time"].values
        if not 0 <= k_a < k_b < t.size:
            raise ValueError(f"selection window {window} outside the {t.size} samples of a run")
        dt = float(t[k_b] - t[k_a])
        z = d["z"].values
        dz = z[:, k_b].astype(np.float64) - z[:, k_a]
        out.append((dz - float(d.attrs["v_s"]) * dt) / (float(d.attrs["u_rms"]) * dt))
    return np.concatenate(out)


def segment_windows(n_ctrl: int, n_segments: int):
    """The control-index windows ``(k_a, k_b)`` of ``n_segments`` consecutive segments of a
    run of ``n_ctrl`` control intervals, as equal as whole intervals allow."""
    if not 1 <= int(n_segments) <= int(n_ctrl):
        raise ValueError(f"n_segments = {n_segments}: must be between 1 and {n_ctrl}")
    cuts = [round(j * n_ctrl / n_segments) for j in range(int(n_segments) + 1)]
    return list(zip(cuts[:-1], cuts[1:]))


def segment_populations(datasets, n_target: int, n_segments: int):
    """Target populations of consecutive trajectory segments (the paper's Discussion:
    "segments of high-performing trajectories"): the baseline runs' time axis cut into
    ``n_segments`` windows (:func:`segment_windows`), and per window the ``n_target``
    trajectories with the largest chi_z over it (:func:`build_target_population` with
    ``window``). Returns ``[(k_a, k_b, dataset)]``; each dataset holds the whole paths."""
    datasets = list(datasets)
    n_ctrl = datasets[0].sizes["time"] - 1
    return [
        (k_a, k_b, build_target_population(datasets, n_target, window=(k_a, k_b)))
        for k_a, k_b in segment_windows(n_ctrl, n_segments)
    ]


def build_target_population(datasets, n_target: int, window=None):
    """Target dataset from baseline runs at one v_s: the ``n_target`` best trajectories.

    ``window = (k_a, k_b)`` (sample indices of the runs' time axis): rank by chi_z over that
    part of the run instead of the whole (:func:`window_chi`); the dataset then has the
    variable ``selection_chi_z`` and the attributes ``selection_window`` (the indices) and
    ``selection_window_time`` (the times); ``threshold_chi_z`` is the window's. None: the
    paper's selection by chi_z over the whole run (the dataset of old, bit for bit).

    Returns an ``xarray.Dataset`` with dims ``(target, time)``: unwrapped positions and
    swimmer velocities every dt_ctrl, chi_z, and for each target the run (index into the
    attribute ``source_runs``) and trajectory it came from, with its strategy's registry code
    (``source_strategy``). All runs must share the time axis (same flow, dt_ctrl, duration).
    """
    import xarray as xr

    datasets = list(datasets)
    if not datasets:
        raise ValueError("no baseline runs given for the target population")
    v_s = {float(d.attrs["v_s_u_rms"]) for d in datasets}
    if len(v_s) != 1:
        raise ValueError(f"target population mixes speeds {sorted(v_s)}")
    t_ref = datasets[0]["time"].values
    for d in datasets[1:]:
        if d.sizes["time"] != t_ref.size or not np.allclose(d["time"].values, t_ref):
            raise ValueError(f"run {d.attrs['run_key']} has a different time axis")
    chi_all = np.concatenate([d["chi_z"].values for d in datasets])
    run_of = np.concatenate([np.full(d.sizes["trajectory"], i) for i, d in enumerate(datasets)])
    traj_of = np.concatenate([np.arange(d.sizes["trajectory"]) for d in datasets])
    rank_by = chi_all if window is None else window_chi(datasets, window)
    order, threshold = select_targets(rank_by, n_target)
    keys = ("x", "y", "z", "v_x", "v_y", "v_z")
    src_run, src_traj = run_of[order], traj_of[order]
    arrays = {k: np.empty((n_target, t_ref.size), dtype=datasets[0][k].dtype) for k in keys}
    for i, d in enumerate(datasets):
        ranks = np.flatnonzero(src_run == i)
        if ranks.size:
            for k in keys:
                arrays[k][ranks] = d[k].values[src_traj[ranks]]
    src = datasets[0]
    ds = xr.Dataset(
        {k: (("target", "time"), v, dict(src[k].attrs)) for k, v in arrays.items()}
        | {
            "chi_z": (("target",), chi_all[order], dict(src["chi_z"].attrs)),
            "source_run": (
                ("target",),
                src_run.astype(np.int32),
                {"long_name": "index into the attribute source_runs"},
            ),
            "source_trajectory": (("target",), src_traj.astype(np.int64)),
            "source_strategy": (
                ("target",),
                np.array(
                    [local_strategy(datasets[r].attrs["strategy"]).code for r in src_run],
                    dtype=np.int16,
                ),
                {
                    "flag_values": " ".join(str(c) for c in STRATEGY_CODES.values()),
                    "flag_meanings": " ".join(STRATEGY_CODES),
                },
            ),
            "source_param": (
                ("target",),
                np.array([float(datasets[r].attrs["param"]) for r in src_run]),
            ),
        },
        coords={
            "target": ("target", np.arange(n_target), {"cf_role": "trajectory_id"}),
            "time": ("time", t_ref, dict(src["time"].attrs)),
        },
        attrs={
            k: src.attrs[k]
            for k in (
                "v_s",
                "v_s_u_rms",
                "u_rms",
                "tau_eta",
                "eta",
                "T",
                "t_start",
                "dt_ctrl",
                "substeps",
                "sampling",
                "turbnav_version",
                "featureType",
                "Conventions",
            )
        }
        | {
            "threshold_chi_z": threshold,
            "n_pool": int(chi_all.size),
            "n_target": int(n_target),
            "source_runs": [d.attrs["run_key"] for d in datasets],
        },
    )
    if window is not None:
        k_a, k_b = (int(k) for k in window)
        ds["selection_chi_z"] = (
            ("target",),
            rank_by[order],
            {"units": "1", "long_name": "chi_z over the selection window (paper Eq. 5)"},
        )
        ds.attrs["selection_window"] = [k_a, k_b]
        ds.attrs["selection_window_time"] = [float(t_ref[k_a]), float(t_ref[k_b])]
    return ds
