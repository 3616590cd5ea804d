"""Tables of the swarm studies (turbnav.study.swarm_studies) against hand and brute-force
computations."""

import math

import numpy as np
import pandas as pd
import xarray as xr

from turbnav.study.swarm_studies import paired_swarm_table, size_table, tracking_onset
from turbnav.swim.modes import MODE_BASELINE, MODE_INTERCEPT, MODE_TRACK, ROLE_PURSUER, ROLE_TARGET


def _runs():
    rows = []
    chi = {
        # (variant, p, T_p): per-replicate <chi_z>
        ("paper", 1.0, 1.0): [0.50, 0.54, 0.52],
        ("paper", 1.0, 0.5): [0.50, 0.54, 0.52],
        ("paper", 0.5, 1.0): [0.45, 0.47, 0.52],
        ("hyst", 0.5, 1.0): [0.49, 0.50, 0.56],
        ("hyst", 1.0, 1.0): [0.50, 0.54, 0.52],
    }
    for (var, p, tp), vals in chi.items():
        for r, v in enumerate(vals):
            rows.append(
                {
                    "variant": var, "j_stay": "horizon", "n_swimmers": 100, "speed": "4",
                    "v_s": 4.0, "T_p_T_E": tp, "p_target": p, "mean": v, "se": 0.01 + 0.001 * r,
                    "replicate": r, "run_key": f"{var}/p{p}-Tp{tp}-r{r}",
                }
            )  # fmt: skip
    return pd.DataFrame(rows)


def test_paired_differences_against_hand_computation():
    tab = paired_swarm_table(_runs(), "paper").set_index(["variant", "p_target", "T_p_T_E"])
    h = tab.loc[("hyst", 0.5, 1.0)]
    assert math.isclose(h["chi"], np.mean([0.49, 0.50, 0.56]))
    assert math.isclose(h["se_replicates"], np.std([0.49, 0.50, 0.56], ddof=1) / math.sqrt(3))
    assert math.isclose(h["se_within_run"], 0.011)
    d = np.array([0.49 - 0.45, 0.50 - 0.47, 0.56 - 0.52])
    assert math.isclose(h["diff_reference"], d.mean())
    assert math.isclose(h["diff_reference_se"], d.std(ddof=1) / math.sqrt(3))
    b = np.array([0.49 - 0.50, 0.50 - 0.54, 0.56 - 0.52])
    assert math.isclose(h["diff_baseline"], b.mean())
    assert math.isclose(h["diff_baseline_se"], b.std(ddof=1) / math.sqrt(3))
    assert math.isclose(h["f_replicates_above_baseline"], 1 / 3)
    p = tab.loc[("paper", 0.5, 1.0)]
    assert math.isnan(p["diff_reference"])
    assert math.isclose(p["diff_baseline"], np.mean([-0.05, -0.07, 0.0]))
    # the baseline itself differs from itself by exactly 0
    assert tab.loc[("paper", 1.0, 0.5), "diff_baseline"] == 0.0


def _dataset(mode, role, R, tau_eta=0.5, eta=0.1):
    n, nt = mode.shape
    return xr.Dataset(
        {
            "mode": (("trajectory", "time"), mode.astype(np.int8)),
            "role": (("trajectory", "time"), role.astype(np.int8)),
            "R": (("trajectory", "time"), R),
        },
        coords={"time": 3.0 + 0.25 * np.arange(nt)},
        attrs={"tau_eta": tau_eta, "eta": eta},
    )


def test_tracking_onset_against_a_loop():
    rng = np.random.default_rng(4)
    n, nt = 40, 30
    mode = rng.choice(
        [MODE_TRACK, MODE_INTERCEPT, MODE_BASELINE], size=(n, nt), p=[0.05, 0.6, 0.35]
    )
    mode[:5] = MODE_INTERCEPT  # some never track
    role = np.where(rng.random((n, nt)) < 0.3, ROLE_TARGET, ROLE_PURSUER)
    R = rng.uniform(0.1, 2.0, (n, nt))
    ds = _dataset(mode, role, R)
    got = tracking_onset(ds)
    times, ever, r0 = [], [], []
    for i in range(n):
        if role[i, 0] != ROLE_PURSUER:
            continue
        ks = [k for k in range(nt) if mode[i, k] == MODE_TRACK]
        ever.append(bool(ks))
        if ks:
            times.append(0.25 * ks[0] / 0.5)
        if mode[i, 0] == MODE_INTERCEPT:
            r0.append(R[i, 0] / 0.1)
    assert math.isclose(got["T_int_tau_eta"], np.mean(times))
    assert math.isclose(got["f_never_track"], 1 - np.mean(ever))
    assert math.isclose(got["R0_eta"], np.mean(r0))


