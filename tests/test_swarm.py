"""Swarm navigation: election, roles, horizon, the p_target -> 1 limit, determinism."""

import math

import numpy as np
import pytest

from turbnav.swim import headings as S
from turbnav.swim import swarm as W
from turbnav.swim import search_lists as SL
from turbnav.flows.analytic import random_modes
from turbnav.flows.fields import ModeFlow
from turbnav.swim.guided_params import GuidedParams
from turbnav.swim.modes import MODE_INTERCEPT, MODE_TRACK, ROLE_PURSUER, ROLE_TARGET
from turbnav.swim.integrate import simulate

L = 2 * np.pi


def test_election_top_fraction_stable_under_ties():
    ubz = np.array([0.3, 1.0, -2.0, 1.0, 0.5, 1.0, 0.0, 2.0])
    role = np.zeros(8, np.int8)
    for p, expect in ((0.25, {7, 1}), (0.5, {7, 1, 3, 5}), (0.4, {7, 1, 3}), (1.0, set(range(8)))):
        k = W.n_targets_of(p, 8)
        assert k == int(math.floor(p * 8 + 0.5))
        W.elect(ubz, k, role)
        assert set(np.flatnonzero(role == ROLE_TARGET)) == expect
    # the count is exact for any N and p
    for n in (1, 7, 1000):
        for p in (0.001, 0.1, 0.33, 0.5, 0.999, 1.0):
            W.elect(
                np.random.default_rng(n).normal(size=n),
                W.n_targets_of(p, n),
                role := np.zeros(n, np.int8),
            )
            assert role.sum() == W.n_targets_of(p, n)
    with pytest.raises(ValueError, match="p_target"):
        W.n_targets_of(0.0, 10)


def _setup(n=200, seed=3, amplitude=0.4):
    flow = ModeFlow(random_modes(24, 3, seed=seed, amplitude=amplitude, omega=1.0), L)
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


KW = dict(T_E=0.6, baseline_code=S.SURF, baseline_param=0.3, substeps=4, t_start=0.0)


def test_p_target_one_is_the_baseline_run_bit_for_bit():
    flow, pos0, params = _setup()
    res = W.simulate_swarm(flow, pos0, 1.5, 1.0, 0.05, params, p_target=1.0, T_p=0.6, **KW)
    ref = simulate(
        flow,
        pos0,
        1.5,
        1.0,
        0.05,
        substeps=4,
        strategy_code=S.SURF,
        strategy_param=0.3,
        t_start=0.0,
    )
    assert np.all(res["role"] == ROLE_TARGET)
    assert np.array_equal(res["pos"], ref.pos)
    assert np.array_equal(res["vel"], ref.vel)
    assert np.array_equal(res["n"][:, 2], ref.nz)


def test_pursuers_choose_current_targets_within_the_horizon():
    # a strong flow, so that interceptions pay (measured: ~10 % of decisions intercept)
    flow, pos0, params = _setup(n=300, amplitude=2.0)
    T_p = 1.0
    res = W.simulate_swarm(flow, pos0, 1.0, 1.5, 0.05, params, p_target=0.3, T_p=T_p, **KW)
    role, mode, tgt, tau = res["role"], res["mode"], res["target"], res["tau"]
    n = role.shape[1]
    assert np.all(role.sum(axis=1) == W.n_targets_of(0.3, n))
    chose = tgt >= 0
    k_idx, i_idx = np.nonzero(chose)
    assert chose.any()
    # only pursuers choose, never themselves, always a swimmer that is a target right now
    assert np.all(role[k_idx, i_idx] == ROLE_PURSUER)
    assert np.all(tgt[k_idx, i_idx] != i_idx)
    assert np.all(role[k_idx, tgt[k_idx, i_idx]] == ROLE_TARGET)
    inter = mode == MODE_INTERCEPT
    assert inter.any() and (mode == MODE_TRACK).any()
    # every interception is predicted to take at most the horizon
    assert np.all(tau[inter] <= T_p * (1 + 1e-6))
    # roles change over time
    assert np.any(role[1:] != role[:-1])


