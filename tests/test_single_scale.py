"""The single-scale flow source (turbnav.flows.single_scale): solenoidal, all energy on one
shell, the target u_rms, Ornstein-Uhlenbeck amplitudes with the asked correlation time, and
a store that StoreFlow reads back within the Lagrange-4 interpolation bound.

References are independent of the generator: brute-force lattice loops, numpy FFTs of the
grid frames, the exact OU statistics (Bartlett's variance of a sample autocorrelation), the
Fourier sum evaluated directly with numpy at off-grid points, and the a-priori interpolation
bounds of tests/test_interp.py.
"""

import itertools
import json
import math

import numpy as np
import pytest

from test_interp import bound_A, bound_u
from turbnav.flows.card import compute_flow_card
from turbnav.flows.single_scale import (
    SingleScaleParams,
    eulerian_T_E,
    generate,
    make_single_scale_flow,
    shell_wavevectors,
)
from turbnav.flows.store import open_flow_store, read_flow_card, verify_flow_store
from turbnav.flows.storeflow import StoreFlow

L = 2 * np.pi


def _fft_modes(frame):
    """Fourier coefficients of a grid frame (numpy, full complex FFT) and the integer
    wavevector components along (z, y, x)."""
    n = frame.shape[1]
    c = np.fft.fftn(frame, axes=(1, 2, 3)) / n**3
    m = np.fft.fftfreq(n, 1.0 / n)
    mz, my, mx = np.meshgrid(m, m, m, indexing="ij")
    return c, mx, my, mz


def _fourier_sum(series, j, pts):
    """u and A at points (3, N) of frame j, summed directly: u = sum 2 Re(uhat e^{i m.x})."""
    ph = np.exp(1j * (series.m.astype(float) @ pts))  # (M, N)
    uh = series.uhat[j]  # (M, 3)
    u = 2.0 * np.real(uh.T @ ph)
    A = np.empty((3, 3, pts.shape[1]))
    for q in range(3):
        A[:, q] = 2.0 * np.real((uh * (1j * series.m[:, q])[:, None]).T @ ph)
    return u, A


def test_shell_wavevectors_against_a_lattice_loop():
    for k0, w in ((2.0, 0.5), (3.0, 0.01), (4.0, 0.5)):
        got = {tuple(v) for v in shell_wavevectors(k0, w)}
        want = set()
        for v in itertools.product(range(-6, 7), repeat=3):
            r = math.sqrt(sum(c * c for c in v))
            if v != (0, 0, 0) and k0 - w <= r < k0 + w and tuple(-c for c in v) not in want:
                want.add(v)
        # one of each +-m pair, the same pairs
        assert len(got) == len(want)
        assert {frozenset((g, tuple(-c for c in g))) for g in got} == {
            frozenset((g, tuple(-c for c in g))) for g in want
        }
    # |m| rounded to 2: |m|^2 in {3, 4, 5, 6}, 8 + 6 + 24 + 24 vectors, 31 pairs
    m = shell_wavevectors(2.0, 0.5)
    assert m.shape == (31, 3)
    assert sorted(set(np.sum(m * m, axis=1).tolist())) == [3, 4, 5, 6]
    # the thin shell |m| = 3: (3,0,0) x 6 and (2,2,1) x 24, 15 pairs
    assert shell_wavevectors(3.0, 0.01).shape == (15, 3)


@pytest.fixture(scope="module")
def small():
    p = SingleScaleParams(n=16, k0=2.0, u_rms=1.3, tau_c=0.5, seed=3, dt_store=0.1, duration=0.4)
    return p, generate(p)


