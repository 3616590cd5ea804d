"""The denser-populations study (issue 25, item 4): the local runs' initial-position
replicates (replicate 0 the run of old), the fixed-fraction design's pool, the
nearest-target distance against a brute-force Monte Carlo in a periodic box, and the table
against hand-computed values."""

import math
import zlib

import numpy as np
import pandas as pd
import pytest
import xarray as xr

from turbnav.flows.analytic import random_modes, sample_on_grid
from turbnav.flows.fields import GridFlow
from turbnav.study.density import (
    density_population,
    density_row,
    density_spread,
    frac_pool_counts,
    frac_pool_size,
    fraction_pool,
    nearest_distance_uniform,
    nearest_distances,
    parse_population,
    population_name,
    replicates_needed,
    same_selection,
    selection_matches,
)
from turbnav.study.targets import build_target_population
from turbnav.swim.modes import MODE_BASELINE, MODE_INTERCEPT, MODE_TRACK
from turbnav.swim.runs import RunSpec
from turbnav.swim.runsetup import initial_positions

L = 2 * np.pi


def old_positions(n, seed, key):
    """Initial positions as the local runs drew them before replicates existed: the seed
    sequence of (seed, CRC-32 of the run key), written out here rather than through
    run_seed."""
    return initial_positions(n, L, np.random.SeedSequence([seed, zlib.crc32(key.encode())]))


# ---- local replicates ------------------------------------------------------------------------


def test_local_replicate_keys():
    s0 = RunSpec("cga", 0.5, 30.0)
    assert s0.replicate == 0
    assert s0.key() == s0.seed_key() == "vs0.5/cga-30"
    s2 = RunSpec("cga", 0.5, 30.0, replicate=2)
    assert s2.key() == "vs0.5/cga-30-r2" and s2.seed_key() == "vs0.5/cga-30/r2"
    # a strategy without a parameter keeps its "0" in both keys
    assert RunSpec("up", 2.0, replicate=1, speed="2").seed_key() == "vs2/up-0/r1"
    with pytest.raises(ValueError, match="replicate must be an integer >= 0"):
        RunSpec("cga", 0.5, 30.0, replicate=-1).validate()


@pytest.fixture(scope="module")
def flow_and_card():
    modes = random_modes(16, 3, seed=4, amplitude=1.0)
    times = np.arange(12) * 0.1
    flow = GridFlow(sample_on_grid(modes, 24, times, L), times, 0.1, L)
    card = dict(u_rms=1.0, eta=0.05, tau_eta=0.1, u_eta=0.5, T_E=0.5, box_size=L, Re_lambda=1.0)
    return flow, card


def test_local_replicate_0_is_the_run_of_old_and_1_starts_apart(flow_and_card):
    from turbnav.swim.runs import run_ensemble

    flow, card = flow_and_card

    def run(**kw):
        spec = RunSpec("surf", 0.5, 2.0, n_swimmers=40, seed=11, dt_ctrl_tau_eta=0.5, substeps=4)
        for k, v in kw.items():
            setattr(spec, k, v)
        return run_ensemble(flow, card, spec, progress=False)

    start = lambda ds: np.stack([ds[c].values[:, 0] for c in ("x", "y", "z")])  # noqa: E731
    r0 = run()
    np.testing.assert_array_equal(start(r0), old_positions(40, 11, "vs0.5/surf-2"))
    # replicate 0 writes the attributes of old: no replicate attribute, the old run key
    assert "replicate" not in r0.attrs and r0.attrs["run_key"] == "vs0.5/surf-2"
    again = run(replicate=0)
    np.testing.assert_array_equal(again.z.values, r0.z.values)
    assert again.attrs == r0.attrs
    r1 = run(replicate=1)
    np.testing.assert_array_equal(start(r1), old_positions(40, 11, "vs0.5/surf-2/r1"))
    assert not np.isclose(start(r0), start(r1)).any()
    assert r1.attrs["replicate"] == 1 and r1.attrs["run_key"] == "vs0.5/surf-2-r1"
    # replicate 1 of another run is independent of replicate 1 of this one
    r1b = run(replicate=1, param=4.0)
    assert not np.isclose(start(r1), start(r1b)).any()


# ---- populations -----------------------------------------------------------------------------


