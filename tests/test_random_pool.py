"""The random-pool study (issue 25, item 3): the fixed random-direction strategy (its
heading mapping, its runs through the one integrator, its place in the registry), and the
population metrics against brute-force loops."""

import math
import sys

import numpy as np
import pandas as pd
import pytest
import xarray as xr

from turbnav.study import random_pool as RP
from turbnav.swim import registry as R

CARD = dict(u_rms=1.0, eta=0.05, tau_eta=0.1, u_eta=0.5, T_E=0.5, box_size=2 * np.pi)


@pytest.fixture(scope="module")
def RD():
    """The module, imported (so ``random_dir`` registered) for this file's tests only: other
    test files see the registry without it (they check its exact plug-in list)."""
    import turbnav.swim.random_direction as module

    yield module
    R._UNLISTED.pop("random_dir", None)
    sys.modules.pop("turbnav.swim.random_direction", None)


# --------------------------------------------------------------------------------------
# the heading mapping
# --------------------------------------------------------------------------------------


def test_heading_mapping_is_isotropic(RD):
    """Over 1e5 uniform draws, <n> = 0 and <n n^T> = I/3 within 4 sigma of the sample mean
    (per component: Var n_i = 1/3; Var n_i^2 = 1/5 - 1/9 = 4/45; Var n_i n_j = 1/15 for
    i != j, moments of the uniform distribution on the sphere), and the fourth moment
    <n_x^2 n_y^2> = 1/15 (Var = 1/105 - 1/225 over 1e5) that a mapping with phi tied to
    n_z would miss."""
    n_draw = 100_000
    s = np.random.default_rng(42).random(n_draw)
    n = RD.direction_of(s)
    np.testing.assert_allclose(np.linalg.norm(n, axis=0), 1.0, atol=1e-12)
    four = 4.0 / math.sqrt(n_draw)
    assert np.all(np.abs(n.mean(axis=1)) < four * math.sqrt(1.0 / 3.0))
    m2 = n @ n.T / n_draw
    for i in range(3):
        for j in range(3):
            sd = math.sqrt(4.0 / 45.0) if i == j else math.sqrt(1.0 / 15.0)
            assert abs(m2[i, j] - (1.0 / 3.0 if i == j else 0.0)) < four * sd, (i, j, m2)
    m4 = np.mean(n[0] ** 2 * n[1] ** 2)
    assert abs(m4 - 1.0 / 15.0) < four * math.sqrt(1.0 / 105.0 - 1.0 / 225.0)
    # n_z is uniform on [-1, 1] and phi uniform on [0, 2 pi): equal counts in the 8 octants
    octant = (n[0] > 0) * 4 + (n[1] > 0) * 2 + (n[2] > 0)
    counts = np.bincount(octant, minlength=8)
    expect = n_draw / 8
    assert np.all(np.abs(counts - expect) < 4 * math.sqrt(expect * (1 - 1 / 8)))


def test_kernel_heading_equals_the_numpy_formula_and_reads_no_flow(RD):
    s = np.array([0.0, 1e-9, 0.123456789, 0.5, 0.75, 1.0 - 1e-12])
    ref = RD.direction_of(s)
    out = np.empty(3)
    for k, v in enumerate(s):
        for u, A in ((np.zeros(3), np.zeros(9)), (np.full(3, 5.0), np.arange(9.0))):
            RD.heading_random(v, u, A, out)
            np.testing.assert_allclose(out, ref[:, k], rtol=0, atol=1e-15)
    # hand-worked: s = 0 is straight up, s = 0.5 horizontal along phi = 2 pi frac(2^19) = 0
    np.testing.assert_allclose(ref[:, 0], [0.0, 0.0, 1.0], atol=1e-15)
    np.testing.assert_allclose(ref[:, 3], [1.0, 0.0, 0.0], atol=1e-15)


