"""The workflow end to end on the smoke config, and its start-up validation.

Each test runs Snakemake in a temporary working directory (``--directory``), so the
repository's own ``results/`` is never touched.
"""

from pathlib import Path

import pytest
import yaml
from conftest import job_counts, run_snakemake

ROOT = Path(__file__).resolve().parents[1]
SMOKE = ROOT / "config" / "smoke.yaml"


def smoke(workdir, *args, extra_config=(), check=True):
    """Snakemake on the smoke config, then ``extra_config`` over it, in ``workdir``."""
    return run_snakemake(workdir, *args, configs=[SMOKE, *extra_config], check=check)


def test_bad_config_stops_before_any_job(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(
        yaml.safe_dump({"local": {"v_s": [], "theta_c_deg": [30], "tau_surf_tau_eta": [1]}})
    )
    r = smoke(tmp_path, "-n", extra_config=[bad], check=False)
    assert r.returncode != 0
    out = r.stdout + r.stderr
    assert "config key local.v_s" in out and "at least 1 item" in out
    assert not (tmp_path / "results").exists()


def test_unknown_source_named(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump({"flow": {"name": "x", "source": "ftp"}}))
    r = smoke(tmp_path, "-n", extra_config=[bad], check=False)
    assert r.returncode != 0 and "config key flow.source" in (r.stdout + r.stderr)


def test_lint_clean(tmp_path):
    r = smoke(tmp_path, "--lint", check=False)
    out = r.stdout + r.stderr
    assert r.returncode == 0, out[-3000:]
    assert "Lints for" not in out, out[-3000:]


def _eq5(ds):
    """chi_z of every swimmer of a run dataset from its stored z (paper Eq. 5): the
    vertical displacement less v_s T, over u_rms T (v_s, u_rms in simulation units)."""
    z = ds["z"].values
    t = ds["time"].values
    T = t[-1] - t[0]
    return (z[:, -1] - z[:, 0] - ds.attrs["v_s"] * T) / (ds.attrs["u_rms"] * T)


def _close(a, b, rtol=1e-6, atol=1e-9):
    """Equal to the precision of a CSV table (8 significant digits written)."""
    import math

    return math.isclose(float(a), float(b), rel_tol=rtol, abs_tol=atol)


def check_smoke_numbers(workdir):
    """The smoke run's tables recomputed from its stored trajectories, independently of the
    study code: every run's chi_z from its z (Eq. 5), every summary mean and SE from those
    chi_z, the optimum table's choices (the largest mean per strategy and speed; the
    baseline the better of CGA and surfing), the guided runs' mode fractions (track,
    intercept and baseline add up to every swimmer at every time; the summary's end
    fractions), the swarm's role fraction (exactly round(p_target N) targets at every
    time), the swarm at p_target = 1 against a local run of the baseline strategy from
    the swarm's own initial positions, and the headline's rows."""
    import json
    import math

    import numpy as np

    from turbnav.core.units import Units
    from turbnav.flows.storeflow import StoreFlow
    from turbnav.io.results import open_dataset
    from turbnav.io.tables import read_table
    from turbnav.swim.integrate import simulate
    from turbnav.swim.modes import MODE_BASELINE, MODE_INTERCEPT, MODE_TRACK, ROLE_TARGET
    from turbnav.swim.registry import local_strategy

    res = Path(workdir) / "results"
    card = json.loads((res / "flow/smoke24/flow_card.json").read_text())

    def runs(pattern):
        out = []
        for p in sorted(res.glob(pattern)):
            ds = open_dataset(p)
            chi = _eq5(ds)
            np.testing.assert_allclose(ds["chi_z"].values, chi, rtol=0, atol=1e-12, err_msg=p)
            assert ds.attrs["u_rms"] == pytest.approx(card["u_rms"], rel=1e-12)
            assert ds.attrs["v_s"] == pytest.approx(ds.attrs["v_s_u_rms"] * card["u_rms"])
            out.append((ds, chi))
        assert out, pattern
        return out

    # local runs: the summary's statistics of each run, the optimum's choices
    local = {ds.attrs["run_key"]: chi for ds, chi in runs("local/smoke24/vs*/*.zarr")}
    summary = read_table(res / "local/smoke24/summary.csv")
    assert len(summary) == len(local) == 2 * 5
    for row in summary.itertuples():
        chi = local[row.run_key]
        assert row.n == chi.size == 64
        assert _close(row.mean, chi.mean()), row.run_key
        assert _close(row.se, chi.std(ddof=1) / math.sqrt(chi.size)), row.run_key
    optimum = read_table(res / "local/smoke24/optimum.csv")
    for v_s, g in summary.groupby("v_s"):
        best = {}
        for strategy in ("cga", "surf"):
            rows = g[g.strategy == strategy]
            top = rows.iloc[int(np.argmax(rows["mean"].to_numpy()))]
            opt = optimum[np.isclose(optimum.v_s, v_s) & (optimum.strategy == strategy)]
            assert len(opt) == 1 and float(opt.param_opt.iloc[0]) == float(top.param)
            assert _close(opt["mean"].iloc[0], top["mean"])
            best[strategy] = float(top["mean"])
        base = optimum[np.isclose(optimum.v_s, v_s) & optimum.baseline.astype(bool)]
        assert len(base) == 1 and base.strategy.iloc[0] == max(best, key=best.get), v_s
    baseline_mean = {
        float(r.v_s): float(r.mean) for r in optimum[optimum.baseline.astype(bool)].itertuples()
    }

    # guided runs: modes, the summary's means over replicates and end fractions
    guided = read_table(res / "guided/smoke24/summary.csv")
    by_config = {}
    for ds, chi in runs("guided/smoke24/*/vs*/*.zarr"):
        mode = ds["mode"].values
        counts = sum((mode == m).sum(axis=0) for m in (MODE_TRACK, MODE_INTERCEPT, MODE_BASELINE))
        assert np.all(counts == mode.shape[0])  # every swimmer in one of the three modes
        key = (ds.attrs["variant"], float(ds.attrs["v_s_u_rms"]), ds.attrs["strategy"])
        by_config.setdefault(key, []).append((chi, mode))
    assert len(guided) == len(by_config) == 2 * 2 * 2
    for row in guided.itertuples():
        reps = by_config[(row.variant, float(row.v_s), row.strategy)]
        assert _close(row.mean, np.mean([chi.mean() for chi, _ in reps])), row
        f_track = np.mean([(m[:, -1] == MODE_TRACK).mean() for _, m in reps])
        f_base = np.mean([(m[:, -1] == MODE_BASELINE).mean() for _, m in reps])
        assert _close(row.f_track_end, f_track) and _close(row.f_baseline_end, f_base), row
        assert row.f_track_end + row.f_baseline_end <= 1.0 + 1e-9
        assert _close(row.baseline_mean, baseline_mean[float(row.v_s)])

    # swarms: the role fraction, the summary's means, p_target = 1 against a local run
    swarm = read_table(res / "swarm/smoke24/paper-horizon/summary.csv")
    by_p = {}
    for ds, chi in runs("swarm/smoke24/paper-horizon/vs*/*.zarr"):
        N = ds.sizes["trajectory"]
        p = float(ds.attrs["p_target"])
        n_target = max(1, min(N, math.floor(p * N + 0.5)))
        assert np.all((ds["role"].values == ROLE_TARGET).sum(axis=0) == n_target)
        by_p.setdefault(p, []).append((ds, chi))
    assert set(by_p) == {0.5, 1.0} and len(swarm) == 2
    for row in swarm.itertuples():
        reps = by_p[float(row.p_target)]
        means = np.array([chi.mean() for _, chi in reps])
        assert _close(row.mean, means.mean()), row
        if getattr(row, "n_replicates", 1) >= 2:  # the SE over initial-position replicates
            assert row.n_replicates == means.size
            assert _close(row.se_replicates, means.std(ddof=1) / math.sqrt(means.size)), row
        assert _close(row.baseline_mean, baseline_mean[float(row.v_s)])
        assert _close(row.diff, row.mean - row.baseline_mean)
        assert _close(row.f_target_time, float(row.p_target))
    flow = StoreFlow(res / "flow/smoke24/store.zarr")
    units = Units.from_card(card)
    for ds, chi in by_p[1.0]:
        # every swimmer a target: the swarm is its baseline, a local run from its positions
        strategy = local_strategy(ds.attrs["baseline_strategy"])
        pos0 = np.stack([ds[c].values[:, 0] for c in ("x", "y", "z")])
        local_run = simulate(
            flow,
            pos0,
            ds.attrs["v_s"],
            ds.attrs["T"],
            ds.attrs["dt_ctrl"],
            substeps=ds.attrs["substeps"],
            strategy_code=strategy.code,
            strategy_param=strategy.param_to_sim(float(ds.attrs["baseline_param"]), units),
            sampling=ds.attrs["sampling"],
            t_start=ds.attrs["t_start"],
        )
        z_local = local_run.pos[:, 2].T
        np.testing.assert_allclose(ds["z"].values, z_local, rtol=0, atol=1e-9)
        T = ds.attrs["T"]
        chi_local = (z_local[:, -1] - z_local[:, 0] - ds.attrs["v_s"] * T) / (card["u_rms"] * T)
        np.testing.assert_allclose(chi, chi_local, rtol=0, atol=1e-9)

    # the headline: the best baseline, and the swarm against it
    head = read_table(res / "headline/smoke24/headline.csv")
    rows = {str(q): r for q, r in zip(head["quantity"], head.itertuples())}
    best_local = next(r for q, r in rows.items() if q.startswith("best local"))
    assert _close(best_local.this_run, max(baseline_mean.values()))
    swarm_row = next(
        r for q, r in rows.items() if q.startswith("swarm at v_s = 2") and "minus" in q
    )
    p_below = swarm[swarm.p_target < 1]
    assert _close(swarm_row.this_run, p_below["mean"].max() - baseline_mean[2.0])


@pytest.mark.slow
def test_smoke_workflow_end_to_end(tmp_path):
    dry = smoke(tmp_path, "-n")
    counts = job_counts(dry.stdout + dry.stderr)
    n_runs = 2 * (1 + 2 + 2)
    assert counts.get("local_run") == n_runs and counts.get("flow_dns") == 1, counts
    # guided: 2 speeds x 2 strategies x 2 variants; swarm: 1 speed x 2 p_target x 1 T_p;
    # each times its replicates (initial-position seeds)
    cfg = yaml.safe_load(SMOKE.read_text())
    guided_reps = cfg["guided"].get("replicates", 1)
    swarm_reps = cfg["swarm"].get("replicates", 1)
    assert swarm_reps >= 2  # the summary's replicate SE is checked below
    assert counts.get("guided_run") == 8 * guided_reps, counts
    assert counts.get("swarm_run") == 2 * swarm_reps, counts

    run = smoke(tmp_path)
    # in-process swimmer jobs and no JHTDB jobs: the swimmer kernels were compiled (or
    # loaded) in the background while the flow jobs ran
    out = run.stdout + run.stderr
    assert "[warmup] DNS kernels ready" in out and "swimmer kernels ready" in out, out[-3000:]
    assert "(background)" in out
    figures = [f"results/figures/fig{k}.{ext}" for k in range(1, 6) for ext in ("pdf", "png")]
    tables = [
        "results/local/smoke24/optimum.csv",
        "results/guided/smoke24/summary.csv",
        "results/swarm/smoke24/paper-horizon/summary.csv",
        "results/headline/smoke24/headline.csv",
        "results/headline/smoke24/headline.md",
    ]
    for f in figures + tables + ["results/flow/smoke24/flow_card.json"]:
        assert (tmp_path / f).stat().st_size > 0, f
    headline = (tmp_path / "results/headline/smoke24/headline.md").read_text()
    assert "best guided" in headline and "Re_lambda" in headline
    check_smoke_numbers(tmp_path)

    again = smoke(tmp_path, "-n")
    assert "Nothing to be done" in again.stdout + again.stderr

    # the HTML report gathers every figure and table with its caption, and the flow card
    smoke(tmp_path, "--report", str(tmp_path / "report.html"))
    html = (tmp_path / "report.html").read_text(errors="replace")
    assert "flow card" in html.lower()
    for label in (
        "local strategies",
        "predictive modes (schematic)",
        "guided strategies",
        "interception and tracking",
        "swarm navigation",
    ):
        assert label in html, label
    for caption in (
        "Guided navigation (paper Sec. III)",
        "Swarm navigation (paper Sec. IV)",
        "headline numbers",
    ):
        assert caption in html, caption

    # one more speed: only its runs, its targets, its guided runs and the aggregates
    extra = tmp_path / "extra.yaml"
    extra.write_text(yaml.safe_dump({"local": {"v_s": ["0.5 u_rms", "1 u_rms", "2 u_rms"]}}))
    dry = smoke(tmp_path, "-n", extra_config=[extra])
    counts = job_counts(dry.stdout + dry.stderr)
    assert counts.get("local_run") == 5, counts
    assert counts.get("targets") == 1 and counts.get("local_summary") == 1, counts
    assert counts.get("speed_optimum") == 1 and counts.get("guided_run") == 4 * guided_reps, counts
    assert "flow_dns" not in counts and "swarm_run" not in counts, counts


def test_smoke_ensemble_end_to_end(tmp_path):
    """Two flows of the smoke config, one speed in u_eta: every stage per flow, then the
    ensemble tables (checked against the per-flow tables by hand) and Figs. 1, 3, 5."""
    import json

    import numpy as np

    from turbnav.io.results import open_dataset
    from turbnav.io.tables import read_table

    ens = ROOT / "config" / "smoke_ensemble.yaml"
    dry = smoke(tmp_path, "-n", extra_config=[ens])
    counts = job_counts(dry.stdout + dry.stderr)
    assert counts.get("flow_dns") == 2 and counts.get("local_run") == 2 * 3 * 5, counts
    assert counts.get("ensemble_tables") == 1 and counts.get("ensemble_figure") == 3, counts
    assert counts.get("reynolds") == 1, counts

    smoke(tmp_path, extra_config=[ens])
    flows = ("smoke24", "smoke24-s4")
    cards = {
        f: json.loads((tmp_path / f"results/flow/{f}/flow_card.json").read_text()) for f in flows
    }
    # the u_eta speed: the same config speed, each flow's own u_rms speed
    for f in flows:
        ds = open_dataset(tmp_path / f"results/local/{f}/vs4ueta/up-0.zarr")
        assert ds.attrs["speed"] == "4ueta"
        assert np.isclose(
            ds.attrs["v_s_u_rms"], 4 * cards[f]["u_eta"] / cards[f]["u_rms"], rtol=1e-12
        )
        assert np.isclose(ds.attrs["v_s_u_eta"], 4.0, rtol=1e-12)
    assert cards["smoke24"]["u_eta"] != cards["smoke24-s4"]["u_eta"]

    best = read_table(tmp_path / "results/ensemble/smoke/best.csv")
    opt = {f: read_table(tmp_path / f"results/local/{f}/optimum.csv") for f in flows}
    for speed in ("0.5", "2", "4ueta"):
        row = best[
            (best.speed == speed) & (best.strategy == "surf") & (best.estimator == "max_over_grid")
        ]
        assert len(row) == 1 and int(row.n_flows.iloc[0]) == 2
        a, b = (
            float(opt[f][(opt[f].speed == speed) & (opt[f].strategy == "surf")]["mean"].iloc[0])
            for f in flows
        )
        assert np.isclose(row["mean"].iloc[0], (a + b) / 2, rtol=1e-6)
        # two flows: sd = |a - b| / sqrt(2), se of the mean = sd / sqrt(2) = |a - b| / 2
        assert np.isclose(row["sd_flows"].iloc[0], abs(a - b) / np.sqrt(2), rtol=1e-6)
        assert np.isclose(row["se_mean"].iloc[0], abs(a - b) / 2, rtol=1e-6)
    assert (best.estimator == "half_split").any()
    paired = read_table(tmp_path / "results/ensemble/smoke/paired.csv")
    assert {"surf - cga", "paper:pred - baseline"} <= set(paired["pair"])
    for k in (1, 3, 5):
        for ext in ("pdf", "png"):
            assert (tmp_path / f"results/figures/smoke/fig{k}.{ext}").stat().st_size > 0
    assert not (tmp_path / "results/figures/fig1.pdf").exists()  # no single-flow figures
    for f in ("results/figures/reynolds.pdf", "results/figures/reynolds.png"):
        assert (tmp_path / f).stat().st_size > 0, f
    fits = read_table(tmp_path / "results/reynolds/fits.csv")
    assert {"best local at 2", "best local at 4ueta"} <= set(fits["label"]), fits["label"]
    again = smoke(tmp_path, "-n", extra_config=[ens])
    assert "Nothing to be done" in again.stdout + again.stderr


def test_local_runs_deleted_when_not_kept(tmp_path):
    """local.keep_runs false: the run datasets are temporary; the summary, the optimum and
    the target population that read them stay, and a second call reruns nothing."""
    from turbnav.io.tables import read_table

    no_keep = tmp_path / "no_keep.yaml"
    no_keep.write_text("local: {keep_runs: false}\n")
    wanted = ["results/local/smoke24/summary.csv", "results/targets/smoke24/vs2.zarr"]
    smoke(tmp_path, *wanted, extra_config=[no_keep])
    summary = read_table(tmp_path / wanted[0])
    assert len(summary) == 2 * 5 and (tmp_path / wanted[1]).is_dir()
    assert (tmp_path / "results/flow/smoke24/store.zarr").is_dir()
    assert not list((tmp_path / "results/local/smoke24").glob("vs*/*.zarr"))
    again = smoke(tmp_path, "-n", *wanted, extra_config=[no_keep])
    assert "Nothing to be done" in again.stdout + again.stderr