def test_solenoidal_and_on_one_shell(small):
    p, s = small
    for j in range(s.times.size):
        c, mx, my, mz = _fft_modes(s.frame(j))
        div = mx * c[0] + my * c[1] + mz * c[2]
        assert np.max(np.abs(div)) <= 1e-12 * np.max(np.abs(c))
        e = 0.5 * np.sum(np.abs(c) ** 2, axis=0)
        kk = np.sqrt(mx**2 + my**2 + mz**2)
        on = (kk >= 1.5) & (kk < 2.5)
        # numpy FFT of the frame: everything outside the shell is round-off
        assert np.sum(e[~on]) <= 1e-24 * np.sum(e)
        # every lattice vector of the shell is occupied (no mode left out)
        assert np.all(e[on] > 0)
        # Parseval: the grid mean of |u|^2 is what the amplitudes say
        assert 2.0 * np.sum(e) == pytest.approx(s.mean_u2(j), rel=1e-12)
    # normalised: the record's mean energy is the target
    assert s.mean_u2() == pytest.approx(p.u_rms**2, rel=1e-12)
    # the same seed gives the same record
    np.testing.assert_array_equal(generate(p).frame(2), s.frame(2))


def _mean_var_factor(phi2, nt):
    """(1/nt^2) sum_{i,j} phi2^|i-j|: the variance of a time mean of nt samples of a
    stationary series with correlation phi2^|lag|, in units of its variance."""
    lags = np.arange(1, nt)
    return (nt + 2.0 * np.sum((nt - lags) * phi2**lags)) / nt**2


def test_u_rms_unnormalised_within_sampling_error():
    """Without normalisation the record's energy scatters around u_rms^2: each of the 4M
    independent real OU series x contributes x^2, whose correlation is rho^(2|lag|), so the
    relative SD of the record's <|u|^2> is sqrt(2 f / (4 M)) with f the variance factor of
    the time mean."""
    base = dict(n=16, k0=2.0, u_rms=1.0455, tau_c=0.8, dt_store=0.1, duration=8.0)
    vals = []
    for seed in range(40):
        s = generate(SingleScaleParams(**base, seed=seed, normalise=False))
        vals.append(s.mean_u2())
    vals = np.array(vals) / base["u_rms"] ** 2
    M = 31
    nt = int(round(base["duration"] / base["dt_store"])) + 1
    f = _mean_var_factor(math.exp(-2 * base["dt_store"] / base["tau_c"]), nt)
    sd = math.sqrt(2.0 * f / (4 * M))
    assert np.all(np.abs(vals - 1.0) < 4.5 * sd)  # each realisation (40 draws)
    assert abs(vals.mean() - 1.0) < 4.0 * sd / math.sqrt(vals.size)  # unbiased
    assert vals.std(ddof=1) == pytest.approx(sd, rel=0.35)  # the scatter is the OU's


def test_ou_autocorrelation_at_tau_c():
    """Over 105 modes (4 independent real series each) and 100 tau_c, the amplitude
    autocorrelation at lag tau_c is exp(-1) within 4 SE, with Bartlett's variance of a sample
    autocorrelation of an AR(1) series at lag h: (1/N)[(1 + phi^2)(1 - phi^2h)/(1 - phi^2) -
    2 h phi^2h], divided by the number of series; lag 1 gives exp(-dt/tau_c) likewise."""
    dt, h = 0.05, 20
    p = SingleScaleParams(
        n=16, k0=4.0, tau_c=h * dt, dt_store=dt, duration=100 * h * dt, seed=7, normalise=False
    )
    s = generate(p)
    u = s.uhat
    M, nt = u.shape[1], u.shape[0]
    assert M == 105
    phi = math.exp(-dt / p.tau_c)

    def r(lag):
        num = np.sum(np.real(np.conj(u[: nt - lag]) * u[lag:]))
        return num / (nt - lag) / (np.sum(np.abs(u) ** 2) / nt)

    def se(lag):
        v = (1 + phi**2) * (1 - phi ** (2 * lag)) / (1 - phi**2) - 2 * lag * phi ** (2 * lag)
        return math.sqrt(v / nt / (4 * M))

    assert r(h) == pytest.approx(math.exp(-1.0), abs=4 * se(h))
    assert r(1) == pytest.approx(phi, abs=4 * se(1))
    assert se(h) < 0.005  # the test resolves exp(-1) to about 1 %


