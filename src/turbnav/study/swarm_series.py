"""Time series for Fig. 5b: mean vertical velocity of a swarm's targets and pursuers, and of
the baseline's instantaneous top and bottom halves.

The velocities are *interval means*: a swimmer's displacement over the control interval
``[t_k, t_{k+1}]`` divided by its length, ``(z_{k+1} - z_k) / (t_{k+1} - t_k)``, attributed
to the role (or half) it had at ``t_k``, the time the controller chose its heading. They
are the vertical velocity actually swum over the interval (whose time average is chi_z's
numerator), not v_z sampled at the control instants: with headings re-aimed within the
interval the two differ. Series have one value per interval, at its start ``t_k``.
"""

from __future__ import annotations

import numpy as np

from turbnav.study.guided_series import interval_vz, mean_over_replicates

__all__ = ["role_vz_series", "baseline_split_series", "mean_over_replicates"]


def _group_means(vz, mask):
    """Per interval: the mean of ``vz`` over swimmers where ``mask`` (0 where none)."""
    return np.where(mask, vz, 0.0).sum(0) / np.maximum(mask.sum(0), 1)


def role_vz_series(ds) -> dict:
    """Interval-mean ``<v_z>/u_rms`` over each control interval of the swimmers that are
    targets and of those that are pursuers at its start (paper Fig. 5b); ``t_tau_eta``:
    the interval starts in tau_eta; ``n_targets``: the number of targets there."""
    from turbnav.swim.modes import ROLE_TARGET

    t, vz = interval_vz(ds)
    vz = vz / ds.attrs["u_rms"]
    tgt = ds["role"].values[:, :-1] == ROLE_TARGET
    return {
        "t_tau_eta": t,
        "targets": _group_means(vz, tgt),
        "pursuers": _group_means(vz, ~tgt),
        "n_targets": tgt.sum(0),
    }


def baseline_split_series(ds) -> dict:
    """Baseline swimmers split at the start of each control interval into the top and bottom
    halves by the instantaneous flow velocity ``u_z = v_z - v_s n_z`` there (ties: lower index
    in the top half); the interval-mean ``<v_z>/u_rms`` of each half over the interval
    (paper Fig. 5b). ``t_tau_eta``: the interval starts in tau_eta."""
    t, vz_int = interval_vz(ds)
    vz = ds["v_z"].values.astype(np.float64)[:, :-1]
    uz = vz - ds.attrs["v_s"] * ds["n_z"].values.astype(np.float64)[:, :-1]
    n = vz.shape[0]
    order = np.argsort(-uz, axis=0, kind="stable")
    top = np.zeros_like(vz, dtype=bool)
    np.put_along_axis(top, order[: n // 2], True, axis=0)
    u = ds.attrs["u_rms"]
    return {
        "t_tau_eta": t,
        "top": _group_means(vz_int, top) / u,
        "bottom": _group_means(vz_int, ~top) / u,
    }
