"""Values of the guided and swarm decisions against a plain-Python reference of the paper.

The reference (:func:`ref_intercept`, :func:`ref_decide`) is written from the paper's
equations only (Sec. III-IV: greedy pursuit Eq. 6, interception Eq. 8 with the aim margin,
the rankings Eq. 9 and Eq. 11, J_stay), with plain floats, ``np.interp`` and a brute-force
periodic search; it shares no code with :mod:`turbnav.swim.decision`. The tests feed it the
inputs that the kernels saw (for whole runs: the recorded positions, with the flow, the
smoothed velocities and the roles recomputed here) and compare every decision's mode,
target, heading and interception time. Each test also shows that it can fail: a reference
with one ingredient left out (no aim margin, J_i without the ``min(tau, T_E)`` cap, the
target's ``z(t + tau)`` without interpolation, ``vbar`` without the ``v_s n`` term) is
contradicted by the same records. Hand-worked cases pin the same ingredients on numbers
that can be checked with a pencil.
"""

import math

import numpy as np
import pytest

from periodic_reference import brute_separation

from turbnav.flows.analytic import random_modes
from turbnav.flows.fields import ModeFlow
from turbnav.swim import guidance as G
from turbnav.swim import headings as S
from turbnav.swim import search_cells as SC
from turbnav.swim import search_lists as SL
from turbnav.swim.decision import decide, decision_scratch
from turbnav.swim.guided_params import GuidedParams
from turbnav.swim.interception import intercept
from turbnav.swim.modes import (
    GREEDY,
    J_PRECALC,
    J_SWARM,
    MODE_BASELINE,
    MODE_INTERCEPT,
    MODE_TRACK,
    PRED,
    ROLE_TARGET,
    STAY_HORIZON,
    STAY_REMAINING,
)
from turbnav.swim.swarm import simulate_swarm

L = 2 * np.pi
Z = np.array([0.0, 0.0, 1.0])


# ---------------------------------------------------------------------------------------
# the plain-Python reference
# ---------------------------------------------------------------------------------------


def ref_intercept(R, w, v_s, h_max):
    """Eq. 8: the first time ``tau > 0`` with ``|R + h z + w tau| = v_s tau``, at the
    highest aim height ``h`` in ``[0, h_max]`` that can be reached; ``(inf, 0)`` if none.

    ``(|w|^2 - v_s^2) tau^2 + 2 (P.w) tau + |P|^2 = 0`` for the aim point ``P = R + h z``.
    A swimmer faster than the drift reaches every point (one positive root). Otherwise a
    point is reached where both roots are real and positive; the reachable heights end
    where the discriminant, a quadratic in ``h``, vanishes (a double root ``-P.w / a``)."""
    R = np.asarray(R, float)
    w = np.asarray(w, float)
    a = float(w @ w) - v_s * v_s

    def first_time(h):
        P = R + h * Z
        b = float(P @ w)
        c = float(P @ P)
        if c <= 0.0:
            return math.inf
        if a < 0.0:
            return (-b - math.sqrt(b * b - a * c)) / a
        disc = b * b - a * c
        if b >= 0.0 or disc < 0.0:
            return math.inf
        return (-b - math.sqrt(disc)) / a if a > 0.0 else -c / (2.0 * b)

    tau = first_time(h_max)
    if a < 0.0 or math.isfinite(tau):
        return tau, h_max
    # the discriminant D(h) = (P.w)^2 - a |P|^2, a quadratic in h: its coefficients from
    # its values at h = 0, 1, 2, its real roots in [0, h_max], highest first
    d0, d1, d2 = (
        (float((R + h * Z) @ w) ** 2 - a * float((R + h * Z) @ (R + h * Z))) for h in (0, 1, 2)
    )
    q2 = 0.5 * (d2 - 2.0 * d1 + d0)
    q1 = d1 - d0 - q2
    if abs(q2) < 1e-12 * (abs(q1) + abs(d0)):
        roots = [-d0 / q1] if q1 != 0.0 else []
    else:
        disc = q1 * q1 - 4.0 * q2 * d0
        roots = [] if disc < 0.0 else [(-q1 + sg * math.sqrt(disc)) / (2.0 * q2) for sg in (1, -1)]
    for h in sorted((r for r in roots if 0.0 <= r <= h_max), reverse=True):
        b = float((R + h * Z) @ w)
        if b < 0.0 and a > 0.0:
            return -b / a, h
    return math.inf, 0.0