def test_calibrated_tau_c_gives_the_card_T_E():
    """T_E_target: the record's T_E from its amplitudes equals the target, and the flow card
    (compute_flow_card on the float32 grid frames, its own sub-grid estimator) measures the
    same."""
    p = SingleScaleParams(
        n=32, k0=2.0, u_rms=1.0, tau_c=1.0, T_E_target=0.8, dt_store=0.1, duration=6.0, seed=2
    )
    s = generate(p)
    assert eulerian_T_E(s.uhat, p.dt_store) == pytest.approx(0.8, rel=1e-6)
    frames = np.stack([s.frame(j).astype(np.float32) for j in range(s.times.size)])
    card = compute_flow_card(frames, s.times, L, p.nu)
    assert card["T_E"] == pytest.approx(0.8, rel=1e-5)
    assert card["u_rms"] == pytest.approx(1.0, rel=1e-6)
    # tau_eta = (2 <S:S>)^(-1/2) = (<A:A>)^(-1/2) for a solenoidal periodic field, and
    # <A:A> = sum over the carried modes of 2 |m|^2 |uhat|^2: exact from the amplitudes
    aa = np.mean(2 * np.sum(np.sum(s.m**2, axis=1)[None, :, None] * np.abs(s.uhat) ** 2, (1, 2)))
    assert card["tau_eta"] == pytest.approx(aa**-0.5, rel=1e-5)
    assert card["epsilon"] == pytest.approx(p.nu * aa, rel=1e-5)  # eps = 2 nu <S:S>


def test_store_roundtrip_through_storeflow(tmp_path):
    p = SingleScaleParams(
        n=32, k0=2.0, u_rms=1.0455, tau_c=0.3, dt_store=0.05, duration=0.2, seed=5
    )
    path = tmp_path / "store.zarr"
    card_json = tmp_path / "card.json"
    card = make_single_scale_flow(path, p, card_json=card_json, progress=None)
    # the store: the DNS's layout, checksums, source and nominal viscosity
    ds = open_flow_store(path)
    assert ds.attrs["source"] == "single_scale"
    assert ds.attrs["viscosity"] == p.nu
    assert ds.attrs["frame_interval"] == pytest.approx(p.dt_store)
    assert ds["velocity"].shape == (5, 3, 32, 32, 32)
    assert verify_flow_store(path)["checksums"]
    assert read_flow_card(ds)["u_rms"] == pytest.approx(card["u_rms"])
    assert json.loads(card_json.read_text())["spinup_converged"] is True
    assert card["single_scale"]["n_modes"] == 31
    assert json.loads(ds.attrs["provenance"])["generator"] == "turbnav.flows.single_scale"

    s = generate(p)
    flow = StoreFlow(path)
    rng = np.random.default_rng(1)
    pts = rng.uniform(-L, 2 * L, (3, 400))
    dx = L / p.n
    for j in (0, 3):
        modes = s.modes(j)
        ue, Ae = _fourier_sum(s, j, pts)
        u, A = flow.evaluate(s.times[j], *pts)
        bu, bA = bound_u(modes, dx), bound_A(modes, dx)
        assert np.all(np.abs(u - ue).max(axis=1) <= bu)
        assert np.all(np.abs(A - Ae).max(axis=2) <= bA)
        # and the bound is not vacuous: it is below 1 % of u_rms here
        assert bu.max() < 0.01 * p.u_rms
    # between frames the store is linear in time: the blend of the two exact sums
    t = 0.3 * s.times[1] + 0.7 * s.times[2]
    u, A = flow.evaluate(t, *pts)
    u1, A1 = _fourier_sum(s, 1, pts)
    u2, A2 = _fourier_sum(s, 2, pts)
    bu = 0.3 * bound_u(s.modes(1), dx) + 0.7 * bound_u(s.modes(2), dx)
    bA = 0.3 * bound_A(s.modes(1), dx) + 0.7 * bound_A(s.modes(2), dx)
    assert np.all(np.abs(u - (0.3 * u1 + 0.7 * u2)).max(axis=1) <= bu)
    assert np.all(np.abs(A - (0.3 * A1 + 0.7 * A2)).max(axis=2) <= bA)


