"""Swarm navigation (paper Sec. IV): a swarm that elects its own targets every control time.

Every ``dt_ctrl`` all swimmers are ranked by their smoothed flow velocity ``ubar_z`` (the
causal exponential smoothing of :mod:`turbnav.swim.smoothing`); the top
``round(p_target N)`` become targets and follow the baseline strategy; the others pursue
them with the modified predictive control: tracking within ``r_track`` as before,
interception candidates among the ``n_candidates`` nearest *current* targets, reachable
only within the horizon ``tau <= T_p``, ranked by paper Eq. 11
``J_i = (ubar_z + v_s n_int_z) tau_i + vbar_i,z (T_p - tau_i)``. The decision is
:func:`turbnav.swim.decision.decide` with ``j_kind = J_SWARM``: one code path with the
precalculated-target guidance (:mod:`turbnav.swim.guidance`); the driver and the record
are those of :mod:`turbnav.swim.drive`, the roles and codes :mod:`turbnav.swim.modes`.

The election is a reduction across the swarm, done serially with a linear-time selection
that gives the set of a stable sort (ties: the lower swimmer index ranks higher), so results
are bit-identical for any thread count; the per-swimmer steps run in parallel. Roles are re-elected every control time; a pursuer whose
chosen target stops being a target simply chooses again (every choice is made afresh at
every control time). Target velocities ``vbar`` are the smoothed swimmer velocities
``u + v_s n`` of every swimmer (updated once per control time with the heading chosen then;
targets' headings are computed first, so pursuers see their current velocities).

Remedies for the swarm's measured losses (docs/readings.md, "Swarm remedies"), each off by
default (``KernelParams`` fields): role hysteresis (:func:`elect_kept`), an election by a
predicted u_z (:func:`election_score`), de-clumping (each pursuer's rank among the
pursuers of lower index within a radius, :func:`turbnav.swim.search_cells.count_within`,
passed to ``decide``) and no downward tracking (in ``decide``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from turbnav.swim import headings
from turbnav.swim.decision import SWIMMER_BLOCK, decide, decision_scratch, sample_and_smooth
from turbnav.swim.drive import (
    PreparedRun,
    drive,
    prepare_run,
    record_arrays,
    record_guided,
    run_result,
)
from turbnav.swim.driver_support import positive_float
from turbnav.swim.guided_params import GuidedParams
from turbnav.swim.modes import (
    ELECT_GRADIENT,
    ELECT_TREND,
    ELECT_UBAR,
    J_SWARM,
    MODE_BASELINE,
    PRED,
    ROLE_PURSUER,
    ROLE_TARGET,
    STAY_READINGS,
)
from turbnav.swim.search_brute import select_smallest, selection_counts, wrap_coordinate
from turbnav.swim.search_cells import count_within, fill_target_cells, target_cells
from turbnav.swim.search_lists import neighbour_lists
from turbnav.swim.smoothing import smooth_update
from turbnav.swim.stepping import SCRATCH_COLS, swimmer_interval

__all__ = [
    "n_targets_of",
    "n_keep_of",
    "elect",
    "elect_kept",
    "election_score",
    "advance_swarm",
    "swarm_scratch",
    "swarm_roles",
    "swarm_targets",
    "swarm_move",
    "simulate_swarm",
    "prepare_swarm",
]


#: swimmers per block of the parallel compaction of the targets (and of the pursuers)
COMPACT_BLOCK = 2048


def n_targets_of(p_target: float, n: int) -> int:
    """Number of targets ``round(p_target N)`` (at least 1; half-way rounds up)."""
    if not (0.0 < p_target <= 1.0):
        raise ValueError(f"p_target = {p_target}: allowed 0 < p_target <= 1")
    return max(1, min(n, int(math.floor(p_target * n + 0.5))))


@njit(cache=True)
def n_keep_of(keep_ratio: float, n_target: int, n: int) -> int:
    """Rank below which a target keeps its role under :func:`elect_kept`:
    ``round(keep_ratio n_target)`` (half-way rounds up), between ``n_target`` and ``n``."""
    return max(n_target, min(n, int(math.floor(keep_ratio * n_target + 0.5))))


@njit(cache=True)
def _top(score, n_target):
    """Indices of the ``n_target`` highest ``score`` (ties: the lower index first; the set
    that a stable descending sort puts first), unordered but for the ``n_target``-th,
    which is last: a histogram selection in linear time
    (:func:`turbnav.swim.search_brute.select_smallest` of ``-score``), where a sort took
    ``N log N`` serial time per control time."""
    n = score.shape[0]
    q = np.empty(n)
    for i in range(n):
        q[i] = -score[i]
    idx = np.empty(max(n_target, 1), dtype=np.int64)
    d2 = np.empty(max(n_target, 1))
    cnt = select_smallest(q, np.arange(n), n, n_target, idx, d2, selection_counts())
    return idx[:cnt]


@njit(cache=True)
def elect(ubar_z, n_target, role):
    """Roles from the smoothed vertical flow velocity: the ``n_target`` highest become
    targets; among equal values the lower index ranks higher (the set of a stable sort,
    found in linear time by :func:`_top`)."""
    top = _top(ubar_z, n_target)
    role[:] = ROLE_PURSUER
    for j in range(top.shape[0]):
        role[top[j]] = ROLE_TARGET


@njit(cache=True)
def elect_kept(score, n_target, n_keep, margin, role):
    """Election with role hysteresis: ``role`` holds the roles of the last control time
    and is overwritten with the new ones; exactly ``n_target`` targets.

    The election cut ``c`` is the ``n_target``-th highest ``score``; the lower cut is
    ``min(c - margin, s_keep)``, ``s_keep`` the ``n_keep``-th highest score (``n_keep >=
    n_target``; ``s_keep = c`` for ``n_keep = n_target``). A target keeps its role while its
    score is at least the lower cut; the remaining slots go to the highest-scoring swimmers
    that are not kept, in the order of :func:`elect` (ties: the lower index first). With
    ``margin = 0`` and ``n_keep = n_target`` the set is that of :func:`elect` except where
    scores tie at the cut. Linear time (three selections, no sort)."""
    n = score.shape[0]
    top = _top(score, n_target)
    cut = score[top[n_target - 1]]
    lower = cut - margin
    if n_keep > n_target:
        top_keep = _top(score, min(n_keep, n))
        lower = min(lower, score[top_keep[top_keep.shape[0] - 1]])
    kept = 0
    for i in range(n):
        if role[i] == ROLE_TARGET and score[i] >= lower and kept < n_target:
            kept += 1
        else:
            role[i] = ROLE_PURSUER
    if kept == n_target:
        return
    # the best of the others fill the remaining slots
    free = np.empty(n - kept, dtype=np.int64)
    q = np.empty(n - kept)
    f = 0
    for i in range(n):
        if role[i] != ROLE_TARGET:
            free[f] = i
            q[f] = -score[i]
            f += 1
    need = n_target - kept
    idx = np.empty(need, dtype=np.int64)
    d2 = np.empty(need)
    cnt = select_smallest(q, free, f, need, idx, d2, selection_counts())
    for j in range(cnt):
        role[idx[j]] = ROLE_TARGET


@njit(cache=True)
def election_score(kind, horizon, ubar_z, u, A, n_base, v_s, prev_ubar_z, dt_ctrl, k):
    """The score a swimmer is elected by (``modes.ELECT_*``), from its smoothed ``ubar_z``,
    its flow sample ``u (3,)`` and ``A (9,)`` (``A[3 i + j] = du_i/dx_j``), the baseline
    heading ``n_base (3,)`` it would swim as a target, and its ``ubar_z`` of the previous
    control time (control index ``k``; ignored at ``k = 0``):

    * ``ELECT_UBAR``: ``ubar_z`` (the paper);
    * ``ELECT_GRADIENT``: ``ubar_z + horizon (u + v_s n_base) . grad u_z``, the change of
      u_z along the velocity it would move with, from the sampled gradient (frozen flow);
    * ``ELECT_TREND``: ``ubar_z + horizon (ubar_z - prev_ubar_z) / dt_ctrl``, the smoothed
      u_z extrapolated with its own trend (0 at ``k = 0``).
    """
    if kind == ELECT_GRADIENT:
        g = (
            (u[0] + v_s * n_base[0]) * A[6]
            + (u[1] + v_s * n_base[1]) * A[7]
            + (u[2] + v_s * n_base[2]) * A[8]
        )
        return ubar_z + horizon * g
    if kind == ELECT_TREND:
        if k == 0:
            return ubar_z
        return ubar_z + horizon * (ubar_z - prev_ubar_z) / dt_ctrl
    return ubar_z


@njit(parallel=True, cache=True, nogil=True)
def advance_swarm(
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
    vbar,
    role,
    n_target,
    cells,
    lists,
    gp,
    rec,
    rec_role,
    move,
    score,
    pcells,
    pw,
    pidx,
):
    """Swarm over ``n_ctrl`` control intervals from global control index ``k0``.

    Per control time: (1) every swimmer samples u and A and updates ``ubar (3, N)`` (set to
    u at k = 0) and its election score (``score (2, N)``: the score of
    :func:`election_score` and the last ``ubar_z``; unused for the paper's score); (2)
    election of ``n_target`` targets (serial, stable; :func:`elect`, or :func:`elect_kept`
    under role hysteresis); (3) targets take the
    baseline heading and update their smoothed velocity ``vbar (3, N)`` with ``u + v_s n``;
    (4) pursuers :func:`turbnav.swim.decision.decide` against the current targets only
    (compacted and sorted into ``cells``, a :class:`turbnav.swim.search_cells.TargetCells`;
    a pursuer is never a target, so it never chooses itself; ``lists``: neighbour lists
    that serve one search each, since the target set changes) and update ``vbar``; (5)
    record row ``k - k0`` (``rec`` as in :func:`turbnav.swim.guidance.advance_guided`, plus
    ``rec_role (n, N)`` int8) and, when ``move``, advance one interval. ``gp.j_kind`` must be
    ``J_SWARM``. De-clumping (``gp.declump_r > 0``): before the decisions every pursuer
    counts the pursuers of lower index within ``gp.declump_r`` (its rank in the clump,
    passed to :func:`turbnav.swim.decision.decide`), through ``pcells``, a
    :class:`turbnav.swim.search_cells.TargetCells` with room for N, and the scratch ``pw
    (3, N)`` (the pursuers' wrapped positions) and ``pidx (N,)`` (swimmer -> pursuer
    index); unused otherwise.

    Steps (1)-(3) are :func:`swarm_roles`, the compaction of the targets before (4)
    :func:`swarm_targets`, the pursuers' velocities, the record and the move
    :func:`swarm_move`: the swarm environment of ``turbnav.rl`` runs the same three with
    decisions of its own in between.
    """
    n = pos.shape[1]
    tt = swarm_scratch(n)
    ttw, ttv, ttvb, tmap, dummy_tz, rec4_all, mode_all, bstart = tt
    n_blocks = (n + SWIMMER_BLOCK - 1) // SWIMMER_BLOCK
    n_keep = n_keep_of(gp.hyst_keep, n_target, n)
    for kk in range(n_ctrl):
        k = k0 + kk
        t_k = t_origin + k * dt_ctrl
        t_k1 = t_origin + (k + 1) * dt_ctrl
        swarm_roles(
            fb,
            pos,
            t_k,
            k,
            dt_ctrl,
            ctrl,
            hd,
            aim,
            ubar,
            vbar,
            role,
            n_target,
            n_keep,
            gp,
            score,
            mode_all,
            rec4_all,
        )
        m = swarm_targets(pos, ctrl, hd, vbar, role, gp, tt, cells, pcells, pw, pidx)
        tw = ttw[:, :m]
        tv = ttv[:, :m]
        tvb = ttvb[:, :m]
        tgt = (tw, tv, tvb, dummy_tz, t_origin, dt_ctrl)
        n_p = n - m
        for block in prange(n_blocks):
            scratch = decision_scratch(gp.n_candidates, m)
            for i in range(block * SWIMMER_BLOCK, min(n, (block + 1) * SWIMMER_BLOCK)):
                if role[i] == ROLE_PURSUER:
                    row = ctrl[i]
                    nb = row[12:15]
                    rec4 = rec4_all[i]
                    rank = clump_rank(i, gp, pw, pidx, n_p, pcells)
                    mode_all[i] = decide(
                        pos,
                        row,
                        ubar,
                        i,
                        t_k,
                        k,
                        tgt,
                        cells,
                        lists,
                        gp,
                        scratch,
                        nb,
                        aim[i],
                        rec4,
                        rank,
                    )
                    if rec4[0] >= 0:
                        rec4[0] = tmap[int(rec4[0])]
                    for c in range(3):
                        hd[c, i] = nb[c]
        swarm_move(
            fb,
            pos,
            hist,
            n_hist,
            t_k,
            t_k1,
            k,
            kk,
            substeps,
            sampling,
            ctrl,
            hd,
            aim,
            ubar,
            vbar,
            role,
            mode_all,
            rec4_all,
            gp,
            rec,
            rec_role,
            move,
        )


@njit(cache=True)
def clump_rank(i, gp, pw, pidx, n_p, pcells):
    """Pursuer ``i``'s rank in its clump: the pursuers of lower index within
    ``gp.declump_r`` (:func:`turbnav.swim.search_cells.count_within` over the compacted
    pursuers ``pw[:, :n_p]`` and their cells ``pcells``; ``pidx``: swimmer -> pursuer
    index); 0 without de-clumping."""
    if gp.declump_r <= 0.0:
        return 0
    p = pidx[i]
    return count_within(
        pw[0, p], pw[1, p], pw[2, p], pw[:, :n_p], gp.box_size, pcells, gp.declump_r, p
    )


@njit(cache=True)
def swarm_scratch(n):
    """Per-control-time scratch of a swarm of ``n``: the current targets compacted (wrapped
    positions ``(3, n)``, sampled and smoothed velocities ``(3, n)``, swimmer indices
    ``(n,)``), a dummy z path, each swimmer's record of the decision ``(n, 4)`` and mode
    ``(n,)``, and the compaction's block offsets."""
    n_cblocks = (n + COMPACT_BLOCK - 1) // COMPACT_BLOCK
    return (
        np.empty((3, n)),
        np.empty((3, n)),
        np.empty((3, n)),
        np.empty(n, dtype=np.int64),
        np.zeros((n, 1)),
        np.empty((n, 4)),
        np.empty(n, dtype=np.int8),
        np.zeros(n_cblocks + 1, dtype=np.int64),
    )


@njit(parallel=True, cache=True, nogil=True)
def swarm_roles(
    fb,
    pos,
    t_k,
    k,
    dt_ctrl,
    ctrl,
    hd,
    aim,
    ubar,
    vbar,
    role,
    n_target,
    n_keep,
    gp,
    score,
    mode_all,
    rec4_all,
):
    """Steps (1)-(3) of :func:`advance_swarm` at control time ``t_k`` (index ``k``): the
    samples and the smoothed velocities, the election (``n_keep``:
    :func:`n_keep_of`), the targets' baseline headings (``hd``, ``mode_all``, a cleared
    ``rec4_all`` row and re-aim point) and their smoothed velocities ``vbar``."""
    n = pos.shape[1]
    hysteresis = gp.hyst_margin > 0.0 or n_keep > n_target
    for i in prange(n):
        row = ctrl[i]
        sample_and_smooth(fb, pos, i, t_k, k, row, ubar, gp.alpha)
        if gp.elect_kind != ELECT_UBAR:
            nb = row[12:15]
            if gp.elect_kind == ELECT_GRADIENT:
                headings.heading(gp.baseline_code, gp.baseline_param, row[3:12], nb)
            score[0, i] = election_score(
                gp.elect_kind,
                gp.elect_horizon,
                ubar[2, i],
                row[0:3],
                row[3:12],
                nb,
                gp.v_s,
                score[1, i],
                dt_ctrl,
                k,
            )
            score[1, i] = ubar[2, i]
    elected_by = ubar[2] if gp.elect_kind == ELECT_UBAR else score[0]
    if hysteresis:
        elect_kept(elected_by, n_target, n_keep, gp.hyst_margin, role)
    else:
        elect(elected_by, n_target, role)
    for i in prange(n):
        if role[i] == ROLE_TARGET:
            row = ctrl[i]
            nb = row[12:15]
            headings.heading(gp.baseline_code, gp.baseline_param, row[3:12], nb)
            mode_all[i] = MODE_BASELINE
            rec4 = rec4_all[i]
            rec4[0] = -1.0
            rec4[1] = math.nan
            rec4[2] = math.nan
            rec4[3] = math.nan
            aim[i, 0] = 0.0
            for c in range(3):
                hd[c, i] = nb[c]
                v = row[c] + gp.v_s * nb[c]
                vbar[c, i] = v if k == 0 else smooth_update(vbar[c, i], v, gp.alpha)


@njit(parallel=True, cache=True, nogil=True)
def swarm_targets(pos, ctrl, hd, vbar, role, gp, tt, cells, pcells, pw, pidx):
    """The current targets compacted in swimmer order into the scratch ``tt``
    (:func:`swarm_scratch`) and filled into ``cells``; with de-clumping also the pursuers
    (``pw``, ``pidx``, ``pcells``, see :func:`advance_swarm`). Returns the number of
    targets ``m``: ``tt[0][:, :m]``, ``tt[1][:, :m]``, ``tt[2][:, :m]`` are their positions,
    velocities and smoothed velocities, ``tt[3][:m]`` their swimmer indices."""
    ttw, ttv, ttvb, tmap, _, _, _, bstart = tt
    n = pos.shape[1]
    n_cblocks = (n + COMPACT_BLOCK - 1) // COMPACT_BLOCK
    # compaction in swimmer order, in parallel: targets per block, their offsets (a
    # serial sum over the blocks), then each block writes its own
    bstart[0] = 0
    for b in prange(n_cblocks):
        cnt = 0
        for i in range(b * COMPACT_BLOCK, min(n, (b + 1) * COMPACT_BLOCK)):
            cnt += role[i] == ROLE_TARGET
        bstart[b + 1] = cnt
    for b in range(n_cblocks):
        bstart[b + 1] += bstart[b]
    for b in prange(n_cblocks):
        mb = bstart[b]
        for i in range(b * COMPACT_BLOCK, min(n, (b + 1) * COMPACT_BLOCK)):
            if role[i] == ROLE_TARGET:
                for c in range(3):
                    ttw[c, mb] = wrap_coordinate(pos[c, i], gp.box_size)
                    ttv[c, mb] = ctrl[i, c] + gp.v_s * hd[c, i]
                    ttvb[c, mb] = vbar[c, i]
                tmap[mb] = i
                mb += 1
    m = bstart[n_cblocks]
    fill_target_cells(ttw[:, :m], gp.box_size, cells)
    if gp.declump_r > 0.0:
        n_p = n - m
        # the pursuers compacted in swimmer order: block b's start is its swimmers less
        # its targets before it
        for b in prange(n_cblocks):
            pb = b * COMPACT_BLOCK - bstart[b]
            for i in range(b * COMPACT_BLOCK, min(n, (b + 1) * COMPACT_BLOCK)):
                if role[i] == ROLE_PURSUER:
                    for c in range(3):
                        pw[c, pb] = wrap_coordinate(pos[c, i], gp.box_size)
                    pidx[i] = pb
                    pb += 1
        fill_target_cells(pw[:, :n_p], gp.box_size, pcells)
    return m


@njit(parallel=True, cache=True, nogil=True)
def swarm_move(
    fb,
    pos,
    hist,
    n_hist,
    t_k,
    t_k1,
    k,
    kk,
    substeps,
    sampling,
    ctrl,
    hd,
    aim,
    ubar,
    vbar,
    role,
    mode_all,
    rec4_all,
    gp,
    rec,
    rec_role,
    move,
):
    """Step (5) of :func:`advance_swarm` once every swimmer has its heading ``hd`` at
    control time ``t_k`` (index ``k``): the pursuers' smoothed velocities with those
    headings, record row ``kk`` and, when ``move``, the interval to ``t_k1``."""
    for i in prange(pos.shape[1]):
        row = ctrl[i]
        if role[i] == ROLE_PURSUER:
            # the pursuers' own smoothed velocity, with the heading chosen just now
            for c in range(3):
                v = row[c] + gp.v_s * hd[c, i]
                vbar[c, i] = v if k == 0 else smooth_update(vbar[c, i], v, gp.alpha)
        record_guided(i, kk, pos, row, gp.v_s, hd[:, i], mode_all[i], rec4_all[i], ubar[:, i], rec)
        rec_role[kk, i] = role[i]
        if move:
            swimmer_interval(
                fb, pos, hist, n_hist, i, t_k, t_k1, substeps, gp.v_s, hd, aim, sampling, ctrl
            )


def simulate_swarm(
    flow,
    pos0,
    v_s,
    T,
    dt_ctrl,
    params: GuidedParams,
    p_target: float,
    T_p: float,
    T_E: float,
    baseline_code: int,
    baseline_param: float,
    stay: str = "horizon",
    substeps: int = 10,
    sampling: str = "every_step",
    t_start=None,
    threads=None,
    progress=None,
):
    """Integrate a swarm (simulation units; ``T_p`` the horizon, ``stay`` the reading of
    J_stay, see :data:`turbnav.swim.modes.STAY_READINGS`). Returns the record of
    :func:`turbnav.swim.guidance.simulate_guided` plus ``role (n_rec, N)`` int8 and
    ``n_target``; ``target`` indices are swimmer indices."""
    run = prepare_swarm(
        flow,
        pos0,
        v_s,
        T,
        dt_ctrl,
        params,
        p_target,
        T_p,
        T_E,
        baseline_code,
        baseline_param,
        stay=stay,
        substeps=substeps,
        sampling=sampling,
        t_start=t_start,
    )
    return drive(flow, run, threads=threads, progress=progress)


def prepare_swarm(
    flow,
    pos0,
    v_s,
    T,
    dt_ctrl,
    params: GuidedParams,
    p_target: float,
    T_p: float,
    T_E: float,
    baseline_code: int,
    baseline_param: float,
    stay: str = "horizon",
    substeps: int = 10,
    sampling: str = "every_step",
    t_start=None,
) -> PreparedRun:
    """The swarm of :func:`simulate_swarm` (same arguments, less ``threads`` and
    ``progress``) set up and not yet driven (see :func:`turbnav.swim.guidance.prepare_guided`)."""
    T_p = positive_float("T_p", T_p)
    if stay not in STAY_READINGS:
        raise ValueError(f"stay = {stay!r} (allowed: {', '.join(STAY_READINGS)})")
    rf = prepare_run(flow, pos0, v_s, T, dt_ctrl, sampling, baseline_code, baseline_param, t_start)
    pos, n = rf.pos, rf.pos.shape[1]
    n_target = n_targets_of(p_target, n)
    gp = params.kernel_params(
        PRED,
        rf.v_s,
        float(flow.box_size),
        rf.dt_ctrl,
        T_E,
        rf.t_end,
        baseline_code,
        baseline_param,
        j_kind=J_SWARM,
        T_p=T_p,
        stay=STAY_READINGS[stay],
    )
    K = params.n_candidates
    hist = np.zeros((2, 3, n))
    n_hist = np.zeros(n, dtype=np.int64)
    ctrl = np.zeros((n, SCRATCH_COLS))
    hd = np.zeros((3, n))
    aim = np.zeros((n, 7))
    ubar = np.zeros((3, n))
    vbar = np.zeros((3, n))
    role = np.zeros(n, dtype=np.int8)
    cells = target_cells(n_target, float(flow.box_size), capacity=n)
    lists = neighbour_lists(n, K, reuse=False)
    score = np.zeros((2, n))
    if gp.declump_r > 0.0:
        clump = (
            target_cells(n - n_target, float(flow.box_size), capacity=n),
            np.zeros((3, n)),
            np.zeros(n, dtype=np.int64),
        )
    else:
        clump = (
            target_cells(1, float(flow.box_size), capacity=1),
            np.zeros((3, 1)),
            np.zeros(1, np.int64),
        )
    rec = record_arrays(rf.n_ctrl + 1, n)
    rec_role = np.empty((rf.n_ctrl + 1, n), dtype=np.int8)

    def step(fb, k, m, move):
        advance_swarm(
            fb,
            pos,
            hist,
            n_hist,
            rf.t_start,
            k,
            m,
            rf.dt_ctrl,
            substeps,
            rf.sampling_code,
            ctrl,
            hd,
            aim,
            ubar,
            vbar,
            role,
            n_target,
            cells,
            lists,
            gp,
            tuple(r[k : k + m] for r in rec),
            rec_role[k : k + m],
            move,
            score,
            *clump,
        )

    def finish() -> dict:
        out = run_result(rec, rf, substeps, sampling)
        out.update(role=rec_role, n_target=n_target)
        return out

    return PreparedRun(rf, step, rec, finish)
