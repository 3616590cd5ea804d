"""Guided runs whose target population changes at segment boundaries
(turbnav.swim.guidance.TargetSegment, config/studies/segments.yaml): one segment is the whole
run bit for bit, swimmers carry their state across a boundary, a segment's swimmers see only
its targets, and predictive control ends its interceptions at the segment's end."""

import math

import numpy as np
import pytest

from periodic_reference import brute_separation
from turbnav.flows.analytic import random_modes
from turbnav.flows.fields import ModeFlow
from turbnav.swim import guidance as G
from turbnav.swim import headings as S
from turbnav.swim.drive import GUIDED_RECORD
from turbnav.swim.guided_params import GuidedParams
from turbnav.swim.modes import GREEDY, MODE_BASELINE, MODE_INTERCEPT, PRED

L = 2 * math.pi
KW = dict(T_E=0.5, baseline_code=S.SURF, baseline_param=0.3, substeps=3, t_start=0.0)


def _params(r_track=0.3):
    return GuidedParams(
        r_track=r_track,
        image_dz=math.inf,
        aim_margin=0.3,
        smoothing_time=0.5,
        n_candidates=20,
        reaim=True,
    )


def _setup(n=80, M=60, T=1.2, dt=0.04, seed=5):
    flow = ModeFlow(random_modes(24, 3, seed=seed, amplitude=0.3, omega=1.0), L)
    rng = np.random.default_rng(seed)
    times = np.arange(int(round(T / dt)) + 1) * dt

    def paths():
        start = rng.uniform(0, L, (3, M))
        v = rng.normal(size=(3, M)) * 0.5
        v[2] += 1.0
        pos = start[None] + times[:, None, None] * v[None]
        return G.TargetPaths(times=times, pos=pos, vel=np.repeat(v[None], times.size, axis=0))

    return flow, paths(), paths(), rng.uniform(0, L, (3, n)), T, dt


def _equal(a, b):
    for key in GUIDED_RECORD:
        assert np.array_equal(a[key], b[key], equal_nan=True), key


@pytest.mark.parametrize("strategy", [GREEDY, PRED])
def test_one_segment_is_the_whole_run(strategy):
    flow, tg, _, pos0, T, dt = _setup()
    n_ctrl = int(round(T / dt))
    whole = G.simulate_guided(flow, pos0, 1.2, T, dt, tg, _params(), strategy, **KW)
    seg = G.simulate_guided(
        flow, pos0, 1.2, T, dt, [G.TargetSegment(0, n_ctrl, tg)], _params(), strategy, **KW
    )
    _equal(whole, seg)
    if strategy == PRED:
        assert MODE_INTERCEPT in set(np.unique(whole["mode"]))


def test_greedy_carries_its_state_across_boundaries():
    """Greedy control does not read the run's end, so three segments of the same population
    are the whole run bit for bit: position, integrator history and smoothed velocity
    cross each boundary unchanged (and a boundary inside a flow window splits the window)."""
    flow, tg, _, pos0, T, dt = _setup()
    n_ctrl = int(round(T / dt))
    cuts = [0, 7, 19, n_ctrl]
    segs = [G.TargetSegment(a, b, tg) for a, b in zip(cuts[:-1], cuts[1:])]
    whole = G.simulate_guided(flow, pos0, 1.2, T, dt, tg, _params(), GREEDY, **KW)
    _equal(whole, G.simulate_guided(flow, pos0, 1.2, T, dt, segs, _params(), GREEDY, **KW))


def test_a_segment_sees_only_its_own_targets():
    """Greedy pursuit in the second segment picks the nearest of the second population
    (brute-force minimum image, every swimmer and control time)."""
    flow, tg1, tg2, pos0, T, dt = _setup(n=30, M=25)
    n_ctrl = int(round(T / dt))
    k1 = 12
    segs = [G.TargetSegment(0, k1, tg1), G.TargetSegment(k1, n_ctrl, tg2)]
    res = G.simulate_guided(flow, pos0, 1.2, T, dt, segs, _params(r_track=0.0), GREEDY, **KW)
    for k in range(n_ctrl + 1):
        tg = tg1 if k < k1 else tg2
        for i in range(pos0.shape[1]):
            s = res["pos"][k, :, i]
            d = [
                np.linalg.norm(brute_separation(s, tg.pos[k, :, m], L, np.inf))
                for m in range(tg.n_targets)
            ]
            assert res["target"][k, i] == int(np.argmin(d))
            assert res["R"][k, i] == pytest.approx(min(d), rel=1e-6)  # float32 record


def test_predictive_interceptions_end_with_their_segment():
    """Zero flow, one target 1.5 below and 0.5 beside a swimmer of speed 1, rising at 1.5:
    the interception takes tau ~ 0.7 (|R + w tau| = v_s tau) and pays over a run of 6, so
    the whole run intercepts at t = 0; in a first segment of length 0.4 it cannot finish,
    and the swimmer swims its baseline until the second segment starts."""
    dt, T = 0.02, 6.0
    times = np.arange(int(round(T / dt)) + 1) * dt
    pos = np.zeros((times.size, 3, 1))
    pos[:, 0, 0] = 2.0
    pos[:, 1, 0] = 1.0
    pos[:, 2, 0] = 1.0 + 1.5 * times
    vel = np.zeros_like(pos)
    vel[:, 2, 0] = 1.5
    tg = G.TargetPaths(times=times, pos=pos, vel=vel)
    flow = ModeFlow(np.zeros((0, 10)), L)
    pos0 = np.array([[1.5], [1.0], [2.5]])
    kw = dict(KW, baseline_code=S.UP, baseline_param=0.0)
    p = _params(r_track=0.05)
    whole = G.simulate_guided(flow, pos0, 1.0, T, dt, tg, p, PRED, **kw)
    assert whole["mode"][0, 0] == MODE_INTERCEPT and whole["tau"][0, 0] > 0.4
    k1 = 20
    n_ctrl = times.size - 1
    segs = [G.TargetSegment(0, k1, tg), G.TargetSegment(k1, n_ctrl, tg)]
    seg = G.simulate_guided(flow, pos0, 1.0, T, dt, segs, p, PRED, **kw)
    assert np.all(seg["mode"][:k1, 0] == MODE_BASELINE)
    assert seg["mode"][k1, 0] == MODE_INTERCEPT


def test_segments_must_cover_the_run():
    flow, tg, _, pos0, T, dt = _setup(n=4, M=5)
    n_ctrl = int(round(T / dt))
    bad = (
        [G.TargetSegment(0, 10, tg), G.TargetSegment(11, n_ctrl, tg)],
        [G.TargetSegment(0, 10, tg)],
        [G.TargetSegment(0, 0, tg), G.TargetSegment(0, n_ctrl, tg)],
        [],
    )
    for segs in bad:
        with pytest.raises(ValueError, match="segment"):
            G.simulate_guided(flow, pos0, 1.2, T, dt, segs, _params(), GREEDY, **KW)