def test_params_refused():
    with pytest.raises(ValueError, match="2/3 cutoff"):
        SingleScaleParams(n=8, k0=3.0).validate()
    with pytest.raises(ValueError, match="tau_c"):
        SingleScaleParams(tau_c=0.0).validate()
    with pytest.raises(ValueError, match="no integer wavevector"):
        shell_wavevectors(1.2, 0.05)


def test_study_tables_by_hand():
    """turbnav.study.single_scale on two hand-made flows: ratios, delta-method SE, the best
    swarm over the given p_target only, flow-to-flow SD, the ladder's power law."""
    import pandas as pd

    from turbnav.study.single_scale import flow_values, ladder_prediction, spread_table

    def flow(kind, base, pred, swarm):
        opt = pd.DataFrame(
            [
                dict(speed="2", v_s=2.0, strategy="surf", param_opt=1.0, mean=base, se=0.01,
                     baseline=True),
                dict(speed="2", v_s=2.0, strategy="cga", param_opt=30.0, mean=base - 0.1,
                     se=0.01, baseline=False),
            ]
        )  # fmt: skip
        g = pd.DataFrame(
            [
                dict(variant="paper", speed="2", v_s=2.0, strategy=s, mean=m, se=0.02,
                     baseline_mean=base, baseline_se=0.01)
                for s, m in (("greedy", pred - 0.05), ("pred", pred))
            ]
        )  # fmt: skip
        w = pd.DataFrame(
            [
                dict(variant="paper", speed="2", v_s=2.0, p_target=p, T_p_T_E=1.0, mean=m, se=0.03)
                for p, m in swarm
            ]
        )
        return {"kind": kind, "optimum": opt, "guided": g, "swarm": w}

    flows = {
        "a": flow("k", 0.4, 0.6, [(0.5, 0.45), (0.25, 0.9), (0.9, 0.5), (1.0, 0.4)]),
        "b": flow("k", 0.5, 0.6, [(0.5, 0.3), (0.9, 0.36), (1.0, 0.5)]),
    }
    # a horizon outside the set (T_p 0.5) is left out too
    extra = flows["a"]["swarm"].iloc[[0]].assign(p_target=0.9, T_p_T_E=0.5, mean=0.59)
    flows["a"]["swarm"] = pd.concat([flows["a"]["swarm"], extra], ignore_index=True)
    v = flow_values(flows, "paper", [0.5, 0.9], 0.5, 1.0, swarm_T_ps=[1.0])
    v = v.set_index(["flow", "quantity"])
    assert v.loc[("a", "best_local"), "value"] == 0.4
    assert v.loc[("a", "best_local"), "strategy"] == "surf-1"
    assert v.loc[("a", "pred/best_local"), "value"] == pytest.approx(1.5)
    se = 1.5 * math.hypot(0.02 / 0.6, 0.01 / 0.4)
    assert v.loc[("a", "pred/best_local"), "se_within"] == pytest.approx(se)
    # p_target 0.25 is not in the set: the best of 0.5 and 0.9 is 0.9 (0.5)
    assert v.loc[("a", "swarm_best/pred"), "value"] == pytest.approx(0.5 / 0.6)
    assert v.loc[("a", "swarm_best/pred"), "strategy"] == "p0.9-Tp1"
    assert v.loc[("b", "swarm_p0.5/pred"), "value"] == pytest.approx(0.3 / 0.6)
    s = spread_table(v.reset_index()).set_index("quantity")
    r = [1.5, 1.2]
    assert s.loc["pred/best_local", "mean"] == pytest.approx(np.mean(r))
    assert s.loc["pred/best_local", "sd_flows"] == pytest.approx(np.std(r, ddof=1))
    assert s.loc["pred/best_local", "n_flows"] == 2
    fit = {"ratio_ref": 2.0, "beta": -0.4, "gamma": -0.2}
    # ratio = A x^0.4 c^-0.2: at x = x_ref / 2, c = c_ref: 2 * 2^-0.4
    assert ladder_prediction(fit, 9.0, 0.7, 18.0, 0.7) == pytest.approx(2.0 * 2**-0.4)
    assert ladder_prediction(fit, 18.0, 0.35, 18.0, 0.7) == pytest.approx(2.0 * 2**0.2)