def test_population_names():
    assert population_name("top", 250) == "top250"
    assert parse_population("frac4000") == ("frac", 4000)
    for bad in ("top", "frac0", "best250", "top250x"):
        with pytest.raises(ValueError):
            parse_population(bad)
    with pytest.raises(ValueError, match="design"):
        population_name("best", 10)


def test_fraction_design_pool_sizes():
    # the paper's setting: 13 pool runs of 1000 swimmers, 1000 targets -> fraction 1/13
    for n, counts in {
        250: [250],
        500: [500],
        1000: [1000],
        1500: [1000, 500],
        2000: [1000, 1000],
        4000: [1000] * 4,
    }.items():
        assert frac_pool_counts(n, 1000, 1000) == counts
        assert frac_pool_size(n, 13, 1000, 1000) == 13 * n
        assert n / frac_pool_size(n, 13, 1000, 1000) == pytest.approx(1000 / 13000)
        assert replicates_needed(n, 1000, 1000) == len(counts)
    # 40 swimmers per run, reference 20 targets: 2 trajectories per run and target
    assert frac_pool_counts(50, 40, 20) == [40, 40, 20]
    with pytest.raises(ValueError, match="fractional"):
        frac_pool_counts(250, 1000, 3000)


def fake_run(key, chi, strategy="cga", param=10.0, n_time=3, seed=0):
    """A local run dataset with what the target population reads."""
    n = len(chi)
    rng = np.random.default_rng(seed)
    pos = {c: (("trajectory", "time"), rng.uniform(0, L, (n, n_time))) for c in "xyz"}
    vel = {
        f"v_{c}": (("trajectory", "time"), rng.normal(size=(n, n_time)).astype(np.float32))
        for c in "xyz"
    }
    attrs = dict(
        v_s=0.5, v_s_u_rms=0.5, u_rms=1.0, tau_eta=0.1, eta=0.05, T=1.0, t_start=0.0,
        dt_ctrl=0.5, substeps=4, sampling="every_step", turbnav_version="t",
        featureType="trajectory", Conventions="CF-1.10", run_key=key, strategy=strategy,
        param=param,
    )  # fmt: skip
    return xr.Dataset(
        pos | vel | {"chi_z": (("trajectory",), np.asarray(chi, dtype=np.float64))},
        coords={"trajectory": np.arange(n), "time": np.arange(n_time) * 0.5},
        attrs=attrs,
    )


def test_fraction_pool_takes_the_first_trajectories_of_each_replicate():
    rng = np.random.default_rng(3)
    n_sw = 40
    reps = [
        [
            fake_run(
                f"vs0.5/cga-{p}{f'-r{r}' if r else ''}",
                rng.normal(size=n_sw),
                param=p,
                seed=10 * r + p,
            )
            for p in (10, 20, 30)
        ]  # fmt: skip
        for r in range(3)
    ]
    n_ref = 20  # 20 of 3 x 40: the fraction 1/6
    # frac10: 20 trajectories of each run of replicate 0
    pool = fraction_pool(reps, 10, n_ref)
    assert [d.sizes["trajectory"] for d in pool] == [20, 20, 20]
    t = density_population("frac", 10, reps, n_ref)
    chi = np.concatenate([d.chi_z.values[:20] for d in reps[0]])
    np.testing.assert_array_equal(t.chi_z.values, np.sort(chi)[::-1][:10])
    assert t.attrs["n_pool"] == 60 and t.attrs["density_design"] == "frac"
    # frac50: replicates 0 and 1 whole, 20 of each run of replicate 2 (pool 300, 1/6)
    t = density_population("frac", 50, reps, n_ref)
    assert t.attrs["n_pool"] == 300
    chi = np.concatenate(
        [d.chi_z.values for r in (0, 1) for d in reps[r]] + [d.chi_z.values[:20] for d in reps[2]]
    )
    np.testing.assert_array_equal(t.chi_z.values, np.sort(chi)[::-1][:50])
    # a target's source is the trajectory of the run it names
    keys = np.asarray(t.attrs["source_runs"])[t.source_run.values]
    runs = {d.attrs["run_key"]: d for r in reps for d in r}
    for k, j, x in zip(keys, t.source_trajectory.values, t.x.values[:, 0]):
        assert runs[k].x.values[j, 0] == x
    with pytest.raises(ValueError, match="needs 3 replicates"):
        fraction_pool(reps[:2], 50, n_ref)
    # at the reference size both designs are the ordinary population
    ordinary = build_target_population(reps[0], n_ref)
    assert same_selection(density_population("top", n_ref, reps, n_ref), ordinary)
    assert same_selection(density_population("frac", n_ref, reps, n_ref), ordinary)
    assert not same_selection(density_population("top", n_ref, reps[1:], n_ref), ordinary)
    assert selection_matches(reps[0], ordinary)
    assert not selection_matches(reps[1], ordinary)
    # top: always from the ordinary pool (replicate 0)
    t = density_population("top", 100, reps, n_ref)
    chi = np.concatenate([d.chi_z.values for d in reps[0]])
    np.testing.assert_array_equal(t.chi_z.values, np.sort(chi)[::-1][:100])