def periodic_separations(x, tw, L, image_dz):
    """``R (3, M)`` from ``x`` to every target: per component the nearest of the images
    within three boxes, then the image one box below where ``R_z > image_dz`` (as
    :func:`periodic_reference.brute_separation`, for all targets at once)."""
    d = np.asarray(tw, float) - np.asarray(x, float)[:, None]
    images = d[..., None] + L * (np.arange(-3, 4) - np.round(d / L)[..., None])
    R = np.take_along_axis(images, np.argmin(np.abs(images), axis=-1)[..., None], -1)[..., 0]
    R[2] = np.where(R[2] > image_dz, R[2] - L, R[2])
    return R


def ref_decide(x, ub, tw, tvb, p, t, paths=None, cap=True, interp=True, margin=True):
    """The guided decision of one swimmer (paper Eqs. 6-11), plain Python.

    ``x`` position, ``ub`` its smoothed flow velocity; ``tw (3, M)`` the targets' positions
    and ``tvb (3, M)`` their smoothed velocities; ``p`` a dict of the parameters
    (``strategy, v_s, L, r_track, image_dz, h_max, K, T_E, T_end, j_kind, T_p, stay``);
    ``paths = (times, z (n_t, M))`` the precalculated targets' z paths (Eq. 9). ``cap``,
    ``interp`` and ``margin`` off leave out one ingredient each (the tests' negative
    controls). Returns ``dict(mode, target, n, tau, gap)``: ``gap`` is how far the choice is
    from a tie (best J against the runner-up or J_stay), inf where no ranking was made."""
    x = np.asarray(x, float)
    ub = np.asarray(ub, float)
    v_s = p["v_s"]
    M = tw.shape[1]
    R = list(periodic_separations(x, tw, p["L"], p["image_dz"]).T)
    d2 = [float(r @ r) for r in R]
    order = sorted(range(M), key=lambda m: (d2[m], m))
    near = order[0]
    rn = math.sqrt(d2[near])
    if p["strategy"] == GREEDY or rn < p["r_track"]:
        mode = MODE_TRACK if rn < p["r_track"] else MODE_INTERCEPT
        return dict(mode=mode, target=near, n=R[near] / rn, tau=math.nan, gap=math.inf)
    h_max = p["h_max"] if margin else 0.0
    ranked = []
    for m in order[: p["K"]]:
        w = tvb[:, m] - ub
        tau, h = ref_intercept(R[m], w, v_s, h_max)
        if not (0.0 < tau < math.inf):
            continue
        P = R[m] + h * Z + w * tau  # the point the swimmer swims to, v_s tau away
        nz = P[2] / (v_s * tau)
        if p["j_kind"] == J_PRECALC:
            if t + tau > p["T_end"]:
                continue
            times, z = paths
            if interp:
                z_then = np.interp(t + tau, times, z[:, m])
            else:
                z_then = z[
                    min(int(math.floor((t + tau) / (times[1] - times[0]))), len(times) - 1), m
                ]
            drift = ub[2] * (min(tau, p["T_E"]) if cap else tau)
            J = drift + v_s * nz * tau + np.interp(p["T_end"], times, z[:, m]) - z_then
        else:
            if tau > p["T_p"]:
                continue
            J = (ub[2] + v_s * nz) * tau + tvb[2, m] * (p["T_p"] - tau)
        ranked.append((J, m, tau, P / (v_s * tau)))
    horizon = p["T_p"] if p["stay"] == STAY_HORIZON else p["T_end"] - t
    j_stay = ub[2] * min(p["T_E"], horizon) + v_s * horizon
    if not ranked:
        return dict(mode=MODE_BASELINE, target=-1, n=None, tau=math.nan, gap=math.inf)
    ranked.sort(key=lambda r: -r[0])
    J, m, tau, n = ranked[0]
    rival = max(j_stay, ranked[1][0]) if len(ranked) > 1 and J > j_stay else j_stay
    gap = abs(J - rival)
    if J > j_stay:
        return dict(mode=MODE_INTERCEPT, target=m, n=n, tau=tau, gap=gap)
    return dict(mode=MODE_BASELINE, target=-1, n=None, tau=math.nan, gap=gap)


def kernel_params(
    strategy=PRED,
    v_s=1.0,
    box=100.0,
    r_track=0.1,
    image_dz=math.inf,
    h_max=0.0,
    K=50,
    T_E=2.0,
    T_end=10.0,
    j_kind=J_PRECALC,
    T_p=math.inf,
    stay=STAY_REMAINING,
):
    """The kernels' parameters, built as the runs build them (``GuidedParams.kernel_params``)."""
    gp = GuidedParams(
        r_track=r_track, image_dz=image_dz, aim_margin=h_max, smoothing_time=0.0, n_candidates=K
    )
    return gp.kernel_params(
        strategy, v_s, box, 0.1, T_E, T_end, S.UP, 0.0, j_kind=j_kind, T_p=T_p, stay=stay
    )


