"""The tuning study's machinery (turbnav.study.tuning): search space, trial values, a
resumable Optuna study, and the held-out summary against hand-computed numbers."""

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

optuna = pytest.importorskip("optuna")

from turbnav.study import tuning as T  # noqa: E402


def test_search_space_checks_name_the_key():
    dims = T.search_space(
        {
            "r_track_eta": {"low": 1, "high": 30, "log": True},
            "n_candidates": {"low": 5, "high": 100, "int": True},
            "j_stay": {"choices": ["horizon", "remaining"]},
        }
    )
    assert [d.name for d in dims] == ["r_track_eta", "n_candidates", "j_stay"]
    assert dims[0].log and dims[1].integer and dims[2].choices == ("horizon", "remaining")
    with pytest.raises(ValueError, match=r"tuning.space.r_track_eta: need finite low < high"):
        T.search_space({"r_track_eta": {"low": 3, "high": 1}})
    with pytest.raises(ValueError, match=r"tuning.space.x: a log range needs low > 0"):
        T.search_space({"x": {"low": 0, "high": 1, "log": True}})
    with pytest.raises(ValueError, match=r"tuning.space.x: missing high"):
        T.search_space({"x": {"low": 0}})
    with pytest.raises(ValueError, match="name at least one key"):
        T.search_space({})


def test_apply_values_replaces_a_quantity_in_any_unit():
    base = {"r_track_L": 0.02, "aim_margin_eta": 10, "smoothing_T_L": 0.07, "n_candidates": 50}
    run = {"p_target": 0.5, "T_p_T_E": 1.0, "j_stay": "horizon"}
    v, r = T.apply_values(base, run, {"r_track_eta": 4.0, "T_p_T_E": 0.5, "n_candidates": 7})
    assert v == {"aim_margin_eta": 10, "smoothing_T_L": 0.07, "n_candidates": 7, "r_track_eta": 4.0}
    assert r == {"p_target": 0.5, "T_p_T_E": 0.5, "j_stay": "horizon"}
    assert base["r_track_L"] == 0.02 and run["T_p_T_E"] == 1.0  # inputs untouched


def _objective(values):
    # two "flows" with a known optimum at x = 0.3, y = horizon
    x = values["x"]
    bonus = 0.1 if values["y"] == "horizon" else 0.0
    return {"a": -((x - 0.3) ** 2) + bonus, "b": -((x - 0.3) ** 2) + bonus + 0.2}


SPACE = {"x": {"low": 0.0, "high": 1.0}, "y": {"choices": ["horizon", "remaining"]}}


def test_trials_resume_after_an_interruption(tmp_path):
    db = tmp_path / "study.db"
    space = T.search_space(SPACE)
    lines = []
    study = T.open_study(db, "s", "tpe", seed=3)
    T.run_trials(
        study, _objective, space, 4, enqueue=[{"x": 0.5, "y": "remaining"}], log=lines.append
    )
    # a trial cut off while running (the process killed between ask and tell)
    study.ask()
    del study
    study = T.open_study(db, "s", "tpe", seed=3)
    states = [t.state.name for t in study.get_trials()]
    assert states == ["COMPLETE"] * 4 + ["FAIL"]
    T.run_trials(
        study, _objective, space, 12, enqueue=[{"x": 0.0, "y": "horizon"}], log=lines.append
    )
    tab = T.trials_table(study)
    assert len(tab) == 12 and 4 not in set(tab["number"])
    # trial 0 is the enqueued reference (not enqueued again on resume)
    assert tab.loc[0, "param:x"] == 0.5 and tab.loc[0, "param:y"] == "remaining"
    assert not (tab["param:x"] == 0.0).any() or tab.loc[tab["param:x"] == 0.0, "number"].min() > 4
    # the objective is the mean of the flows' values, each kept, and best_so_far a running max
    for _, row in tab.iterrows():
        ref = _objective({"x": row["param:x"], "y": row["param:y"]})
        assert math.isclose(row["chi:a"], ref["a"]) and math.isclose(row["chi:b"], ref["b"])
        assert math.isclose(row["value"], (ref["a"] + ref["b"]) / 2)
    assert np.array_equal(tab["best_so_far"], np.maximum.accumulate(tab["value"]))
    assert len(lines) == 12 and "ETA" in lines[-1]
    imp = T.importance_table(study)
    assert set(imp["param"]) == {"x", "y"} and math.isclose(imp["importance"].sum(), 1.0)


def test_unknown_sampler_is_named(tmp_path):
    with pytest.raises(
        ValueError, match=r"tuning.sampler = 'grid' \(allowed: tpe, cmaes, random\)"
    ):
        T.open_study(tmp_path / "s.db", "s", "grid")


