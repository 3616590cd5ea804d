"""Replicates of guided and swarm runs (issue 24, item 1): replicate 0 is the run of old bit for
bit, the others start elsewhere; the summaries' statistics over replicates, the interval-mean
vertical velocity of Figs. 3 and 5, the headline's SE columns and the config keys, each
against an independent computation."""

import math
import re
import statistics
import zlib

import numpy as np
import pandas as pd
import pytest
import xarray as xr
import yaml

from turbnav.core.errors import ConfigError
from turbnav.core.units import fmt_value
from turbnav.flows.analytic import random_modes, sample_on_grid
from turbnav.flows.fields import GridFlow
from turbnav.pipeline.config import load_schema, swarm_sizes, swarm_variants, validate_config
from turbnav.swim.runsetup import initial_positions, replicate_key

from test_config import ROOT, SCHEMA, default

L = 2 * np.pi
VARIANT = {
    "r_track_eta": 4,
    "image_dz_eta": 100,
    "aim_margin_eta": 4,
    "smoothing_tau_eta": 1.0,
    "n_candidates": 10,
}
# the baseline of v_s = 0.5 as an optimum table has it (what baseline_of reads)
OPTIMUM = pd.DataFrame(
    [dict(v_s=0.5, strategy="surf", param_opt=1.0, baseline=True, mean=0.1, se=0.01)]
)


def old_positions(n, seed, key):
    """Initial positions as the runs drew them before replicates existed: the seed sequence
    of (seed, CRC-32 of the key), written out here rather than through run_seed."""
    return initial_positions(n, L, np.random.SeedSequence([seed, zlib.crc32(key.encode())]))


@pytest.fixture(scope="module")
def flow_and_card():
    modes = random_modes(16, 3, seed=4, amplitude=1.0)
    times = np.arange(12) * 0.1
    flow = GridFlow(sample_on_grid(modes, 24, times, L), times, 0.1, L)
    card = dict(
        u_rms=1.0,
        eta=0.05,
        tau_eta=0.1,
        u_eta=0.5,
        T_E=0.5,
        box_size=L,
        Re_lambda=1.0,
        integral_length=1.0,
        T_L=0.5,
    )
    return flow, card


def test_replicate_key():
    assert replicate_key("vs0.5/swarm", 0) == "vs0.5/swarm"
    assert replicate_key("vs0.5/swarm", 3) == "vs0.5/swarm/r3"
    for bad in (-1, 1.5):
        with pytest.raises(ValueError, match="replicate must be an integer >= 0"):
            replicate_key("k", bad)


def test_swarm_replicates_start_apart_and_replicate_0_is_the_run_of_old(flow_and_card):
    from turbnav.swim.swarm_runs import SwarmRunSpec, run_swarm

    flow, card = flow_and_card

    def run(replicate):
        spec = SwarmRunSpec(
            0.5, 0.25, 1.0, "t", VARIANT, n_swimmers=40, seed=11, dt_ctrl_tau_eta=0.5,
            substeps=4, replicate=replicate,
        )  # fmt: skip
        return spec, run_swarm(flow, card, spec, OPTIMUM, progress=False)

    s0, r0 = run(0)
    s1, r1 = run(1)
    start = lambda ds: np.stack([ds[c].values[:, 0] for c in ("x", "y", "z")])  # noqa: E731
    # replicate 0: today's key "vs<v_s>/swarm", hence today's positions and run key
    assert s0.seed_key() == "vs0.5/swarm" and s0.key() == "t-horizon/vs0.5/p0.25-Tp1"
    np.testing.assert_array_equal(start(r0), old_positions(40, 11, "vs0.5/swarm"))
    assert r0.attrs["replicate"] == 0 and r0.attrs["run_key"] == s0.key()
    # replicate 1: its own key and positions, so its own swarm
    assert s1.seed_key() == "vs0.5/swarm/r1" and s1.key() == "t-horizon/vs0.5/p0.25-Tp1-r1"
    np.testing.assert_array_equal(start(r1), old_positions(40, 11, "vs0.5/swarm/r1"))
    assert not np.isclose(start(r0), start(r1)).any()
    assert r1.attrs["replicate"] == 1
    assert not np.allclose(r0.chi_z.values.mean(), r1.chi_z.values.mean())
    # the default spec is replicate 0, bit for bit
    _, again = run(0)
    np.testing.assert_array_equal(again.z.values, r0.z.values)