def ref_params(gp):
    """The reference's parameter dict from the kernels' parameters."""
    return dict(
        strategy=gp.strategy,
        v_s=gp.v_s,
        L=gp.box_size,
        r_track=gp.r_track,
        image_dz=gp.image_dz,
        h_max=gp.aim_margin,
        K=gp.n_candidates,
        T_E=gp.T_E,
        T_end=gp.T_end,
        j_kind=gp.j_kind,
        T_p=gp.T_p,
        stay=gp.stay,
    )


def kernel_decide(gp, x, ub, tw, tvb, t=0.0, tz=None, dt=0.1):
    """:func:`decide` for one swimmer; ``tz (n_t, M)`` time-major. Returns ``(mode, n, rec)``."""
    M = tw.shape[1]
    tzk = np.zeros((M, 2)) if tz is None else np.ascontiguousarray(np.asarray(tz, float).T)
    tw = np.ascontiguousarray(tw - gp.box_size * np.floor(tw / gp.box_size))
    tvb = np.ascontiguousarray(tvb, dtype=float)
    cells = SC.target_cells(M, gp.box_size)
    SC.fill_target_cells(tw, gp.box_size, cells)
    n = np.zeros(3)
    aim = np.zeros(7)
    rec = np.zeros(4)
    mode = decide(
        np.asarray(x, float).reshape(3, 1),
        np.zeros(15),
        np.asarray(ub, float).reshape(3, 1),
        0,
        t,
        int(round(t / dt)),
        (tw, tvb, tvb, tzk, 0.0, dt),
        cells,
        SL.no_neighbour_lists(1),
        gp,
        decision_scratch(gp.n_candidates, M),
        n,
        aim,
        rec,
    )
    return mode, n, rec


def mode_flow_u(modes, t, pos):
    """u (3, N) of a mode flow at positions ``pos (3, N)``: the sum of the modes, numpy."""
    k, a, b, w = modes[:, 0:3], modes[:, 3:6], modes[:, 6:9], modes[:, 9]
    ph = k @ pos - w[:, None] * t
    return a.T @ np.cos(ph) + b.T @ np.sin(ph)


def elect_ref(ubz, n_target):
    """The ``n_target`` highest smoothed u_z (ties: the lower index)."""
    return sorted(range(ubz.size), key=lambda i: (-ubz[i], i))[:n_target]


# ---------------------------------------------------------------------------------------
# hand-worked cases
# ---------------------------------------------------------------------------------------


def test_interception_with_an_aim_margin_hand_worked():
    # a resting target 3 away horizontally, v_s = 1, margin 4: the aim point (3, 0, 4) is
    # 5 away, reached at tau = 5, heading (0.6, 0, 0.8)
    assert intercept(3.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 4.0) == (pytest.approx(5.0), 4.0)
    assert ref_intercept([3, 0, 0], [0, 0, 0], 1.0, 4.0) == (pytest.approx(5.0), 4.0)
    # a target sinking at 0.5 from 3 ahead, v_s = 1, margin 1: |(3, 0, 1 - 0.5 tau)| = tau,
    # 10 - tau + 0.25 tau^2 = tau^2, tau = (-2 + sqrt(4 + 120)) / 3
    tau, h = intercept(3.0, 0.0, 0.0, 0.0, 0.0, -0.5, 1.0, 1.0)
    assert h == 1.0 and tau == pytest.approx((-2 + math.sqrt(124)) / 3, rel=1e-12)
    # a target 3 below and 0.5 aside rising at 2, v_s = 1, margin 2.5: with P = R + h z,
    # (P.w)^2 - (|w|^2 - v_s^2) |P|^2 = (h - 3)^2 - 0.75 must be >= 0, so the highest
    # reachable aim height is h = 3 - sqrt(3)/2, where the two interception times merge
    # at tau = -P.w / 3 = sqrt(3)/3
    tau, h = intercept(0.5, 0.0, -3.0, 0.0, 0.0, 2.0, 1.0, 2.5)
    assert h == pytest.approx(3 - math.sqrt(3) / 2, rel=1e-12)
    assert tau == pytest.approx(math.sqrt(3) / 3, rel=1e-7)
    rtau, rh = ref_intercept([0.5, 0.0, -3.0], [0.0, 0.0, 2.0], 1.0, 2.5)
    assert (rtau, rh) == (pytest.approx(tau, rel=1e-7), pytest.approx(h, rel=1e-12))
    # with margin 2 the aim point 1 above the target is reachable: h = h_max
    assert intercept(0.5, 0.0, -3.0, 0.0, 0.0, 2.0, 1.0, 2.0)[1] == 2.0