def test_random_dir_is_registered_unlisted(RD):
    s = R.local_strategy("random_dir")
    assert s is RD.RANDOM_DIR and R.by_code(RD.RANDOM_DIR_CODE) is s
    assert s in R.plugin_strategies() and not s.listed and not s.swept
    # in no listing that rules, sweeps, figures and tables read
    assert "random_dir" not in R.local_names() and "random_dir" not in R.LOCAL_STRATEGIES
    assert "random_dir" not in dict(R.STRATEGY_CODES)
    from turbnav.pipeline.config import local_grids, target_pool_strategies

    assert "random_dir" not in target_pool_strategies()
    assert "random_dir" not in local_grids({"theta_c_deg": [10], "tau_surf_tau_eta": [1.0]})
    # importing again registers nothing twice; a clash of name or code still fails
    assert R.register(RD.RANDOM_DIR) is s
    with pytest.raises(ValueError, match="already registered"):
        R.register(R.LocalStrategy("random_dir", 777, "x", heading=RD.heading_random))
    with pytest.raises(ValueError, match="is taken"):
        R.register(R.LocalStrategy("other", RD.RANDOM_DIR_CODE, "x", heading=RD.heading_random))
    with pytest.raises(ValueError, match="unlisted"):
        R.register(
            R.LocalStrategy(
                "swept_unlisted",
                778,
                "x",
                param_name="p",
                param_unit="1",
                sweep_key="p",
                heading=RD.heading_random,
                listed=False,
            )
        )


# --------------------------------------------------------------------------------------
# a random-direction run through run_ensemble and the one integrator
# --------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def abc():
    from turbnav.flows.analytic import abc_flow
    from turbnav.flows.fields import ModeFlow

    return ModeFlow(abc_flow(1.0, 0.7, 0.4))


def _spec(strategy, **kw):
    from turbnav.swim.runs import RunSpec

    base = dict(v_s=0.5, n_swimmers=32, seed=3, dt_ctrl_tau_eta=0.5)
    base.update(duration_tau_eta=10.0, substeps=5)
    return RunSpec(strategy, **{**base, **kw})


@pytest.fixture(scope="module")
def random_run(RD, abc):
    from turbnav.swim.runs import run_ensemble

    return run_ensemble(abc, CARD, _spec("random_dir"), progress=False)


def test_random_run_keeps_each_heading_fixed_and_equal_to_the_drawn_one(RD, abc, random_run):
    from turbnav.swim.runsetup import initial_positions, run_seed

    ds = random_run
    spec = _spec("random_dir")
    assert ds.attrs["run_key"] == "vs0.5/random_dir-0" and ds.attrs["strategy"] == "random_dir"
    assert (ds.strategy_code.values == RD.RANDOM_DIR_CODE).all()
    # the parameters: a child stream of the run's seed, independent of the positions
    seq = run_seed(spec.seed, spec.key())
    pos0 = initial_positions(spec.n_swimmers, abc.box_size, seq)
    drawn = np.random.default_rng(np.random.SeedSequence(seq.entropy, spawn_key=(0,))).random(
        spec.n_swimmers
    )
    np.testing.assert_array_equal(ds.strategy_param.values, drawn)
    np.testing.assert_array_equal(np.stack([ds.x[:, 0], ds.y[:, 0], ds.z[:, 0]]), pos0)
    n = RD.direction_of(drawn)  # (3, N)
    # n_z recorded at every control time is the drawn one (float32)
    np.testing.assert_allclose(
        ds.n_z.values, np.repeat(n[2][:, None], ds.sizes["time"], 1), rtol=0, atol=1e-7
    )
    # the whole heading: (v - u(x, t)) / v_s from the recorded velocity and the exact flow
    v_s = float(ds.attrs["v_s"])
    for k, t in enumerate(ds.time.values):
        x, y, z = (ds[c].values[:, k] for c in ("x", "y", "z"))
        u, _ = abc.evaluate(float(t), x, y, z)
        v = np.stack([ds[c].values[:, k] for c in ("v_x", "v_y", "v_z")]).astype(np.float64)
        np.testing.assert_allclose((v - u) / v_s, n, rtol=0, atol=2e-5)
    # the headings are spread over the sphere, not all up
    assert n[2].min() < -0.3 and n[2].max() > 0.3


def test_built_in_runs_carry_no_drawn_parameter(abc):
    from turbnav.swim.runs import run_ensemble

    ds = run_ensemble(abc, CARD, _spec("up"), progress=False)
    assert "strategy_param" not in ds and (ds.n_z.values == 1.0).all()