def test_holdout_summary_against_hand_computation():
    rows = []
    chi = {
        ("paper", "f1"): [0.40, 0.44],
        ("paper", "f2"): [0.50, 0.52],
        ("tuned", "f1"): [0.46, 0.50],
        ("tuned", "f2"): [0.51, 0.55],
        ("baseline", "f1"): [0.45, 0.45],
        ("baseline", "f2"): [0.49, 0.49],
    }
    for (s, f), vals in chi.items():
        for r, v in enumerate(vals):
            rows.append(
                {
                    "set": s,
                    "flow": f,
                    "split": "test",
                    "replicate": r,
                    "chi_mean": v,
                    "se_within_run": 0.01 * (r + 1),
                }
            )
    out = T.holdout_summary(pd.DataFrame(rows)).set_index("set")
    tuned = out.loc["tuned"]
    f1, f2 = np.mean([0.46, 0.50]), np.mean([0.51, 0.55])
    assert math.isclose(tuned["mean"], (f1 + f2) / 2)
    sd = np.std([f1, f2], ddof=1)
    assert math.isclose(tuned["sd_flows"], sd) and math.isclose(
        tuned["se_flows"], sd / math.sqrt(2)
    )
    # replicate SE: SD over the two replicates / sqrt(2), averaged over the flows
    se_rep = np.mean([np.std([0.46, 0.50], ddof=1), np.std([0.51, 0.55], ddof=1)]) / math.sqrt(2)
    assert math.isclose(tuned["se_replicates"], se_rep)
    assert math.isclose(tuned["se_within_run"], 0.015)
    d = np.array([f1 - 0.42, f2 - 0.51])
    assert math.isclose(tuned["diff_paper"], d.mean())
    assert math.isclose(tuned["diff_paper_se_flows"], d.std(ddof=1) / math.sqrt(2))
    db = np.array([f1 - 0.45, f2 - 0.49])
    assert math.isclose(tuned["diff_baseline"], db.mean())
    assert "diff_paper" not in out.columns or math.isnan(out.loc["paper", "diff_paper"])


def test_check_tuning_names_the_key():
    from turbnav.pipeline.tuning_job import check_tuning

    tu = {
        "train_flows": ["a"],
        "test_flows": ["b"],
        "variant": "paper",
        "v_s": ["2 u_rms"],
    }
    check_tuning(tu, ["a", "b"], ["paper"], ["2"], ["2"])
    with pytest.raises(ValueError, match=r"tuning.test_flows: 'c' is not a flow.*allowed: a, b"):
        check_tuning({**tu, "test_flows": ["c"]}, ["a", "b"], ["paper"], ["2"], ["2"])
    with pytest.raises(ValueError, match=r"tuning.test_flows: \['a'\] are training flows too"):
        check_tuning({**tu, "test_flows": ["a"]}, ["a", "b"], ["paper"], ["2"], ["2"])
    with pytest.raises(ValueError, match=r"tuning.variant: 'x' \(allowed: paper\)"):
        check_tuning({**tu, "variant": "x"}, ["a", "b"], ["paper"], ["2"], ["2"])
    with pytest.raises(ValueError, match=r"tuning.v_s: '2 u_rms' is not in local.v_s"):
        check_tuning(tu, ["a", "b"], ["paper"], ["2"], ["4"])


TUNING_SMOKE = """
tuning:
  name: smoke
  v_s: [2.0 u_rms]
  variant: paper
  train_flows: [smoke24]
  test_flows: [smoke24-s4]
  n_trials: {n_trials}
  seed: 2
  n_swimmers: 48
  holdout_replicates: 2
  space:
    r_track_eta: {{low: 1, high: 20, log: true}}
    T_p_T_E: {{low: 0.25, high: 2.0}}
"""


@pytest.mark.slow
def test_tuning_workflow_resumes_and_checks_held_out_flows(tmp_path, snakemake_runner):
    """The tuning study end to end on the two smoke flows: trial 0 is the paper's values,
    a larger n_trials runs only the missing trials, and the held-out table has every set
    on every flow from every replicate."""
    from turbnav.io.tables import read_table

    root = Path(__file__).resolve().parents[1]
    configs = [root / "config/smoke.yaml", root / "config/smoke_ensemble.yaml"]
    cfg = tmp_path / "tuning.yaml"
    cfg.write_text(TUNING_SMOKE.format(n_trials=2))
    snakemake_runner(tmp_path, "tuning", configs=[*configs, cfg])
    d = tmp_path / "results/tuning/smoke/vs2"
    tab = read_table(d / "trials.csv")
    assert list(tab["number"]) == [0, 1]
    assert tab.loc[0, "param:r_track_eta"] == 10 and tab.loc[0, "param:T_p_T_E"] == 1.0
    rows = read_table(d / "holdout_runs.csv")
    assert len(rows) == 3 * 2 * 2
    assert set(rows["set"]) == {"tuned", "paper", "baseline"}
    assert dict(zip(rows["flow"], rows["split"])) == {"smoke24": "train", "smoke24-s4": "test"}
    # the paper set on the training flow from replicate 0 is trial 0 itself
    paper0 = rows[(rows["set"] == "paper") & (rows["flow"] == "smoke24") & (rows["replicate"] == 0)]
    assert math.isclose(paper0["chi_mean"].iloc[0], tab.loc[0, "value"], rel_tol=0, abs_tol=0)
    assert (tmp_path / "results/figures/tuning-smoke.png").stat().st_size > 10_000
    # resume: two more trials, the first two untouched
    cfg.write_text(TUNING_SMOKE.format(n_trials=4))
    snakemake_runner(tmp_path, "tuning", configs=[*configs, cfg])
    tab2 = read_table(d / "trials.csv")
    assert list(tab2["number"]) == [0, 1, 2, 3]
    assert tab2.iloc[:2].equals(tab)
    log = (tmp_path / "results/logs/tuning/smoke/vs2/tune.log").read_text()
    assert log.count("[tuning] trial ") == 2