def _flat_then_rising(t0, rate, T_end=10.0, dt=0.1):
    """z path of a target that rests at z = 50 until ``t0``, then rises at ``rate``."""
    times = np.arange(int(round(T_end / dt)) + 1) * dt
    return times, (50.0 + rate * np.clip(times - t0, 0.0, None))[:, None]


def test_decide_aims_above_the_target_by_the_margin():
    """Margin 4 on a resting target 3 away: tau = 5, heading (0.6, 0, 0.8); without the
    margin the same target would be intercepted at tau = 3, heading (1, 0, 0)."""
    x = np.array([50.0, 50.0, 50.0])
    tw = np.array([[53.0], [50.0], [50.0]])
    # at rest until t = 5, rising at 2.2 after: J = v_s n_z tau + z(T) - z(tau)
    #   = 4 + 11 = 15 > J_stay = v_s T = 10 (margin 0: J = 0 + 11 > 10 at tau = 3)
    times, tz = _flat_then_rising(5.0, 2.2)
    gp = kernel_params(h_max=4.0, T_E=2.0)
    mode, n, rec = kernel_decide(gp, x, [0, 0, 0], tw, np.zeros((3, 1)), tz=tz)
    assert mode == MODE_INTERCEPT and rec[0] == 0
    assert rec[3] == pytest.approx(5.0, rel=1e-12)
    assert n == pytest.approx([0.6, 0.0, 0.8], abs=1e-12)
    ref = ref_decide(x, [0, 0, 0], tw, np.zeros((3, 1)), ref_params(gp), 0.0, (times, tz))
    assert ref["tau"] == pytest.approx(5.0) and ref["n"] == pytest.approx([0.6, 0, 0.8])


def test_decide_caps_the_drift_term_at_T_E():
    """J_i = ubar_z min(tau, T_E) + v_s n_z tau + z(T) - z(t + tau) (Eq. 9): with the cap
    the interception does not pay, without it it would.

    ubar = (0, 0, 0.5), a resting target 3 away, v_s = 1, margin 0: w = (0, 0, -0.5),
    tau = sqrt(12) = 3.46; v_s n_z tau = w_z tau = -1.73. The target rises at 1.85 from
    t = 4: z(T) - z(tau) = 11.1. Capped (T_E = 1): J = 0.5 - 1.73 + 11.1 = 9.87; uncapped
    J = 1.73 - 1.73 + 11.1 = 11.1; J_stay = 0.5 min(T_E, 10) + 10 = 10.5."""
    x = np.array([50.0, 50.0, 50.0])
    tw = np.array([[53.0], [50.0], [50.0]])
    times, tz = _flat_then_rising(4.0, 1.85)
    gp = kernel_params(T_E=1.0)
    tau = math.sqrt(12.0)
    capped = 0.5 * 1.0 - 0.5 * tau + 1.85 * 6.0
    uncapped = 0.5 * tau - 0.5 * tau + 1.85 * 6.0
    j_stay = 0.5 * 1.0 + 10.0
    assert capped < j_stay - 0.5 and uncapped > j_stay + 0.5
    mode, n, rec = kernel_decide(gp, x, [0, 0, 0.5], tw, np.zeros((3, 1)), tz=tz)
    assert mode == MODE_BASELINE and rec[0] == -1 and n == pytest.approx([0, 0, 1])
    p = ref_params(gp)
    assert ref_decide(x, [0, 0, 0.5], tw, np.zeros((3, 1)), p, 0.0, (times, tz))["mode"] == (
        MODE_BASELINE
    )
    no_cap = ref_decide(x, [0, 0, 0.5], tw, np.zeros((3, 1)), p, 0.0, (times, tz), cap=False)
    assert no_cap["mode"] == MODE_INTERCEPT