def test_guided_replicates_pair_the_strategies_and_keep_replicate_0():
    from turbnav.swim.guided_common import guided_setup
    from turbnav.swim.guided_runs import GuidedRunSpec

    class Flow:  # what guided_setup reads of a flow: the box and the time range
        box_size = L
        t_range = (0.0, 1.0)

    card = dict(u_rms=1.0, eta=0.05, tau_eta=0.1, u_eta=0.5, T_E=0.5, box_size=L)
    card.update(integral_length=1.0, T_L=0.5)

    def start(strategy, replicate):
        spec = GuidedRunSpec(
            strategy, 0.5, "t", VARIANT, n_swimmers=30, seed=7, replicate=replicate
        )
        *_, pos0, _, _ = guided_setup(Flow(), card, spec, OPTIMUM, spec.seed_key())
        return spec, pos0

    g0, p0 = start("greedy", 0)
    assert g0.seed_key() == "vs0.5/guided" and g0.key() == "t/vs0.5/greedy"
    np.testing.assert_array_equal(p0, old_positions(30, 7, "vs0.5/guided"))
    g2, p2 = start("greedy", 2)
    _, q2 = start("pred", 2)
    assert g2.key() == "t/vs0.5/greedy-r2"
    np.testing.assert_array_equal(p2, q2)  # greedy and pred of a replicate: paired
    np.testing.assert_array_equal(p2, old_positions(30, 7, "vs0.5/guided/r2"))
    assert not np.isclose(p0, p2).any()


# ---- summaries ------------------------------------------------------------------------------


def fake_swarm(chi, p_target, replicate, variant="paper", v_s=0.5, role_frac=0.25, n_t=5):
    """A swarm dataset with what the summary reads (chi_z, role, attributes)."""
    n = chi.size
    role = np.zeros((n, n_t), np.int8)
    role[: int(role_frac * n)] = 1
    return xr.Dataset(
        {"chi_z": ("trajectory", chi), "role": (("trajectory", "time"), role)},
        attrs=dict(
            variant=variant,
            j_stay="horizon",
            v_s_u_rms=v_s,
            v_s_u_eta=2 * v_s,
            speed=f"{v_s:g}",
            p_target=p_target,
            T_p_T_E=1.0,
            replicate=replicate,
            run_key=f"{variant}-horizon/vs{v_s:g}/p{p_target:g}-Tp1"
            + (f"-r{replicate}" if replicate else ""),
        ),
    )


def test_swarm_summary_over_replicates():
    from turbnav.study.summaries import swarm_run_table, swarm_summary

    rng = np.random.default_rng(3)
    chis = {(p, r): rng.normal(0.3 + r * 0.05, 0.4, 50) for p in (0.5, 1.0) for r in range(3)}
    runs = [fake_swarm(c, p, r) for (p, r), c in chis.items()]
    runs.append(fake_swarm(rng.normal(0.2, 0.4, 80), 0.5, 0, variant="other"))  # R = 1
    optimum = OPTIMUM.assign(v_s=0.5)
    table = swarm_summary(runs, optimum)
    assert len(table) == 3 and len(swarm_run_table(runs, optimum)) == 7
    for p in (0.5, 1.0):
        row = table[(table.variant == "paper") & (table.p_target == p)].iloc[0]
        means = [sum(chis[p, r]) / 50 for r in range(3)]  # per-run <chi_z>, plain Python
        sd = statistics.stdev(means)
        within = sum(statistics.stdev(chis[p, r]) / math.sqrt(50) for r in range(3)) / 3
        assert row["n_replicates"] == 3 and row["replicates"] == "0 1 2"
        assert row["mean"] == pytest.approx(sum(means) / 3, rel=1e-13)
        assert row["sd_replicates"] == pytest.approx(sd, rel=1e-12)
        assert row["se_replicates"] == pytest.approx(sd / math.sqrt(3), rel=1e-12)
        assert row["se_within_run"] == pytest.approx(within, rel=1e-12)
        assert row["se"] == row["se_replicates"] and row["se_source"] == "replicates"
        assert row["diff_se"] == pytest.approx(math.hypot(sd / math.sqrt(3), 0.01), rel=1e-12)
        assert row["n"] == 50 and row["n_swimmers"] == 50
        assert row["run_key"] == f"paper-horizon/vs0.5/p{p:g}-Tp1"  # replicate 0's key
        assert row["f_target_time"] == pytest.approx(12 / 50)  # int(0.25 * 50) targets
    one = table[table.variant == "other"].iloc[0]
    assert one["n_replicates"] == 1 and math.isnan(one["se_replicates"])
    assert math.isnan(one["sd_replicates"]) and one["se_source"] == "within_run"
    assert (
        one["se"]
        == one["se_within_run"]
        == pytest.approx(statistics.stdev(runs[-1].chi_z.values) / math.sqrt(80), rel=1e-12)
    )