def test_targets_from_a_pool_with_random_runs_name_their_source(RD, abc, random_run):
    from turbnav.study.targets import build_target_population
    from turbnav.swim.runs import run_ensemble

    up = run_ensemble(abc, CARD, _spec("up"), progress=False)
    ds = build_target_population([up, random_run], 40)
    RP.label_sources(ds, {**R.STRATEGY_CODES, "random_dir": RD.RANDOM_DIR_CODE})
    chi = np.concatenate([up.chi_z.values, random_run.chi_z.values])
    n_rand_expected = int(np.sum(np.argsort(-chi, kind="stable")[:40] >= 32))
    shares = RP.source_shares(ds)
    assert shares["random_dir"] == pytest.approx(n_rand_expected / 40)
    assert shares["up"] == pytest.approx(1 - n_rand_expected / 40)
    assert shares["cga"] == shares["surf"] == 0.0
    assert 0 < n_rand_expected < 32  # both sources present: the test can tell them apart


# --------------------------------------------------------------------------------------
# the population metrics against brute force
# --------------------------------------------------------------------------------------


def test_mean_pairwise_separation_against_a_loop():
    L = 2.5
    rng = np.random.default_rng(1)
    m = 37
    p = rng.uniform(0, L, (3, m)) + L * rng.integers(-3, 4, (3, m))  # unwrapped
    total, count = 0.0, 0
    for i in range(m):
        for j in range(i + 1, m):
            d2 = 0.0
            for c in range(3):
                d = abs(p[c, i] - p[c, j]) % L
                d2 += min(d, L - d) ** 2
            total += math.sqrt(d2)
            count += 1
    got = RP.mean_pairwise_separation(p[0], p[1], p[2], L, chunk=5)
    assert got == pytest.approx(total / count, rel=1e-12)
    # hand-worked: two points 0.9 L apart along x are 0.1 L apart through the boundary
    assert RP.mean_pairwise_separation([0.0, 0.9 * L], [0, 0], [0, 0], L) == pytest.approx(0.1 * L)


def test_mean_pairwise_correlation_against_a_loop():
    rng = np.random.default_rng(2)
    m, nt = 23, 50
    common = rng.normal(size=nt)
    a = rng.normal(size=(m, nt)) + rng.uniform(0, 2, (m, 1)) * common
    a[5] = 3.0  # no variance: left out
    rows = [i for i in range(m) if i != 5]
    r = [np.corrcoef(a[i], a[j])[0, 1] for i in rows for j in rows if i < j]
    assert RP.mean_pairwise_correlation(a) == pytest.approx(np.mean(r), rel=1e-10)
    assert RP.mean_pairwise_correlation(np.tile(common, (4, 1))) == pytest.approx(1.0)


def _targets(codes, flags, n_time=11, seed=0):
    rng = np.random.default_rng(seed)
    m = len(codes)
    pos = {c: (("target", "time"), rng.uniform(0, 2 * np.pi, (m, n_time))) for c in "xyz"}
    return xr.Dataset(
        pos
        | {
            "v_z": (("target", "time"), rng.normal(size=(m, n_time)).astype(np.float32)),
            "chi_z": (("target",), rng.normal(size=m)),
            "source_strategy": (
                ("target",),
                np.asarray(codes, np.int16),
                {
                    "flag_values": " ".join(str(v) for v in flags.values()),
                    "flag_meanings": " ".join(flags),
                },
            ),
        },
        attrs={"eta": 0.05, "n_pool": 10 * m, "threshold_chi_z": 0.3, "v_s_u_rms": 1.0},
    )