def test_decide_interpolates_the_target_path_between_control_times():
    """z(t + tau) is linear between the control times of the target's path: a resting
    target 3.5 away (v_s = 1, tau = 3.5) on a path sampled every dt = 1 that rises at 1.48
    from t = 3: z(3.5) = 50.74, z(10) = 60.36, J = 9.62 < J_stay = 10 (baseline); the
    sample at t = 3 (z = 50) would give J = 10.36 (intercept)."""
    x = np.array([50.0, 50.0, 50.0])
    tw = np.array([[53.5], [50.0], [50.0]])
    times, tz = _flat_then_rising(3.0, 1.48, dt=1.0)
    gp = kernel_params(T_E=2.0)
    assert 1.48 * 6.5 < 10.0 - 0.3 and 1.48 * 7.0 > 10.0 + 0.3
    mode, _, rec = kernel_decide(gp, x, [0, 0, 0], tw, np.zeros((3, 1)), tz=tz, dt=1.0)
    assert mode == MODE_BASELINE and rec[0] == -1
    p = ref_params(gp)
    assert ref_decide(x, [0, 0, 0], tw, np.zeros((3, 1)), p, 0.0, (times, tz))["mode"] == (
        MODE_BASELINE
    )
    floor = ref_decide(x, [0, 0, 0], tw, np.zeros((3, 1)), p, 0.0, (times, tz), interp=False)
    assert floor["mode"] == MODE_INTERCEPT
    # a steeper rise (1.6: J = 10.4 > 10) pays, with the interpolated z as well
    times, tz = _flat_then_rising(3.0, 1.6, dt=1.0)
    mode, _, rec = kernel_decide(gp, x, [0, 0, 0], tw, np.zeros((3, 1)), tz=tz, dt=1.0)
    assert mode == MODE_INTERCEPT and rec[3] == pytest.approx(3.5, rel=1e-12)


# ---------------------------------------------------------------------------------------
# random decisions against the reference
# ---------------------------------------------------------------------------------------


def _random_case(rng):
    """One decision: 12 targets in a box of 4 with random smoothed velocities and wiggly z
    paths (sampled every 0.25, so that t + tau falls between samples), a swimmer, and
    random parameters (margin, T_E below typical interception times, either ranking)."""
    box, M, dt = 4.0, 12, 0.25
    k = int(rng.integers(0, 8))
    t = k * dt
    n_t = k + int(rng.integers(6, 17)) + 1  # the path ends at T, a control time
    times = np.arange(n_t) * dt
    T_end = times[-1]
    rise = rng.uniform(0.0, 3.0, M) * dt  # some targets rise faster than the swimmer
    z = np.cumsum(rng.normal(rise, 0.8, (times.size, M)), axis=0) + rng.uniform(0, box, M)
    strategy = GREEDY if rng.uniform() < 0.1 else PRED
    j_kind = J_SWARM if rng.uniform() < 0.4 else J_PRECALC
    gp = kernel_params(
        strategy=strategy,
        v_s=rng.uniform(0.5, 2.0),
        box=box,
        r_track=rng.uniform(0.05, 0.4),
        image_dz=math.inf if rng.uniform() < 0.7 else 0.6 * box,
        h_max=rng.uniform(0.05, 0.6),
        K=int(rng.choice([3, 6, M])),
        T_E=rng.uniform(0.1, 0.6),
        T_end=T_end,
        j_kind=j_kind,
        T_p=rng.uniform(0.5, 2.5) if j_kind == J_SWARM else math.inf,
        stay=STAY_HORIZON if j_kind == J_SWARM else STAY_REMAINING,
    )
    tw = rng.uniform(0, box, (3, M))
    tvb = rng.normal(0.0, 0.6, (3, M))
    tvb[2] += 0.4
    x = rng.uniform(0, box, 3)
    if rng.uniform() < 0.2:  # near a target: tracking
        x = tw[:, 0] + rng.normal(0.0, 0.2, 3)
    ub = rng.normal(0.0, 0.6, 3)
    return gp, x, ub, tw, tvb, t, times, z


def test_decide_equals_the_reference_decision_on_random_cases():
    """800 decisions (greedy and predictive, both rankings, margins, the cap binding,
    t + tau between path samples): the kernel's mode, target, heading and tau are the
    reference's; the reference without the margin, the cap or the interpolation differs
    from the kernel in many of them."""
    rng = np.random.default_rng(24)
    n_cases = 800
    compared = 0
    wrong = {"margin": 0, "cap": 0, "interp": 0}
    modes = []
    for _ in range(n_cases):
        gp, x, ub, tw, tvb, t, times, z = _random_case(rng)
        p = ref_params(gp)
        sep = periodic_separations(x, tw, gp.box_size, gp.image_dz)
        for m in range(3):
            assert np.array_equal(sep[:, m], brute_separation(x, tw[:, m], p["L"], p["image_dz"]))
        ref = ref_decide(x, ub, tw, tvb, p, t, (times, z))
        if ref["gap"] < 1e-9:
            continue  # a tie: either answer is right
        compared += 1
        mode, n, rec = kernel_decide(gp, x, ub, tw, tvb, t=t, tz=z, dt=0.25)
        modes.append(mode)
        assert mode == ref["mode"], (mode, ref)
        assert rec[0] == ref["target"]
        # where the highest reachable aim point is a double root in tau (the discriminant
        # vanishes), round-off of order eps in it moves tau by sqrt(eps): 1e-6, not 1e-12
        if ref["n"] is not None:
            assert n == pytest.approx(ref["n"], abs=1e-6)
        if mode == MODE_INTERCEPT and gp.strategy == PRED:
            assert rec[3] == pytest.approx(ref["tau"], rel=1e-6)
        else:
            assert math.isnan(rec[3])
        for what in wrong:
            alt = ref_decide(x, ub, tw, tvb, p, t, (times, z), **{what: False})
            if (
                alt["mode"] != mode
                or alt["target"] != rec[0]
                or (alt["n"] is not None and not np.allclose(alt["n"], n, atol=1e-6))
            ):
                wrong[what] += 1
    assert compared >= n_cases - 10
    modes = np.array(modes)
    for m in (MODE_TRACK, MODE_INTERCEPT, MODE_BASELINE):
        assert (modes == m).sum() >= 30, (m, np.bincount(modes))
    # each ingredient decides a good part of the cases
    print(np.bincount(modes), wrong)
    assert min(wrong.values()) >= 15, wrong


