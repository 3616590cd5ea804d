"""The guided control of one swimmer at one control time (paper Sec. III, Eqs. 6-11),
shared by the guided runs (:mod:`turbnav.swim.guidance`) and the swarm
(:mod:`turbnav.swim.swarm`): one code path for every formula.

:func:`decide` chooses greedy pursuit (Eq. 6) or predictive control (Eq. 10: track /
intercept / baseline), with the ranking of Eq. 9 (precalculated targets) or Eq. 11 (swarm
horizon ``T_p``). Its building blocks: the target searches (:mod:`turbnav.swim.search_brute`,
:mod:`turbnav.swim.search_cells`, :mod:`turbnav.swim.search_lists`), the interception of
Eq. 8 (:mod:`turbnav.swim.interception`) and the smoothing
(:mod:`turbnav.swim.smoothing`); its scratch comes from :func:`decision_scratch`, allocated
once per block of :data:`SWIMMER_BLOCK` swimmers by the drivers, so that a decision
allocates nothing. :func:`sample_and_smooth` samples the flow at a swimmer and updates its
smoothed flow velocity.

A decision is two steps, :func:`evaluate` (the searches, the candidates' interceptions and
``J``, the rule's choice) and :func:`steer` (the heading of a choice: :func:`steer_track`,
:func:`steer_intercept`, :func:`steer_baseline`), so that a learning environment
(``turbnav.rl``) observes what the rule evaluates and swims a choice of its own through the
same code.

Readings of the paper's terse points are in ``docs/readings.md`` ("Guided strategies").
Simulation units (lengths in box units, times in the flow's time unit).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from turbnav.flows.fields import KIND_SAMPLES, eval_point
from turbnav.swim import headings
from turbnav.swim.interception import intercept_candidates
from turbnav.swim.modes import (
    GREEDY,
    J_PRECALC,
    MODE_BASELINE,
    MODE_INTERCEPT,
    MODE_TRACK,
    PRED,
    STAY_HORIZON,
    TRACK_AIM_ABOVE,
    TRACK_AIM_BASELINE,
)
from turbnav.swim.search_brute import (
    precedes,
    select_smallest,
    selection_counts,
    separation,
    target_distances,
    wrap_coordinate,
)
from turbnav.swim.search_cells import brute_is_faster
from turbnav.swim.search_lists import (
    count_list_use,
    list_capacity,
    list_distances_to,
    list_limit,
    list_search_to,
    list_select_from,
    nearest_kept,
)
from turbnav.swim.smoothing import smooth_update

__all__ = [
    "SWIMMER_BLOCK",
    "CAND_ROWS",
    "CHOICE_BASELINE",
    "CHOICE_TRACK",
    "decision_scratch",
    "sample_and_smooth",
    "decide",
    "evaluate",
    "steer",
    "steer_track",
    "steer_intercept",
    "steer_baseline",
    "clear_outputs",
    "j_needed",
]


@njit(cache=True)
def sample_and_smooth(fb, pos, i, t_k, k, row, ubar, alpha):
    """u and A at swimmer ``i`` at control time ``t_k`` (index ``k``) into ``row[0:12]``,
    and its smoothed flow velocity ``ubar[:, i]`` updated (set to u at ``k = 0``). A
    :data:`turbnav.flows.fields.KIND_SAMPLES` bundle hands in the sample of swimmer ``i``
    (taken by the caller at ``pos[:, i]``, ``t_k``)."""
    if fb[0] == KIND_SAMPLES:
        samples = fb[5]
        for c in range(12):
            row[c] = samples[i, c]
    else:
        eval_point(fb, t_k, pos[0, i], pos[1, i], pos[2, i], True, row)
    for c in range(3):
        if k == 0:
            ubar[c, i] = row[c]
        else:
            ubar[c, i] = smooth_update(ubar[c, i], row[c], alpha)


@njit(cache=True)
def _target_z_at(tz, m, t, t_origin, dt_ctrl):
    """z of precalculated target ``m`` at time ``t`` (linear between its control times);
    ``tz (M, n_t)``, one target's path contiguous so that both ends of the interval share a
    cache line (the candidates' times differ, so rows of a time-major array would not)."""
    n = tz.shape[1]
    f = (t - t_origin) / dt_ctrl
    if f <= 0.0:
        return tz[m, 0]
    k = int(math.floor(f))
    if k >= n - 1:
        return tz[m, n - 1]
    r = f - k
    ku = np.uint64(k)
    return tz[m, ku] + r * (tz[m, ku + np.uint64(1)] - tz[m, ku])


#: swimmers per block of the controllers' parallel loops: each block allocates one
#: :func:`decision_scratch`, so that a decision allocates nothing (a numba allocation costs
#: a few candidates' ranking, docs/history/2026-12-21-vectorised-interceptions.md)
SWIMMER_BLOCK = 32

#: rows of the candidates' scratch of :func:`decision_scratch`
CAND_ROWS = 10


@njit(cache=True)
def decision_scratch(K, M):
    """Scratch of :func:`decide` for ``K`` candidates among at most ``M`` targets: ``(idx,
    d2)`` of the searches (``max(K, 2)``, int64 and float64), the histogram of their
    selection (:func:`turbnav.swim.search_brute.selection_counts`), the candidates'
    geometry ``cand (CAND_ROWS, K)`` (rows 0-7: see
    :func:`turbnav.swim.interception.intercept_candidates`; rows 8-9: the ranking of a
    clump's pursuer), where few targets make the brute-force search faster, the
    distances ``(M,)`` and the target indices ``0..M-1`` that it selects from (else
    empty), and the distances of a neighbour list's members
    (:func:`turbnav.swim.search_lists.list_distances_to`; lists of a larger capacity use
    their own rows)."""
    k2 = max(K, 2)
    n_brute = M if brute_is_faster(M, K) else 0
    return (
        np.empty(k2, dtype=np.int64),
        np.empty(k2),
        selection_counts(),
        np.empty((CAND_ROWS, max(K, 1))),
        np.empty(n_brute),
        np.arange(n_brute),
        np.empty(list_capacity(K)),
    )


#: :func:`evaluate`'s choice when no candidate is taken: swim the baseline strategy
CHOICE_BASELINE = -1
#: :func:`evaluate`'s choice to pursue the nearest target (tracking within ``r_track``,
#: greedy pursuit beyond)
CHOICE_TRACK = -2


@njit(cache=True)
def decide(
    pos, row, ubar, i, t, k, targets, cells, lists, gp, scratch, out_n, out_aim, out_rec, rank=0
):
    """Guided control of swimmer ``i`` at time ``t`` (control index ``k``); returns the
    mode code.

    Inputs: unwrapped positions ``pos (3, N)``; this swimmer's flow sample ``row``
    (``row[3:12]`` = A, for the baseline heading); smoothed flow velocities ``ubar (3, N)``;
    ``targets = (tw, tv, tvb, tz, t_origin, dt_ctrl)``, the targets that may be chosen at
    this control time (the swarm passes its current targets only): wrapped positions
    ``tw (3, M)``, sampled velocities ``tv (3, M)``, smoothed velocities ``tvb (3, M)`` and,
    for ``gp.j_kind == J_PRECALC``, their unwrapped z paths ``tz (M, n_t)`` at
    ``t_origin + k dt_ctrl``; ``cells``: the :class:`turbnav.swim.search_cells.TargetCells`
    of ``tw``; ``lists``: the :class:`turbnav.swim.search_lists.NeighbourLists` of the
    swimmers (capacity 0 for none), in which ``i`` is this swimmer's index too; ``scratch``:
    :func:`decision_scratch` for ``gp.n_candidates`` and at least ``M`` targets; ``gp``:
    :data:`turbnav.swim.guided_params.KernelParams`.

    Outputs: heading ``out_n`` (3,) (unit); ``out_aim`` (7,) the re-aim point (see
    :func:`turbnav.swim.stepping.swimmer_interval`; ``out_aim[0] = 0`` for a held heading);
    ``out_rec`` (4,): chosen target, an index into the arrays passed (-1 none), ``|R|`` to
    it, ``R_z/|R|``, ``tau`` (NaN unless intercepting).

    The remedies of docs/readings.md ("Swarm remedies"): ``gp.track_aim`` (the aim of a
    tracking swimmer) and ``rank``, the swimmer's rank in its clump of pursuers (0: the
    paper's rule; ``c > 0``, predictive control only: no tracking, and the ``c``-th best
    candidate by ``J`` among those that beat ``J_stay``, counted from 0 and modulo their
    number); ``gp.j_margin``: an interception must beat ``J_stay`` by ``j_margin H`` (``H``
    the horizon of ``J_stay``); ``gp.track_better`` (predictive control): a target within
    ``r_track`` is tracked only if its predicted displacement over ``H`` (``vbar_z H``, or
    ``z(T) - z(t)`` of a precalculated path) beats that threshold, else the candidates are
    ranked as beyond ``r_track``.

    The decision is :func:`evaluate` (the searches, the candidates' interceptions and ``J``,
    the choice) followed by the heading of the choice (:func:`steer_track`,
    :func:`steer_intercept`, :func:`steer_baseline`); the learning environments
    (``turbnav.rl``) call the same functions with a choice of their own.
    """
    choice, m_near, _ = evaluate(
        pos, ubar, i, t, k, targets, cells, lists, gp, scratch, rank, False
    )
    return steer(choice, m_near, pos, row, ubar, i, targets, gp, scratch, out_n, out_aim, out_rec)


@njit(cache=True)
def steer(choice, m_near, pos, row, ubar, i, targets, gp, scratch, out_n, out_aim, out_rec):
    """The heading of :func:`evaluate`'s ``choice`` (``CHOICE_TRACK``: the nearest target
    ``m_near``; a candidate slot ``c >= 0`` of ``scratch``; else the baseline), written as
    :func:`decide` documents; returns the mode code."""
    clear_outputs(out_aim, out_rec)
    if choice == CHOICE_TRACK:
        return steer_track(pos, i, m_near, targets, gp, out_n, out_aim, out_rec)
    if choice >= 0:
        idx = scratch[0]
        cand = scratch[3]
        return steer_intercept(
            pos, ubar, i, idx[choice], cand[6, choice], cand[7, choice], targets, gp, out_n, out_rec
        )
    return steer_baseline(row, gp, out_n)


@njit(cache=True, inline="always")
def clear_outputs(out_aim, out_rec):
    """No re-aim point, no chosen target."""
    out_aim[0] = 0.0
    out_rec[0] = -1.0
    out_rec[1] = math.nan
    out_rec[2] = math.nan
    out_rec[3] = math.nan


@njit(cache=True)
def steer_baseline(row, gp, out_n):
    """The baseline strategy's heading from the flow sample ``row`` (``row[3:12]`` = A);
    returns ``MODE_BASELINE``. ``out_aim`` and ``out_rec`` are left as cleared."""
    headings.heading(gp.baseline_code, gp.baseline_param, row[3:12], out_n)
    return MODE_BASELINE


@njit(cache=True)
def steer_track(pos, i, m, targets, gp, out_n, out_aim, out_rec):
    """Pursuit of target ``m`` (paper Eq. 6; the tracking mode of predictive control within
    ``r_track``): the heading at the target (with ``gp.track_aim == TRACK_AIM_ABOVE``, while
    within ``r_track``, at the point ``aim_margin`` above it, as an interception faster than
    the drift has it) and, with ``gp.reaim``, its re-aim point; returns ``MODE_TRACK``
    within ``r_track``, else ``MODE_INTERCEPT`` (greedy pursuit of a distant target)."""
    tw, tv = targets[0], targets[1]
    L = gp.box_size
    x = pos[0, i]
    y = pos[1, i]
    z = pos[2, i]
    sx = wrap_coordinate(x, L)
    sy = wrap_coordinate(y, L)
    sz = wrap_coordinate(z, L)
    rx, ry, rz = separation(sx, sy, sz, tw[0, m], tw[1, m], tw[2, m], L, gp.image_dz)
    rn = math.sqrt(rx * rx + ry * ry + rz * rz)
    tracking = rn < gp.r_track
    pz = rz + gp.aim_margin if tracking and gp.track_aim == TRACK_AIM_ABOVE else rz
    pn = math.sqrt(rx * rx + ry * ry + pz * pz)
    if pn > 0.0:
        out_n[0] = rx / pn
        out_n[1] = ry / pn
        out_n[2] = pz / pn
    else:
        headings.heading_up(out_n)
    out_rec[0] = m
    out_rec[1] = rn
    out_rec[2] = rz / rn if rn > 0.0 else 0.0
    if gp.reaim != 0:
        out_aim[0] = 1.0
        out_aim[1] = x + rx
        out_aim[2] = y + ry
        out_aim[3] = z + pz
        out_aim[4] = tv[0, m]
        out_aim[5] = tv[1, m]
        out_aim[6] = tv[2, m]
    return MODE_TRACK if tracking else MODE_INTERCEPT


@njit(cache=True)
def steer_intercept(pos, ubar, i, m, tau, h, targets, gp, out_n, out_rec):
    """Interception of target ``m`` (paper Eq. 8) at time ``tau`` aiming ``h`` above it (as
    :func:`turbnav.swim.interception.intercept` solved them): the heading at the predicted
    meeting point; returns ``MODE_INTERCEPT``."""
    tw, tvb = targets[0], targets[2]
    ub = ubar[:, i]
    L = gp.box_size
    sx = wrap_coordinate(pos[0, i], L)
    sy = wrap_coordinate(pos[1, i], L)
    sz = wrap_coordinate(pos[2, i], L)
    rx, ry, rz = separation(sx, sy, sz, tw[0, m], tw[1, m], tw[2, m], L, gp.image_dz)
    px = rx + (tvb[0, m] - ub[0]) * tau
    py = ry + (tvb[1, m] - ub[1]) * tau
    pz = rz + h + (tvb[2, m] - ub[2]) * tau
    pn = math.sqrt(px * px + py * py + pz * pz)
    out_n[0] = px / pn
    out_n[1] = py / pn
    out_n[2] = pz / pn
    rn = math.sqrt(rx * rx + ry * ry + rz * rz)
    out_rec[0] = m
    out_rec[1] = rn
    out_rec[2] = rz / rn
    out_rec[3] = tau
    return MODE_INTERCEPT


@njit(cache=True)
def evaluate(pos, ubar, i, t, k, targets, cells, lists, gp, scratch, rank, rank_all):
    """The searches and the ranking of :func:`decide` (same arguments) and its choice,
    without a heading: returns ``(choice, m_near, cnt)``.

    ``choice``: :data:`CHOICE_TRACK` (pursue the nearest target ``m_near``), a candidate slot
    ``c >= 0`` (intercept target ``scratch[0][c]``) or :data:`CHOICE_BASELINE`; ``m_near``:
    the nearest target (-1 for none); ``cnt``: the candidates ranked, the ``K`` nearest in
    any order (0 when the choice needed no ranking). For candidate ``c < cnt`` the scratch
    holds its target ``idx[c]``, squared distance ``d2[c]``, separation ``R = cand[0:3, c]``,
    relative drift ``w = cand[3:6, c]``, interception time and aim height ``cand[6:8, c]``
    (:func:`turbnav.swim.interception.intercept_candidates`) and ``J = cand[8, c]`` (paper
    Eq. 9 or 11; ``-inf`` where the rule does not rank it: not reachable, or not within the
    run or the horizon). ``rank_all`` (predictive control): rank the candidates even when
    the choice is made without them (tracking), as an observation of them wants; the
    choice is the same.
    """
    x = pos[0, i]
    y = pos[1, i]
    z = pos[2, i]
    ub = ubar[:, i]
    tw, tv, tvb, tz, t_origin, dt_ctrl = targets
    L = gp.box_size
    sx = wrap_coordinate(x, L)
    sy = wrap_coordinate(y, L)
    sz = wrap_coordinate(z, L)
    # the nearest target decides tracking; the K nearest are needed only when not tracking.
    # With few targets one brute-force distance pass serves both searches.
    # A valid neighbour list answers both searches: its limit bounds every non-member.
    m_near = -1
    K = gp.n_candidates
    idx, d2, counts, cand, dq_all, order, dq_list = scratch
    if dq_list.shape[0] < lists.members.shape[1]:
        dq_list = lists.dist2[i]
    M = tw.shape[1]
    brute = brute_is_faster(M, K if gp.strategy == PRED else 1)
    if brute and dq_all.shape[0] < M:
        raise ValueError("decide: scratch too small for the targets (decision_scratch)")
    dq = dq_all[:M]
    limit = -1.0
    if not brute and gp.strategy == PRED:
        limit = list_limit(lists, i, k, x, y, z, L)
    if brute:
        m_near, _ = target_distances(sx, sy, sz, tw, L, gp.image_dz, dq)
    else:
        if limit > 0.0:
            m_near, q_near = list_distances_to(lists, i, sx, sy, sz, tw, L, gp.image_dz, dq_list)
            if not (q_near <= limit * limit):
                limit = -1.0
        if limit <= 0.0:
            m_near, _ = nearest_kept(
                lists, i, k, x, y, z, sx, sy, sz, tw, L, gp.image_dz, cells, idx, d2
            )
    if m_near < 0:
        return CHOICE_BASELINE, m_near, 0
    clumped = rank > 0 and gp.strategy == PRED
    choice = CHOICE_BASELINE
    decided = False
    m = m_near
    rx, ry, rz = separation(sx, sy, sz, tw[0, m], tw[1, m], tw[2, m], L, gp.image_dz)
    rn = math.sqrt(rx * rx + ry * ry + rz * rz)
    tracking = rn < gp.r_track
    if tracking and gp.track_better != 0 and gp.strategy == PRED and not clumped:
        # track only a target worth following: its predicted displacement over the
        # horizon of J_stay must beat J_stay (else rank the candidates, as beyond
        # r_track)
        if gp.j_kind == J_PRECALC:
            j_track = tz[m, tz.shape[1] - 1] - _target_z_at(tz, m, t, t_origin, dt_ctrl)
        else:
            j_track = tvb[2, m] * (gp.T_p if gp.stay == STAY_HORIZON else gp.T_end - t)
        if not (j_track > j_needed(gp, ub, t)):
            tracking = False
    if tracking and gp.track_aim == TRACK_AIM_BASELINE and rz < 0.0 and not clumped:
        # no downward tracking: a target below is not followed, the baseline is swum
        decided = True
    elif gp.strategy == GREEDY or (tracking and not clumped):
        # greedy pursuit (Eq. 6) and the tracking mode of predictive control
        choice = CHOICE_TRACK
        decided = True
    if decided and not rank_all:
        return choice, m_near, 0
    # interception (Eqs. 7-9 or 11): rank the K nearest
    if brute:
        cnt = select_smallest(dq, order, M, K, idx, d2, counts)
    else:
        # the K nearest in any order (ties in J go to the nearer candidate below)
        cnt = -1
        if limit > 0.0:
            cnt = list_select_from(lists, i, K, idx, d2, counts, dq_list)
            if cnt < K or not (d2[K - 1] <= limit * limit):
                cnt = -1
            else:
                count_list_use(lists, i)
        if cnt < 0:
            cnt = list_search_to(
                lists,
                i,
                k,
                x,
                y,
                z,
                sx,
                sy,
                sz,
                tw,
                L,
                gp.image_dz,
                cells,
                K,
                idx,
                d2,
                counts,
                dq_list,
            )
    v_s = gp.v_s
    best_j = -math.inf
    best_c = -1
    # the candidates' R and w gathered, their interceptions solved in one vector loop
    for c in range(cnt):
        mu = np.uint64(idx[c])  # no negative-index wraparound (search_brute.separation2)
        rx, ry, rz = separation(sx, sy, sz, tw[0, mu], tw[1, mu], tw[2, mu], L, gp.image_dz)
        cand[0, c] = rx
        cand[1, c] = ry
        cand[2, c] = rz
        cand[3, c] = tvb[0, mu] - ub[0]
        cand[4, c] = tvb[1, mu] - ub[1]
        cand[5, c] = tvb[2, mu] - ub[2]
    intercept_candidates(cand, cnt, v_s, gp.aim_margin)
    if cand.shape[0] < CAND_ROWS:
        raise ValueError("decide: scratch too small for the ranking (decision_scratch)")
    cand[8, :cnt] = -math.inf
    for c in range(cnt):
        tau = cand[6, c]
        if not (tau > 0.0 and tau < math.inf):
            continue
        m = idx[c]
        mu = np.uint64(m)
        rz = cand[2, c]
        wz = cand[5, c]
        h = cand[7, c]
        nz = (rz + h + wz * tau) / (v_s * tau)
        if gp.j_kind == J_PRECALC:
            if t + tau > gp.T_end:
                continue
            J = (
                ub[2] * min(tau, gp.T_E)
                + v_s * nz * tau
                + tz[mu, tz.shape[1] - 1]
                - _target_z_at(tz, mu, t + tau, t_origin, dt_ctrl)
            )
        else:
            if tau > gp.T_p:
                continue
            J = (ub[2] + v_s * nz) * tau + tvb[2, m] * (gp.T_p - tau)
        cand[8, c] = J
        if J > best_j or (
            J == best_j and best_c >= 0 and precedes(d2[c], m, d2[best_c], idx[best_c])
        ):
            best_j = J
            best_c = c
    if decided:
        return choice, m_near, cnt
    if clumped and best_c >= 0:
        best_c = _clump_choice(cand, idx, d2, cnt, gp, ub, t, rank)
        if best_c >= 0:
            best_j = cand[8, best_c]
    if best_c >= 0 and best_j > j_needed(gp, ub, t):
        choice = best_c
    return choice, m_near, cnt


@njit(cache=True)
def _clump_choice(cand, idx, d2, cnt, gp, ub, t, rank):
    """The candidate of a clump's pursuer of rank ``rank > 0``: among the candidates whose
    ``J`` (``cand[8]``, ``-inf`` where not reachable) beats ``J_stay`` (with the
    interception margin, :func:`j_needed`), ordered by ``J``
    (best first; ties: the nearer, then the lower index, as the paper's choice), the one at
    position ``rank`` modulo their number; -1 for none. ``cand[9]`` is scratch."""
    j_stay = j_needed(gp, ub, t)
    n_ok = 0
    for c in range(cnt):
        if cand[8, c] > j_stay:
            # insertion into the list cand[9, :n_ok] of candidate numbers, best first
            j = n_ok
            while j > 0:
                p = int(cand[9, j - 1])
                if cand[8, p] > cand[8, c] or (
                    cand[8, p] == cand[8, c] and precedes(d2[p], idx[p], d2[c], idx[c])
                ):
                    break
                cand[9, j] = cand[9, j - 1]
                j -= 1
            cand[9, j] = c
            n_ok += 1
    if n_ok == 0:
        return -1
    return int(cand[9, rank % n_ok])


@njit(cache=True, inline="always")
def j_needed(gp, ub, t):
    """What an interception's ``J`` must exceed: ``J_stay = ubar_z min(T_E, H) + v_s H``
    over the horizon ``H`` of ``gp.stay`` (``T_p`` or ``T - t``), plus ``gp.j_margin H``
    (the remedy "interception margin", 0 in the paper)."""
    horizon = gp.T_p if gp.stay == STAY_HORIZON else gp.T_end - t
    j_stay = ub[2] * min(gp.T_E, horizon) + gp.v_s * horizon
    if gp.j_margin != 0.0:
        j_stay += gp.j_margin * horizon
    return j_stay
