"""The swarm remedies of issue 24 (docs/readings.md, "Swarm remedies"): each one's value
against a plain-Python computation, and the paper's rule bit for bit with every one off.

Remedies: role hysteresis (:func:`turbnav.swim.swarm.elect_kept`), no downward tracking
(``tracking_aim`` in :func:`turbnav.swim.decision.decide`), election by a predicted u_z
(:func:`turbnav.swim.swarm.election_score`), de-clumping (the clump rank of
:func:`turbnav.swim.search_cells.count_within` and its choice in ``decide``), the
interception margin (``j_margin`` in ``decide``), tracking only targets that pay
(``track_better`` in ``decide``).
"""

import json
import math
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
import paper_rule_reference as PR  # noqa: E402

from turbnav.flows.analytic import random_modes  # noqa: E402
from turbnav.flows.fields import ModeFlow  # noqa: E402
from turbnav.swim import headings as S  # noqa: E402
from turbnav.swim import search_cells as SC  # noqa: E402
from turbnav.swim import search_lists as SL  # noqa: E402
from turbnav.swim import swarm as W  # noqa: E402
from turbnav.swim.decision import decide, decision_scratch  # noqa: E402
from turbnav.swim.guided_params import GuidedParams, KernelParams  # noqa: E402
from turbnav.swim.modes import (  # noqa: E402
    ELECT_GRADIENT,
    ELECT_TREND,
    ELECT_UBAR,
    J_SWARM,
    MODE_BASELINE,
    MODE_INTERCEPT,
    MODE_TRACK,
    PRED,
    ROLE_PURSUER,
    ROLE_TARGET,
    STAY_HORIZON,
    TRACK_AIM_ABOVE,
    TRACK_AIM_BASELINE,
    TRACK_AIM_TARGET,
)

L = 2 * np.pi


# ---------------------------------------------------------------------------------------
# every remedy off: the paper's rule, bit for bit
# ---------------------------------------------------------------------------------------


def test_remedies_off_reproduce_the_paper_rule_bit_for_bit():
    """The guided and swarm runs of tests/paper_rule_reference.py, pinned by the code before
    the remedies existed (commit 8a08aba), give the same bytes in every record array."""
    want = json.loads(PR.DIGESTS.read_text())
    cpu = want.pop("_host_cpu")
    if cpu != PR.host_cpu():
        pytest.skip(
            f"digests written on CPU {cpu['name']} (features {cpu['features'][:12]}); this is "
            f"{PR.host_cpu()['name']}: the bytes of compiled kernels may differ"
        )
    got = PR.digests(PR.all_runs())
    assert set(got) == set(want)
    for run, arrays in want.items():
        for key, digest in arrays.items():
            if key.startswith("summary"):
                continue
            assert got[run][key] == digest, (
                f"{run}.{key} changed (final mean z {got[run]['summary_final_z_mean']!r}, "
                f"pinned {arrays['summary_final_z_mean']!r})"
            )


CARD = dict(
    eta=0.02,
    integral_length=0.5,
    box_size=L,
    tau_eta=0.1,
    T_E=1.5,
    T_L=2.0,
    u_rms=0.8,
)
PAPER = dict(
    r_track_eta=10,
    image_dz_eta=100,
    aim_margin_eta=10,
    smoothing_tau_eta=3.5,
    n_candidates=50,
    heading="reaim",
)