# ---- nearest-target distance ------------------------------------------------------------------


def brute_nearest(q, t, box, exclude_self=False):
    """Minimum-image nearest distance by an explicit loop over blocks of query points."""
    out = np.empty(q.shape[1])
    for i in range(0, q.shape[1], 500):
        d = q[:, i : i + 500, None] - t[:, None, :]
        d -= box * np.round(d / box)
        r = np.sqrt((d**2).sum(axis=0))
        if exclude_self:
            r[r == 0.0] = np.inf
        out[i : i + 500] = r.min(axis=1)
    return out


def test_nearest_distances_match_brute_force():
    rng = np.random.default_rng(5)
    t = rng.uniform(0, L, (3, 300))
    q = rng.uniform(-2 * L, 3 * L, (3, 700))  # unwrapped positions: wrapped by the search
    np.testing.assert_allclose(nearest_distances(q, t, L), brute_nearest(q, t, L), rtol=1e-12)
    np.testing.assert_allclose(
        nearest_distances(t + 2 * L, t, L, exclude_self=True),
        brute_nearest(t, t, L, exclude_self=True),
        rtol=1e-12,
    )


def test_nearest_distance_theory_against_monte_carlo():
    """Gamma(4/3) (3/(4 pi n))^(1/3) is the Poisson limit: exact for M uniform points up to
    O(1/M) while the nearest point is well inside half the box (n L^3 >> 1). At M = 1000 the
    Monte Carlo (10 target sets x 4000 uniform query points) has a relative SE of ~0.3 %
    (SD of one set's mean ~1 %), so the tolerance is 1.5 % (~5 SE; the O(1/M) bias is 0.1 %).
    At M = 1 (n L^3 = 1) the formula is off by 13 %: it cannot pass by accident."""
    M = 1000
    ratios = []
    for s in range(10):
        rng = np.random.default_rng(100 + s)
        t = rng.uniform(0, L, (3, M))
        q = rng.uniform(0, L, (3, 4000))
        ratios.append(brute_nearest(q, t, L).mean() / nearest_distance_uniform(M, L))
    assert np.mean(ratios) == pytest.approx(1.0, abs=0.015)
    # nearest neighbours within the set: the same law for the M - 1 others
    t = np.random.default_rng(7).uniform(0, L, (3, M))
    d_tt = brute_nearest(t, t, L, exclude_self=True).mean()
    assert d_tt / nearest_distance_uniform(M - 1, L) == pytest.approx(1.0, abs=0.04)
    # one point: the mean minimum-image distance is that of a uniform point in the cube
    # [-L/2, L/2]^3 from its centre, 0.4803 L; the formula's ball reaches beyond the box
    # and gives 0.554 L, so it fails where n L^3 is not large
    rng = np.random.default_rng(9)
    one = np.mean(
        [
            brute_nearest(rng.uniform(0, L, (3, 4000)), rng.uniform(0, L, (3, 1)), L).mean()
            for _ in range(10)
        ]
    )
    assert one / L == pytest.approx(0.4803, abs=0.005)
    assert one / nearest_distance_uniform(1, L) < 0.9
    # clustered targets (all in one eighth of the box) leave voids: the ratio is well above 1
    clustered = rng.uniform(0, L / 2, (3, M))
    q = rng.uniform(0, L, (3, 4000))
    assert nearest_distances(q, clustered, L).mean() / nearest_distance_uniform(M, L) > 2.0


