"""Target-guided navigation (paper Sec. III, Eqs. 6-10): greedy pursuit and predictive
interception of precalculated high-performing trajectories.

:func:`simulate_guided` integrates guided swimmers against precalculated targets
(:class:`TargetPaths`, sampled at the guided control times): per control time the kernel
:func:`advance_guided` refills the targets' cell list and, per swimmer in parallel, samples
the flow, smooths it, takes :func:`turbnav.swim.decision.decide` (shared with the swarm)
and advances one control interval with the integrator of the local strategies
(:func:`turbnav.swim.stepping.swimmer_interval`). The windowed driver and the record are
:mod:`turbnav.swim.drive`, the parameters :mod:`turbnav.swim.guided_params`, the codes
:mod:`turbnav.swim.modes`.

Units: everything here is in simulation units (lengths in box units, times in the flow's
time unit); :class:`turbnav.swim.guided_params.GuidedParams` converts from the config's
paper units with the flow card.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from turbnav.swim.decision import SWIMMER_BLOCK, decide, decision_scratch, sample_and_smooth
from turbnav.swim.drive import (
    PreparedRun,
    drive,
    prepare_run,
    record_arrays,
    record_guided,
    run_result,
)
from turbnav.swim.guided_params import GuidedParams
from turbnav.swim.modes import GREEDY, PRED
from turbnav.swim.search_cells import fill_target_cells, target_cells
from turbnav.swim.search_lists import neighbour_lists, no_neighbour_lists, target_drift
from turbnav.swim.smoothing import smooth_series
from turbnav.swim.stepping import SCRATCH_COLS, swimmer_interval

__all__ = [
    "TargetPaths",
    "TargetSegment",
    "check_time_axes",
    "advance_guided",
    "simulate_guided",
    "prepare_guided",
]


@dataclass
class TargetPaths:
    """Precalculated targets at the guided swimmers' control times (simulation units).

    ``times (n_t,)``; ``pos (n_t, 3, M)`` unwrapped positions; ``vel (n_t, 3, M)`` their
    velocities ``u + v_s n`` as recorded; built from a targets dataset with
    :meth:`from_dataset`.
    """

    times: np.ndarray
    pos: np.ndarray
    vel: np.ndarray
    chi_z: np.ndarray | None = None

    @classmethod
    def from_dataset(cls, ds) -> "TargetPaths":
        pos = np.stack([ds[c].values.T for c in ("x", "y", "z")], axis=1)
        vel = np.stack([ds[c].values.T.astype(np.float64) for c in ("v_x", "v_y", "v_z")], axis=1)
        chi = ds["chi_z"].values if "chi_z" in ds else None
        return cls(
            times=np.asarray(ds["time"].values, dtype=np.float64),
            pos=np.ascontiguousarray(pos),
            vel=np.ascontiguousarray(vel),
            chi_z=chi,
        )

    @property
    def n_targets(self) -> int:
        return self.pos.shape[2]

    def kernel_arrays(self, box_size: float, alpha: float, k_first: int = 0, k_last=None):
        """``(tw, tv, tvb, tz, k_first)`` for :func:`advance_guided`: the samples
        ``k_first..k_last`` (default: all) of the paths. The velocities are smoothed over
        the whole recorded path before the cut, so a target's smoothed velocity at a
        segment's start carries its history as in the uncut run."""
        sl = slice(int(k_first), None if k_last is None else int(k_last) + 1)
        pos = self.pos[sl]
        tw = np.ascontiguousarray(pos - box_size * np.floor(pos / box_size))
        tvb = np.ascontiguousarray(smooth_series(self.vel, alpha)[sl])
        tz = np.ascontiguousarray(pos[:, 2, :].T)
        return tw, np.ascontiguousarray(self.vel[sl]), tvb, tz, int(k_first)


@dataclass
class TargetSegment:
    """The targets that may be chosen over the control intervals ``k_start <= k < k_end``
    of a guided run (and at the final control time, for the last segment): ``paths``
    sampled at the run's control times from its start (at least up to ``k_end``). Within a
    segment a swimmer sees only these targets, and interceptions and ``J_stay`` of
    predictive control end at the segment's end (``T_end`` = the time of ``k_end``), as
    if each segment were a run of its own whose swimmers carry their state (position,
    integrator history, smoothed velocity) across the boundary. Used for target
    populations ranked over trajectory segments (config/studies/segments.yaml)."""

    k_start: int
    k_end: int
    paths: TargetPaths