def test_config_keys_of_the_remedies():
    paper = GuidedParams.from_config(PAPER, CARD)
    # the remedies' keys at their off values change nothing, the description included
    off = dict(
        PAPER,
        hysteresis_margin_u_rms=0,
        hysteresis_keep_ratio=1,
        tracking_aim="target",
        election="ubar",
        declump_eta=0,
        intercept_margin_u_rms=0,
        track_if_better=False,
    )
    assert GuidedParams.from_config(off, CARD) == paper
    gp = paper.kernel_params(PRED, 1.0, L, 0.01, 1.5, 3.0, S.SURF, 0.3)
    assert (gp.hyst_margin, gp.hyst_keep, gp.track_aim, gp.elect_kind) == (
        0.0,
        1.0,
        TRACK_AIM_TARGET,
        ELECT_UBAR,
    )
    assert (gp.elect_horizon, gp.declump_r, gp.j_margin, gp.track_better) == (0.0, 0.0, 0.0, 0)
    # KernelParams built without the new fields (as older callers do) has them off
    legacy = KernelParams(*gp[:16])
    assert legacy == gp
    on = dict(
        PAPER,
        hysteresis_margin_u_rms=0.25,
        hysteresis_keep_ratio=1.5,
        tracking_aim="above",
        election="gradient",
        election_horizon_T_E=0.4,
        declump_eta=0.5,
        intercept_margin_u_rms=0.1,
        track_if_better=True,
    )
    p = GuidedParams.from_config(on, CARD)
    assert p.hysteresis_margin == pytest.approx(0.25 * 0.8)
    assert p.hysteresis_keep_ratio == 1.5
    assert p.tracking_aim == "above"
    assert (p.election, p.election_horizon) == ("gradient", pytest.approx(0.4 * 1.5))
    assert p.declump_radius == pytest.approx(0.5 * 0.02)
    assert p.intercept_margin == pytest.approx(0.1 * 0.8)
    assert p.track_if_better and p.kernel_params(PRED, 1.0, L, 0.01, 1, 3, 4, 0.3).track_better == 1
    assert p.describe.startswith(paper.describe + ", ")
    gp = p.kernel_params(PRED, 1.0, L, 0.01, 1.5, 3.0, S.SURF, 0.3)
    assert (gp.track_aim, gp.elect_kind, gp.declump_r, gp.j_margin) == (
        TRACK_AIM_ABOVE,
        ELECT_GRADIENT,
        pytest.approx(0.01),
        pytest.approx(0.08),
    )
    trend = GuidedParams.from_config(
        dict(PAPER, election="trend", election_horizon_tau_eta=2), CARD
    )
    assert trend.election_horizon == pytest.approx(0.2)
    for bad, match in (
        (dict(election="gradient"), "election_horizon"),
        (dict(election_horizon_T_E=0.5), "election_horizon"),
        (dict(election="trend", election_horizon_T_E=0.5, election_horizon_T_L=0.5), "one of"),
        (dict(tracking_aim="below"), "tracking_aim"),
        (dict(hysteresis_keep_ratio=0.5), "hysteresis_keep_ratio"),
        (dict(hysteresis_margin_u_rms=-1), "hysteresis_margin"),
        (dict(intercept_margin_u_rms=-0.1), "intercept_margin"),
        (dict(track_if_better="yes"), "track_if_better"),
    ):
        with pytest.raises(ValueError, match=match):
            GuidedParams.from_config(dict(PAPER, **bad), CARD)


# ---------------------------------------------------------------------------------------
# role hysteresis
# ---------------------------------------------------------------------------------------


def elect_kept_ref(score, n_target, n_keep, margin, was_target):
    """Plain Python: the lower cut min(c - margin, s_keep) from the ranks (ties: the lower
    index ranks higher), the last targets at or above it kept, the rest filled by rank."""
    n = len(score)
    order = sorted(range(n), key=lambda i: (-score[i], i))
    cut = score[order[n_target - 1]]
    lower = min(cut - margin, score[order[n_keep - 1]])
    kept = [i for i in range(n) if was_target[i] and score[i] >= lower][:n_target]
    targets = set(kept)
    for i in order:
        if len(targets) == n_target:
            break
        targets.add(i)
    return targets