def test_one_replicate_keeps_the_columns_of_old():
    """With one replicate the columns the tables had before replicates keep their values:
    the run's own statistics (written out here from its chi_z)."""
    from turbnav.study.summaries import swarm_summary

    rng = np.random.default_rng(5)
    chi = rng.normal(0.1, 0.3, 64)
    row = swarm_summary([fake_swarm(chi, 0.5, 0)], OPTIMUM).iloc[0]
    assert row["mean"] == chi.mean() and row["std"] == chi.std(ddof=1)
    assert row["se"] == chi.std(ddof=1) / np.sqrt(64) and row["n"] == 64
    assert row["diff"] == chi.mean() - 0.1 and row["diff_se"] == np.hypot(row["se"], 0.01)
    old = ["variant", "j_stay", "speed", "v_s", "v_s_u_eta", "p_target", "T_p_T_E", "mean"]
    assert list(swarm_summary([fake_swarm(chi, 0.5, 0)], OPTIMUM).columns[:8]) == old


def fake_guided(chi, strategy, replicate, n_t=4):
    """A guided dataset: every swimmer in baseline mode, the first replicate + 1 of them
    tracking at t = 0."""
    from turbnav.swim.modes import MODE_BASELINE, MODE_TRACK

    n = chi.size
    mode = np.full((n, n_t), MODE_BASELINE, np.int8)
    mode[: replicate + 1, 0] = MODE_TRACK
    return xr.Dataset(
        {
            "chi_z": ("trajectory", chi),
            "mode": (("trajectory", "time"), mode),
            "n_z": (("trajectory", "time"), np.ones((n, n_t))),
            "R": (("trajectory", "time"), np.ones((n, n_t))),
        },
        attrs=dict(
            variant="paper",
            heading="reaim",
            strategy=strategy,
            v_s_u_rms=0.5,
            v_s_u_eta=1.0,
            speed="0.5",
            baseline_strategy="surf",
            baseline_param=1.0,
            eta=0.05,
            replicate=replicate,
            run_key=f"paper/vs0.5/{strategy}" + (f"-r{replicate}" if replicate else ""),
        ),
    )


def test_guided_summary_over_replicates():
    from turbnav.study.summaries import guided_summary

    rng = np.random.default_rng(8)
    chis = {(s, r): rng.normal(0.2, 0.3, 40) for s in ("greedy", "pred") for r in range(2)}
    table = guided_summary([fake_guided(c, s, r) for (s, r), c in chis.items()], OPTIMUM)
    assert list(table.strategy) == ["greedy", "pred"]
    for _, row in table.iterrows():
        means = [statistics.fmean(chis[row.strategy, r]) for r in range(2)]
        assert row["se_replicates"] == pytest.approx(
            statistics.stdev(means) / math.sqrt(2), rel=1e-12
        )
        assert row["ratio"] == pytest.approx(statistics.fmean(means) / 0.1, rel=1e-12)
        assert row["n_replicates"] == 2 and row["f_baseline_end"] == 1.0
        assert row["f_track_t0"] == pytest.approx((1 / 40 + 2 / 40) / 2, rel=1e-12)


# ---- interval-mean vertical velocity ----------------------------------------------------------