def check_time_axes(target_times, t_start: float, dt_ctrl: float, n_ctrl: int) -> None:
    """The targets must be sampled at exactly the guided control times (no interpolation)."""
    tt = np.asarray(target_times, dtype=np.float64)
    want = t_start + dt_ctrl * np.arange(n_ctrl + 1)
    if tt.size < want.size or not np.allclose(
        tt[: want.size], want, rtol=0, atol=1e-9 * max(1.0, abs(want[-1]))
    ):
        raise ValueError(
            "targets are not sampled at the guided control times: targets have "
            f"{tt.size} times from {tt[0] if tt.size else None} every "
            f"{np.diff(tt[:2])[0] if tt.size > 1 else None}, guided swimmers need {want.size} "
            f"from {t_start} every {dt_ctrl} (same swimmers.dt_ctrl_tau_eta and duration for "
            "the local and the guided stages)"
        )


@njit(parallel=True, cache=True, nogil=True)
def advance_guided(
    fb,
    pos,
    hist,
    n_hist,
    t_origin,
    k0,
    n_ctrl,
    dt_ctrl,
    substeps,
    sampling,
    ctrl,
    hd,
    aim,
    ubar,
    targets,
    cells,
    lists,
    gp,
    rec,
    move,
):
    """Guided swimmers over ``n_ctrl`` control intervals from global control index ``k0``.

    At each control time ``t_k = t_origin + k dt_ctrl``, per swimmer (independently, in
    parallel, in three passes over the swimmers): sample u and A and update the smoothed
    flow velocity ``ubar (3, N)`` (set to u at k = 0); :func:`turbnav.swim.decision.decide`
    and record row ``k - k0`` of ``rec``; and (when ``move``) advance one interval. ``targets = (tw, tv, tvb, tz, k_first)``:
    wrapped positions, sampled velocities and smoothed velocities ``(n_t, 3, M)``, and
    unwrapped z paths ``(M, n_t)`` of the precalculated targets at the control times from
    index ``k_first`` (0: from the run's start; a :class:`TargetSegment`'s start); ``cells``: a
    :class:`turbnav.swim.search_cells.TargetCells` for them, refilled at every control
    time; ``lists``: the swimmers' :class:`turbnav.swim.search_lists.NeighbourLists` (drift
    from the same paths). ``rec = (pos (n,3,N) f8, vel (n,3,N) f4, n (n,3,N) f4, mode (n,N)
    i1, target (n,N) i4, R (n,N) f4, Rz/R (n,N) f4, tau (n,N) f4, ubar (n,3,N) f4)``
    (:data:`turbnav.swim.drive.GUIDED_RECORD`).
    """
    tw_all, tv_all, tvb_all, tz, k_first = targets
    t_paths = t_origin + k_first * dt_ctrl
    n = pos.shape[1]
    rec4_all = np.empty((n, 4))
    n_blocks = (n + SWIMMER_BLOCK - 1) // SWIMMER_BLOCK
    v_s = gp.v_s
    for kk in range(n_ctrl):
        k = k0 + kk
        t_k = t_origin + k * dt_ctrl
        t_k1 = t_origin + (k + 1) * dt_ctrl
        tw = tw_all[k - k_first]
        tv = tv_all[k - k_first]
        tvb = tvb_all[k - k_first]
        tgt_k = (tw, tv, tvb, tz, t_paths, dt_ctrl)
        fill_target_cells(tw, gp.box_size, cells)
        # in phases over all swimmers (flow samples, decisions, intervals), so that each
        # phase finds its own data in the caches: the flow's frames, then the targets'
        # arrays (every swimmer is independent of the others: same results in any order)
        for i in prange(n):
            sample_and_smooth(fb, pos, i, t_k, k, ctrl[i], ubar, gp.alpha)
        for block in prange(n_blocks):
            scratch = decision_scratch(gp.n_candidates, tw.shape[1])
            for i in range(block * SWIMMER_BLOCK, min(n, (block + 1) * SWIMMER_BLOCK)):
                row = ctrl[i]
                nb = row[12:15]
                rec4 = rec4_all[i]
                mode = decide(
                    pos, row, ubar, i, t_k, k, tgt_k, cells, lists, gp, scratch, nb, aim[i], rec4
                )
                hd[0, i] = nb[0]
                hd[1, i] = nb[1]
                hd[2, i] = nb[2]
                record_guided(i, kk, pos, row, v_s, nb, mode, rec4, ubar[:, i], rec)
        if move:
            for i in prange(n):
                swimmer_interval(
                    fb, pos, hist, n_hist, i, t_k, t_k1, substeps, v_s, hd, aim, sampling, ctrl
                )