def test_elect_kept_hand_worked():
    s = np.array([0.9, 0.5, 0.45, 0.2, 0.1])
    was = np.array([1, 0, 1, 0, 0], np.int8)  # swimmers 0 and 2 were targets

    def run(margin, n_keep):
        role = was.copy()
        W.elect_kept(s, 2, n_keep, margin, role)
        return set(np.flatnonzero(role == ROLE_TARGET))

    # the paper's election takes 0 and 1; swimmer 2 (0.45) is 0.05 below the cut 0.5
    role = np.zeros(5, np.int8)
    W.elect(s, 2, role)
    assert set(np.flatnonzero(role)) == {0, 1}
    assert run(0.0, 2) == {0, 1}
    assert run(0.06, 2) == {0, 2}  # lower cut 0.44: 2 keeps its role, 1 is not elected
    assert run(0.04, 2) == {0, 1}  # lower cut 0.46
    assert run(0.0, 3) == {0, 2}  # the 3rd score 0.45 is the lower cut
    assert run(0.0, 4) == {0, 2}
    # nobody was a target (the first control time): the paper's election
    role = np.zeros(5, np.int8)
    W.elect_kept(s, 2, 4, 1.0, role)
    assert set(np.flatnonzero(role)) == {0, 1}
    assert W.n_keep_of(1.5, 2, 5) == 3 and W.n_keep_of(10.0, 2, 5) == 5
    assert W.n_keep_of(1.0, 2, 5) == 2


def test_elect_kept_against_brute_force():
    rng = np.random.default_rng(11)
    differs = 0
    for trial in range(400):
        n = int(rng.integers(2, 14))
        n_target = int(rng.integers(1, n + 1))
        # scores on a coarse grid make ties at the cuts common
        score = np.round(rng.normal(size=n), 1 if trial % 2 else 6)
        was = np.zeros(n, np.int8)
        if trial % 5:
            was[rng.choice(n, n_target, replace=False)] = ROLE_TARGET
        margin = float(rng.choice([0.0, 0.05, 0.3, 2.0]))
        n_keep = W.n_keep_of(float(rng.choice([1.0, 1.3, 2.0, 5.0])), n_target, n)
        role = was.copy()
        W.elect_kept(score, n_target, n_keep, margin, role)
        got = set(np.flatnonzero(role == ROLE_TARGET))
        assert got == elect_kept_ref(score, n_target, n_keep, margin, was), trial
        assert np.all(np.isin(role, (ROLE_PURSUER, ROLE_TARGET)))
        plain = np.zeros(n, np.int8)
        W.elect(score, n_target, plain)
        differs += got != set(np.flatnonzero(plain))
    assert differs > 40  # the hysteresis is not the paper's election in disguise


# ---------------------------------------------------------------------------------------
# runs replayed from their records
# ---------------------------------------------------------------------------------------

KW = dict(T_E=0.6, baseline_code=S.SURF, baseline_param=0.3, substeps=4, t_start=0.0)


def _setup(n=120, seed=3):
    flow = ModeFlow(random_modes(24, 3, seed=seed, amplitude=2.0, omega=1.0), L)
    pos0 = np.random.default_rng(seed).uniform(0, L, (3, n))
    params = GuidedParams(
        r_track=0.15,
        image_dz=math.inf,
        aim_margin=0.15,
        smoothing_time=0.3,
        n_candidates=20,
        reaim=True,
    )
    return flow, pos0, params


def _replay_samples(flow, res, params):
    """u, A and the smoothed ubar at every recorded control time, from the recorded
    (float64) positions: ``[(u (3, N), A (3, 3, N), ubar (3, N))]``."""
    alpha = -math.expm1(-res["dt_ctrl"] / params.smoothing_time)
    out = []
    ubar = None
    for k, t in enumerate(res["times"]):
        p = res["pos"][k]
        u, A = flow.evaluate(np.full(p.shape[1], t), p[0], p[1], p[2])
        u = np.asarray(u, float)
        ubar = u.copy() if k == 0 else ubar + alpha * (u - ubar)
        out.append((u, np.asarray(A, float), ubar.copy()))
    return out


def _role_flips(role):
    """How many times a swimmer changed its role between consecutive control times."""
    return int(np.sum(role[1:] != role[:-1]))