def fake_trajectories(n=7, n_t=9, seed=2):
    rng = np.random.default_rng(seed)
    time = 0.3 + np.cumsum(rng.uniform(0.04, 0.06, n_t))  # uneven intervals
    z = np.cumsum(rng.normal(0.0, 0.1, (n, n_t)), axis=1) + 50.0  # unwrapped, far from 0
    ds = xr.Dataset(
        {
            "z": (("trajectory", "time"), z),
            "v_z": (("trajectory", "time"), rng.normal(0, 1, (n, n_t)).astype(np.float32)),
            "n_z": (("trajectory", "time"), rng.uniform(-1, 1, (n, n_t)).astype(np.float32)),
            "role": (("trajectory", "time"), rng.integers(0, 2, (n, n_t)).astype(np.int8)),
        },
        coords={"time": time},
        attrs=dict(tau_eta=0.05, u_rms=2.0, v_s=0.7),
    )
    return ds, time, z


def test_interval_mean_series_against_a_loop():
    from turbnav.study.guided_series import mean_vz_series
    from turbnav.study.swarm_series import baseline_split_series, role_vz_series

    ds, time, z = fake_trajectories()
    n, n_t = z.shape
    role = ds["role"].values
    vz_inst = ds["v_z"].values.astype(np.float64)
    uz = vz_inst - 0.7 * ds["n_z"].values.astype(np.float64)
    t, mean = mean_vz_series(ds)
    roles = role_vz_series(ds)
    split = baseline_split_series(ds)
    assert t.size == mean.size == n_t - 1
    for k in range(n_t - 1):
        assert t[k] == pytest.approx((time[k] - time[0]) / 0.05, rel=1e-13)
        v = [(z[i, k + 1] - z[i, k]) / (time[k + 1] - time[k]) / 2.0 for i in range(n)]
        assert mean[k] == pytest.approx(sum(v) / n, rel=1e-12)
        tg = [v[i] for i in range(n) if role[i, k] == 1]
        pu = [v[i] for i in range(n) if role[i, k] != 1]
        assert roles["targets"][k] == pytest.approx(sum(tg) / len(tg) if tg else 0.0, abs=1e-12)
        assert roles["pursuers"][k] == pytest.approx(sum(pu) / len(pu) if pu else 0.0, abs=1e-12)
        assert roles["n_targets"][k] == len(tg)
        # the halves by the flow velocity at t_k (ties to the lower index), then their swim
        top = sorted(range(n), key=lambda i: (-uz[i, k], i))[: n // 2]
        bottom = [i for i in range(n) if i not in top]
        assert split["top"][k] == pytest.approx(sum(v[i] for i in top) / len(top), rel=1e-12)
        assert split["bottom"][k] == pytest.approx(
            sum(v[i] for i in bottom) / len(bottom), rel=1e-12
        )


def test_mean_over_replicates_skips_nan():
    from turbnav.study.guided_series import mean_over_replicates

    t = np.array([0.0, 1.0, 2.0])
    a = {"t_tau_eta": t, "x": np.array([1.0, np.nan, np.nan])}
    b = {"t_tau_eta": t, "x": np.array([3.0, 4.0, np.nan])}
    m = mean_over_replicates([a, b])
    np.testing.assert_array_equal(m["x"], [2.0, 4.0, np.nan])
    assert m["n_replicates"] == 2
    with pytest.raises(ValueError, match="different time axes"):
        mean_over_replicates([a, {"t_tau_eta": t + 1, "x": t}])


# ---- the headline's SE columns ----------------------------------------------------------------


def test_headline_gives_both_standard_errors():
    from turbnav.study.headline import headline_table

    optimum = pd.DataFrame(
        [dict(v_s=v, strategy="surf", param_opt=1.0, baseline=True, mean=0.1, se=0.01)
         for v in (2.0, 4.0)]
    )  # fmt: skip
    guided = pd.DataFrame(
        [dict(variant="paper", v_s=v, strategy=s, mean=0.4, se=0.02, ratio=4.0,
              baseline_mean=0.1, baseline_se=0.01)
         for v in (2.0, 4.0) for s in ("greedy", "pred")]
    )  # fmt: skip
    swarm = pd.DataFrame(
        [dict(variant="paper", j_stay="horizon", n_swimmers=n, v_s=v, T_p_T_E=1.0,
              p_target=0.5, mean=m, baseline_mean=0.1, baseline_se=0.01, diff=m - 0.1,
              se=0.03, se_replicates=0.03, se_within_run=0.008, n_replicates=4)
         for v, m in ((2.0, 0.09), (4.0, 0.3)) for n in (1000, 3000)]
    )  # fmt: skip
    swarm.loc[swarm.n_swimmers == 3000, "mean"] = 9.0  # another size: never the headline's
    card = dict(Re_lambda=40, L_box_over_eta=98, duration_tau_eta=60, duration_T_L=5,
                u_rms=1.0, u_eta=0.3)  # fmt: skip
    t = headline_table(optimum, guided, swarm, card, "paper", "paper-horizon", 1000)
    t = t.set_index("quantity")
    d = t.loc[[q for q in t.index if q.startswith("swarm at v_s = 2")][0]]
    assert d["this_run"] == pytest.approx(-0.01)
    assert d["se_replicates"] == pytest.approx(math.hypot(0.03, 0.01))
    assert d["se_within_run"] == pytest.approx(math.hypot(0.008, 0.01))
    assert d["se"] == d["se_replicates"] and d["n_replicates"] == 4
    f = t.loc[[q for q in t.index if q.startswith("swarm at v_s = 4 (T_p")][0]]
    assert f["this_run"] == pytest.approx(0.75)
    assert f["se_replicates"] == pytest.approx(0.75 * math.hypot(0.03 / 0.3, 0.02 / 0.4))
    assert f["se_within_run"] == pytest.approx(0.75 * math.hypot(0.008 / 0.3, 0.02 / 0.4))
    g = t.loc["best guided <chi_z> (max over v_s and strategy)"]  # a table of old: within-run
    assert math.isnan(g["se_replicates"]) and g["se"] == g["se_within_run"] == 0.02


# ---- config keys ------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "edit, key, allowed",
    [
        (lambda c: c["swarm"].update(replicates=0), "swarm.replicates", ">= 1"),
        (lambda c: c["swarm"].update(replicates=1.5), "swarm.replicates", "integer"),
        (lambda c: c["guided"].update(replicates=0), "guided.replicates", ">= 1"),
        (lambda c: c["swarm"].update(n_swimmers=[1000, 1]), r"swarm.n_swimmers\[1\]", ">= 2"),
        (lambda c: c["swarm"].update(n_swimmers=[]), "swarm.n_swimmers", "at least 1"),
        (lambda c: c["swarm"].update(n_swimmers="many"), "swarm.n_swimmers", "type"),
        (
            lambda c: c["swarm"].update(compare_variants=["paper", "nope"]),
            r"swarm.compare_variants\[1\]",
            "'nope' is not a guided or swarm variant",
        ),
        (lambda c: c["swarm"].update(compare_variants="paper"), "swarm.compare_variants", "array"),
    ],
)
def test_bad_replicate_keys_name_the_key(edit, key, allowed):
    cfg = default()
    edit(cfg)
    with pytest.raises(ConfigError) as e:
        validate_config(cfg, SCHEMA)
    assert re.search(rf"config key {key}: .*{re.escape(allowed)}", str(e.value)), str(e.value)