def simulate_guided(
    flow,
    pos0,
    v_s,
    T,
    dt_ctrl,
    targets,
    params: GuidedParams,
    strategy: int,
    T_E: float,
    baseline_code: int,
    baseline_param: float,
    substeps: int = 10,
    sampling: str = "every_step",
    t_start=None,
    threads=None,
    progress=None,
    neighbour_lists_on: bool = True,
):
    """Integrate guided swimmers (greedy or predictive) against precalculated targets.

    Simulation units throughout. ``targets``: a :class:`TargetPaths` (the targets of the
    whole run) or a sequence of :class:`TargetSegment` that cover the run's control
    intervals in order (each swimmer carries its state across their boundaries).
    ``strategy``: :data:`turbnav.swim.modes.GREEDY` or
    :data:`~turbnav.swim.modes.PRED`; ``baseline_code``/``baseline_param``: the local
    strategy of the baseline mode (:mod:`turbnav.swim.headings` codes; theta_c in radians,
    tau_surf in time units). ``T`` is truncated to whole control intervals as in
    :func:`turbnav.swim.integrate.simulate`; the targets must be sampled at exactly those
    control times (checked). Returns a dict with ``times`` and the record arrays named in
    :data:`turbnav.swim.drive.GUIDED_RECORD` (one row per control time, the final time
    included), plus ``T``, ``dt_ctrl``, ``v_s``, ``n_ctrl``, and ``search``: how many
    K-nearest searches the predictive controller answered from its neighbour lists
    (``list_uses``), how many lists it built (``list_builds``), and how many
    nearest-target searches the kept nearest target saved (``nearest_kept``).
    ``neighbour_lists_on=False`` searches the cell list every time (same results bit for
    bit; the reference of the tests).
    """
    run = prepare_guided(
        flow,
        pos0,
        v_s,
        T,
        dt_ctrl,
        targets,
        params,
        strategy,
        T_E,
        baseline_code,
        baseline_param,
        substeps=substeps,
        sampling=sampling,
        t_start=t_start,
        neighbour_lists_on=neighbour_lists_on,
    )
    return drive(flow, run, threads=threads, progress=progress)