def test_swarm_hysteresis_roles_replayed():
    """Every recorded role of a swarm with a hysteresis margin and a keep ratio is the
    plain-Python election (elect_kept_ref) of the ubar_z replayed from the recorded
    positions, with the recorded roles of the control time before; the paper's election
    of the same scores disagrees, and roles change less often than in the paper's swarm."""
    flow, pos0, params = _setup()
    margin = 0.5
    p = replace(params, hysteresis_margin=margin, hysteresis_keep_ratio=1.2)
    res = W.simulate_swarm(flow, pos0, 1.0, 1.5, 0.05, p, 0.4, 1.0, **KW)
    paper = W.simulate_swarm(flow, pos0, 1.0, 1.5, 0.05, params, 0.4, 1.0, **KW)
    n = pos0.shape[1]
    n_target = res["n_target"]
    n_keep = W.n_keep_of(1.2, n_target, n)
    samples = _replay_samples(flow, res, p)
    differs = 0
    was = np.zeros(n, np.int8)
    for k, (_, _, ubar) in enumerate(samples):
        # the replay repeats the kernel's arithmetic (same flow kernel, same smoothing
        # formula), so its scores are the kernel's bit for bit: no tolerance at the cuts
        sz = ubar[2]
        role = res["role"][k]
        want = elect_kept_ref(sz, n_target, n_keep, margin, was == ROLE_TARGET)
        assert set(np.flatnonzero(role == ROLE_TARGET)) == want, k
        differs += want != set(np.argsort(-sz, kind="stable")[:n_target])
        was = role
    assert differs > 5
    assert _role_flips(res["role"]) < 0.7 * _role_flips(paper["role"])


def test_election_score_hand_worked():
    u = np.array([1.0, 0.0, 0.5])
    A = np.zeros(9)
    A[6:9] = (0.2, -0.1, 0.4)  # grad u_z
    nb = np.array([0.0, 0.0, 1.0])
    # gradient: v = u + 2 n = (1, 0, 2.5); v . grad u_z = 0.2 + 1.0 = 1.2; 0.3 + 0.5 * 1.2
    s = W.election_score(ELECT_GRADIENT, 0.5, 0.3, u, A, nb, 2.0, 99.0, 0.05, 3)
    assert s == pytest.approx(0.9, rel=1e-14)
    # trend: (0.3 - 0.2) / 0.05 = 2 per time unit, over 0.1: 0.3 + 0.2
    s = W.election_score(ELECT_TREND, 0.1, 0.3, u, A, nb, 2.0, 0.2, 0.05, 3)
    assert s == pytest.approx(0.5, rel=1e-14)
    assert W.election_score(ELECT_TREND, 0.1, 0.3, u, A, nb, 2.0, 0.2, 0.05, 0) == 0.3
    assert W.election_score(ELECT_UBAR, 0.1, 0.3, u, A, nb, 2.0, 0.2, 0.05, 3) == 0.3


@pytest.mark.parametrize("election", ["gradient", "trend"])
def test_swarm_election_by_prediction_replayed(election):
    """Every recorded role is the top round(p N) of the predicted score recomputed in
    numpy from the replayed samples (gradient: the baseline heading from A, ubar_z + H (u
    + v_s n_base) . grad u_z; trend: ubar_z + H (ubar_z - ubar_z,prev) / dt_ctrl); the
    election by ubar_z alone disagrees at most control times."""
    flow, pos0, params = _setup()
    H, v_s, dt = 0.4, 1.0, 0.05
    p = replace(params, election=election, election_horizon=H)
    res = W.simulate_swarm(flow, pos0, v_s, 1.0, dt, p, 0.4, 1.0, **KW)
    n_target = res["n_target"]
    samples = _replay_samples(flow, res, p)
    checked = differs = 0
    prev = None
    for k, (u, A, ubar) in enumerate(samples):
        if election == "gradient":
            nb = S.headings(KW["baseline_code"], KW["baseline_param"], A)
            v = u + v_s * nb
            score = ubar[2] + H * (v[0] * A[2, 0] + v[1] * A[2, 1] + v[2] * A[2, 2])
        else:
            score = ubar[2] if k == 0 else ubar[2] + H * (ubar[2] - prev) / dt
        prev = ubar[2]
        srt = np.sort(score)[::-1]
        if srt[n_target - 1] - srt[n_target] > 1e-9:
            want = set(np.argsort(-score, kind="stable")[:n_target])
            assert set(np.flatnonzero(res["role"][k] == ROLE_TARGET)) == want, k
            checked += 1
            differs += want != set(np.argsort(-ubar[2], kind="stable")[:n_target])
    assert checked >= len(samples) - 2
    assert differs > len(samples) // 2