# ---- table -----------------------------------------------------------------------------------

CARD = dict(box_size=L, integral_length=L / 4, eta=0.05, tau_eta=0.1, T_E=0.5)


def fake_guided(chi, pos0, modes, R0):
    """A guided run dataset: chi_z, positions, modes and |R| (what the table reads)."""
    n, nt = len(chi), len(modes[0])
    pos0 = np.asarray(pos0, dtype=np.float64)
    data = {
        c: (("trajectory", "time"), np.repeat(pos0[i][:, None], nt, axis=1))
        for i, c in enumerate("xyz")
    }
    R = np.full((n, nt), np.nan)
    R[:, 0] = R0
    data |= {
        "chi_z": (("trajectory",), np.asarray(chi, dtype=np.float64)),
        "mode": (("trajectory", "time"), np.asarray(modes, dtype=np.int8)),
        "R": (("trajectory", "time"), R),
    }
    return xr.Dataset(
        data,
        coords={"trajectory": np.arange(n), "time": np.arange(nt) * 0.1},
        attrs=dict(tau_eta=0.1, T_E=0.5, eta=0.05, run_key="k"),
    )


def test_density_row_by_hand():
    Tr, Ic, Bl = MODE_TRACK, MODE_INTERCEPT, MODE_BASELINE
    # three swimmers at t0; the same positions in both runs (paired)
    pos0 = [[0.1, 3.0, L - 0.1], [0.0, 3.0, 0.0], [0.0, 3.0, 0.0]]
    modes = [[Ic, Ic, Tr, Tr], [Ic, Tr, Tr, Tr], [Bl, Bl, Bl, Bl]]
    alt = fake_guided([0.5, 0.7, 0.2], pos0, modes, [0.2, 0.3, np.nan])
    ref = fake_guided([0.4, 0.4, 0.3], pos0, modes, [0.2, 0.3, np.nan])
    # two targets at t0: at the origin (unwrapped one box up in x) and at (3, 3, 0)
    targets = xr.Dataset(
        {
            "x": (("target", "time"), [[L, L], [3.0, 3.0]]),
            "y": (("target", "time"), [[0.0, 0.0], [3.0, 3.0]]),
            "z": (("target", "time"), [[0.0, 0.0], [0.0, 0.0]]),
            "chi_z": (("target",), [0.9, 0.6]),
        },
        attrs=dict(n_pool=26, threshold_chi_z=0.6),
    )
    row = density_row(alt, ref, targets, CARD)
    assert row["n_target"] == 2 and row["n_pool"] == 26
    assert row["threshold_chi_z"] == 0.6
    assert row["targets_mean_chi_z"] == pytest.approx(0.75)
    assert row["L_box_L"] == pytest.approx(4.0)
    assert row["n_L3"] == pytest.approx(2 / 64)
    # paired: differences 0.1, 0.3, -0.1 -> mean 0.1, SD 0.2, SE 0.2 / sqrt 3
    assert row["diff"] == pytest.approx(0.1)
    assert row["se_within"] == pytest.approx(0.2 / math.sqrt(3))
    assert row["mean_alt"] == pytest.approx(1.4 / 3)
    # swimmer 0 at (0.1, 0, 0) is 0.1 from the origin target; swimmer 1 at (3, 3, 3) is 3
    # from (3, 3, 0); swimmer 2 at (L - 0.1, 0, 0) is 0.1 (minimum image)
    d = np.array([0.1, 3.0, 0.1])
    assert row["d_near_L"] == pytest.approx(d.mean() / (L / 4))
    assert row["d_near_eta"] == pytest.approx(d.mean() / 0.05)
    uni = math.gamma(4 / 3) * (3 / (4 * math.pi * 2 / L**3)) ** (1 / 3)
    assert row["d_near_uniform_L"] == pytest.approx(uni / (L / 4))
    assert row["d_near_ratio"] == pytest.approx(d.mean() / uni)
    # the two targets: sqrt(3^2 + 3^2) apart (no shorter image: both offsets < L/2)
    d_tt = math.hypot(3.0, 3.0)
    uni1 = math.gamma(4 / 3) * (3 / (4 * math.pi * 1 / L**3)) ** (1 / 3)
    assert row["d_tt_ratio"] == pytest.approx(d_tt / uni1)
    # interception: first tracking at 0.2 and 0.1 (1 and 2 tau_eta), swimmer 2 never tracks
    assert row["T_int_median_tau_eta"] == pytest.approx(1.5)
    assert row["frac_never_track"] == pytest.approx(1 / 3)
    assert row["R_first_eta"] == pytest.approx(0.25 / 0.05)
    assert row["R_first_L"] == pytest.approx(0.25 / (L / 4))