# ---------------------------------------------------------------------------------------
# the re-aimed tracking heading follows the moving target
# ---------------------------------------------------------------------------------------


@pytest.mark.parametrize("sampling", ["every_step", "paper"])
def test_greedy_reaims_at_the_moving_target_between_control_times(sampling):
    """In a zero flow a greedy swimmer re-aimed at every integration step swims the
    pursuit curve of the extrapolated target x_m(t_k) + v_m (t - t_k): recomputed here
    step by step from each recorded position (exact for targets on straight lines). An aim
    point frozen at x_m(t_k) would end up 5e-4 to 0.04 away."""
    T, dt, substeps, v_s = 1.0, 0.1, 5, 1.0
    times = np.arange(11) * dt
    start = np.array([[3.0, 2.0], [3.0, 4.0], [3.0, 3.5]])
    v = np.array([[0.9, -0.4], [0.3, 0.0], [0.2, 0.6]])
    tpos = start[None] + times[:, None, None] * v[None]
    tg = G.TargetPaths(times=times, pos=tpos, vel=np.repeat(v[None], times.size, axis=0))
    pos0 = np.array([[2.2, 2.9, 1.5], [3.1, 3.3, 4.4], [3.0, 2.8, 3.6]])
    params = GuidedParams(
        r_track=0.3, image_dz=math.inf, aim_margin=0.1, smoothing_time=0.2, reaim=True
    )
    res = G.simulate_guided(
        ModeFlow(np.zeros((0, 10)), L),
        pos0,
        v_s,
        T,
        dt,
        tg,
        params,
        GREEDY,
        T_E=1.0,
        baseline_code=S.UP,
        baseline_param=0.0,
        substeps=substeps,
        sampling=sampling,
        t_start=0.0,
    )
    pos = res["pos"]
    h = dt / substeps
    frozen_miss = []
    for k in range(times.size - 1):
        for i in range(pos0.shape[1]):
            x = pos[k, :, i].copy()
            d = [np.linalg.norm(tpos[k, :, m] - x) for m in range(2)]
            m = int(np.argmin(d))
            assert res["target"][k, i] == m
            y = x.copy()
            for j in range(substeps):
                aim = tpos[k, :, m] + v[:, m] * (j * h)
                x = x + h * v_s * (aim - x) / np.linalg.norm(aim - x)
                aim_frozen = tpos[k, :, m]
                y = y + h * v_s * (aim_frozen - y) / np.linalg.norm(aim_frozen - y)
            assert pos[k + 1, :, i] == pytest.approx(x, abs=1e-12), (k, i)
            frozen_miss.append(np.linalg.norm(y - x))
    assert min(frozen_miss) > 1e-4, min(frozen_miss)


# ---------------------------------------------------------------------------------------
# whole runs: every recorded decision against the reference
# ---------------------------------------------------------------------------------------


def _check_recorded(res, k, i, ref, swimmer_of=None, tau_rel=1e-5):
    """The decision recorded for swimmer ``i`` at control time ``k`` is ``ref``'s (the record
    is float32: headings to 1e-6, tau to ``tau_rel``)."""
    assert res["mode"][k, i] == ref["mode"], (k, i, ref)
    want = ref["target"]
    if swimmer_of is not None and want >= 0:
        want = swimmer_of[want]
    assert res["target"][k, i] == want, (k, i)
    if ref["n"] is not None:
        assert res["n"][k, :, i] == pytest.approx(ref["n"], abs=2e-6), (k, i)
    if ref["mode"] == MODE_INTERCEPT:
        assert res["tau"][k, i] == pytest.approx(ref["tau"], rel=tau_rel), (k, i)