# ---------------------------------------------------------------------------------------
# no downward tracking
# ---------------------------------------------------------------------------------------


def _gp(**kw):
    base = dict(
        strategy=PRED,
        v_s=1.0,
        box_size=100.0,
        r_track=0.2,
        image_dz=math.inf,
        aim_margin=0.1,
        n_candidates=5,
        alpha=1.0,
        T_E=1.0,
        T_end=10.0,
        j_kind=J_SWARM,
        T_p=1.0,
        stay=STAY_HORIZON,
        baseline_code=S.UP,
        baseline_param=0.0,
        reaim=1,
    )
    base.update(kw)
    return KernelParams(**base)


def _decide(gp, x, ub, tw, tv, tvb, rank=0):
    M = tw.shape[1]
    n = np.zeros(3)
    aim = np.zeros(7)
    rec = np.zeros(4)
    cells = SC.target_cells(M, gp.box_size)
    SC.fill_target_cells(tw, gp.box_size, cells)
    mode = decide(
        np.asarray(x, float).reshape(3, 1),
        np.zeros(15),
        np.asarray(ub, float).reshape(3, 1),
        0,
        0.0,
        0,
        (tw, tv, tvb, np.zeros((M, 1)), 0.0, 0.1),
        cells,
        SL.no_neighbour_lists(1),
        gp,
        decision_scratch(gp.n_candidates, M),
        n,
        aim,
        rec,
        rank,
    )
    return mode, n, aim, rec


def test_tracking_aim_hand_worked():
    x = (50.0, 50.0, 50.0)
    below = np.array([[50.03], [50.0], [49.96]])  # 0.05 away, R = (0.03, 0, -0.04)
    above = np.array([[50.03], [50.0], [50.04]])
    tv = np.array([[0.1], [0.2], [0.7]])
    zero = np.zeros((3, 1))
    # the paper: aim at the target, (0.6, 0, -0.8)
    mode, n, aim, rec = _decide(_gp(), x, [0, 0, 0], below, tv, zero)
    assert mode == MODE_TRACK and n == pytest.approx([0.6, 0, -0.8])
    assert aim[1:4] == pytest.approx([50.03, 50.0, 49.96])
    # above: aim at R + 0.1 z = (0.03, 0, 0.06), n = (1, 0, 2)/sqrt(5); the re-aim point
    # moves with the target's sampled velocity; R and R_z/R are the target's
    mode, n, aim, rec = _decide(_gp(track_aim=TRACK_AIM_ABOVE), x, [0, 0, 0], below, tv, zero)
    assert mode == MODE_TRACK and n == pytest.approx(np.array([1, 0, 2]) / math.sqrt(5))
    assert aim[0] == 1.0 and aim[1:4] == pytest.approx([50.03, 50.0, 50.06])
    assert aim[4:7] == pytest.approx([0.1, 0.2, 0.7])
    assert rec[0] == 0 and rec[1] == pytest.approx(0.05) and rec[2] == pytest.approx(-0.8)
    # held heading: the same direction, no re-aim point
    mode, n, aim, _ = _decide(
        _gp(track_aim=TRACK_AIM_ABOVE, reaim=0), x, [0, 0, 0], below, tv, zero
    )
    assert n == pytest.approx(np.array([1, 0, 2]) / math.sqrt(5)) and aim[0] == 0.0
    # baseline: a target below is not tracked (baseline UP, no target); one above is
    mode, n, aim, rec = _decide(_gp(track_aim=TRACK_AIM_BASELINE), x, [0, 0, 0], below, tv, zero)
    assert mode == MODE_BASELINE and n == pytest.approx([0, 0, 1]) and rec[0] == -1
    assert aim[0] == 0.0
    mode, n, _, rec = _decide(_gp(track_aim=TRACK_AIM_BASELINE), x, [0, 0, 0], above, tv, zero)
    assert mode == MODE_TRACK and n == pytest.approx([0.6, 0, 0.8]) and rec[0] == 0