def test_swarm_sizes_and_variants():
    cfg = validate_config(default(), SCHEMA)
    assert cfg["guided"]["replicates"] >= 1 and cfg["swarm"]["replicates"] >= 1
    cfg["swarm"]["n_swimmers"] = None
    assert swarm_sizes(cfg) == [cfg["swimmers"]["n_swimmers"]]
    cfg["swarm"]["n_swimmers"] = 500
    assert swarm_sizes(cfg) == [500]
    cfg["swarm"]["n_swimmers"] = [3000, 1000]
    assert swarm_sizes(cfg) == [3000, 1000]
    cfg["swarm"].update(variant="paper", compare_variants=["rescaled", "paper"])
    assert swarm_variants(cfg) == ["paper", "rescaled"]
    bare = default()
    for k in ("replicates", "compare_variants"):
        bare["swarm"].pop(k, None)
    bare["guided"].pop("replicates", None)
    validate_config(bare, SCHEMA)  # the schema's defaults: one replicate, no comparison
    assert bare["swarm"]["replicates"] == bare["guided"]["replicates"] == 1
    assert bare["swarm"]["compare_variants"] == []


# ---- run paths and the DAG: every replicate, size and variant is a job, every one gathered --


def test_one_replicate_has_the_run_paths_of_old():
    from turbnav.pipeline.runpaths import RunPaths, replicate_of, replicate_part

    cfg = validate_config(default(), SCHEMA)
    cfg["swarm"]["replicates"] = cfg["guided"]["replicates"] = 1
    runs = RunPaths(cfg)
    old = [  # the paths the rules wrote before replicates existed (common.smk of 8a08aba)
        f"results/swarm/dns64/paper-horizon/vs{vs}/p{fmt_value(p)}-Tp{fmt_value(t)}.zarr"
        for vs in ("2", "4")
        for p in cfg["swarm"]["p_target"]
        for t in cfg["swarm"]["T_p_T_E"]
    ]
    assert runs.swarm_runs("dns64") == old
    assert runs.guided_runs("dns64", ["paper"], ["2"]) == [
        "results/guided/dns64/paper/vs2/greedy.zarr",
        "results/guided/dns64/paper/vs2/pred.zarr",
    ]
    cfg["swarm"].update(replicates=2, n_swimmers=[1000, 300])
    runs = RunPaths(cfg)
    assert runs.swarm_replicates("f", "4", "0.5", "1", n=300) == [
        "results/swarm/f/paper-horizon/vs4/p0.5-Tp1-N300.zarr",
        "results/swarm/f/paper-horizon/vs4/p0.5-Tp1-N300-r1.zarr",
    ]
    assert len(runs.swarm_runs("f")) == 2 * len(old) * 2
    assert runs.size_of("") == 1000 and runs.size_of("-N300") == 300
    assert [replicate_of(replicate_part(r)) for r in range(3)] == [0, 1, 2]