def test_density_spread_by_hand():
    rows = []
    for flow, (diff, se) in {"a": (0.1, 0.01), "b": (0.3, 0.03), "c": (0.2, 0.02)}.items():
        rows.append(
            dict(
                flow=flow,
                v_s=2.0,
                design="top",
                n_target=250,
                strategy="greedy",
                diff=diff,
                se_within=se,
                mean_alt=0.5 + diff,
                se_alt=0.05,
            )  # fmt: skip
        )
    s = density_spread(pd.DataFrame(rows), values=("diff", "mean_alt"))
    d = s[s["quantity"] == "diff"].iloc[0]
    assert d["mean"] == pytest.approx(0.2)
    assert d["sd_flows"] == pytest.approx(0.1)  # SD of 0.1, 0.3, 0.2 (ddof 1)
    assert d["se_flows"] == pytest.approx(0.1 / math.sqrt(3))
    assert d["mean_se_within"] == pytest.approx(0.02)
    assert d["n_flows"] == 3
    m = s[s["quantity"] == "mean_alt"].iloc[0]
    assert m["mean"] == pytest.approx(0.7) and m["mean_se_within"] == pytest.approx(0.05)


# ---- workflow and figure ---------------------------------------------------------------------


def test_the_study_plans_its_jobs_and_only_with_its_key(tmp_path, snakemake_runner):
    import re

    import yaml
    from conftest import job_counts

    from test_config import ROOT

    extra = tmp_path / "density.yaml"
    extra.write_text(
        yaml.safe_dump({"density_study": {"v_s": ["2.0 u_rms"], "n_target": [10, 20, 40]}})
    )
    r = snakemake_runner(
        tmp_path / "work", "-n", "results/studies/density/table.csv",
        configs=[ROOT / "config/smoke.yaml", extra],
    )  # fmt: skip
    out = r.stdout + r.stderr
    counts = job_counts(out)
    # smoke: 5 pool runs of 64 swimmers per speed, 20 targets (fraction 1/16): frac40 takes
    # 128 trajectories per run, so replicate 1 of every pool run; frac10 the first 32
    assert counts["density_local_run"] == 5, counts
    assert counts["density_targets"] == 4  # top10, top40, frac10, frac40 (20: the ordinary)
    assert counts["study_guided_run"] == 4 * 2  # populations x strategies
    assert counts["density_table"] == 1
    planned = set(re.findall(r"results/studies/density/\S+?\.zarr", out))
    assert "results/studies/density/smoke24/pool/vs2/surf-0.5-r1.zarr" in planned
    assert "results/studies/density/smoke24/frac40/guided/paper/vs2/pred.zarr" in planned
    assert not any("top20" in p or "frac20" in p or "-r2" in p for p in planned)
    # without its key the study's rules are not read
    r = snakemake_runner(tmp_path / "plain", "-n", configs=[ROOT / "config/smoke.yaml"])
    assert "density" not in r.stdout + r.stderr


def test_density_figure_is_written(tmp_path):
    from turbnav.study.figures.density import figure_density

    rows = []
    for design in ("top", "frac"):
        for n in (250, 1000, 4000):
            for q in ("diff", "R_first_L", "T_int_median_T_E", "d_near_L", "d_near_uniform_L"):
                rows.append(
                    dict(v_s=2.0, design=design, n_target=n, strategy="greedy", quantity=q,
                         mean=1.0 / n, sd_flows=0.1 / n, se_flows=0.05 / n, n_flows=4)
                )  # fmt: skip
    out = figure_density(pd.DataFrame(rows), tmp_path / "density")
    assert [p[-3:] for p in out] == ["pdf", "png"]
    assert all((tmp_path / f"density.{e}").stat().st_size > 1000 for e in ("pdf", "png"))