def test_track_if_better_hand_worked():
    """A target 0.05 away (within r_track 0.2), ubar_z = 0.5 at the swimmer, v_s = 2, T_p =
    3, T_E = 0.1: J_stay = 0.5 * 0.1 + 2 * 3 = 6.05. A target rising at vbar_z = 2.5 (J =
    7.5) is tracked; one at 1.9 (5.7) is not: the candidates are ranked instead (here J =
    R_z + vbar_z T_p, since ubar_z + w_z = vbar_z), and a far target at 2.4 (J = 7.2 from R
    = (1.5, 0, 0)) is intercepted, or with none that pays, the baseline. The paper's rule
    tracks the near one whatever it pays."""
    x = (50.0, 50.0, 50.0)
    ub = [0.0, 0.0, 0.5]
    gp = _gp(v_s=2.0, T_p=3.0, T_E=0.1, aim_margin=0.0, track_better=1)
    near = np.array([[50.03], [50.0], [49.96]])
    for vz, want in ((2.5, MODE_TRACK), (1.9, MODE_BASELINE)):
        tvb = np.array([[0.0], [0.0], [vz]])
        assert _decide(gp, x, ub, near, tvb, tvb)[0] == want, vz
        assert _decide(gp._replace(track_better=0), x, ub, near, tvb, tvb)[0] == MODE_TRACK
    # 1.9 with a paying far target: intercepted, its tau that of Eq. 8 with h = 0
    tw = np.array([[50.03, 51.5], [50.0, 50.0], [49.96, 50.0]])
    tvb = np.array([[0.0, 0.0], [0.0, 0.0], [1.9, 2.4]])
    mode, _, _, rec = _decide(gp, x, ub, tw, tvb, tvb)
    J, tau = _interception_j(tw[:, 1] - np.array(x), tvb[:, 1] - ub, 2.0, 0.5, 2.4, 3.0)
    assert J == pytest.approx(7.2) and mode == MODE_INTERCEPT and rec[0] == 1
    assert rec[3] == pytest.approx(tau, rel=1e-12)
    # with the interception margin, tracking must beat the same raised threshold:
    # 2.5 * 3 = 7.5 < 6.05 + 0.5 * 3 (and as a candidate, J = -0.04 + 7.5 does not either)
    tvb = np.array([[0.0], [0.0], [2.5]])
    assert _decide(gp._replace(j_margin=0.5), x, ub, near, tvb, tvb)[0] == MODE_BASELINE


def _min_image(d):
    return d - L * np.round(d / L)


@pytest.mark.parametrize("aim", ["above", "baseline"])
def test_swarm_tracking_aim_from_the_record(aim):
    """For every pursuer whose nearest current target (brute force over the recorded
    positions and roles) is within r_track: ``above`` records the heading toward R +
    aim_margin z (float32 record), ``baseline`` tracks exactly the targets at or above it
    and swims the baseline below them (no target recorded)."""
    flow, pos0, params = _setup()
    # a large tracking radius: many pursuers track, from below and from above
    params = replace(params, r_track=0.8, aim_margin=0.3)
    p = replace(params, tracking_aim=aim)
    res = W.simulate_swarm(flow, pos0, 2.0, 1.5, 0.05, p, 0.4, 1.0, **KW)
    pos, role, mode, tgt = res["pos"], res["role"], res["mode"], res["target"]
    near_below = near_above = 0
    for k in range(pos.shape[0]):
        targets = np.flatnonzero(role[k] == ROLE_TARGET)
        for i in np.flatnonzero(role[k] == ROLE_PURSUER):
            R = _min_image(pos[k][:, targets] - pos[k][:, i : i + 1])
            d = np.sqrt((R**2).sum(axis=0))
            j = int(np.argmin(d))
            if d[j] >= params.r_track or abs(d[j] - params.r_track) < 1e-9:
                continue
            Rj = R[:, j]
            if aim == "above":
                P = Rj + np.array([0.0, 0.0, params.aim_margin])
                assert mode[k, i] == MODE_TRACK and tgt[k, i] == targets[j], (k, i)
                assert res["n"][k, :, i] == pytest.approx(P / np.linalg.norm(P), abs=2e-6)
            elif Rj[2] < 0:
                assert mode[k, i] == MODE_BASELINE and tgt[k, i] == -1, (k, i)
            else:
                assert mode[k, i] == MODE_TRACK and tgt[k, i] == targets[j], (k, i)
            near_below += Rj[2] < 0
            near_above += Rj[2] >= 0
    assert near_below > 10 and near_above > 10, (near_below, near_above)