def _swarm_setup():
    # a strong flow, so that interceptions pay (about one pursuer decision in eight)
    flow = ModeFlow(random_modes(24, 3, seed=3, amplitude=2.0, omega=1.0), L)
    pos0 = np.random.default_rng(7).uniform(0, L, (3, 64))
    params = GuidedParams(
        r_track=0.15,
        image_dz=math.inf,
        aim_margin=0.2,
        smoothing_time=0.3,
        n_candidates=16,
        reaim=True,
    )
    return flow, pos0, params


def _swarm_reference(flow, res, params, v_s, p_target, T_p, T_E, dt, targets_swim, pursuers_swim):
    """Replay the swarm's decisions from its recorded positions (paper Sec. IV): u from the
    modes, ubar and the election, the targets' heading (UP here) and the smoothed swimmer
    velocities vbar = smooth(u + v_s n); ``targets_swim`` / ``pursuers_swim`` False leave
    the v_s n term out of vbar for that role (negative controls). Yields ``(k, i, ref,
    tmap)`` for every pursuer decision."""
    pos = res["pos"]
    n_rec, _, N = pos.shape
    alpha = -math.expm1(-dt / params.smoothing_time)
    n_target = res["n_target"]
    p = dict(
        strategy=PRED,
        v_s=v_s,
        L=L,
        r_track=params.r_track,
        image_dz=params.image_dz,
        h_max=params.aim_margin,
        K=params.n_candidates,
        T_E=T_E,
        T_end=res["times"][-1],
        j_kind=J_SWARM,
        T_p=T_p,
        stay=STAY_HORIZON,
    )
    ubar = np.zeros((3, N))
    vbar = np.zeros((3, N))
    for k in range(n_rec):
        t = res["times"][k]
        u = mode_flow_u(flow.modes, t, pos[k])
        ubar = u.copy() if k == 0 else ubar + alpha * (u - ubar)
        tmap = sorted(elect_ref(ubar[2], n_target))  # compacted in swimmer order
        is_target = np.zeros(N, bool)
        is_target[tmap] = True
        heading = np.zeros((3, N))
        heading[2, is_target] = 1.0
        tw = np.ascontiguousarray(pos[k][:, tmap])
        swim_t = v_s * heading[:, is_target] if targets_swim else 0.0
        v_t = u[:, is_target] + swim_t
        vbar[:, is_target] = (
            v_t if k == 0 else vbar[:, is_target] + alpha * (v_t - vbar[:, is_target])
        )
        tvb = vbar[:, tmap]
        for i in np.flatnonzero(~is_target):
            ref = ref_decide(pos[k][:, i], ubar[:, i], tw, tvb, p, t)
            heading[:, i] = Z if ref["n"] is None else ref["n"]
            yield k, i, ref, tmap, is_target
        pur = ~is_target
        swim_p = v_s * heading[:, pur] if pursuers_swim else 0.0
        v_p = u[:, pur] + swim_p
        vbar[:, pur] = v_p if k == 0 else vbar[:, pur] + alpha * (v_p - vbar[:, pur])


def _disagrees(res, k, i, ref, tmap):
    want = tmap[ref["target"]] if ref["target"] >= 0 else -1
    if res["mode"][k, i] != ref["mode"] or res["target"][k, i] != want:
        return True
    if ref["mode"] == MODE_INTERCEPT:
        return not math.isclose(res["tau"][k, i], ref["tau"], rel_tol=1e-4)
    return False


def test_swarm_decisions_equal_the_reference_replay():
    """64 swimmers, half of them targets (UP), 13 control times: every pursuer decision
    recorded by :func:`simulate_swarm` (mode, target, heading, tau) is the reference's,
    replayed from the recorded positions with the targets' vbar = smooth(u + v_s n), the
    pursuers' too (it matters once they are elected). Replays without the v_s n term in
    the targets' or the pursuers' vbar are contradicted by the record."""
    flow, pos0, params = _swarm_setup()
    v_s, p_target, T_p, T_E, dt = 1.0, 0.5, 1.5, 0.6, 0.05
    res = simulate_swarm(
        flow,
        pos0,
        v_s,
        0.6,
        dt,
        params,
        p_target,
        T_p,
        T_E,
        S.UP,
        0.0,
        substeps=4,
        t_start=0.0,
    )
    args = (flow, res, params, v_s, p_target, T_p, T_E, dt)
    n_compared = n_tie = 0
    modes = []
    for k, i, ref, tmap, is_target in _swarm_reference(*args, True, True):
        assert np.array_equal(res["role"][k] == ROLE_TARGET, is_target), k
        if ref["gap"] < 1e-9:
            n_tie += 1
            continue
        n_compared += 1
        modes.append(ref["mode"])
        _check_recorded(res, k, i, ref, swimmer_of=tmap)
    modes = np.array(modes)
    assert n_tie <= 2 and n_compared == 13 * 32 - n_tie
    assert (modes == MODE_INTERCEPT).sum() >= 40 and (modes == MODE_BASELINE).sum() >= 40, (
        np.bincount(modes)
    )
    for targets_swim, pursuers_swim in ((False, True), (True, False)):
        bad = sum(
            _disagrees(res, k, i, ref, tmap)
            for k, i, ref, tmap, _ in _swarm_reference(*args, targets_swim, pursuers_swim)
        )
        assert bad >= 5, (targets_swim, pursuers_swim, bad)