def test_swarm_equals_the_one_cell_search(monkeypatch):
    """A swarm whose 400 current targets go through the cell list (refilled at every control
    time) records exactly what it records with a single cell (brute-force order), and
    what it records when every search is the sorted cell search instead of a radius search
    and a selection."""
    import turbnav.swim.swarm as swarm_module

    flow, pos0, params = _setup(n=800)
    cells = W.simulate_swarm(flow, pos0, 1.0, 1.5, 0.05, params, p_target=0.5, T_p=1.0, **KW)
    one_cell = swarm_module.target_cells
    monkeypatch.setattr(
        swarm_module, "target_cells", lambda M, L, capacity: one_cell(M, L, 1e9, capacity)
    )
    single = W.simulate_swarm(flow, pos0, 1.0, 1.5, 0.05, params, p_target=0.5, T_p=1.0, **KW)
    assert one_cell(400, L).n_per_axis == 6
    # and without the one-shot neighbour lists: every search by the sorted cell search
    monkeypatch.undo()
    monkeypatch.setattr(
        swarm_module, "neighbour_lists", lambda n, K, reuse: SL.no_neighbour_lists(n)
    )
    sorted_search = W.simulate_swarm(
        flow, pos0, 1.0, 1.5, 0.05, params, p_target=0.5, T_p=1.0, **KW
    )
    for key, value in cells.items():
        if isinstance(value, np.ndarray):
            assert np.array_equal(value, single[key], equal_nan=True), key
            assert np.array_equal(value, sorted_search[key], equal_nan=True), key
    assert MODE_INTERCEPT in set(np.unique(cells["mode"]))


def test_swarm_deterministic_across_threads():
    import numba

    flow, pos0, params = _setup(n=400)
    runs = [
        W.simulate_swarm(
            flow, pos0, 2.0, 0.8, 0.05, params, p_target=0.5, T_p=0.5, threads=th, **KW
        )
        for th in (1, min(2, numba.config.NUMBA_NUM_THREADS))
    ]
    for key in ("pos", "vel", "n", "mode", "target", "R", "tau", "ubar", "role"):
        assert np.array_equal(runs[0][key], runs[1][key], equal_nan=True), key


def test_election_equals_a_stable_sort_at_large_n():
    """The linear-time selection of the election gives the set of a stable descending sort
    (ties: the lower index), for swarms far larger than one selection bucket, with many
    equal values, and for the hysteresis election with every remedy off."""
    rng = np.random.default_rng(8)
    for n in (17, 1000, 30001):
        for decimals in (1, 3, 12):
            ubz = np.round(rng.normal(size=n), decimals)
            for p in (0.001, 0.1, 0.5, 0.9, 1.0):
                k = W.n_targets_of(p, n)
                role = np.zeros(n, np.int8)
                W.elect(ubz, k, role)
                want = np.argsort(-ubz, kind="stable")[:k]
                assert set(np.flatnonzero(role == ROLE_TARGET)) == set(want), (n, p)
                # elect_kept with nobody kept: the same election
                kept = np.zeros(n, np.int8)
                W.elect_kept(ubz, k, k, 0.0, kept)
                assert np.array_equal(kept, role)


def test_large_swarm_compacts_across_blocks():
    """5000 swimmers (the targets' and the pursuers' compaction runs in blocks of
    swarm.COMPACT_BLOCK): every recorded target is a current target other than the
    pursuer itself, and the records are the same for 1 and 2 threads, de-clumping on."""
    import numba
    from dataclasses import replace

    assert W.COMPACT_BLOCK < 5000
    flow, pos0, params = _setup(n=5000)
    p = replace(params, declump_radius=0.05)
    runs = [
        W.simulate_swarm(flow, pos0, 1.0, 0.15, 0.05, p, p_target=0.3, T_p=1.0, threads=th, **KW)
        for th in (1, min(2, numba.config.NUMBA_NUM_THREADS))
    ]
    res = runs[0]
    role, tgt = res["role"], res["target"]
    k_idx, i_idx = np.nonzero(tgt >= 0)
    assert k_idx.size > 300
    assert np.all(role[k_idx, i_idx] == ROLE_PURSUER)
    assert np.all(role[k_idx, tgt[k_idx, i_idx]] == ROLE_TARGET)
    assert np.all(tgt[k_idx, i_idx] != i_idx)
    for key in ("pos", "n", "mode", "target", "role"):
        assert np.array_equal(runs[0][key], runs[1][key], equal_nan=True), key