def test_size_table_averages_onsets_over_replicates():
    runs = _runs()
    # a second size with the same run keys (a run key does not name the size)
    runs = pd.concat([runs, runs.assign(n_swimmers=300)], ignore_index=True)
    onsets = pd.DataFrame(
        {
            "run_key": runs["run_key"],
            "n_swimmers": runs["n_swimmers"],
            "T_int_tau_eta": np.arange(len(runs), dtype=float),
        }
    )
    tab = size_table(runs, onsets, "paper").set_index(["variant", "p_target", "T_p_T_E"])
    for n in (100, 300):
        sel = runs[(runs.variant == "hyst") & (runs.p_target == 0.5) & (runs.n_swimmers == n)]
        got = tab[tab.n_swimmers == n].loc[("hyst", 0.5, 1.0), "T_int_tau_eta"]
        assert math.isclose(got, float(np.mean(sel.index)))


def _config(**swarm):
    from pathlib import Path

    import yaml

    root = Path(__file__).resolve().parents[1]
    with open(root / "config/config.yaml") as fh:
        cfg = yaml.safe_load(fh)
    cfg["swarm"].update(swarm)
    return cfg


def test_swarm_only_variants_resolve_over_their_base_and_are_checked():
    from pathlib import Path

    import pytest

    from turbnav.core.errors import ConfigError
    from turbnav.pipeline.config import load_schema, swarm_variant_params, validate_config

    schema = load_schema(
        Path(__file__).resolve().parents[1] / "workflow/schemas/config.schema.yaml"
    )
    cfg = _config(
        variants={
            "hyst": {"hysteresis_keep_ratio": 1.5},
            "resc": {"base": "rescaled", "n_candidates": 7},
        },
        compare_variants=["hyst", "resc"],
    )
    validate_config(cfg, schema)
    params = swarm_variant_params(cfg)
    assert params["hyst"] == {**cfg["guided"]["variants"]["paper"], "hysteresis_keep_ratio": 1.5}
    assert params["resc"] == {**cfg["guided"]["variants"]["rescaled"], "n_candidates": 7}
    assert params["paper"] == cfg["guided"]["variants"]["paper"]
    bad = [
        ({"paper": {"n_candidates": 3}}, r"swarm.variants.paper: 'paper' is a guided variant"),
        ({"x": {"base": "nope"}}, r"swarm.variants.x.base: 'nope' is not a guided variant"),
        ({"x": {"n_candidates": 0}}, r"swarm.variants.x: 0 is less than the minimum of 1"),
        ({"x": {"r_track_L": 0.1}}, r"swarm.variants.x: give exactly one of r_track_eta"),
        ({"x": {"no_such_key": 1}}, r"swarm.variants.x: Additional properties"),
    ]
    for variants, msg in bad:
        with pytest.raises(ConfigError, match=msg):
            validate_config(_config(variants=variants), schema)
    with pytest.raises(ConfigError, match=r"compare_variants\[0\]: 'y' is not a guided or swarm"):
        validate_config(_config(compare_variants=["y"]), schema)


def test_study_figures_are_written(tmp_path):
    from turbnav.study.figures.swarm_studies import figure_swarm_sizes, figure_swarm_variants

    runs = _runs()
    out = figure_swarm_variants(paired_swarm_table(runs, "paper"), "paper", tmp_path / "variants")
    runs = pd.concat([runs, runs.assign(n_swimmers=300)], ignore_index=True)
    onsets = runs[["run_key", "n_swimmers"]].assign(T_int_tau_eta=0.5, R0_eta=20.0)
    out += figure_swarm_sizes(size_table(runs, onsets, "paper"), tmp_path / "sizes")
    assert sorted(p.rsplit("/", 1)[1] for p in out) == [
        "sizes.pdf", "sizes.png", "variants.pdf", "variants.png",
    ]  # fmt: skip
    assert all((tmp_path / p.rsplit("/", 1)[1]).stat().st_size > 5000 for p in out)