def _guided_replay(flow_amp=1.0, rise=2.5, N=60, M=60, dt=0.25, n_ctrl=8, T_E=0.1, seed=5):
    """A predictive guided run and its replay by the reference: ``(compared modes, the
    number of decisions that each reference without an ingredient gets wrong)``."""
    flow = ModeFlow(random_modes(24, 3, seed=seed, amplitude=flow_amp, omega=1.0), L)
    rng = np.random.default_rng(seed)
    v_s = 1.0
    T = n_ctrl * dt
    times = np.arange(n_ctrl + 1) * dt
    start = rng.uniform(0, L, (3, M))
    v = rng.normal(0.0, 0.4, (3, M))
    v[2] += rise  # targets that rise faster than the swimmers: interceptions pay
    omega = rng.uniform(3.0, 8.0, M)
    amp = rng.uniform(0.1, 0.5, M)
    tpos = start[None] + times[:, None, None] * v[None]
    tpos[:, 2, :] += amp * np.sin(omega * times[:, None])
    tvel = np.repeat(v[None], times.size, axis=0)
    tvel[:, 2, :] += amp * omega * np.cos(omega * times[:, None])
    tg = G.TargetPaths(times=times, pos=tpos, vel=tvel)
    pos0 = rng.uniform(0, L, (3, N))
    params = GuidedParams(
        r_track=0.2, image_dz=math.inf, aim_margin=0.25, smoothing_time=0.3, n_candidates=10
    )
    res = G.simulate_guided(
        flow,
        pos0,
        v_s,
        T,
        dt,
        tg,
        params,
        PRED,
        T_E=T_E,
        baseline_code=S.UP,
        baseline_param=0.0,
        substeps=4,
        t_start=0.0,
    )
    alpha = -math.expm1(-dt / params.smoothing_time)
    tvb = tvel.copy()
    for k in range(1, times.size):
        tvb[k] = tvb[k - 1] + alpha * (tvel[k] - tvb[k - 1])
    p = dict(
        strategy=PRED,
        v_s=v_s,
        L=L,
        r_track=params.r_track,
        image_dz=params.image_dz,
        h_max=params.aim_margin,
        K=params.n_candidates,
        T_E=T_E,
        T_end=T,
        j_kind=J_PRECALC,
        T_p=math.inf,
        stay=STAY_REMAINING,
    )
    pos = res["pos"]
    ubar = None
    wrong = {"margin": 0, "cap": 0, "interp": 0}
    modes = []
    for k in range(times.size):
        u = mode_flow_u(flow.modes, times[k], pos[k])
        ubar = u.copy() if k == 0 else ubar + alpha * (u - ubar)
        for i in range(N):
            args = (pos[k][:, i], ubar[:, i], tpos[k], tvb[k], p, times[k], (times, tpos[:, 2]))
            ref = ref_decide(*args)
            if ref["gap"] < 1e-9:
                continue
            modes.append(ref["mode"])
            _check_recorded(res, k, i, ref)
            for what in wrong:
                wrong[what] += _disagrees(res, k, i, ref_decide(*args, **{what: False}), range(M))
    return np.array(modes), wrong


def test_predictive_guided_run_decisions_equal_the_reference_replay():
    """A predictive guided run (margin, T_E below the interception times, target paths
    that curve between their samples): every recorded decision is the reference's,
    replayed from the recorded positions, the flow's u and the targets' smoothed recorded
    velocities; replays without the margin, the cap or the interpolation are
    contradicted by the record."""
    modes, wrong = _guided_replay()
    assert modes.size >= 9 * 60 - 2
    assert (modes == MODE_INTERCEPT).sum() >= 40 and (modes == MODE_BASELINE).sum() >= 40, (
        np.bincount(modes)
    )
    assert min(wrong.values()) >= 5, wrong