def test_the_workflow_runs_and_gathers_every_replicate(tmp_path, snakemake_runner):
    over = {
        "guided": {"replicates": 2},
        "swarm": {
            "replicates": 3,
            "compare_variants": ["rescaled"],
            "n_swimmers": [64, 32],
            "p_target": [0.5, 1.0],
        },
    }
    extra = tmp_path / "extra.yaml"
    extra.write_text(yaml.safe_dump(over))
    r = snakemake_runner(
        tmp_path / "work",
        "-n",
        "results/swarm/smoke24/paper-horizon/summary.csv",
        "results/guided/smoke24/summary.csv",
        "results/figures/fig5.pdf",
        configs=[ROOT / "config/smoke.yaml", extra],
    )
    out = r.stdout + r.stderr
    from conftest import job_counts

    counts = job_counts(out)
    # 2 variants x 2 sizes x 1 speed x 2 p_target x 1 T_p x 3 replicates
    assert counts["swarm_run"] == 24, counts
    assert counts["guided_run"] == 2 * 2 * 2 * 2  # variants x speeds x strategies x replicates
    outputs = set(re.findall(r"results/(?:swarm|guided)/\S+?\.zarr", out))
    for name in (
        "swarm/smoke24/paper-horizon/vs2/p0.5-Tp1.zarr",  # the path of old
        "swarm/smoke24/paper-horizon/vs2/p0.5-Tp1-r2.zarr",
        "swarm/smoke24/paper-horizon/vs2/p0.5-Tp1-N32-r1.zarr",
        "swarm/smoke24/rescaled-horizon/vs2/p1-Tp1-N32.zarr",
        "guided/smoke24/paper/vs2/pred.zarr",
        "guided/smoke24/rescaled/vs0.5/greedy-r1.zarr",
    ):
        assert f"results/{name}" in outputs, name
    assert not any("-r0" in o or "-N64" in o for o in outputs)


def test_shipped_smoke_config_has_replicates():
    smoke = yaml.safe_load((ROOT / "config/smoke.yaml").read_text())
    assert smoke["swarm"]["replicates"] == 2
    assert load_schema(ROOT / "workflow/schemas/config.schema.yaml")  # parses