def prepare_guided(
    flow,
    pos0,
    v_s,
    T,
    dt_ctrl,
    targets,
    params: GuidedParams,
    strategy: int,
    T_E: float,
    baseline_code: int,
    baseline_param: float,
    substeps: int = 10,
    sampling: str = "every_step",
    t_start=None,
    neighbour_lists_on: bool = True,
) -> PreparedRun:
    """The guided run of :func:`simulate_guided` (same arguments, less ``threads`` and
    ``progress``) set up and not yet driven: :func:`turbnav.swim.drive.drive` (a flow the
    kernels evaluate) or :func:`turbnav.swim.drive.drive_lockstep` (many runs on a
    point-query flow) drives it; its ``finish()`` gives :func:`simulate_guided`'s dict."""
    if strategy not in (GREEDY, PRED):
        raise ValueError(f"strategy must be modes.GREEDY or modes.PRED, got {strategy!r}")
    rf = prepare_run(flow, pos0, v_s, T, dt_ctrl, sampling, baseline_code, baseline_param, t_start)
    whole = isinstance(targets, TargetPaths)
    segments = [TargetSegment(0, rf.n_ctrl, targets)] if whole else list(targets)
    check_segments(segments, rf.n_ctrl)
    pos, n = rf.pos, rf.pos.shape[1]
    L = float(flow.box_size)
    K = 1 if strategy == GREEDY else params.n_candidates
    # per segment: its kernel parameters (T_end at its end), its targets' arrays from its
    # first control index, their cell list and the swimmers' neighbour lists of them
    seg_gp, seg_tgt, seg_cells, seg_lists = [], [], [], []
    for seg in segments:
        check_time_axes(
            seg.paths.times[seg.k_start :],
            rf.t_start + seg.k_start * rf.dt_ctrl,
            rf.dt_ctrl,
            seg.k_end - seg.k_start,
        )
        t_end = rf.t_end if whole else rf.t_start + seg.k_end * rf.dt_ctrl
        gp = params.kernel_params(
            strategy, rf.v_s, L, rf.dt_ctrl, T_E, t_end, baseline_code, baseline_param
        )
        seg_gp.append(gp)
        # (the whole run's paths are passed uncut: a path longer than the run keeps its
        # later samples, which J of predictive control reads, as it always did)
        k_last = None if whole else seg.k_end
        seg_tgt.append(seg.paths.kernel_arrays(L, gp.alpha, seg.k_start, k_last))
        seg_cells.append(target_cells(seg.paths.n_targets, L))
        if neighbour_lists_on:
            # the lists index the drift by the run's control index
            cut = slice(0, None if whole else seg.k_end + 1)
            seg_lists.append(neighbour_lists(n, K, target_drift(seg.paths.pos[cut])))
        else:
            seg_lists.append(no_neighbour_lists(n))
    hist = np.zeros((2, 3, n))
    n_hist = np.zeros(n, dtype=np.int64)
    ctrl = np.zeros((n, SCRATCH_COLS))
    hd = np.zeros((3, n))
    aim = np.zeros((n, 7))
    ubar = np.zeros((3, n))
    rec = record_arrays(rf.n_ctrl + 1, n)

    def step(fb, k, m, move):
        for s, ka, ma in segment_pieces(segments, k, m, rf.n_ctrl):
            advance_guided(
                fb,
                pos,
                hist,
                n_hist,
                rf.t_start,
                ka,
                ma,
                rf.dt_ctrl,
                substeps,
                rf.sampling_code,
                ctrl,
                hd,
                aim,
                ubar,
                seg_tgt[s],
                seg_cells[s],
                seg_lists[s],
                seg_gp[s],
                tuple(r[ka : ka + ma] for r in rec),
                move,
            )

    def finish() -> dict:
        out = run_result(rec, rf, substeps, sampling)
        out["search"] = {
            "list_uses": sum(int(li.uses.sum()) for li in seg_lists),
            "list_builds": sum(int(li.builds.sum()) for li in seg_lists),
            "nearest_kept": sum(int(li.near_uses.sum()) for li in seg_lists),
        }
        return out

    return PreparedRun(rf, step, rec, finish)


def check_segments(segments, n_ctrl: int) -> None:
    """The segments must cover the control intervals ``0..n_ctrl`` in order, without gaps
    or overlaps (ValueError naming the first that does not)."""
    if not segments:
        raise ValueError("no target segments given")
    k = 0
    for j, seg in enumerate(segments):
        if seg.k_start != k or not seg.k_end > seg.k_start:
            raise ValueError(
                f"target segment {j} covers control intervals [{seg.k_start}, {seg.k_end}); "
                f"the segments must cover [0, {n_ctrl}) in order, and this one must start "
                f"at {k} and be non-empty"
            )
        k = seg.k_end
    if k != n_ctrl:
        raise ValueError(f"the target segments end at control index {k}, the run at {n_ctrl}")


def segment_pieces(segments, k: int, m: int, n_ctrl: int):
    """The window of ``m`` control intervals from ``k`` cut at segment boundaries:
    ``(segment index, first index, count)`` per piece; the final control time ``n_ctrl``
    (recorded, not stepped) belongs to the last segment."""
    out = []
    end = k + m
    for s, seg in enumerate(segments):
        hi = seg.k_end + (1 if s == len(segments) - 1 else 0)
        a, b = max(k, seg.k_start), min(end, hi)
        if a < b:
            out.append((s, a, b - a))
    return out