def test_population_metrics_from_their_definitions():
    flags = {"up": 0, "cga": 1, "surf": 2, "random_dir": 120}
    ds = _targets([0, 2, 2, 120, 1, 2, 120, 2], flags)
    row = RP.population_row("f", "1", "random", ds, {"box_size": 2 * np.pi, "integral_length": 1.5})
    assert (row["share_up"], row["share_cga"], row["share_surf"], row["share_random_dir"]) == (
        1 / 8,
        1 / 8,
        4 / 8,
        2 / 8,
    )
    idx = RP.sample_times(11, 5)
    np.testing.assert_array_equal(idx, [0, 2, 5, 8, 10])
    x, y, z = (ds[c].values for c in "xyz")
    sep = np.mean([RP.mean_pairwise_separation(x[:, k], y[:, k], z[:, k], 2 * np.pi) for k in idx])
    assert row["sep_L"] == pytest.approx(sep / 1.5) and row["sep_eta"] == pytest.approx(sep / 0.05)
    assert row["corr_dz"] == pytest.approx(RP.mean_pairwise_correlation(z - z[:, :1]))
    assert row["threshold_chi_z"] == 0.3 and row["n_pool"] == 80 and row["n_target"] == 8
    # the paper's flags (no random_dir) still give its column, at 0
    paper = _targets([0, 1, 2, 2], {"up": 0, "cga": 1, "surf": 2})
    assert RP.source_shares(paper, ["random_dir"])["random_dir"] == 0.0


def test_summary_table_pairs_per_flow():
    rng = np.random.default_rng(3)
    pops, guided = [], []
    for f in ("a", "b", "c"):
        for v in (0.5, 2.0):
            base = {"flow": f, "vs": str(v), "v_s": v}
            for pop in RP.POPULATIONS:
                pops.append(
                    base
                    | {
                        "population": pop,
                        "share_random_dir": rng.uniform() if pop == "random" else 0.0,
                    }
                    | {m: rng.normal() for m in RP.METRICS}
                )
            for s in ("greedy", "pred"):
                guided.append(
                    base
                    | {
                        "strategy": s,
                        "diff": rng.normal(),
                        "se_within": rng.uniform(),
                        "mean_ref": rng.normal(),
                    }
                )
    pops, guided = pd.DataFrame(pops), pd.DataFrame(guided)
    t = RP.summary_table(pops, guided)
    row = t[(t.quantity == "d_sep_L") & (t.v_s == 2.0)].iloc[0]
    p = pops[pops.v_s == 2.0].set_index(["flow", "population"])["sep_L"].unstack()
    d = p["random"] - p["paper"]
    assert row["mean"] == pytest.approx(d.mean()) and row["sd_flows"] == pytest.approx(d.std())
    assert row["paper"] == pytest.approx(p["paper"].mean()) and row["n_flows"] == 3
    g = guided[(guided.strategy == "pred") & (guided.v_s == 0.5)]
    row = t[(t.quantity == "gain_pred") & (t.v_s == 0.5)].iloc[0]
    assert row["mean"] == pytest.approx(g["diff"].mean())
    assert row["sd_flows"] == pytest.approx(g["diff"].std())
    assert row["mean_se_within"] == pytest.approx(g["se_within"].mean())
    assert row["paper"] == pytest.approx(g["mean_ref"].mean())
    share = t[(t.quantity == "share_random_dir") & (t.v_s == 0.5)].iloc[0]
    q = pops[(pops.population == "random") & (pops.v_s == 0.5)]["share_random_dir"]
    assert share["mean"] == pytest.approx(q.mean())


def test_figure_is_written(tmp_path):
    rng = np.random.default_rng(4)
    pops, guided = [], []
    for f in ("a", "b"):
        for v in (0.5, 2.0):
            base = {"flow": f, "vs": str(v), "v_s": v}
            for pop in RP.POPULATIONS:
                shares = {f"share_{s}": rng.uniform() for s in ("up", "cga", "surf", "random_dir")}
                pops.append(
                    base | {"population": pop} | shares | {m: rng.normal() for m in RP.METRICS}
                )
            for s in ("greedy", "pred"):
                guided.append(base | {"strategy": s, "diff": rng.normal(), "se_within": 0.01})
    from turbnav.study.figures.random_pool import figure_random_pool

    out = figure_random_pool(pd.DataFrame(pops), pd.DataFrame(guided), tmp_path / "rp")
    assert [p.endswith(e) for p, e in zip(out, ("rp.pdf", "rp.png"))] == [True, True]
    assert all((tmp_path / f"rp.{e}").stat().st_size > 1000 for e in ("pdf", "png"))