# ---------------------------------------------------------------------------------------
# de-clumping
# ---------------------------------------------------------------------------------------


def test_count_within_against_brute_force():
    rng = np.random.default_rng(4)
    for trial in range(6):
        M = int(rng.integers(5, 400))
        pts = rng.uniform(0, L, (3, M))
        # clumps: copies of a few points moved by tiny amounts, some across the seam
        c = rng.integers(0, M, M // 3)
        pts[:, : c.size] = pts[:, c] + rng.normal(size=(3, c.size)) * 10.0 ** rng.integers(-8, -1)
        pts[:, :5] = np.array([[0.0, L - 1e-9, 1e-9, 0.5 * L, 1e-12]] * 3)
        cells = SC.target_cells(M, L, per_cell=float(rng.choice([0.5, 2.0, 50.0])))
        tw = np.ascontiguousarray(pts - L * np.floor(pts / L))
        SC.fill_target_cells(tw, L, cells)
        for r in (0.0, 1e-6, 0.05, 0.7, 4.0):
            for m in range(M):
                d = _min_image(tw[:, :m] - tw[:, m : m + 1])
                want = int(np.sum((d**2).sum(axis=0) <= r * r))
                got = SC.count_within(tw[0, m], tw[1, m], tw[2, m], tw, L, cells, r, m)
                assert got == want, (trial, r, m)


def _interception_j(R, w, v_s, ubz, vbz, T_p):
    """Eq. 11 for aim height 0 and a swimmer faster than the drift (|w| < v_s)."""
    R = np.asarray(R, float)
    w = np.asarray(w, float)
    a = w @ w - v_s**2
    b = R @ w
    c = R @ R
    tau = (-b - math.sqrt(b * b - a * c)) / a
    nz = (R[2] + w[2] * tau) / (v_s * tau)
    return (ubz + v_s * nz) * tau + vbz * (T_p - tau), tau


def test_decide_clump_rank_takes_the_ranked_candidate():
    """Four targets: three beat J_stay, one (rising slowly) does not. Rank c takes the c-th
    best of the three by the J of Eq. 11 computed here (modulo three); a pursuer of rank 0
    within r_track of a target tracks it, one of rank 1 intercepts instead."""
    x = np.array([50.0, 50.0, 50.0])
    ub = np.array([0.0, 0.0, 1.5])
    tw = np.array([[51.0, 48.5, 50.0, 50.0], [50.0, 50.0, 52.0, 49.0], [50.0, 50.3, 50.0, 50.0]])
    tvb = np.array([[0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0], [2.3, 2.6, 3.0, 1.0]])
    gp = _gp(v_s=2.0, T_p=3.0, T_E=0.1, aim_margin=0.0, r_track=0.01)

    def js_of(tw):
        return [
            _interception_j(tw[:, m] - x, tvb[:, m] - ub, 2.0, ub[2], tvb[2, m], 3.0)
            for m in range(tw.shape[1])
        ]

    j_stay = 1.5 * 0.1 + 2.0 * 3.0
    js = js_of(tw)
    ok = [m for m in np.argsort([j for j, _ in js])[::-1] if js[m][0] > j_stay]
    # the set-up is what it says: J = R_z + vbar_z T_p here, three of them above J_stay
    assert [j for j, _ in js] == pytest.approx([6.9, 8.1, 9.0, 3.0])
    assert ok == [2, 1, 0]
    for rank in range(7):
        mode, n, _, rec = _decide(gp, x, ub, tw, tvb, tvb, rank=rank)
        assert mode == MODE_INTERCEPT and rec[0] == ok[rank % 3], rank
        assert rec[3] == pytest.approx(js[ok[rank % 3]][1], rel=1e-12)
    # target 0 within r_track: rank 0 tracks it, rank 1 ranks all four (target 0 too)
    near = tw.copy()
    near[:, 0] = x + [0.005, 0, 0]
    assert _decide(gp, x, ub, near, tvb, tvb, rank=0)[0] == MODE_TRACK
    js_near = js_of(near)
    ok_near = [m for m in np.argsort([j for j, _ in js_near])[::-1] if js_near[m][0] > j_stay]
    mode, _, _, rec = _decide(gp, x, ub, near, tvb, tvb, rank=1)
    assert mode == MODE_INTERCEPT and rec[0] == ok_near[1 % len(ok_near)]
    # the interception margin m: J must beat J_stay + m T_p. m = 0.9 leaves target 2
    # (9.0 > 6.15 + 2.7), m = 1.0 none; with m = 0.6 (threshold 7.95) rank 1 takes target
    # 1 (8.1) and rank 2 comes round to target 2
    assert _decide(gp._replace(j_margin=0.9), x, ub, tw, tvb, tvb)[3][0] == 2
    assert _decide(gp._replace(j_margin=1.0), x, ub, tw, tvb, tvb)[0] == MODE_BASELINE
    for rank, want in ((0, 2), (1, 1), (2, 2), (3, 1)):
        assert _decide(gp._replace(j_margin=0.6), x, ub, tw, tvb, tvb, rank=rank)[3][0] == want
    # no candidate beats J_stay: baseline whatever the rank
    slow = tvb.copy()
    slow[2] = 1.0
    for rank in (0, 1, 2):
        assert _decide(gp, x, ub, tw, slow, slow, rank=rank)[0] == MODE_BASELINE


def test_swarm_declump_from_the_record():
    """The clump rank of every pursuer (pursuers of lower index within the radius, brute
    force over the recorded positions and roles): no pursuer of rank >= 1 tracks, those of
    rank 0 track as the paper's; clumps exist in the run (else this tests nothing)."""
    flow, pos0, params = _setup()
    params = replace(params, r_track=0.8, aim_margin=0.8)
    r = 0.3
    p = replace(params, declump_radius=r)
    res = W.simulate_swarm(flow, pos0, 2.0, 1.5, 0.05, p, 0.4, 1.0, **KW)
    pos, role, mode = res["pos"], res["role"], res["mode"]
    ranked_near = tracked = 0
    for k in range(pos.shape[0]):
        pur = np.flatnonzero(role[k] == ROLE_PURSUER)
        targets = np.flatnonzero(role[k] == ROLE_TARGET)
        P = pos[k] - L * np.floor(pos[k] / L)
        for a, i in enumerate(pur):
            d = _min_image(P[:, pur[:a]] - P[:, i : i + 1])
            rank = int(np.sum((d**2).sum(axis=0) <= r * r))
            R = _min_image(pos[k][:, targets] - pos[k][:, i : i + 1])
            dn = np.sqrt((R**2).sum(axis=0)).min()
            if abs(dn - params.r_track) < 1e-9:
                continue
            if rank > 0:
                assert mode[k, i] != MODE_TRACK, (k, i)
                ranked_near += dn < params.r_track
            elif dn < params.r_track:
                assert mode[k, i] == MODE_TRACK, (k, i)
                tracked += 1
    # pursuers of rank >= 1 within r_track of a target (the paper's rule would track)
    assert ranked_near > 20 and tracked > 20, (ranked_near, tracked)


def test_remedies_deterministic_across_threads():
    import numba

    flow, pos0, params = _setup(n=300)
    p = replace(
        params,
        hysteresis_margin=0.2,
        tracking_aim="above",
        election="gradient",
        election_horizon=0.3,
        declump_radius=0.05,
    )
    runs = [
        W.simulate_swarm(flow, pos0, 2.0, 0.8, 0.05, p, 0.5, 0.5, threads=th, **KW)
        for th in (1, min(2, numba.config.NUMBA_NUM_THREADS))
    ]
    for key in ("pos", "vel", "n", "mode", "target", "R", "tau", "ubar", "role"):
        assert np.array_equal(runs[0][key], runs[1][key], equal_nan=True), key
