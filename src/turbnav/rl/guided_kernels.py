"""The batch kernels of the guided and swarm learning environments: the workflow's decision
split at the point where a policy chooses.

The workflow's controller (:func:`turbnav.swim.decision.decide`) is
:func:`turbnav.swim.decision.evaluate` (searches, interceptions, ``J``, the rule's choice)
then :func:`turbnav.swim.decision.steer` (the heading of the choice). Here the two halves
run in two kernel calls with the policy between them:

* an *observe* kernel at control time ``t_k``: the flow sample and the smoothed velocity
  (:func:`turbnav.swim.decision.sample_and_smooth`; in the swarm,
  :func:`turbnav.swim.swarm.swarm_roles` and :func:`turbnav.swim.swarm.swarm_targets`
  first), then per swimmer :func:`observe_swimmer`: ``evaluate`` with every candidate
  ranked (``rank_all``), the observation (:mod:`turbnav.rl.guided_features`), the
  candidates kept for the act kernel (target, ``tau``, aim height; nearest first), and the
  rule's own choice as an action (``paper``);
* an *act* kernel: per swimmer the heading of its action (:func:`steer_action`: the
  ``steer_*`` functions of the decision, with the kept candidate's numbers), then the
  interval (:func:`turbnav.swim.stepping.swimmer_interval`; in the swarm
  :func:`turbnav.swim.swarm.swarm_move`, which also updates the smoothed velocities).

So an action equal to ``paper`` swims what ``decide`` swims, bit for bit. Simulation units
inside; the observation's units are applied on the way out (``sc``, :func:`scales`).
Kernel state as in :func:`turbnav.swim.guidance.advance_guided`; kept candidates
``cand_m (N, K)`` int64 (target index into the control time's target arrays, -1 for a slot
that cannot be intercepted), ``cand_tau``, ``cand_h (N, K)``, ``m_near (N,)`` (the nearest
target, -1 for none), ``paper (N,)`` int64. No kernel reduces across swimmers (the swarm's
election is :mod:`turbnav.swim.swarm`'s), so results do not depend on the thread count.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from turbnav.rl.features import OBS_DIM, write_features
from turbnav.rl.guided_features import (
    CAND_DIM,
    HEAD_DIM,
    J_STAY,
    ROLE,
    T_LEFT,
    TRACK,
    TRACKING,
)
from turbnav.swim.decision import (
    CHOICE_TRACK,
    SWIMMER_BLOCK,
    clear_outputs,
    decision_scratch,
    evaluate,
    j_needed,
    sample_and_smooth,
    steer_baseline,
    steer_intercept,
    steer_track,
)
from turbnav.swim.drive import record_guided
from turbnav.swim.modes import ROLE_PURSUER
from turbnav.swim.search_brute import precedes, separation, wrap_coordinate
from turbnav.swim.search_cells import fill_target_cells
from turbnav.swim.stepping import swimmer_interval
from turbnav.swim.swarm import clump_rank

__all__ = [
    "scales",
    "observe_swimmer",
    "observe_target",
    "steer_action",
    "guided_observe",
    "guided_act",
    "swarm_observe",
    "swarm_act",
]


def scales(setup, integral_length: float, t_end: float) -> tuple:
    """``sc``: the observation's scales from a :class:`turbnav.rl.episodes.LocalSetup`, the
    card's integral length L and the episode's end (simulation units): ``(1/u_rms, tau_eta,
    tau_s, theta_c, 1/L, 1/tau_eta, T_end, 1/T)``."""
    return (
        float(setup.u_scale),
        float(setup.a_scale),
        float(setup.tau_s),
        float(setup.theta_c),
        1.0 / float(integral_length),
        1.0 / float(setup.units.tau_eta),
        float(t_end),
        1.0 / float(setup.T),
    )


@njit(cache=True, inline="always")
def _head(row, ubar, i, t, gp, sc, role, obs):
    """The local features and the head of the observation (``tracking`` left to the
    caller)."""
    u_scale, a_scale, tau_s, theta_c, inv_len, _, t_end, inv_T = sc
    write_features(row, u_scale, a_scale, tau_s, theta_c, obs, i)
    ub = ubar[:, i]
    for c in range(3):
        obs[i, OBS_DIM + c] = ub[c] * u_scale
    obs[i, J_STAY] = j_needed(gp, ub, t) * inv_len
    obs[i, T_LEFT] = (t_end - t) * inv_T
    obs[i, ROLE] = role


@njit(cache=True)
def observe_swimmer(
    pos,
    row,
    ubar,
    i,
    t,
    k,
    targets,
    cells,
    lists,
    gp,
    scratch,
    slot,
    sc,
    rank,
    obs,
    cand_m,
    cand_tau,
    cand_h,
    m_near,
    paper,
):
    """Observation row ``obs[i]`` of a pursuing swimmer at time ``t`` (control index ``k``)
    and its kept candidates; ``row[0:12]`` holds its flow sample, ``ubar`` is updated.
    Arguments of :func:`turbnav.swim.decision.evaluate` (``rank``: its clump rank, 0 but
    under de-clumping), ``slot (K,)`` int64 scratch."""
    _head(row, ubar, i, t, gp, sc, 0.0, obs)
    u_scale = sc[0]
    inv_len = sc[4]
    inv_time = sc[5]
    K = gp.n_candidates
    choice, mn, cnt = evaluate(pos, ubar, i, t, k, targets, cells, lists, gp, scratch, rank, True)
    idx, d2, _, cand, _, _, _ = scratch
    tw = targets[0]
    tvb = targets[2]
    tracking = 0.0
    if mn >= 0:
        L = gp.box_size
        rx, ry, rz = separation(
            wrap_coordinate(pos[0, i], L),
            wrap_coordinate(pos[1, i], L),
            wrap_coordinate(pos[2, i], L),
            tw[0, mn],
            tw[1, mn],
            tw[2, mn],
            L,
            gp.image_dz,
        )
        if math.sqrt(rx * rx + ry * ry + rz * rz) < gp.r_track:
            tracking = 1.0
    obs[i, TRACKING] = tracking
    # the candidates nearest first, in the order of every target search (insertion sort:
    # the searches return them in any order)
    for c in range(cnt):
        j = c
        while j > 0 and precedes(d2[c], idx[c], d2[slot[j - 1]], idx[slot[j - 1]]):
            slot[j] = slot[j - 1]
            j -= 1
        slot[j] = c
    act = K + 1
    if choice == CHOICE_TRACK:
        act = TRACK
    for j in range(K):
        o = HEAD_DIM + CAND_DIM * j
        cand_m[i, j] = -1
        if j >= cnt:
            for e in range(CAND_DIM):
                obs[i, o + e] = 0.0
            continue
        c = slot[j]
        m = idx[c]
        for e in range(3):
            obs[i, o + e] = cand[e, c] * inv_len
            obs[i, o + 3 + e] = tvb[e, m] * u_scale
        J = cand[8, c]
        if J > -math.inf:
            obs[i, o + 6] = cand[6, c] * inv_time
            obs[i, o + 7] = J * inv_len
            obs[i, o + 8] = 1.0
            cand_m[i, j] = m
            cand_tau[i, j] = cand[6, c]
            cand_h[i, j] = cand[7, c]
        else:
            obs[i, o + 6] = 0.0
            obs[i, o + 7] = 0.0
            obs[i, o + 8] = 0.0
        if c == choice:
            act = 1 + j
    m_near[i] = mn
    paper[i] = act


@njit(cache=True)
def observe_target(row, ubar, i, t, gp, sc, obs, cand_m, m_near, paper):
    """Observation row of a swarm's target (it swims the baseline): the head with role 1,
    no candidates; its only action is the baseline."""
    _head(row, ubar, i, t, gp, sc, 1.0, obs)
    obs[i, TRACKING] = 0.0
    K = gp.n_candidates
    for e in range(HEAD_DIM, HEAD_DIM + CAND_DIM * K):
        obs[i, e] = 0.0
    for j in range(K):
        cand_m[i, j] = -1
    m_near[i] = -1
    paper[i] = K + 1


@njit(cache=True)
def steer_action(
    a, pos, row, ubar, i, targets, gp, cand_m, cand_tau, cand_h, m_near, out_n, out_aim, out_rec
):
    """The heading of action ``a`` (:mod:`turbnav.rl.guided_features`) of swimmer ``i``
    from its kept candidates, through the decision's ``steer_*`` (outputs as
    :func:`turbnav.swim.decision.decide`'s); returns the mode code. A track without a
    target, or an interception of a slot that cannot be intercepted, swims the baseline."""
    clear_outputs(out_aim, out_rec)
    K = gp.n_candidates
    if a == TRACK:
        if m_near[i] >= 0:
            return steer_track(pos, i, m_near[i], targets, gp, out_n, out_aim, out_rec)
    elif a <= K:
        j = a - 1
        m = cand_m[i, j]
        if m >= 0:
            return steer_intercept(
                pos, ubar, i, m, cand_tau[i, j], cand_h[i, j], targets, gp, out_n, out_rec
            )
    return steer_baseline(row, gp, out_n)


@njit(parallel=True, cache=True, nogil=True)
def guided_observe(
    fb,
    pos,
    t_k,
    k,
    ctrl,
    ubar,
    targets,
    cells,
    lists,
    gp,
    sc,
    obs,
    cand_m,
    cand_tau,
    cand_h,
    m_near,
    paper,
):
    """Guided swimmers at control time ``t_k`` (index ``k``): the targets' cell list
    refilled, then per swimmer the sample and the smoothed velocity (as
    :func:`turbnav.swim.guidance.advance_guided`) and :func:`observe_swimmer`.
    ``targets = (tw, tv, tvb, tz, t_paths, dt_ctrl)`` at this control time."""
    tw = targets[0]
    fill_target_cells(tw, gp.box_size, cells)
    n = pos.shape[1]
    n_blocks = (n + SWIMMER_BLOCK - 1) // SWIMMER_BLOCK
    for block in prange(n_blocks):
        scratch = decision_scratch(gp.n_candidates, tw.shape[1])
        slot = np.empty(max(gp.n_candidates, 1), dtype=np.int64)
        for i in range(block * SWIMMER_BLOCK, min(n, (block + 1) * SWIMMER_BLOCK)):
            row = ctrl[i]
            sample_and_smooth(fb, pos, i, t_k, k, row, ubar, gp.alpha)
            observe_swimmer(
                pos,
                row,
                ubar,
                i,
                t_k,
                k,
                targets,
                cells,
                lists,
                gp,
                scratch,
                slot,
                sc,
                0,
                obs,
                cand_m,
                cand_tau,
                cand_h,
                m_near,
                paper,
            )


@njit(parallel=True, cache=True, nogil=True)
def guided_act(
    fb,
    pos,
    hist,
    n_hist,
    t_k,
    t_k1,
    substeps,
    sampling,
    ctrl,
    hd,
    aim,
    ubar,
    targets,
    gp,
    actions,
    cand_m,
    cand_tau,
    cand_h,
    m_near,
    rec4_all,
    rec,
    swim_dz,
    r_scale,
    reward,
):
    """Guided swimmers' actions at ``t_k`` (after :func:`guided_observe` there): heading
    (:func:`steer_action`), record row 0 of ``rec`` (:data:`turbnav.swim.drive.GUIDED_RECORD`,
    as ``advance_guided`` records), the interval to ``t_k1`` on the window ``fb``, and
    ``reward[i] = (z(t_k1) - z(t_k) - swim_dz) r_scale``."""
    for i in prange(pos.shape[1]):
        row = ctrl[i]
        nb = row[12:15]
        rec4 = rec4_all[i]
        mode = steer_action(
            actions[i],
            pos,
            row,
            ubar,
            i,
            targets,
            gp,
            cand_m,
            cand_tau,
            cand_h,
            m_near,
            nb,
            aim[i],
            rec4,
        )
        hd[0, i] = nb[0]
        hd[1, i] = nb[1]
        hd[2, i] = nb[2]
        record_guided(i, 0, pos, row, gp.v_s, nb, mode, rec4, ubar[:, i], rec)
        z0 = pos[2, i]
        swimmer_interval(
            fb, pos, hist, n_hist, i, t_k, t_k1, substeps, gp.v_s, hd, aim, sampling, ctrl
        )
        reward[i] = (pos[2, i] - z0 - swim_dz) * r_scale


@njit(parallel=True, cache=True, nogil=True)
def swarm_observe(
    pos,
    t_k,
    k,
    ctrl,
    ubar,
    role,
    targets,
    cells,
    lists,
    gp,
    sc,
    pw,
    pidx,
    pcells,
    n_p,
    obs,
    cand_m,
    cand_tau,
    cand_h,
    m_near,
    paper,
):
    """A swarm's swimmers at control time ``t_k`` after :func:`turbnav.swim.swarm.swarm_roles`
    and :func:`turbnav.swim.swarm.swarm_targets` (``targets``: the current targets,
    compacted; ``pw``, ``pidx``, ``pcells``, ``n_p``: the pursuers for de-clumping):
    :func:`observe_swimmer` for a pursuer (with its clump rank, as
    :func:`turbnav.swim.swarm.advance_swarm` passes it to ``decide``), :func:`observe_target`
    for a target."""
    n = pos.shape[1]
    n_blocks = (n + SWIMMER_BLOCK - 1) // SWIMMER_BLOCK
    m = targets[0].shape[1]
    for block in prange(n_blocks):
        scratch = decision_scratch(gp.n_candidates, m)
        slot = np.empty(max(gp.n_candidates, 1), dtype=np.int64)
        for i in range(block * SWIMMER_BLOCK, min(n, (block + 1) * SWIMMER_BLOCK)):
            row = ctrl[i]
            if role[i] == ROLE_PURSUER:
                rank = clump_rank(i, gp, pw, pidx, n_p, pcells)
                observe_swimmer(
                    pos,
                    row,
                    ubar,
                    i,
                    t_k,
                    k,
                    targets,
                    cells,
                    lists,
                    gp,
                    scratch,
                    slot,
                    sc,
                    rank,
                    obs,
                    cand_m,
                    cand_tau,
                    cand_h,
                    m_near,
                    paper,
                )
            else:
                observe_target(row, ubar, i, t_k, gp, sc, obs, cand_m, m_near, paper)


@njit(parallel=True, cache=True, nogil=True)
def swarm_act(
    pos,
    ctrl,
    hd,
    aim,
    ubar,
    role,
    targets,
    tmap,
    gp,
    actions,
    cand_m,
    cand_tau,
    cand_h,
    m_near,
    mode_all,
    rec4_all,
):
    """The pursuers' actions (:func:`steer_action`; a target's action is ignored, its
    baseline heading set by :func:`turbnav.swim.swarm.swarm_roles`): heading ``hd``, mode
    and record of the decision (target as a swimmer index), as the decisions of
    :func:`turbnav.swim.swarm.advance_swarm` write them; :func:`turbnav.swim.swarm.swarm_move`
    follows."""
    for i in prange(pos.shape[1]):
        if role[i] == ROLE_PURSUER:
            row = ctrl[i]
            nb = row[12:15]
            rec4 = rec4_all[i]
            mode_all[i] = steer_action(
                actions[i],
                pos,
                row,
                ubar,
                i,
                targets,
                gp,
                cand_m,
                cand_tau,
                cand_h,
                m_near,
                nb,
                aim[i],
                rec4,
            )
            if rec4[0] >= 0:
                rec4[0] = tmap[int(rec4[0])]
            for c in range(3):
                hd[c, i] = nb[c]
